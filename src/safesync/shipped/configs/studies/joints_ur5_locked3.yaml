# The same experiment as joints_ur5_all6 (configs/ur5_6dof.yaml: the same hand path, delay,
# bounds, start, 1 kHz control and 10 kHz plant) with the three wrist joints locked at their
# start angles (the 6-joint start's last three ik_seed values), so that the IK seed of the three
# active joints is the 6-joint start's first three: both arms start from the same configuration.
# gains: auto designs the gains for the 3-joint model.
title: UR5, the three wrist joints locked at the 6-joint start (configs/ur5_6dof.yaml)
experiment: ../ur5_6dof.yaml
set:
  - "robot.lock={wrist_1_joint: 2.48538, wrist_2_joint: -2.59739, wrist_3_joint: 3.36342}"
  - "initial.ik_seed=[5.36816, -0.483464, 2.27126]"
quick: [simulation.duration=0.5]
