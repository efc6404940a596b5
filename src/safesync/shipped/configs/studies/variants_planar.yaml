# Every controller variant on the paper's planar arm (the tuned paper scenario, T = 0.45 s).
title: Controller variants, planar 2-DoF arm (tuned paper scenario)
experiment: ../paper_planar2dof_tuned.yaml
quick: [simulation.duration=5]
figures: true
sweep:
  grid:
    controller.variant: [paper, no_barrier, no_icl, known_model, predictive]
