# The paper's controller with the predictive variant's tightened bound k_m - delta
# (delta = 0.25 k_m, the default controller.prediction.max_shift): separates what the tighter
# (stiffer) barrier buys from what the prediction buys.
title: Delay sweep, planar 2-DoF arm, paper's controller with the bound k_m - delta
experiment: ../paper_planar2dof_tuned.yaml
set: ["bounds={k_m: [0.3, 1.05]}"]
quick: [simulation.duration=8]
sweep:
  grid:
    delay.T: [0.0, 0.1, 0.2, 0.3, 0.45, 0.6, 0.75, 0.9, 1.0]
