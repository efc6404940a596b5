# The same experiment as joints_ur5_all6 (configs/ur5_6dof.yaml: the same hand path, delay,
# bounds, start position, 1 kHz control and 10 kHz plant) with the three wrist joints locked at
# the angles the six-joint run starts from, and the IK of the three active joints seeded at the
# six-joint start's first three angles: both arms start from the same configuration (to 1e-9
# rad; tests/test_report.py checks it). gains: auto designs the gains for the 3-joint model.
# The six-joint start is the IK solution of initial.p nearest ur5_6dof's ik_seed (0.032 rad from
# it: the seed's own position is 11.9 mm from initial.p), so these angles are the seed's to
# 0.006 rad.
title: UR5, the three wrist joints locked at the six-joint start (configs/ur5_6dof.yaml)
experiment: ../ur5_6dof.yaml
set:
  - "robot.lock={wrist_1_joint: 2.48812515, wrist_2_joint: -2.59143224, wrist_3_joint: 3.36342000}"
  - "initial.ik_seed=[5.39086492, -0.48389286, 2.25038139]"
quick: [simulation.duration=0.5]
