# yaml-language-server: $schema=experiment.schema.json
# The spatial RRR arm (robots/spatial_3dof.urdf) following a 3-D Lissajous hand path that stays
# inside its workspace. zeta_j(0) is about 70 % of the truth, zeta_y(0) is zero (nothing known).
name: spatial_3dof_lissajous
seed: 0
robot:
  file: ../robots/spatial_3dof.yaml
human:
  source: lissajous
  center: [0.50, 0.15, 0.40]
  amplitude: [0.08, 0.12, 0.08]
  angular_frequency: [0.6, 0.6, 1.2]
  phase: [0.0, -1.5707963267948966, 0.0]
delay:
  T: 0.3
controller:
  k_r: 5.0
  k_phi: 1.0
  k1: 0.5
  k_icl: 100.0
  gamma_kinematic: 1.0
  gamma_dynamic: 0.5
  sigma: 0.002
  inverse: {method: damped, damping: 0.05, threshold: 0.1}
icl:
  stack_size: 25
  window: 0.2
bounds:
  k_m: [0.3, 0.3, 0.3]
initial:
  p: [0.55, 0.17, 0.42]
  ik_branch: elbow_up
  zeta_j: [0.02, 0.02, 0.3, 0.01, 0.25, -0.02]
  zeta_y: [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]
simulation:
  duration: 30.0
  plant_rate: 1000
  control_rate: 100
