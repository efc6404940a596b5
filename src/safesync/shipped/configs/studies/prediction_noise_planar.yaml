# The predictive variant's two predictors fed by a tracker that gives noisy positions only
# (data/noisy_circles.py writes the recordings: the paper's circle at 100 Hz with 0, 1 and
# 3 mm of noise per axis). The Taylor predictor extrapolates with derivatives estimated from
# the positions (the recorded-trajectory spline); the Kalman filter takes the positions alone,
# its measurement noise set to the largest of the three levels (a designer's tracker spec).
title: Prediction from noisy positions, planar 2-DoF arm
experiment: ../paper_planar2dof_tuned.yaml
set:
  - "human={source: recorded, path: studies/data/circle_noise_0mm.csv}"
  - controller.prediction.position_std=0.003
quick: [simulation.duration=8]
sweep:
  grid:
    human.path: [studies/data/circle_noise_0mm.csv, studies/data/circle_noise_1mm.csv,
                 studies/data/circle_noise_3mm.csv]
    delay.T: [0.45, 0.9]
    controller.variant: [paper, predictive]
    controller.prediction.method: [taylor, kalman]
