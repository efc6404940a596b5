# Every link's mass and inertia scaled in the MuJoCo plant (the nominal model is drawn around
# the URDF, not around the scaled plant).
title: Link masses off by a factor, planar 2-DoF (MuJoCo plant)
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
    plant.mass_scale: [0.8, 1.2]
