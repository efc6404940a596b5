# What the barrier is for: a tight bound on x (k_m = [0.25, 1.4] m instead of [0.4, 1.4]) on the
# tuned paper scenario. The quadratic no_barrier variant tracks as well on average but its error
# leaves the bound; the BLF keeps it inside, provided the control rate is high enough for the
# stiffer barrier term (at 100 Hz the sampled loop of the BLF diverges: both rates are run).
title: Tight bound, BLF against a quadratic Lyapunov function (planar 2-DoF)
experiment: ../paper_planar2dof_tuned.yaml
set: ["bounds={k_m: [0.25, 1.4]}", simulation.plant_rate=2000, simulation.duration=20]
quick: [simulation.duration=4]
sweep:
  grid:
    simulation.control_rate: [100, 1000]
    controller.variant: [paper, no_barrier]
