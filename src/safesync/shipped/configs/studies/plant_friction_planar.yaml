# The MuJoCo plant with dry joint friction (frictionloss, plant.coulomb_friction) that the
# controller's dynamic regressor has no column for; estimates from a nominal model (+-10 %).
title: Dry friction the regressor does not model, planar 2-DoF (MuJoCo plant)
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
    plant.coulomb_friction: [0.0, 0.5, 2.0, 4.0]
