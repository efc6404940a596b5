# The first seconds are where a wrong nominal model shows (the start transient, before the
# estimates have moved): short runs. 100 nominal models within +-10 % of the truth (masses,
# inertias, COMs, lengths), each giving
# the initial estimates zeta_j(0), zeta_y(0); the gains are the tuned paper's.
title: Robustness to the nominal model, planar 2-DoF (+-10 %, 100 models)
experiment: ../paper_planar2dof_tuned.yaml
set:
  - "robot.nominal={spread: 0.1}"
  - initial.zeta_j=nominal
  - initial.zeta_y=nominal
  - initial.zeta_y_convention=base
  - simulation.duration=10
quick: [simulation.duration=3]
quick_seeds: 3
sweep:
  seeds: 100
