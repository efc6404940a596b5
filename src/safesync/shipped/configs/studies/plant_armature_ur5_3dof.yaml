# Rotor inertia (armature) on every joint of the MuJoCo plant, unknown to the controller.
title: Armature the regressor does not model, UR5 3-DoF (MuJoCo plant)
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
    plant.armature: [0.1, 0.5]
