# yaml-language-server: $schema=experiment.schema.json
# The paper's scenario with the one change it needs to satisfy the paper's claims on this plant.
#
# Changed (and only this): the singularity-robust inverse of J-hat, damping 0.01 -> 0.2 m/rad
# and threshold 0.05 -> 0.3 m/rad. Why: the reference leaves the reachable workspace once per
# cycle (|p| >= 0.45 m, the circle reaches 0.404 m), where J-hat is singular; with light damping
# qdot_r = J# (pdot_hT + k1 phi e) and its derivative grow to hundreds of rad/s and the
# M qddot_r feed-forward drives the arm out of its bounds within 7 s. Heavier damping bounds
# ||J#|| <= 1/(2 lambda) = 2.5 rad/m near the singular arc. Every paper gain is unchanged.
name: paper_planar2dof_tuned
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
