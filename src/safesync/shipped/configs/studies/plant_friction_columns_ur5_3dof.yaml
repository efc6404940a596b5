# The same dry friction as plant_friction_ur5_3dof.yaml, given as the robot's own friction
# (robot.friction.coulomb): the MuJoCo plant renders it as frictionloss and the dynamic
# regressor gets its smooth Coulomb columns f_c tanh(qdot / epsilon).
title: Dry friction with the regressor's Coulomb columns, UR5 3-DoF (MuJoCo plant)
experiment: ../ur5_3dof.yaml
set:
  - plant.engine=mujoco
  - safety.barrier_margin_stop=0.02
  - robot.nominal.spread=0.1
  - initial.zeta_j=nominal
  - initial.zeta_y=nominal
quick: [simulation.duration=1]
sweep:
  grid:
    robot.friction.coulomb: [[0.5, 0.5, 0.5], [2.0, 2.0, 2.0], [4.0, 4.0, 4.0]]
