# yaml-language-server: $schema=experiment.schema.json
# The UR5 from example-robot-data with its three wrist joints locked at neutral (a 3-DoF arm,
# task point at tool0), following a 3-D hand path in front of it. zeta_j(0) is about 70 % of the
# truth and zeta_y(0) is zero: the gradient law must learn gravity from scratch.
name: ur5_3dof
seed: 0
robot:
  file: ../robots/ur5_3dof.yaml
human:
  source: lissajous
  center: [0.45, 0.30, 0.20]
  amplitude: [0.10, 0.10, 0.08]
  angular_frequency: [0.5, 0.5, 1.0]
  phase: [0.0, -1.5707963267948966, 0.0]
delay:
  T: 0.3
controller:
  k_r: 20.0
  k_phi: 5.0
  k1: 0.5
  k_icl: 100.0
  gamma_kinematic: 1.0
  gamma_dynamic: 2.0
  sigma: 0.002
  inverse: {method: damped, damping: 0.05, threshold: 0.1}
icl:
  stack_size: 25
  window: 0.2
bounds:
  k_m: [0.3, 0.3, 0.3]
initial:
  p: [0.57, 0.32, 0.22]
  ik_branch: elbow_up
  zeta_j: [0.13, 0.30, 0.07, 0.27]
  zeta_y: [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]
simulation:
  duration: 30.0
  plant_rate: 1000
  control_rate: 100
