# yaml-language-server: $schema=experiment.schema.json
# The paper's planar arm following an ellipse that stays inside its workspace (0.45 m < |p| <
# 2.15 m): a benign companion of the paper scenario. The paper's gains except k_r = 3 (the paper's
# k_r = 0.1 lets the over-estimated gravity of zeta_y(0) throw the arm out of its bounds within
# 1 s from this more stretched start).
name: planar_2dof_ellipse
seed: 0
robot:
  file: ../robots/planar_2dof.yaml
human:
  source: ellipse
  center: [0.9, 0.4]
  semi_axes: [0.25, 0.15]
  angular_frequency: 0.5
delay:
  T: 0.45
controller:
  k_r: 3.0
  k_phi: 1.0
  k1: 0.8
  k_icl: 100.0
  gamma_kinematic: 1.0
  gamma_dynamic: 0.5
  sigma: 0.002
icl:
  stack_size: 25
  window: 0.2
bounds:
  k_m: [0.4, 0.4]
initial:
  p: [1.12, 0.42]
  ik_branch: elbow_up
  zeta_j: [0.5, 0.25]
  zeta_y: [0.502, 0.082, 0.158, 0.0185, 9.5, 2.78, 0.0185]
  zeta_y_convention: paper_2link
simulation:
  duration: 50.0
