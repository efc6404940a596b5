"""Findings that predict a failed run, each with the key to change and a value that would pass.

Evaluated with the *true* plant along the initial state and the inverse kinematics of the
reference (the user checking their own robot and config):

* **velocity loop** — dt max_q lambda_max(M(q)^{-1} K_r) (k_r dt / lambda_min(M) for a scalar
  k_r): the zero-order-hold damper diverges at 2 (:mod:`safesync.control.gain_design`,
  step 1); a passing value is the design rule's;
* **barrier stiffness** — (k1 lambda_max(M^{-1} K_r) + k_phi r_J) D(e) dt^2 at
  |e| = BARRIER_CHECK_FRACTION k_m (and at the start error if larger), r_J = ||J||^2 /
  lambda_min(M) for m = n, lambda_max(J M^{-1} J^T) for n > m (gain design, step 3); the
  undamped ZOH oscillator diverges at 4;
* **first-tick torque** — the controller's first command against the URDF effort limits, split
  into its parts (W_y zeta_y, k_r eta, the barrier term); when the first control period alone
  would accelerate a joint past its velocity limit, the run is predicted to diverge;
* **adaptation transient** — the Lyapunov bound on the dynamic parameters' excursion from the
  start, sqrt(max Gamma2 eta(0)^T M(q0) eta(0)), against ||zeta_y-hat(0)||: above
  EXCURSION_LIMIT times it zeta_y-hat winds up during the start transient (faster still when the
  first command saturates), and the adapted model's velocity feedback M-hat(zeta_y-hat) qddot_r
  exceeds the zero-order-hold limit: the torque alternates sign on consecutive ticks (predicted
  to oscillate; gain design step 4c);
* **plant integrator** — the fixed-step RK4 plant against the URDF's viscous joint friction,
  dt_p max_q lambda_max(M^{-1} F_v): it diverges at RK4_DAMPING_LIMIT;
* **gravity hold** — the gravity torque along the path against the URDF effort limits: at the
  limit the arm cannot be held (predicted to diverge);
* **joint limits** — the IK of the reference (and the start) outside the position limits;
* **missing limits** — effort or velocity limits that are zero or missing in the URDF.

A finding of severity ``"diverges"`` makes ``safesync check`` exit with status 1.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from safesync.assembly.assembly import ExperimentParts
from safesync.control.gain_design import (
    BARRIER_CHECK_FRACTION,
    STIFFNESS_LIMIT,
    VELOCITY_LOOP_RATIO,
    barrier_slope,
    excursion_gamma_dynamic,
    velocity_loop_spectrum,
)
from safesync.control.synchronization_controller import Measurement, SynchronizationController
from safesync.exceptions import RuntimeFault
from safesync.human.trajectory import HumanTrajectory
from safesync.model.plant import RigidBodyPlant
from safesync.settings import GAIN_KEYS, ExperimentConfig
from safesync.simulation.initial_conditions import joint_limits, limit_excess, wrap_into_limits
from safesync.simulation.reference_ik import REACH_TOLERANCE_M, ReferenceMotion

DIVERGES = "diverges"
WARNING = "warning"

ZOH_DAMPING_LIMIT = 2.0
"""dt lambda_max(M^{-1} K_r) at which the sampled velocity loop diverges."""
ZOH_STIFFNESS_LIMIT = 4.0
"""K dt^2 / lambda_min at which the sampled undamped oscillator diverges."""
RK4_DAMPING_LIMIT = 2.785
"""dt a at which the fixed-step RK4 on x' = -a x diverges (its stability region on the real
axis ends at -2.785)."""
PLANT_DAMPING_RATIO = 1.0
"""Largest dt_p lambda_max(M^{-1} F_v) accepted without a warning (and what ``init`` writes)."""
DEFAULT_VELOCITY_SCALE = 10.0
"""Joint speed [rad/s] the first-period check uses where the URDF has no velocity limit."""
EFFORT_FROM_GRAVITY = 3.0
"""A missing effort limit is suggested as this times the largest gravity torque on the path."""


@dataclasses.dataclass(frozen=True)
class Finding:
    """One predicted problem.

    Attributes:
        check: Which check found it (``velocity_loop``, ``barrier_stiffness``,
            ``first_tick_torque``, ``joint_limits``, ``missing_limits``, ``gains_auto``,
            ``task_bandwidth``, ``plant_integrator``, ``gravity_hold``, ``adaptation_transient``).
        severity: ``"diverges"`` (the run is predicted to fail) or ``"warning"``.
        key: The config key to change, e.g. ``controller.k_r``.
        message: What was found, with numbers.
        suggestion: A value of ``key`` that passes the check (as text, YAML syntax).
    """

    check: str
    severity: str
    key: str
    message: str
    suggestion: str

    def __str__(self) -> str:
        return f"{self.message}; set {self.key}: {self.suggestion}"


def _fmt(values: np.ndarray) -> str:
    return "[" + ", ".join(f"{v:.4g}" for v in np.atleast_1d(values)) + "]"


def _reached(motion: ReferenceMotion) -> np.ndarray:
    return motion.q[motion.residual <= REACH_TOLERANCE_M]


def _joint_gain(value: float | tuple[float, ...], n: int) -> np.ndarray:
    """A scalar or per-joint gain as its n diagonal entries."""
    return np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()


def _gain_text(values: np.ndarray, scalar: bool) -> str:
    return f"{float(values[0]):.4g}" if scalar else _fmt(values)


def velocity_loop_findings(
    config: ExperimentConfig, plant: RigidBodyPlant, configurations: np.ndarray
) -> list[Finding]:
    """dt max_q mu_max(M(q)^{-1} K_r) along the configurations (for K_r = k_r I:
    k_r dt / lambda_min(M); see the module docstring)."""
    c = config.controller.numbers()
    dt = config.simulation.control_dt
    scalar = np.ndim(c.k_r) == 0
    k_r = _joint_gain(c.k_r, plant.nv)
    mu_max = max(velocity_loop_spectrum(plant.mass_matrix(q), k_r)[1] for q in configurations)
    ratio = mu_max * dt
    if ratio < 1.0:
        return []
    passing = k_r * (VELOCITY_LOOP_RATIO / ratio)
    severity = DIVERGES if ratio >= ZOH_DAMPING_LIMIT else WARNING
    if scalar:  # mu_max = k_r / lambda_min(M)
        lam = float(k_r[0]) / mu_max
        found = (
            f"k_r dt / lambda_min(M) = {float(k_r[0]):.4g} * {dt:.4g} / {lam:.4g} = {ratio:.3g}"
        )
    else:
        found = f"dt max lambda_max(M^-1 K_r) = {ratio:.3g} (k_r = {_fmt(k_r)}, dt = {dt:.4g} s)"
    return [
        Finding(
            "velocity_loop",
            severity,
            "controller.k_r",
            f"sampled-data velocity loop: {found} (the zero-order-hold loop diverges at "
            f"{ZOH_DAMPING_LIMIT:g})",
            f"{_gain_text(passing, scalar)}  (or controller.gains: auto)",
        )
    ]


def barrier_stiffness_findings(
    config: ExperimentConfig,
    plant: RigidBodyPlant,
    configurations: np.ndarray,
    start_error: np.ndarray,
) -> list[Finding]:
    """(k1 r_v + k_phi r_b) D(e) dt^2 (see the module docstring; for m = n and K_r = k_r I
    (k_r k1 + k_phi ||J||^2) D(e) dt^2 / lambda_min(M))."""
    c = config.controller.numbers()
    dt = config.simulation.control_dt
    bounds = np.array(config.bounds.k_m, dtype=float)
    k_r = _joint_gain(c.k_r, plant.nv)
    masses = [plant.mass_matrix(q) for q in configurations]
    jacobians = [plant.task_kinematics(q).jacobian for q in configurations]
    lam = min(float(np.linalg.eigvalsh(M)[0]) for M in masses)
    jac = max(float(np.linalg.norm(J, 2)) for J in jacobians)
    velocity_rate = max(velocity_loop_spectrum(M, k_r)[1] for M in masses)
    if jacobians[0].shape[1] > jacobians[0].shape[0]:  # n > m: the inverse task inertia
        barrier_rate = max(
            float(np.linalg.eigvalsh(J @ np.linalg.solve(M, J.T))[-1])
            for M, J in zip(masses, jacobians, strict=True)
        )
    else:
        barrier_rate = jac**2 / lam
    fraction = max(BARRIER_CHECK_FRACTION, float(np.max(np.abs(start_error) / bounds)))
    fraction = min(fraction, 0.999)
    bound = float(np.min(bounds))
    slope = barrier_slope(fraction * bound, bound)
    ratio = (c.k1 * velocity_rate + c.k_phi * barrier_rate) * slope * dt**2
    if ratio < STIFFNESS_LIMIT:
        return []
    allowed = STIFFNESS_LIMIT / (dt**2 * slope)
    severity = DIVERGES if ratio >= ZOH_STIFFNESS_LIMIT else WARNING
    message = (
        f"sampled-data barrier stiffness: (k1 lambda_max(M^-1 K_r) + k_phi r_J) D(e) dt^2 = "
        f"{ratio:.3g} at |e| = {fraction:.2f} k_m (r_J = {barrier_rate:.4g} 1/kg, ||J|| = "
        f"{jac:.4g} m/rad, lambda_min = {lam:.4g} kg m^2; the zero-order-hold oscillator "
        f"diverges near {ZOH_STIFFNESS_LIMIT:g})"
    )
    if c.k1 * velocity_rate < 0.5 * allowed:
        passing = max(0.0, (allowed - c.k1 * velocity_rate) / barrier_rate)
        return [
            Finding("barrier_stiffness", severity, "controller.k_phi", message, f"{passing:.4g}")
        ]
    passing = 0.5 * allowed / velocity_rate
    return [Finding("barrier_stiffness", severity, "controller.k1", message, f"{passing:.4g}")]


def plant_damping_rate(plant: RigidBodyPlant, configurations: np.ndarray) -> float:
    """max_q lambda_max(M(q)^{-1} F_v) [1/s]: the fastest mode of the URDF's viscous joint
    friction F_v = diag(f_v) on the inertia, which the fixed-step plant must resolve (the
    xArm7's wrist: f_v = 2 N m s/rad on 1.4e-4 kg m^2, 14 500 1/s). 0 without friction."""
    viscous = np.asarray(plant.friction.viscous, dtype=float)
    if not np.any(viscous > 0):
        return 0.0
    return max(largest_damping_rate(plant.mass_matrix(q), viscous)
               for q in configurations)  # fmt: skip


def largest_damping_rate(mass_matrix: np.ndarray, viscous: np.ndarray) -> float:
    """lambda_max(M^{-1} F_v) for F_v = diag(viscous) >= 0 (M^{-1} F_v is similar to the
    symmetric F_v^{1/2} M^{-1} F_v^{1/2})."""
    root = np.sqrt(viscous)
    return float(np.linalg.eigvalsh(root[:, None] * np.linalg.inv(mass_matrix) * root)[-1])


def plant_integrator_findings(
    config: ExperimentConfig, plant: RigidBodyPlant, configurations: np.ndarray
) -> list[Finding]:
    """The fixed-step RK4 plant (``plant.engine: pinocchio``, ``plant.integrator: rk4``)
    against the URDF's viscous joint friction: dt_p max lambda_max(M^{-1} F_v) beyond
    RK4_DAMPING_LIMIT diverges (the run's plant state turns non-finite), beyond
    PLANT_DAMPING_RATIO a warning."""
    if config.plant.engine != "pinocchio" or config.plant.integrator != "rk4":
        return []
    rate = plant_damping_rate(plant, configurations)
    dt_plant = 1.0 / config.simulation.plant_rate
    ratio = rate * dt_plant
    if ratio <= PLANT_DAMPING_RATIO:
        return []
    control = config.simulation.control_rate
    passing = control * np.ceil(rate / (PLANT_DAMPING_RATIO * control))
    severity = DIVERGES if ratio >= RK4_DAMPING_LIMIT else WARNING
    message = (
        f"the fixed-step plant does not resolve the URDF's joint damping: dt_p "
        f"lambda_max(M^-1 F_v) = {dt_plant:.4g} s * {rate:.4g} 1/s = {ratio:.3g} (RK4 diverges "
        f"at {RK4_DAMPING_LIMIT:g})"
    )
    return [
        Finding("plant_integrator", severity, "simulation.plant_rate", message, f"{passing:.6g}")
    ]


GRAVITY_WARNING_SHARE = 0.8
"""|G_i| / effort_i along the path above which ``check`` warns (at 1 the arm cannot be held)."""


def gravity_hold_findings(
    config: ExperimentConfig, plant: RigidBodyPlant, configurations: np.ndarray
) -> list[Finding]:
    """Gravity along the start and the reference against the URDF effort limits (with
    ``simulation.torque_limits: urdf``): a joint whose gravity torque reaches its limit cannot
    hold the arm there, whatever the gains (the run is predicted to diverge); above
    GRAVITY_WARNING_SHARE of it, little is left for the motion (a warning)."""
    effort = np.asarray(plant.model.effortLimit, dtype=float)
    limited = np.isfinite(effort) & (effort > 0)
    if config.simulation.torque_limits != "urdf" or not np.any(limited):
        return []
    gravity = np.max([np.abs(plant.gravity_torque(q)) for q in configurations], axis=0)
    share = np.where(limited, gravity / np.where(limited, effort, 1.0), 0.0)
    joint = int(np.argmax(share))
    if share[joint] < GRAVITY_WARNING_SHARE:
        return []
    names = tuple(plant.model.names[1:])
    severity = DIVERGES if share[joint] >= 1.0 else WARNING
    message = (
        f"gravity along the path needs {gravity[joint]:.4g} N m at joint {names[joint]!r}, "
        f"{share[joint]:.3g} of its effort limit {effort[joint]:.4g} N m (at 1 the actuator "
        "cannot hold the arm)"
    )
    return [
        Finding(
            "gravity_hold", severity, "human", message,
            "a path where the arm is held with torque to spare (safesync init chooses one)",
        )
    ]  # fmt: skip


def first_tick_findings(
    config: ExperimentConfig,
    parts: ExperimentParts,
    controller_factory: Callable[[], SynchronizationController],
) -> list[Finding]:
    """The first command against the effort limits and what it does in one control period.

    Args:
        config: The resolved config.
        parts: The assembled experiment (its controller is not touched).
        controller_factory: () -> a fresh controller of the same config.
    """
    robot = parts.robot
    plant = robot.plant
    state = parts.initial_state
    first = _first_command(parts, controller_factory)
    if first is None:
        return []  # a start outside the bounds: reported (and refused) by the preflight itself
    out, zeta_y = first
    tau = out.torque
    d = out.diagnostics
    feedforward = (
        robot.dynamic.regressor(
            state.q, state.v, d.qdot_r, d.qddot_r, config.controller.friction_velocity
        )
        @ zeta_y
    )
    gains = config.controller.numbers()
    k_r = _joint_gain(gains.k_r, robot.dof)
    velocity = k_r * d.eta
    barrier = tau - feedforward - velocity
    effort = np.asarray(plant.model.effortLimit, dtype=float)
    vlimit = np.asarray(plant.model.velocityLimit, dtype=float)
    dt = config.simulation.control_dt
    accel = plant.forward_dynamics(state.q, state.v, tau)
    speed = np.abs(state.v + accel * dt)
    scale = np.where(vlimit > 0, vlimit, DEFAULT_VELOCITY_SCALE)
    limited = effort > 0
    over = limited & (np.abs(tau) > effort)
    if not np.any(over) and not np.any(speed > scale):
        return []
    names = robot.structure.joint_names
    parts_text = (
        f"W_y zeta_y = {_fmt(feedforward)}, k_r eta = {_fmt(velocity)}, barrier {_fmt(barrier)} N m"
    )
    severity = DIVERGES if np.any(speed > scale) else WARNING
    torque_ratio = np.where(limited, np.abs(tau) / np.where(limited, effort, 1.0), 0.0)
    joint = int(np.argmax(np.maximum(torque_ratio, speed / scale)))
    message = (
        f"first-tick torque {_fmt(tau)} N m (effort limits {_fmt(effort)}; {parts_text}); after "
        f"one control period joint {names[joint]!r} would move at {speed[joint]:.3g} rad/s "
        f"(velocity limit {vlimit[joint]:.3g} rad/s)"
    )
    contributions = {
        "initial.zeta_y": np.abs(feedforward[joint]),
        "controller.k_r": np.abs(velocity[joint]),
        "controller.k_phi": np.abs(barrier[joint]),
    }
    key = max(contributions, key=lambda name: contributions[name])
    if key == "initial.zeta_y":
        suggestion = "nominal  (with robot.nominal: {spread: 0.1} or the manufacturer URDF), or 0"
    elif key == "controller.k_r":
        target = 0.5 * (effort[joint] if limited[joint] else np.abs(tau[joint]))
        rest = np.abs(tau[joint] - velocity[joint])
        factor = max(0.0, target - rest) / max(np.abs(velocity[joint]), 1e-300)
        suggestion = f"{_gain_text(k_r * factor, np.ndim(gains.k_r) == 0)}" + _auto_hint(parts)
        if factor <= 0.0:  # no k_r passes (k_r = 0 leaves no damping): k_r eta(0) and the
            # barrier term both grow with the start error e_pT(0)
            key, suggestion = _start_key(config), _START_SUGGESTION
    else:
        factor = (
            0.5
            * (effort[joint] if limited[joint] else np.abs(tau[joint]))
            / max(np.abs(barrier[joint]), 1e-300)
        )
        suggestion = f"{gains.k_phi * min(factor, 1.0):.4g}" + _auto_hint(parts)
    return [Finding("first_tick_torque", severity, key, message, suggestion)]


_START_SUGGESTION = (
    "a start nearer p_h(-T) (k_r eta(0) and the barrier term grow with e_pT(0); the rest of the "
    "first command alone exceeds half the effort limit, so no k_r > 0 passes)"
)


def _start_key(config: ExperimentConfig) -> str:
    return "initial.q" if config.initial.q is not None else "initial.p"


def _auto_hint(parts: ExperimentParts) -> str:
    """The alternative a first-tick suggestion names: ``gains: auto`` when the gains were given,
    a start nearer the delayed human when they were designed (k_r eta(0) grows with k1 e_pT(0)
    and with the control rate)."""
    if parts.designed_gains is None:
        return "  (or controller.gains: auto)"
    return "  (the gains are designed: or start nearer p_h(-T), initial.p)"


EXCURSION_LIMIT = 1.0
"""sqrt(Gamma2 eta(0)^T M eta(0)) / ||zeta_y-hat(0)|| above which the start transient is predicted
to wind the dynamic estimate up into a sign-alternating torque. Measured on the UR5 with its
wrist locked at 1 kHz: 0.9 ran clean, 1.4 and above chattered for the whole run; the gain
design keeps EXCURSION_SHARE = 0.5."""


def adaptation_transient_findings(
    config: ExperimentConfig,
    parts: ExperimentParts,
    controller_factory: Callable[[], SynchronizationController],
) -> list[Finding]:
    """The start transient's Lyapunov bound on the zeta_y-hat excursion (module docstring).

    Args:
        config: The resolved config.
        parts: The assembled experiment (its controller is not touched).
        controller_factory: () -> a fresh controller of the same config.
    """
    first = _first_command(parts, controller_factory)
    if first is None:
        return []
    out, zeta_y = first
    state = parts.initial_state
    eta = out.diagnostics.eta
    kinetic = float(eta @ parts.robot.plant.mass_matrix(state.q) @ eta)
    gamma = float(np.max(np.asarray(config.controller.numbers().gamma_dynamic, dtype=float)))
    scale = float(np.linalg.norm(zeta_y))
    if not (kinetic > 0 and scale > 0):
        return []
    excursion = float(np.sqrt(gamma * kinetic))
    if excursion <= EXCURSION_LIMIT * scale:
        return []
    passing = excursion_gamma_dynamic(scale, kinetic)
    effort = np.asarray(parts.robot.plant.model.effortLimit, dtype=float)
    saturated = bool(np.any((effort > 0) & (np.abs(out.torque) > effort)))
    message = (
        f"the dynamic adaptation winds up at the start: sqrt(gamma_dynamic eta(0)^T M eta(0)) = "
        f"sqrt({gamma:.4g} * {kinetic:.4g}) = {excursion:.3g} > {EXCURSION_LIMIT:g} * "
        f"||zeta_y(0)|| = {scale:.3g}"
        + (" and the first command saturates" if saturated else "")
        + "; the adapted model's velocity feedback then exceeds the zero-order-hold limit and "
        "the torque alternates sign on consecutive ticks (predicted to oscillate)"
    )
    suggestion = f"{passing:.4g}" + (
        "  (what controller.gains: auto now designs)" if parts.designed_gains is None else ""
    )
    return [Finding("adaptation_transient", DIVERGES, "controller.gamma_dynamic", message,
                    suggestion)]  # fmt: skip


def _first_command(parts: ExperimentParts, controller_factory):
    """The first control output (adaptation off) and zeta_y-hat(0); None for a start outside
    the bounds (reported by the preflight itself)."""
    state = parts.initial_state
    controller = controller_factory()
    zeta_y = controller.state.zeta_y.copy()
    p0 = parts.robot.plant.task_position(state.q)
    fresh = parts.delayed_human.fresh()
    try:
        out = controller.step(
            Measurement(0.0, state.q, state.v, p0, fresh.delayed(0.0)), adapt=False
        )
    except RuntimeFault:
        return None
    return out, zeta_y


TASK_BANDWIDTH_CHECK = 1.0
"""The task loop's rate k1 / min k_m^2 below this many times the path's bandwidth: warned."""


def task_bandwidth_findings(
    config: ExperimentConfig, human: HumanTrajectory, times: np.ndarray
) -> list[Finding]:
    """A task loop slower than the human path: the current error e_p then lags by about the
    path's motion over one loop time constant and leaves k_m, whatever the barrier does for
    e_pT (measured on the redundant example-robot-data arms, whose n-joint inertia bounds
    k_r: UR5 omega_e / omega_h = 2.8, e_p within 0.26 k_m; Panda 0.64, 1.06 k_m; Z1 0.20,
    1.20 k_m; UR10 0.04, a barrier violation at 7.2 s). omega_e = k1 / min k_m^2 is the gain
    design's linearization near e = 0; omega_h = max ||pddot_h|| / max ||pdot_h|| over the run
    (the highest angular frequency of a Lissajous path). A warning: the threshold rests on
    these four runs, not on a proof."""
    k1 = config.controller.k1
    if not isinstance(k1, int | float) or times.size < 2:
        return []
    samples = [human.sample(float(t)) for t in times]
    speed = max(float(np.linalg.norm(s.velocity)) for s in samples)
    acceleration = max(float(np.linalg.norm(s.acceleration)) for s in samples)
    if not speed > 0:
        return []
    omega_h = acceleration / speed
    omega_e = float(k1) / float(np.min(config.bounds.k_m)) ** 2
    if omega_e >= TASK_BANDWIDTH_CHECK * omega_h:
        return []
    rate = config.simulation.control_rate * TASK_BANDWIDTH_CHECK * omega_h / omega_e
    message = (
        f"the task loop (k1 / k_m^2 = {omega_e:.3g} rad/s) is slower than the human path "
        f"({omega_h:.3g} rad/s): e_p will lag and may leave k_m (for designed gains the loop "
        "rate grows with the control rate)"
    )
    return [Finding("task_bandwidth", WARNING, "simulation.control_rate", message, f"{rate:.4g}")]


def joint_limit_findings(
    plant: RigidBodyPlant, motion: ReferenceMotion, q0: np.ndarray, start_key: str
) -> list[Finding]:
    """The start and the reference IK outside the position limits."""
    limits = joint_limits(plant.model)
    out = []
    start = limit_excess(plant.model, q0)
    if np.any(start > 0):
        i = int(np.argmax(start))
        out.append(
            Finding(
                "joint_limits",
                WARNING,
                start_key,
                f"the start is outside the joint limits: {limits.names[i]} by {start[i]:.4g} rad "
                f"(limits [{limits.lower[i]:.4g}, {limits.upper[i]:.4g}])",
                "a start inside the limits (initial.p is solved within them)",
            )
        )
    reached = motion.residual <= REACH_TOLERANCE_M
    # A continuation may wind a joint by 2 pi; what counts is whether the configuration has an
    # angle within the limits.
    excess = np.array(
        [limit_excess(plant.model, wrap_into_limits(plant.model, q)) for q in motion.q]
    )
    excess[~reached] = 0.0
    for i in np.flatnonzero(excess.max(axis=0, initial=0.0) > 0):
        times = motion.t[excess[:, i] > 0]
        out.append(
            Finding(
                "joint_limits",
                WARNING,
                "human",
                f"the reference's inverse kinematics leaves the limits of {limits.names[i]} "
                f"([{limits.lower[i]:.4g}, {limits.upper[i]:.4g}] rad) by up to "
                f"{excess[:, i].max():.4g} rad for t in [{times[0]:.2f}, {times[-1]:.2f}] s",
                "a path inside the joint limits (safesync init designs one), or "
                "initial.ik_branch: elbow_down / nearest",
            )
        )
    return out


def suggested_limits(plant: RigidBodyPlant, configurations: np.ndarray, joint_speeds: np.ndarray):
    """Effort and velocity limits for a URDF that lacks them: EFFORT_FROM_GRAVITY times the
    largest |G_i| over the configurations (at least 1 N m), and three times the largest joint
    speed of the reference (at least 1 rad/s)."""
    gravity = np.max(np.abs([plant.gravity_torque(q) for q in configurations]), axis=0)
    effort = np.maximum(EFFORT_FROM_GRAVITY * gravity, 1.0)
    speed = np.max(np.abs(joint_speeds), axis=0) if len(joint_speeds) else np.zeros(plant.nv)
    return effort, np.maximum(3.0 * speed, 1.0)


def missing_limit_findings(plant: RigidBodyPlant, motion: ReferenceMotion) -> list[Finding]:
    """Effort or velocity limits that are zero or missing in the URDF."""
    model = plant.model
    names = tuple(model.names[1:])
    effort = np.asarray(model.effortLimit, dtype=float)
    velocity = np.asarray(model.velocityLimit, dtype=float)
    reached = _reached(motion)
    configurations = reached if len(reached) else motion.q[:1]
    suggested_effort, suggested_velocity = suggested_limits(plant, configurations, motion.qdot)
    out = []
    for key, values, suggested, what in (
        ("robot.limits.effort", effort, suggested_effort, "effort [N m]"),
        ("robot.limits.velocity", velocity, suggested_velocity, "velocity [rad/s]"),
    ):
        bad = ~(np.isfinite(values) & (values > 0))
        if np.any(bad):
            out.append(
                Finding(
                    "missing_limits",
                    WARNING,
                    key,
                    f"the URDF has no {what} limit for {[names[i] for i in np.flatnonzero(bad)]}",
                    _fmt(np.where(bad, suggested, values)) + "  (derived from the nominal path)",
                )
            )
    return out


def idle_gains_auto_findings(config: ExperimentConfig) -> list[Finding]:
    """``controller.gains: auto`` on a config that gives every gain a number designs nothing:
    a warning naming the key (``ControllerConfig.idle_gains_auto``)."""
    if not config.controller.idle_gains_auto:
        return []
    return [
        Finding(
            "gains_auto",
            WARNING,
            "controller.gains",
            "controller.gains: auto designs nothing: every gain "
            f"({', '.join(GAIN_KEYS)}) is given a number (write auto for a gain to design it, "
            "e.g. controller.k_r: auto)",
            "null",
        )
    ]
