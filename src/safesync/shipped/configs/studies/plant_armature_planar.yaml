# Rotor inertia (armature) on every joint of the MuJoCo plant, unknown to the controller.
title: Armature the regressor does not model, planar 2-DoF (MuJoCo plant)
experiment: ../paper_planar2dof_tuned.yaml
set:
  - plant.engine=mujoco
  - safety.barrier_margin_stop=0.02
  - robot.nominal.spread=0.1
  - initial.zeta_j=nominal
  - initial.zeta_y=nominal
  - initial.zeta_y_convention=base
quick: [simulation.duration=1]
sweep:
  grid:
    plant.armature: [0.1, 0.5]
