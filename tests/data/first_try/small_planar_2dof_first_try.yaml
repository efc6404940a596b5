# Test data (issue 7): a first try as a new user writes it for a 2-DoF arm with 0.1 m and 0.2 m
# links: the path and bounds of `safesync init`, but the gains and the initial estimates copied
# from the closest shipped config (paper_planar2dof_tuned). The first torque is far beyond the
# effort limits and the plant state goes non-finite within a fraction of a second.
name: small_planar_2dof_first_try
seed: 0
robot:
  file: small_planar_2dof.urdf
  task_axes: xy
  gravity: [0.0, -9.81, 0.0]     # a vertical plane, as the paper's arm
human:
  # A Lissajous path around a well-conditioned configuration clear of the joint limits
  # (reach 0.224 m; smallest sigma_min(J) along it 0.0677 m/rad).
  source: lissajous
  center: [0.04152, 0.195985]
  amplitude: [0.0269336, 0.0269336]
  angular_frequency: [0.6, 0.6]
  phase: [0, -1.5708]
delay:
  T: 0.3
controller:
  k_r: 0.1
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
  # |e_i| < k_m,i: half the path amplitude, and at least 4 T times the peak hand speed.
  k_m: [0.0193922, 0.0193922]
initial:
  # p_h(0) offset by 10 % of k_m, on the path's own IK branch.
  p: [0.0703928, 0.195985]
  ik_branch: nearest
  ik_seed: [-0.0151371, 1.74427]
  zeta_j: [0.5, 0.25]
  zeta_y: [0.502, 0.082, 0.158, 0.0185, 9.5, 2.78, 0.0185]
  zeta_y_convention: paper_2link
simulation:
  duration: 10
  plant_rate: 1000
  control_rate: 100
