# Every link's mass and inertia scaled in the MuJoCo plant (the nominal model is drawn around
# the URDF, not around the scaled plant).
title: Link masses off by a factor, UR5 3-DoF (MuJoCo plant)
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
    plant.mass_scale: [0.8, 1.2]
