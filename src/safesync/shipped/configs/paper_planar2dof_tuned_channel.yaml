# yaml-language-server: $schema=experiment.schema.json
# The tuned paper scenario over a realistic measurement channel, through the safety supervisor
# (docs/reliability.md): the hand reaches the robot after a true delay of 0.40 s plus uniform
# jitter in [0, 30] ms, sampled at 50 Hz, with 5 % Bernoulli loss. The controller still assumes
# T = 0.45 s, which covers delay + jitter + one sensor period, so every tick has data for t - T.
# Torques are limited to the URDF effort limits and 1000 N m/s.
name: paper_planar2dof_tuned_channel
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
  inverse:
    method: damped
    damping: 0.2
    threshold: 0.3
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
channel:
  sensor_rate_hz: 50
  delay_s: 0.40
  jitter: uniform
  jitter_low_s: 0.0
  jitter_high_s: 0.03
  loss: bernoulli
  loss_probability: 0.05
safety:
  max_hold: 20
  torque_rate_limit: 1000.0
