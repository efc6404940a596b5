"""The fixed-step plant against the smoothed Coulomb friction, and the ICL data it biases.

The true plant's joint friction f_i(qdot) = f_v,i qdot_i + f_c,i tanh(qdot_i / eps)
(:mod:`safesync.model.friction`) has at rest the slope

    F = diag(f_v + f_c / eps)   [N m s/rad]:

near qdot = 0 the friction is a damper F on the inertia M(q). Its modes are the generalized
eigenpairs F v_k = mu_k M v_k (M^{-1} F is similar to the symmetric L^{-1} F L^{-T}, M = L L^T:
mu_k real, >= 0 [1/s]). The fixed-step RK4 plant damps a mode stably only while
dt_p mu_k < RK4_DAMPING_LIMIT (2.785, the stability interval of the classical RK4 step on
the negative real axis). A Coulomb mode beyond it does not blow up (outside |qdot_i| < eps the
tanh saturates and the slope is gone), but whenever the joints of the mode rest or turn the
step settles on a spurious motion, a fixed point or a flip from step to step, in which the
position advances at a rate that differs from the velocity by a share of eps: on the paper's
planar arm with 1 N m on each joint, held against gravity plus 0.5 N m, (q_k+1 - q_k) / dt_p
and (v_k + v_k+1) / 2 agree to 1e-9 eps at dt_p mu_max = 2.6, differ by 0.15 eps at 3.0 and
by 1.0 eps at 6.0 (``tests/test_friction_chatter.py``). The Talos arm (f_c = 1 N m on every
joint, eps = 0.01 rad/s) at 5 kHz has a mode at dt_p mu = 10.7; the RMS second difference of
its wrist velocities over the run was 5.7e-3 rad/s, against 7.5e-5 at 50 kHz (dt_p mu = 1.07).

The controller samples that velocity once per control period. ICL's window integral
Y = trapz(W_j) (:mod:`safesync.control.integral_window`) over L = window / dt_c samples then
carries, per unresolved mode, an error of about dt_c eps g_k per sample, taken with a random
sign (a fit, not derived: the spurious motions come and go as the joints rest and turn),
g_k = ||J v_k|| / ||v_k||_inf [m/rad] (the task-point speed of the mode when its fastest joint
moves at 1 rad/s), while U = p(t) - p(t - window) is exact. Against the window's displacement
v_p L dt_c (v_p the path's RMS speed [m/s]) the ICL data's relative residual is

    rho = eps sum_{k: dt_p mu_k > RK4_DAMPING_LIMIT} g_k / (v_p sqrt(L))

(:func:`chatter_residual`, the largest over the path's configurations). Predicted against the
residual |U - Y zeta_j| / |U| of the closed loop's own windows (median): the Talos arm at
500 / 5000 Hz 1.0e-3 against 1.3e-3 measured (9e-6 without its Coulomb friction; zeta_j-hat
2.88 % off at the end of 10 s, 0.05 % without it, 0.075 % at a 20 kHz plant, 0.81 % at 10 kHz);
the Z1 at 200 / 4000 Hz 1.6e-4 against 9.7e-5 (4.2e-5 without: zeta_j 0.21 %, 0.03 % without);
the xArm7 at 200 / 20000 Hz 3.9e-5 against 9.3e-5 (7.3e-5 without: zeta_j 0.10 %, 0.05 %
without). The modes the plant leaves unresolved there belong to the flange joints (g_k 2-5
mm/rad, the Talos wrist's 26 mm/rad). A residual rho of the ICL data moves zeta_j-hat by
the stack's conditioning times rho: the Kinova's trapezoid residual 4.4e-4 of |U| ended
1.26 % off, 1.0e-4 0.13 % (``experiment_generator.LOOP_BANDWIDTH_FACTOR``).
CHATTER_RESIDUAL_LIMIT was the largest rho `init`'s plant rate accepted. Measured, not derived.

*Every Coulomb mode resolved* (issue 17, the Z1). rho counts a mode by its task gain g_k, but
a mode of zero task gain still chatters in qdot: the Z1's joint6 and gripper (their Jacobian
columns are zero, g_k ~ 2-5 mm/rad with the URDF's geometry) have mu = 1.2e5 and 3.5e5 1/s
(f_c / (eps M_ii), M_77 = 3.2e-4 kg m^2), a time constant of 3-8 us that the 4 kHz plant
(dt_p mu = 86) does not resolve. Their sampled qdot chatters (the stuck gripper's read
-0.25 rad/s while q_7 stayed put): with W_y's friction at the measured qdot the gripper drifted
1.9 rad in 30 s, 0.94 rad past its limit; with it at qdot_r, the chatter entered W_j's columns
(which are not zero one by one) and zeta_j-hat ended 16 % off (10 s). The plant must therefore
resolve every Coulomb mode, whatever its task gain: ``init`` writes a plant rate with
dt_p max_q mu_max <= COULOMB_STEP_RATIO (:func:`coulomb_resolving_substeps`) and ``check``
warns beyond it (:func:`friction_chatter_findings`). Inside RK4's stability interval the
at-rest mode decays monotonically (the RK4 factor R(-x) = 1 - x + x^2/2 - x^3/6 + x^4/24 is
in (0.27, 1) for 0 < x < 2.785) and, away from rest, the tanh's slope is smaller still, so
the step's motion is the ODE's (``tests/test_friction_chatter.py``: 1e-9 eps at 2.6).
The accuracy of the fast transient itself does not matter: it lasts microseconds.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from safesync.human.trajectory import HumanTrajectory
from safesync.model.friction import FrictionModel
from safesync.model.plant import RigidBodyPlant
from safesync.preflight.failure_prediction import (
    RK4_DAMPING_LIMIT,
    WARNING,
    Finding,
    largest_damping_rate,
)
from safesync.settings import ExperimentConfig

CHATTER_RESIDUAL_LIMIT = 2e-4
"""Largest predicted relative residual rho of the ICL data from the plant's unresolved Coulomb
modes (module docstring)."""
COULOMB_STEP_RATIO = 2.5
"""Largest dt_p mu_max of the friction's slope at rest on the inertia (max over the path) that
``init`` writes and ``check`` passes: inside RK4's stability limit RK4_DAMPING_LIMIT = 2.785,
with 10 % left for the configurations the self-motion visits off the reference path (the Z1's
mu_max over random configurations spans 3.2-3.6e5 1/s)."""
SUBSTEP_DIGITS = 2
"""The plant steps per control period that the Coulomb rule writes are rounded up to this many
significant digits (691 -> 700)."""


class FrictionModes(NamedTuple):
    """The modes of the friction's slope at rest on the inertia, at one configuration.

    Attributes:
        rates: mu_k [1/s], ascending, (n,).
        task_gains: g_k = ||J v_k|| / ||v_k||_inf [m/rad], (n,).
    """

    rates: np.ndarray
    task_gains: np.ndarray


def friction_slope(friction: FrictionModel) -> np.ndarray:
    """F = f_v + f_c / eps [N m s/rad], (n,): the slope of the joint friction at qdot = 0."""
    return np.asarray(friction.viscous, dtype=float) + (
        np.asarray(friction.coulomb, dtype=float) / friction.smoothing
    )


def friction_modes(
    mass_matrix: np.ndarray, slope: np.ndarray, jacobian: np.ndarray
) -> FrictionModes:
    """The generalized eigenpairs F v = mu M v, F = diag(slope), and their task gains.

    With M = L L^T, mu and u are the eigenpairs of the symmetric L^{-1} F L^{-T} and
    v = L^{-T} u.

    Args:
        mass_matrix: M(q), (n, n) [kg m^2], positive definite.
        slope: The diagonal of F, (n,) [N m s/rad], >= 0.
        jacobian: J(q) on the task axes, (m, n) [m/rad].
    """
    lower = np.linalg.cholesky(mass_matrix)
    inverse = np.linalg.inv(lower)
    rates, vectors = np.linalg.eigh((inverse * slope) @ inverse.T)
    modes = inverse.T @ vectors
    gains = np.linalg.norm(jacobian @ modes, axis=0) / np.max(np.abs(modes), axis=0)
    return FrictionModes(np.maximum(rates, 0.0), gains)


def residual_scale(smoothing: float, path_speed: float, window_samples: float) -> float:
    """eps / (v_p sqrt(L)) [rad/m]: rho per unit g_k of an unresolved mode.

    Args:
        smoothing: eps [rad/s].
        path_speed: v_p, the RMS speed of the path [m/s], > 0.
        window_samples: L, control samples per ICL window.
    """
    return smoothing / (path_speed * np.sqrt(max(window_samples, 1.0)))


def chatter_residual(modes: list[FrictionModes], plant_rate_hz: float, scale: float) -> float:
    """rho of the module docstring: the largest over ``modes`` (one entry per configuration)
    of scale * sum of g_k over the modes with mu_k / plant_rate > RK4_DAMPING_LIMIT."""
    worst = 0.0
    for mode in modes:
        unresolved = mode.rates > RK4_DAMPING_LIMIT * plant_rate_hz
        worst = max(worst, scale * float(np.sum(mode.task_gains[unresolved])))
    return worst


def resolving_plant_rate(modes: list[FrictionModes], scale: float) -> float:
    """The smallest plant rate [Hz] at which :func:`chatter_residual` is at most
    CHATTER_RESIDUAL_LIMIT: at each configuration the fastest modes may stay unresolved while
    their summed rho stays within the limit, the next one must satisfy
    mu / rate <= RK4_DAMPING_LIMIT (0 when every mode may stay unresolved)."""
    needed = 0.0
    for mode in modes:
        order = np.argsort(mode.rates)[::-1]  # fastest first: the first left unresolved
        shares = np.cumsum(scale * mode.task_gains[order])
        allowed = int(np.searchsorted(shares, CHATTER_RESIDUAL_LIMIT, side="right"))
        if allowed < order.size:
            rate = float(mode.rates[order[allowed]]) / RK4_DAMPING_LIMIT
            while RK4_DAMPING_LIMIT * rate < mode.rates[order[allowed]]:  # rounding
                rate = float(np.nextafter(rate, np.inf))
            needed = max(needed, rate)
    return needed


class ChatterPrediction(NamedTuple):
    """The plant's Coulomb chatter along a path (module docstring).

    Attributes:
        residual: rho at the plant rate given to :func:`predict_chatter`.
        resolving_rate_hz: The smallest plant rate with rho <= CHATTER_RESIDUAL_LIMIT [Hz].
    """

    residual: float
    resolving_rate_hz: float


def predict_chatter(
    friction: FrictionModel,
    mass_matrices: list[np.ndarray],
    jacobians: list[np.ndarray],
    path_speed: float,
    window_samples: float,
    plant_rate_hz: float,
) -> ChatterPrediction:
    """rho and the rate that resolves it, for a plant with this friction along a path.

    Args:
        friction: The true plant's joint friction.
        mass_matrices: M(q_k) along the path, each (n, n) [kg m^2].
        jacobians: J(q_k) along the path, each (m, n) [m/rad].
        path_speed: v_p, the RMS speed of the human path [m/s].
        window_samples: L = icl.window / control period.
        plant_rate_hz: The plant rate the residual is predicted at [Hz].

    Returns:
        (0, 0) without Coulomb friction (an unresolved viscous mode diverges instead:
        ``check``'s ``plant_integrator``) or without a moving path.
    """
    if not np.any(np.asarray(friction.coulomb) > 0) or not path_speed > 0:
        return ChatterPrediction(0.0, 0.0)
    slope = friction_slope(friction)
    modes = [friction_modes(M, slope, J) for M, J in zip(mass_matrices, jacobians, strict=True)]
    scale = residual_scale(friction.smoothing, path_speed, window_samples)
    return ChatterPrediction(
        chatter_residual(modes, plant_rate_hz, scale), resolving_plant_rate(modes, scale)
    )


def coulomb_mode_rate(plant: RigidBodyPlant, configurations: np.ndarray) -> float:
    """max over ``configurations`` of mu_max [1/s], the fastest mode of the friction's slope at
    rest F = diag(f_v + f_c / eps) on M(q) (:func:`friction_modes`); 0 without Coulomb
    friction (a viscous mode is ``plant_integrator``'s)."""
    if not np.any(np.asarray(plant.friction.coulomb) > 0):
        return 0.0
    slope = friction_slope(plant.friction)
    return max(largest_damping_rate(plant.mass_matrix(q), slope) for q in configurations)


def coulomb_resolving_substeps(mode_rate: float, control_rate_hz: float) -> int:
    """The fewest plant steps per control period with dt_p mu_max <= COULOMB_STEP_RATIO,
    rounded up to SUBSTEP_DIGITS significant digits (0 when ``mode_rate`` is 0).

    Args:
        mode_rate: mu_max [1/s] (:func:`coulomb_mode_rate`).
        control_rate_hz: The control rate [Hz].
    """
    if not mode_rate > 0:
        return 0
    least = int(np.ceil(mode_rate / (COULOMB_STEP_RATIO * control_rate_hz)))
    unit = 10 ** max(len(str(least)) - SUBSTEP_DIGITS, 0)
    return int(-(-least // unit) * unit)


def path_speed(human: HumanTrajectory, times: np.ndarray) -> float:
    """v_p = sqrt(mean_k ||pdot_h(t_k)||^2) [m/s], the RMS speed of the human path."""
    velocities = np.array([np.asarray(human.sample(float(t)).velocity) for t in times])
    return float(np.sqrt(np.mean(np.sum(velocities**2, axis=1)))) if velocities.size else 0.0


def plant_chatter(
    plant: RigidBodyPlant,
    configurations: np.ndarray,
    speed: float,
    window_s: float,
    control_rate_hz: float,
    plant_rate_hz: float,
) -> ChatterPrediction:
    """:func:`predict_chatter` of ``plant`` along ``configurations`` with the ICL window
    ``window_s`` [s] sampled at ``control_rate_hz``."""
    if not np.any(np.asarray(plant.friction.coulomb) > 0):
        return ChatterPrediction(0.0, 0.0)
    masses = [plant.mass_matrix(q) for q in configurations]
    jacobians = [plant.task_kinematics(q).jacobian for q in configurations]
    return predict_chatter(
        plant.friction, masses, jacobians, speed, window_s * control_rate_hz, plant_rate_hz
    )


def friction_chatter_findings(
    config: ExperimentConfig,
    plant: RigidBodyPlant,
    configurations: np.ndarray,
    human: HumanTrajectory,
    times: np.ndarray,
) -> list[Finding]:
    """``check``'s warning when the fixed-step plant (``plant.engine: pinocchio``,
    ``plant.integrator: rk4``) leaves a Coulomb mode unresolved, dt_p mu_max >
    COULOMB_STEP_RATIO along the path (module docstring: the joint velocities chatter, whatever
    the mode's task gain), with the plant rate ``init`` would write (a multiple of the control
    rate) and the chatter's predicted bias rho of the ICL data.

    Args:
        config: The experiment.
        plant: The true plant.
        configurations: q(0) and the reached configurations of the reference path, (K, nq).
        human: The human trajectory p_h(t).
        times: The reference's sample times [s].
    """
    if config.plant.engine != "pinocchio" or config.plant.integrator != "rk4":
        return []
    simulation = config.simulation
    mode_rate = coulomb_mode_rate(plant, configurations)
    ratio = mode_rate / simulation.plant_rate
    if not ratio > COULOMB_STEP_RATIO:
        return []
    prediction = plant_chatter(
        plant, configurations, path_speed(human, times), config.icl.window,
        simulation.control_rate, simulation.plant_rate,
    )  # fmt: skip
    control = simulation.control_rate
    passing = control * coulomb_resolving_substeps(mode_rate, control)
    message = (
        f"the fixed-step plant at {simulation.plant_rate:g} Hz does not resolve the smoothed "
        f"Coulomb friction (f_c tanh(qdot / {plant.friction.smoothing:g})): its fastest mode at "
        f"rest, mu_max = {mode_rate:.3g} 1/s, has dt_p mu_max = {ratio:.3g} (RK4 is stable "
        f"below {RK4_DAMPING_LIMIT:g}; init writes at most {COULOMB_STEP_RATIO:g}), so the "
        "joint velocities chatter: a friction-dominated joint drifts (the Z1's gripper left its "
        "limit) and the ICL data are biased by about "
        f"{prediction.residual:.2g} of each window's displacement (the Talos arm's 1.3e-3 "
        "left zeta_j-hat 2.9 % off), more where a chattering joint's own W_j columns are not zero"
    )
    return [Finding("friction_chatter", WARNING, "simulation.plant_rate", message, f"{passing:g}")]
