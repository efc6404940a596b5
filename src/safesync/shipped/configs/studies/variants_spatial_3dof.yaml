# Every controller variant on the spatial RRR arm following a 3-D Lissajous path.
title: Controller variants, spatial 3-DoF arm (robots/spatial_3dof)
experiment: ../spatial_3dof_lissajous.yaml
quick: [simulation.duration=3]
sweep:
  grid:
    controller.variant: [paper, no_barrier, no_icl, known_model, predictive]
