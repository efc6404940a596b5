# yaml-language-server: $schema=experiment.schema.json
# The paper's Section IV scenario, with the paper's values exactly.
# Planar 2-DoF arm (links 0.85 m / 1.3 m, masses 0.558 / 0.291 kg), human circle
# p_h = [0.55 + 0.2 cos 0.5t, 0.25 + 0.2 sin 0.5t], delay T = 0.45 s, 50 s at 100 Hz.
# Not benign: the arm cannot reach |p| < 0.45 m and the circle comes within 0.404 m of the base,
# so J-hat turns singular once a cycle. With the default singularity-robust inverse this run
# stops with an honest fault (see docs/paper_scenario.md); paper_planar2dof_tuned.yaml changes
# only what it must.
name: paper_planar2dof
seed: 0
robot:
  file: ../robots/planar_2dof.yaml
human:
  source: paper_circle
delay:
  T: 0.45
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
  human: [0.75, 0.45]
  robot: [1.15, 1.85]        # k_m = robot - human = [0.4, 1.4]
initial:
  p: [0.78, 0.23]
  ik_branch: elbow_up
  zeta_j: [0.5, 0.25]
  # The paper's zeta_y(0), read as [a1, a2, a3, f_v1, g a4, g a5, f_v2] of the classic 2-link set
  # (docs/parameters.md); converted to safesync's base parameters on load.
  zeta_y: [0.502, 0.082, 0.158, 0.0185, 9.5, 2.78, 0.0185]
  zeta_y_convention: paper_2link
simulation:
  duration: 50.0
  plant_rate: 1000
  control_rate: 100
  torque_limits: none    # the paper's exact run: no actuator limit (the URDF's are 50 N m)
