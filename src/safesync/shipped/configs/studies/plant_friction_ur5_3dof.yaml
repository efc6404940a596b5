# The MuJoCo plant with dry joint friction (frictionloss, plant.coulomb_friction) that the
# controller's dynamic regressor has no column for; estimates from a nominal model (+-10 %).
title: Dry friction the regressor does not model, UR5 3-DoF (MuJoCo plant)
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
    plant.coulomb_friction: [0.0, 0.5, 2.0, 4.0]
