# Every controller variant on the UR5 with its wrist locked (example-robot-data meshes).
title: Controller variants, UR5 3-DoF (wrist locked)
experiment: ../ur5_3dof.yaml
quick: [simulation.duration=3]
sweep:
  grid:
    controller.variant: [paper, no_barrier, no_icl, known_model, predictive]
