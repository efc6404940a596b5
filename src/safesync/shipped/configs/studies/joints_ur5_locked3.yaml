# The same experiment as joints_ur5_all6 (configs/ur5_6dof.yaml: the same hand path, delay,
# bounds, start position, 1 kHz control and 10 kHz plant) with the three wrist joints locked at
# the angles the six-joint run starts from, and the IK of the three active joints seeded at the
# six-joint start's first three angles: both arms start from the same configuration (to 1e-9
# rad; tests/test_report.py checks it). gains: auto designs the gains for the 3-joint model.
# The six-joint start is the IK solution of initial.p from ur5_6dof's ik_seed, not the ik_seed
# itself, whose wrist angles (2.48538, -2.59739, 3.36342) are another configuration.
title: UR5, the three wrist joints locked at the six-joint start (configs/ur5_6dof.yaml)
experiment: ../ur5_6dof.yaml
set:
  - "robot.lock={wrist_1_joint: 1.76430103, wrist_2_joint: -1.82211685, wrist_3_joint: 1.68170881}"
  - "initial.ik_seed=[2.56588249, 1.92336028, 2.22759859]"
quick: [simulation.duration=0.5]
