# The first seconds are where a wrong nominal model shows (the start transient, before the
# estimates have moved): short runs. 100 nominal models within +-10 % of the truth for the
# UR5 3-DoF, each giving the initial
# estimates; the gains are those of configs/ur5_3dof.yaml.
title: Robustness to the nominal model, UR5 3-DoF (+-10 %, 100 models)
experiment: ../ur5_3dof.yaml
set:
  - "robot.nominal={spread: 0.1}"
  - initial.zeta_j=nominal
  - initial.zeta_y=nominal
  - simulation.duration=8
quick: [simulation.duration=2]
quick_seeds: 3
sweep:
  seeds: 100
