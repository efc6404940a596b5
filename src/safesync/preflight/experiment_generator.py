"""A complete experiment for a robot nobody has tuned for (``safesync init``).

From the robot alone (its URDF, read as the manufacturer's model) the generator chooses:

* **task axes** — all three for an arm of 3 or more joints; for a 2-DoF arm the two world axes
  the task point moves along most over random configurations. Every joint not locked is
  controlled: an arm of n > m joints (a 6-joint UR5, a 7-joint Panda) is redundant and gets the
  null-space objective ``posture`` toward its start (``controller.null_space``, gain
  NULL_SPACE_GAIN);
* **a working configuration q_c** — among seeded random configurations within the joint limits,
  the one that maximizes sigma_min(J_p) times the distance to the nearest joint limit (capped at
  LIMIT_MARGIN_RAD), among those where gravity takes at most WORKING_GRAVITY_FRACTION of every
  URDF effort limit: well-conditioned, away from the limits, and held by the actuators with
  room for a path;
* **the human path** — a Lissajous curve around p(q_c) (an ellipse in 2-D, a figure-eight in
  3-D) with amplitude AMPLITUDE_FRACTION of the arm's reach and angular frequency
  ANGULAR_FREQUENCY; amplitude and frequency are halved until the inverse kinematics along the
  path stays reachable, within the joint limits (by LIMIT_MARGIN_RAD / 2), away from
  singularities (sigma_min >= SINGULAR_FRACTION sigma_min(q_c)), below VELOCITY_FRACTION of
  the velocity limits and with gravity within GRAVITY_FRACTION of the effort limits;
* **bounds** — k_m = max(BOUND_AMPLITUDE_FRACTION * amplitude, BOUND_DELAY_FACTOR * T * peak
  hand speed), the same on every axis;
* **the start** — p(0) = p_h(0) offset by START_OFFSET_FRACTION k_m along the first axis,
  solved on the path's own IK branch (``ik_branch: nearest``);
* **the nominal model** — a +-10 % perturbation of the robot (``robot.nominal: {spread: 0.1}``),
  which gives ``initial.zeta_j``, ``initial.zeta_y`` (``nominal``) and ``controller.gains: auto``;
* **the control rate** (when not given) — 100 Hz, raised for a redundant arm to the first of
  CONTROL_RATES_HZ at which the slowest mode of the velocity loop the gain design allows
  (its per-joint K_r, :mod:`safesync.control.gain_design` step 1b),
  omega_v = VELOCITY_LOOP_RATIO rate min_q lambda_min(M-hat^{-1} D) / max_q lambda_max(M-hat^{-1}
  D) over the path (the n-joint nominal inertia, D its smallest diagonal), is
  LOOP_BANDWIDTH_FACTOR times the path's highest angular frequency; the plant rate is 10 times
  the control rate, or more (PLANT_SUBSTEPS) until the fixed-step plant resolves the URDF's
  joint damping, dt_p max_q lambda_max(M^{-1} F_v) <= PLANT_DAMPING_RATIO, and every mode of
  its smoothed Coulomb friction, dt_p max_q mu_max <= COULOMB_STEP_RATIO
  (:mod:`safesync.preflight.friction_chatter`);
* **the friction compensation** — ``controller.friction_velocity: reference`` (W_y's friction
  columns at qdot_r) for an arm whose URDF has Coulomb friction, the paper's ``measured``
  otherwise (:func:`friction_velocity_for`);
* **prismatic joints** (a gripper's fingers), **joints that do not move the task point** (a
  gripper on another branch, the Talos arm's) and **joints that move no mass** (the Bravo 7
  gripper's fingers) are locked at neutral (``robot.lock``);
* **limits** — where the URDF's effort or velocity limits are zero or missing, explicit values
  (``robot.limits``) derived from the nominal model and the path
  (:func:`safesync.preflight.failure_prediction.suggested_limits`).

The result is YAML text with comments (:func:`render_experiment`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from safesync.control.gain_design import VELOCITY_LOOP_RATIO, velocity_loop_shape
from safesync.exceptions import (
    InputError,
    InvalidInertiaError,
    JointLockError,
    TaskDimensionError,
    UnsupportedJointError,
)
from safesync.human.analytic import LissajousTrajectory
from safesync.model.joint_locks import lock_mapping
from safesync.model.nominal import PerturbationSpec, perturbed_nominal
from safesync.model.robot_model import RobotModel, load_robot
from safesync.preflight.failure_prediction import (
    PLANT_DAMPING_RATIO,
    plant_damping_rate,
    suggested_limits,
)
from safesync.preflight.friction_chatter import (
    CHATTER_RESIDUAL_LIMIT,
    coulomb_mode_rate,
    coulomb_resolving_substeps,
    path_speed,
    plant_chatter,
)
from safesync.simulation.initial_conditions import joint_angles, joint_limits, limit_excess
from safesync.simulation.reference_ik import (
    REACH_TOLERANCE_M,
    ReferenceMotion,
    follow_reference,
)

CANDIDATES = 300
"""Random configurations tried for the working configuration."""
LIMIT_MARGIN_RAD = 0.5
"""Distance to the joint limits [rad] above which a configuration counts as clear of them."""
AMPLITUDE_FRACTION = 0.12
"""Path amplitude as a fraction of the arm's reach (distance of the task point from the base)."""
ANGULAR_FREQUENCY = 0.6
"""Angular frequency of the path [rad/s] before any halving."""
SINGULAR_FRACTION = 0.4
"""Smallest sigma_min along the path as a fraction of sigma_min at the working configuration."""
GRAVITY_FRACTION = 0.5
"""Largest |G_i(q)| / effort limit_i at the working configuration and along the path: the
actuators hold the arm with half their torque left for the motion and the feedback (the
Bravo 7's shoulder needs 10.7 N m of its 9 N m at some random configurations)."""
WORKING_GRAVITY_FRACTION = 0.9 * GRAVITY_FRACTION
"""Largest |G_i(q_c)| / effort limit_i at the working configuration itself: the path around it
needs room below GRAVITY_FRACTION. (The Bravo 7 gripper's best-ranked configuration took 0.497
of its shoulder's effort at rest; every path around it but one of 1/16 of the amplitude went
past 0.5, and init wrote a 4 mm path with a 2 mm bound: e_p reached 0.999 k_m, zeta_j-hat ended
2.29 % off. The next candidate, at 0.305, takes the first halving: 32 mm, zeta_j 0.10 %.)"""
VELOCITY_FRACTION = 0.3
"""Largest joint speed along the path as a fraction of the velocity limit."""
BOUND_AMPLITUDE_FRACTION = 0.5
BOUND_DELAY_FACTOR = 4.0
START_OFFSET_FRACTION = 0.1
NOMINAL_SPREAD = 0.1
NOMINAL_SEED = 1
SHRINK_STEPS = 6
MAX_AUTOMATIC_LOCKS = 8
"""Prismatic joints (gripper fingers) :func:`_load` locks at most before giving up."""
CONTROL_RATES_HZ = (100.0, 200.0, 500.0, 1000.0)
"""The control rates the generator chooses from for a redundant arm [Hz]."""
LOOP_BANDWIDTH_FACTOR = 4.0
"""omega_v at least this many times the path's highest angular frequency. The control rate it
sets also sets the accuracy of the ICL data: Y = integral W_j is the trapezoidal rule over the
control samples, and the residual U - Y zeta_j of the closed loop's windows falls as dt^2
(measured on the Kinova: 4.4e-4 of |U| at 100 Hz, 1.0e-4 at 200 Hz). At 2 the Kinova ran at
100 Hz (ratio 3.6) and its smallest kinematic parameters (2.5 and 9.8 mm) ended 1.26 % and
0.22 % off (0.13 % at 200 Hz); the Z1 (ratio 2.5) 0.48 %. Measured, not derived."""
NULL_SPACE_GAIN = 1.0
"""k_nu [1/s] of the ``posture`` objective written for a redundant arm: the self-motion returns
to q(0) with a time constant of 1 s, slower than the task loop."""
PATH_CHECK_RATE_HZ = 10.0
ICL_WINDOW_S = 0.2
"""icl.window [s] written (the ICL data's integration window)."""
PLANT_SUBSTEPS = (10, 20, 50, 100, 200)
"""Plant steps per control period the generator chooses from (the first that resolves the
joint damping, :func:`_plant_rate`)."""
MAX_PLANT_SUBSTEPS = 2000
"""The most plant steps per control period the Coulomb rule writes (the xArm7 needs 1500 at
200 Hz: 300 kHz); beyond it the YAML says that the friction is not resolved."""


@dataclasses.dataclass(frozen=True)
class GeneratedExperiment:
    """What :func:`generate_experiment` chose (every number of the YAML)."""

    name: str
    robot_file: str
    task_frame: str | None
    task_offset: tuple[float, float, float] | None
    task_axes: str
    lock: tuple[tuple[str, float | None], ...]
    center: tuple[float, ...]
    amplitude: tuple[float, ...]
    angular_frequency: tuple[float, ...]
    phase: tuple[float, ...]
    bounds: tuple[float, ...]
    start: tuple[float, ...]
    ik_seed: tuple[float, ...]
    delay_s: float
    duration_s: float
    control_rate_hz: float
    plant_rate_hz: float
    effort_limits: tuple[float, ...] | None
    velocity_limits: tuple[float, ...] | None
    reach_m: float
    sigma_min_path: float
    null_space_objective: str = "none"
    friction_chatter: float = 0.0
    """rho of :mod:`safesync.preflight.friction_chatter` at the chosen plant rate (0 when the
    plant rate was given)."""
    friction_velocity: str = "measured"
    """``controller.friction_velocity``: ``reference`` for an arm whose URDF has Coulomb
    friction (:func:`friction_velocity_for`), else the paper's ``measured``."""


def _load(robot: str, task_frame, task_offset, task_axes, lock) -> RobotModel:
    """The robot with ``lock`` locked; its prismatic joints (a gripper's fingers), the joints
    that do not move the task point (a gripper on another branch of the tree, the Talos arm's)
    and the joints that move no mass (the Bravo 7 gripper's fingers) are added to ``lock`` (in
    place, at neutral) when it has any: the structural regressors are revolute, the controller
    moves the task point, and a massless joint has no inertia to control."""
    for _ in range(MAX_AUTOMATIC_LOCKS):
        try:
            return _load_locked(robot, task_frame, task_offset, task_axes, lock)
        except UnsupportedJointError as error:
            if not error.prismatic or not error.joint or error.joint in lock:
                raise
            lock[error.joint] = None
        except TaskDimensionError as error:
            if not error.off_task or any(joint in lock for joint in error.off_task):
                raise
            lock.update(dict.fromkeys(error.off_task))
        except InvalidInertiaError as error:
            if not error.massless_subtree or not error.joint or error.joint in lock:
                raise
            lock[error.joint] = None
    return _load_locked(robot, task_frame, task_offset, task_axes, lock)


def _load_locked(robot: str, task_frame, task_offset, task_axes, lock) -> RobotModel:
    kwargs = {"task_frame": task_frame, "task_offset": task_offset, "lock": dict(lock) or None}
    if task_axes is not None:
        model = load_robot(robot, task_axes=task_axes, **kwargs)
        if model.task_dimension not in (2, 3):
            raise _joint_count_error(robot, lock, model.plant.model.names[1:])
        return model
    remaining: tuple[str, ...] = ()
    for axes in ("xyz", "xy"):
        try:
            model = load_robot(robot, task_axes=axes, **kwargs)
        except TaskDimensionError as error:
            if error.off_task:  # not a joint count: :func:`_load` locks them
                raise
            remaining = error.joints
            continue
        if len(axes) != 2:
            return model
        rng = np.random.default_rng(0)
        points = np.array(
            [model.plant.task_position_3d(q) for q in _random_configurations(model, 64, rng)]
        )
        spread = points.std(axis=0)
        chosen = "".join(sorted("xyz"[i] for i in np.argsort(spread)[-2:]))
        return load_robot(robot, task_axes=chosen, **kwargs)
    raise _joint_count_error(robot, lock, remaining)


def _joint_count_error(robot: str, lock: Mapping[str, float | None], remaining) -> InputError:
    """The refusal of a model with fewer than 2 joints (after locking ``lock``), or of task
    axes other than 2 or 3."""
    count = len(remaining)
    joints = f"{count} joint{'s' * (count != 1)} ({', '.join(remaining)})" if count else "no joint"
    needed = "safesync controls 2 or 3 task axes with at least as many joints"
    if not lock:
        return InputError(f"{robot}: it has {joints}; {needed}")
    every = ", ".join([*lock, *remaining])
    return JointLockError(
        f"{robot}: locking {', '.join(lock)} leaves {joints}; {needed}: lock fewer of the "
        f"joints {every}",
        joint=", ".join(lock),
    )


def _tip_offset(model: RobotModel) -> tuple[float, float, float] | None:
    """When the task point sits on the last joint's axis (J_p rank-deficient everywhere), the
    end of the last link estimated as twice its centre-of-mass lever, in the task frame."""
    rng = np.random.default_rng(1)
    sigma = [
        np.linalg.svd(model.plant.task_kinematics(q).jacobian, compute_uv=False)[-1]
        for q in _random_configurations(model, 16, rng)
    ]
    if max(sigma) > 1e-9:
        return None
    pinocchio_model = model.plant.model
    last = pinocchio_model.njoints - 1
    lever = 2.0 * np.asarray(pinocchio_model.inertias[last].lever)
    task_point = pinocchio_model.frames[model.loaded.task_frame_id]
    frame = pinocchio_model.frames[task_point.parentFrame]  # the frame the task point is on
    offset = np.round(frame.placement.inverse().act(lever), 6)  # round-off is not structure
    return (float(offset[0]), float(offset[1]), float(offset[2]))


def _random_configurations(robot: RobotModel, count: int, rng: np.random.Generator) -> np.ndarray:
    model = robot.plant.model
    limits = joint_limits(model)
    lower = np.where(np.isfinite(limits.lower), limits.lower, -np.pi)
    upper = np.where(np.isfinite(limits.upper), limits.upper, np.pi)
    angles = rng.uniform(lower, upper, size=(count, model.nv))
    neutral = pin.neutral(model)
    return np.array([pin.integrate(model, neutral, a) for a in angles])


def _limit_margin(robot: RobotModel, q: np.ndarray) -> float:
    limits = joint_limits(robot.plant.model)
    angles = joint_angles(robot.plant.model, q)
    margin = np.minimum(angles - limits.lower, limits.upper - angles)
    return float(np.min(margin, initial=np.inf))


def _path_ok(robot: RobotModel, human, q_c, duration, sigma_floor, margin_floor, speed_cap):
    t = np.arange(0.0, duration + 1e-9, 1.0 / PATH_CHECK_RATE_HZ)
    # Start the continuation at the path's first point from the working configuration.
    motion = follow_reference(robot.plant, human, t, q_c, restarts=0)
    if np.any(motion.residual > REACH_TOLERANCE_M):
        return None
    model = robot.plant.model
    sigma = min(
        float(np.linalg.svd(robot.plant.task_kinematics(q).jacobian, compute_uv=False)[-1])
        for q in motion.q
    )
    if sigma < sigma_floor:
        return None
    if min(_limit_margin(robot, q) for q in motion.q) < margin_floor:
        return None
    if np.any(np.max(np.abs(motion.qdot), axis=0) > speed_cap):
        return None
    if max(_gravity_share(robot, q) for q in motion.q) > GRAVITY_FRACTION:
        return None
    if np.any(limit_excess(model, motion.q[0]) > 0):
        return None
    return motion, sigma


def _gravity_share(robot: RobotModel, q: np.ndarray) -> float:
    """max_i |G_i(q)| / effort_i over the joints with an effort limit (0 without any)."""
    effort = np.asarray(robot.plant.model.effortLimit, dtype=float)
    limited = np.isfinite(effort) & (effort > 0)
    if not np.any(limited):
        return 0.0
    return float(np.max(np.abs(robot.plant.gravity_torque(q))[limited] / effort[limited]))


def _ranked_candidates(
    model: RobotModel, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, float]:
    """``CANDIDATES`` random configurations, their order best first by the score
    sigma_min(J(q)) * min(limit margin, ``LIMIT_MARGIN_RAD``) (0 at a limit), and the median
    reach [m]: the distance on the task axes from the first joint to the task point."""
    candidates = _random_configurations(model, CANDIDATES, rng)
    model.plant.task_position_3d(pin.neutral(model.plant.model))  # forward kinematics
    first_joint = model.plant.data.oMi[1].translation.copy()  # fixed in the world
    axes = model.description.task_axis_indices
    scores = []
    reach = []
    for q in candidates:
        s = np.linalg.svd(model.plant.task_kinematics(q).jacobian, compute_uv=False)[-1]
        margin = min(_limit_margin(model, q), LIMIT_MARGIN_RAD)
        holds = _gravity_share(model, q) <= WORKING_GRAVITY_FRACTION
        scores.append(s * max(margin, 0.0) * holds)
        reach.append(
            np.linalg.norm(model.plant.task_position_3d(q)[list(axes)] - first_joint[list(axes)])
        )
    return candidates, np.argsort(scores)[::-1], float(np.median(reach))


class _Path(NamedTuple):
    """The human path chosen: p_h(t) = center + amplitudes sin(frequencies t + phase) [m], the
    joint motion that follows it and the smallest sigma_min(J) [m/rad] along it."""

    human: LissajousTrajectory
    center: np.ndarray
    amplitudes: np.ndarray
    frequencies: tuple[float, ...]
    phase: tuple[float, ...]
    motion: ReferenceMotion
    sigma_min: float


def _find_path(
    robot: str,
    model: RobotModel,
    candidates: np.ndarray,
    order: np.ndarray,
    reach_m: float,
    duration_s: float,
) -> _Path:
    """A Lissajous path around one of the five best candidates that the arm follows (reachable,
    ``LIMIT_MARGIN_RAD`` / 2 from the limits, sigma_min above ``SINGULAR_FRACTION`` of the
    centre's, within the speed cap): amplitude ``AMPLITUDE_FRACTION`` of the reach, halved
    and the frequency cut by 3/4 up to ``SHRINK_STEPS`` times.

    Raises:
        InputError: No candidate has such a path.
    """
    speed_limits = np.asarray(model.plant.model.velocityLimit, dtype=float)
    speed_cap = np.where(speed_limits > 0, VELOCITY_FRACTION * speed_limits, np.inf)
    dim = model.task_dimension
    phase = (0.0, -np.pi / 2, 0.0)[:dim]
    for index in order[:5]:
        q_c = candidates[index]
        center = model.plant.task_position(q_c)
        sigma_c = float(
            np.linalg.svd(model.plant.task_kinematics(q_c).jacobian, compute_uv=False)[-1]
        )
        amplitude = AMPLITUDE_FRACTION * reach_m
        omega = ANGULAR_FREQUENCY
        for _ in range(SHRINK_STEPS):
            frequencies = (omega, omega, 2 * omega)[:dim]
            amplitudes = np.full(dim, amplitude)
            # p_h(t) = p(q_c) + A sin(w t + phase): the path circles the working point.
            human = LissajousTrajectory(tuple(center), tuple(amplitudes), frequencies, phase)
            found = _path_ok(
                model,
                human,
                q_c,
                min(duration_s, 2 * np.pi / omega),
                SINGULAR_FRACTION * sigma_c,
                0.5 * LIMIT_MARGIN_RAD
                if np.isfinite(joint_limits(model.plant.model).lower).any()
                else -np.inf,
                speed_cap,
            )
            if found is not None:
                motion, sigma_path = found
                return _Path(human, center, amplitudes, frequencies, phase, motion, sigma_path)
            amplitude *= 0.5
            omega *= 0.75
    raise InputError(
        f"{robot}: no path found that stays reachable, within the joint limits and away from "
        "singular configurations; check the joint limits and the task frame"
    )


def _missing_limits(
    model: RobotModel, motion
) -> tuple[tuple[float, ...] | None, tuple[float, ...] | None]:
    """The effort [N m] and velocity [rad/s] limits to write where the model gives none (not
    finite or <= 0): ``suggested_limits`` of a perturbed nominal model along ``motion``, the
    model's own elsewhere; None for a kind the model gives in full."""
    effort = np.asarray(model.plant.model.effortLimit, dtype=float)
    velocity = np.asarray(model.plant.model.velocityLimit, dtype=float)
    effort_limits = velocity_limits = None
    missing_effort = ~(np.isfinite(effort) & (effort > 0))
    missing_velocity = ~(np.isfinite(velocity) & (velocity > 0))
    if np.any(missing_effort) or np.any(missing_velocity):
        nominal = perturbed_nominal(model, PerturbationSpec.uniform(NOMINAL_SPREAD), NOMINAL_SEED)
        suggested_effort, suggested_velocity = suggested_limits(
            nominal.plant, motion.q, motion.qdot
        )
        if np.any(missing_effort):
            effort_limits = tuple(np.where(missing_effort, suggested_effort, effort).tolist())
        if np.any(missing_velocity):
            velocity_limits = tuple(
                np.where(missing_velocity, suggested_velocity, velocity).tolist()
            )
    return effort_limits, velocity_limits


def _inertia_ratio(model: RobotModel, motion) -> float:
    """omega_v dt / VELOCITY_LOOP_RATIO of the per-joint K_r the gain design gives the nominal
    model along ``motion``: min_q lambda_min(M-hat^{-1} D) / max_q lambda_max(M-hat^{-1} D),
    D = min_q diag(M-hat) (:func:`safesync.control.gain_design.velocity_loop_shape`)."""
    nominal = perturbed_nominal(model, PerturbationSpec.uniform(NOMINAL_SPREAD), NOMINAL_SEED)
    return velocity_loop_shape([nominal.plant.mass_matrix(q) for q in motion.q]).ratio


def _control_rate(model: RobotModel, path: _Path, given: float | None) -> float:
    """The control rate [Hz]: ``given``, or the rule of the module docstring (the fastest of
    CONTROL_RATES_HZ when none is enough).

    Slowing the path instead was tried and refused: a path slow enough for the Panda's or the
    UR10's velocity loop hardly excites zeta_j within a run, the designed ICL gain then grows
    to 1e7-6e9 and the stack's first offers kick the torque into saturation."""
    if given is not None:
        return float(given)
    if not model.redundant:
        return CONTROL_RATES_HZ[0]
    ratio = _inertia_ratio(model, path.motion)
    needed = LOOP_BANDWIDTH_FACTOR * max(path.frequencies)
    for rate in CONTROL_RATES_HZ:
        if VELOCITY_LOOP_RATIO * ratio * rate >= needed:
            return rate
    return CONTROL_RATES_HZ[-1]


def _plant_rate(model: RobotModel, path: _Path, control_rate_hz: float) -> tuple[float, float]:
    """The plant rate [Hz] and the ICL chatter residual rho it leaves: the first of
    PLANT_SUBSTEPS times the control rate at which the fixed-step RK4 plant resolves the URDF's
    joint damping, dt_p max_q lambda_max(M^{-1} F_v) <= PLANT_DAMPING_RATIO
    (:func:`~safesync.preflight.failure_prediction.plant_damping_rate`; ``check`` predicts
    divergence beyond RK4_DAMPING_LIMIT), or more, up to MAX_PLANT_SUBSTEPS, until every mode
    of the smoothed Coulomb friction is resolved, dt_p max_q mu_max <= COULOMB_STEP_RATIO
    (:func:`~safesync.preflight.friction_chatter.coulomb_resolving_substeps`; the Z1: 4 kHz ->
    140 kHz, the gripper held instead of leaving its limit)."""
    rate = plant_damping_rate(model.plant, path.motion.q)
    viscous = next(
        (n for n in PLANT_SUBSTEPS if rate / (n * control_rate_hz) <= PLANT_DAMPING_RATIO),
        PLANT_SUBSTEPS[-1],
    )
    coulomb = coulomb_resolving_substeps(
        coulomb_mode_rate(model.plant, path.motion.q), control_rate_hz
    )
    plant_rate = max(viscous, min(coulomb, MAX_PLANT_SUBSTEPS)) * control_rate_hz
    speed = path_speed(path.human, path.motion.t)
    chatter = plant_chatter(
        model.plant, path.motion.q, speed, ICL_WINDOW_S, control_rate_hz, plant_rate
    )
    return plant_rate, chatter.residual


def generate_experiment(
    robot: str,
    *,
    task_frame: str | None = None,
    task_offset: tuple[float, float, float] | None = None,
    task_axes: str | None = None,
    lock: Mapping[str, float | None] | Sequence[str] = (),
    delay_s: float = 0.3,
    duration_s: float = 30.0,
    control_rate_hz: float | None = None,
    plant_rate_hz: float | None = None,
    seed: int = 0,
    name: str | None = None,
) -> GeneratedExperiment:
    """Chooses every number of an experiment for ``robot`` (see the module docstring).

    Args:
        robot: A URDF path, an example-robot-data name or a robot file (as for ``inspect``).
        task_frame, task_offset, task_axes: As for ``inspect``.
        lock: Joints to lock: name -> angle [rad] (None: neutral), or names (at neutral).
        delay_s: Delay T [s]. duration_s: Run length [s]. control_rate_hz, plant_rate_hz: [Hz]
            (None: the control rate of the module docstring's rule, the plant 10 times it).
        seed: Seed of the random configurations.
        name: Experiment name (default: from the robot).

    Raises:
        InputError: No configuration / path fits the rules (the message says which).
    """
    lock = lock_mapping(lock)
    model = _load(robot, task_frame, task_offset, task_axes, lock)
    if task_offset is None:
        tip = _tip_offset(model)
        if tip is not None:
            task_offset = tip
            model = _load(robot, task_frame, task_offset, task_axes, lock)
    rng = np.random.default_rng(seed)
    candidates, order, reach_m = _ranked_candidates(model, rng)
    path = _find_path(robot, model, candidates, order, reach_m, duration_s)
    control_rate_hz = _control_rate(model, path, control_rate_hz)
    chatter = 0.0
    if plant_rate_hz is None:
        plant_rate_hz, chatter = _plant_rate(model, path, control_rate_hz)
    human = path.human
    dim = model.task_dimension
    omega = path.frequencies[0]
    speed = float(
        np.max(
            np.linalg.norm(
                [human.sample(float(t)).velocity for t in np.linspace(0, 2 * np.pi / omega, 200)],
                axis=1,
            )
        )
    )
    bound = max(BOUND_AMPLITUDE_FRACTION * path.amplitudes[0], BOUND_DELAY_FACTOR * delay_s * speed)
    start = np.array(human.sample(0.0).position, dtype=float)
    start[0] += START_OFFSET_FRACTION * bound
    effort_limits, velocity_limits = _missing_limits(model, path.motion)
    stem = Path(robot).stem if Path(robot).suffix else robot
    return GeneratedExperiment(
        name=name or f"{stem}_init",
        robot_file=robot,
        task_frame=task_frame,
        task_offset=task_offset,
        task_axes=model.task_axes,
        lock=tuple(lock.items()),
        center=tuple(float(x) for x in path.center),
        amplitude=tuple(float(x) for x in path.amplitudes),
        angular_frequency=tuple(float(x) for x in path.frequencies),
        phase=tuple(float(x) for x in path.phase),
        bounds=tuple([float(bound)] * dim),
        start=tuple(float(x) for x in start),
        ik_seed=tuple(float(x) for x in joint_angles(model.plant.model, path.motion.q[0])),
        delay_s=float(delay_s),
        duration_s=float(duration_s),
        control_rate_hz=float(control_rate_hz),
        plant_rate_hz=float(plant_rate_hz),
        effort_limits=effort_limits,
        velocity_limits=velocity_limits,
        reach_m=reach_m,
        sigma_min_path=float(path.sigma_min),
        null_space_objective="posture" if model.redundant else "none",
        friction_chatter=chatter,
        friction_velocity=friction_velocity_for(model),
    )


def friction_velocity_for(model: RobotModel) -> str:
    """``reference`` where the URDF gives some joint Coulomb friction, else ``measured``.

    With W_y's friction at the measured qdot, a joint whose Coulomb level dominates its other
    torques (the Z1's gripper: f_c = 1 N m against |G_7| <= 0.04 N m) is at an equilibrium at
    nearly every velocity, and the sampled loop's mismatch moves it (1.3 rad in 30 s, past its
    limit); at qdot_r the compensation holds it, and the difference f(qdot) - f(qdot_r) is
    passive (docs/theory.md). Viscous friction alone is linear: it enters the loop as a
    damping either way, and the paper's law is kept."""
    return "reference" if bool(np.any(np.asarray(model.plant.friction.coulomb) > 0)) else "measured"


def yaml_number(value: float, digits: int | None = None) -> str:
    """``value`` (shortest round trip, or ``digits`` significant digits) written so that YAML
    reads a number: ``1000000`` (not ``1e+06``, which YAML 1.1 reads as a string),
    ``1.0e-05``, ``0.45``."""
    x = float(value)
    if x.is_integer() and abs(x) < 1e15:
        return str(int(x))
    text = repr(x) if digits is None else f"{x:.{digits}g}"
    if "e" in text and "." not in text.split("e")[0]:
        mantissa, exponent = text.split("e")
        text = f"{mantissa}.0e{exponent}"
    return text


def _list(values) -> str:
    return "[" + ", ".join(yaml_number(v, 6) for v in values) + "]"


def _null_space_lines(spec: GeneratedExperiment) -> list[str]:
    """The ``controller.null_space`` lines of a redundant arm (none for n = m)."""
    if spec.null_space_objective == "none":
        return []
    return [
        f"  # {len(spec.ik_seed)} joints for {len(spec.task_axes)} task axes: the self-motion "
        "in the null space of J-hat",
        "  # returns to the start configuration (safesync.control.null_space).",
        f"  null_space: {{objective: {spec.null_space_objective}, gain: "
        f"{yaml_number(NULL_SPACE_GAIN)}, posture: start}}",
    ]


def _friction_velocity_lines(spec: GeneratedExperiment) -> list[str]:
    """The ``controller.friction_velocity`` line of an arm with URDF Coulomb friction (none
    with the paper's default, ``measured``)."""
    if spec.friction_velocity == "measured":
        return []
    return [
        "  # The URDF gives joints Coulomb friction: W_y compensates it at qdot_r, not at the",
        "  # measured qdot (a friction-dominated joint would drift; docs/theory.md).",
        f"  friction_velocity: {spec.friction_velocity}",
    ]


def _chatter_lines(spec: GeneratedExperiment) -> list[str]:
    """The note above ``plant_rate`` when even MAX_PLANT_SUBSTEPS plant steps per control
    period leave the smoothed Coulomb friction's chatter above CHATTER_RESIDUAL_LIMIT (none
    otherwise)."""
    if not spec.friction_chatter > CHATTER_RESIDUAL_LIMIT:
        return []
    return [
        "  # Even at this rate the fixed-step plant does not resolve the URDF's smoothed Coulomb",
        f"  # friction: its chatter biases the ICL data by about {spec.friction_chatter:.2g} of "
        "a window's",
        f"  # displacement (limit {CHATTER_RESIDUAL_LIMIT:g}), and zeta_j-hat may converge off "
        "the truth",
        "  # (safesync.preflight.friction_chatter; `safesync check` names a rate that does not).",
    ]


def render_experiment(spec: GeneratedExperiment, robot_text: str) -> str:
    """The experiment as commented YAML.

    Args:
        spec: What :func:`generate_experiment` chose.
        robot_text: How ``robot.file`` is written (a path relative to the YAML file, or a name).
    """
    lines = [
        f"# Generated by `safesync init {spec.robot_file}`: a first experiment for this robot.",
        "# Every number below was chosen from the robot model alone (safesync.experiment.",
        "# experiment_generator documents each rule); edit freely, then `safesync check` it.",
        f"name: {spec.name}",
        "seed: 0",
        "robot:",
        f"  file: {robot_text}",
    ]
    if spec.task_frame is not None:
        lines.append(f"  task_frame: {spec.task_frame}")
    if spec.task_offset is not None:
        lines.append(f"  task_offset: {_list(spec.task_offset)}")
    lines.append(f"  task_axes: {spec.task_axes}")
    if spec.lock:
        locked = ", ".join(f"{j}: {'null' if a is None else repr(float(a))}" for j, a in spec.lock)
        lines.append(f"  lock: {{{locked}}}   # joint: angle [rad], null = neutral")
    lines += [
        "  # The model the engineer has: here a +-10 % perturbation of the URDF (masses, inertias,",
        "  # COMs, lengths). Replace by `file: <manufacturer URDF>` when you have one.",
        f"  nominal: {{spread: {NOMINAL_SPREAD}, seed: {NOMINAL_SEED}}}",
    ]
    if spec.effort_limits is not None or spec.velocity_limits is not None:
        lines.append(
            "  # The URDF's effort and/or velocity limits are zero or missing: explicit limits"
        )
        lines.append(
            "  # derived from the nominal model (3x the largest gravity torque on the path) and"
        )
        lines.append("  # from the path (3x its largest joint speed). Replace by the datasheet's.")
        lines.append("  limits:")
        if spec.effort_limits is not None:
            lines.append(f"    effort: {_list(spec.effort_limits)}     # N m")
        if spec.velocity_limits is not None:
            lines.append(f"    velocity: {_list(spec.velocity_limits)}   # rad/s")
    lines += [
        "human:",
        "  # A Lissajous path around a well-conditioned configuration clear of the joint limits",
        f"  # (reach {spec.reach_m:.3g} m; smallest sigma_min(J) along it "
        f"{spec.sigma_min_path:.3g} m/rad).",
        "  source: lissajous",
        f"  center: {_list(spec.center)}",
        f"  amplitude: {_list(spec.amplitude)}",
        f"  angular_frequency: {_list(spec.angular_frequency)}",
        f"  phase: {_list(spec.phase)}",
        "delay:",
        f"  T: {yaml_number(spec.delay_s)}",
        "controller:",
        "  # Designed from the nominal model, the control rate and the bounds",
        "  # (safesync.control.gain_design); `safesync run` prints the values it chose.",
        "  gains: auto",
        *_friction_velocity_lines(spec),
        *_null_space_lines(spec),
        "icl:",
        "  stack_size: 25",
        f"  window: {yaml_number(ICL_WINDOW_S)}",
        "bounds:",
        "  # |e_i| < k_m,i: half the path amplitude, and at least 4 T times the peak hand speed.",
        f"  k_m: {_list(spec.bounds)}",
        "initial:",
        "  # p_h(0) offset by 10 % of k_m, on the path's own IK branch.",
        f"  p: {_list(spec.start)}",
        "  ik_branch: nearest",
        f"  ik_seed: {_list(spec.ik_seed)}",
        "  zeta_j: nominal",
        "  zeta_y: nominal",
        "simulation:",
        f"  duration: {yaml_number(spec.duration_s)}",
        *_chatter_lines(spec),
        f"  plant_rate: {yaml_number(spec.plant_rate_hz)}",
        f"  control_rate: {yaml_number(spec.control_rate_hz)}",
        "",
    ]
    return "\n".join(lines)
