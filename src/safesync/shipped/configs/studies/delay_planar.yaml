# RMS e_p (the error to the *current* hand) against the delay T, paper vs predictive.
title: Delay sweep, planar 2-DoF arm
experiment: ../paper_planar2dof_tuned.yaml
quick: [simulation.duration=8]
sweep:
  grid:
    delay.T: [0.0, 0.1, 0.2, 0.3, 0.45, 0.6, 0.75, 0.9, 1.0]
    controller.variant: [paper, predictive]
