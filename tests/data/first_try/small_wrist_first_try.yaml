# Test data (issue 7): a first try for a small 3-DoF arm with its wrist locked: the path and
# bounds of `safesync init`, the gains copied from the closest shipped config (ur5_3dof).
# k_r dt = 0.2 against 2 lambda_min(M) of about 5e-4 kg m^2: the sampled loop is unstable.
name: small_wrist_first_try
seed: 0
robot:
  file: small_wrist_4dof.urdf
  task_frame: tool
  task_axes: xyz
  lock: {wrist_joint: null}   # at neutral
  # The model the engineer has: here a +-10 % perturbation of the URDF (masses, inertias,
  # COMs, lengths). Replace by `file: <manufacturer URDF>` when you have one.
  nominal: {spread: 0.1, seed: 1}
human:
  # A Lissajous path around a well-conditioned configuration clear of the joint limits
  # (reach 0.195 m; smallest sigma_min(J) along it 0.0818 m/rad).
  source: lissajous
  center: [0.0623012, 0.116606, 0.0948587]
  amplitude: [0.0233814, 0.0233814, 0.0233814]
  angular_frequency: [0.6, 0.6, 1.2]
  phase: [0, -1.5708, 0]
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
icl:
  stack_size: 25
  window: 0.2
bounds:
  # |e_i| < k_m,i: half the path amplitude, and at least 4 T times the peak hand speed.
  k_m: [0.0376424, 0.0376424, 0.0376424]
initial:
  # p_h(0) offset by 10 % of k_m, on the path's own IK branch.
  p: [0.0894468, 0.116606, 0.11824]
  ik_branch: nearest
  ik_seed: [0.937092, 0.803287, -1.88235]
  zeta_j: nominal
  zeta_y: 0
simulation:
  duration: 10
  plant_rate: 1000
  control_rate: 100
