"""From a validated experiment config to the objects of a run.

Each function builds one thing from one config section: the robot, the human trajectory, the
delayed source, the controller, the initial plant state, the control loop. The runner composes
them; a user's own script can call them individually.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from safesync.assembly.initial_estimates import resolve_initial_vector
from safesync.assembly.true_plant import build_plant_hold
from safesync.control.gain_design import (
    DesignedGains,
    StartTransient,
    design_gains,
    path_samples,
)
from safesync.control.synchronization_controller import (
    ControllerSettings,
    SynchronizationController,
)
from safesync.exceptions import InputError
from safesync.human.analytic import LissajousTrajectory, circle, ellipse, paper_circle
from safesync.human.channel import SimulatedChannel
from safesync.human.delay_line import DelayedSource
from safesync.human.prediction import (
    HumanPredictor,
    KalmanPredictor,
    PredictionClamp,
    TaylorPredictor,
)
from safesync.human.recorded import DEFAULT_SMOOTHING_LAM, RecordedTrajectory
from safesync.human.recorded_bag import bag_topic
from safesync.human.recorded_stream import RecordedStream
from safesync.human.recorded_window import WHOLE_RECORDING, RecordingWindow
from safesync.human.trajectory import HumanTrajectory
from safesync.model.mujoco_plant import per_joint
from safesync.model.nominal import (
    NominalModel,
    PerturbationSpec,
    nominal_from_file,
    perturbed_nominal,
)
from safesync.model.robot_model import RobotModel, load_robot
from safesync.model.two_link_convention import two_link_to_base_matrix
from safesync.safety.joint_safety import JointSafety, joint_safety
from safesync.safety.sample_gate import SampleGate
from safesync.safety.supervisor import SafetySupervisor, resolve_torque_limits
from safesync.settings import (
    ChannelConfig,
    ExperimentConfig,
    HumanConfig,
    HumanRecorded,
    RobotConfig,
    SafetyConfig,
    SimulationConfig,
)
from safesync.settings.located_errors import located_in
from safesync.settings.variants import VARIANTS
from safesync.simulation.closed_loop import layout_widths
from safesync.simulation.control_loops import (
    ControlLoop,
    IdealDelayLoop,
    controller_series_widths,
    prediction_series,
)
from safesync.simulation.initial_conditions import solve_initial_configuration
from safesync.simulation.integrators import PlantHold, PlantState
from safesync.simulation.reference_ik import follow_reference
from safesync.simulation.supervised_loop import SupervisedLoop, supervisor_series


def build_robot(config: RobotConfig) -> RobotModel:
    """Loads the robot of a config (robot file, URDF or example-robot-data name, plus overrides)."""
    return load_robot(
        str(config.file_path) if config.file_path is not None else config.file,
        task_frame=config.task_frame,
        task_offset=config.task_offset,
        task_axes=config.task_axes,
        lock=config.lock,
        gravity=config.gravity,
        friction=config.friction,  # the same FrictionConfig a robot file loads
        effort_limits=None if config.limits is None else config.limits.effort,
        velocity_limits=None if config.limits is None else config.limits.velocity,
    )


@located_in
def build_experiment_robot(config: ExperimentConfig) -> RobotModel:
    """:func:`build_robot` of ``config.robot``, its errors with the config's file and line."""
    return build_robot(config.robot)


def build_nominal(config: ExperimentConfig, robot: RobotModel) -> NominalModel | None:
    """The nominal model of ``robot.nominal`` (None when the section is absent).

    Raises:
        NominalModelError: A nominal file that does not load or has a different structure (the
            message says how; located at ``robot.nominal``).
    """
    nominal = config.robot.nominal
    if nominal is None:
        return None
    if nominal.file is not None:
        source = str(nominal.file_path) if nominal.file_path is not None else nominal.file
        return nominal_from_file(robot, source)
    spec = PerturbationSpec(scale=dict(nominal.scale or {}), spread=dict(nominal.spread or {}))
    return perturbed_nominal(robot, spec, config.seed if nominal.seed is None else nominal.seed)


#: Spacing [s] of the nominal reference motion the gain design evaluates (at most; finer for
#: short ICL windows, so that every window has at least this many samples).
DESIGN_SAMPLE_S = 0.02
DESIGN_SAMPLES_PER_WINDOW = 5


def design_sample_dt(config: ExperimentConfig) -> float:
    """The spacing [s] of the nominal reference motion of the gain design."""
    return min(DESIGN_SAMPLE_S, config.icl.window / DESIGN_SAMPLES_PER_WINDOW)


def design_controller_gains(
    config: ExperimentConfig,
    robot: RobotModel,
    nominal: NominalModel,
    human: HumanTrajectory,
    initial_state: PlantState,
) -> DesignedGains:
    """The gains of :func:`safesync.control.gain_design.design_gains` for this experiment: the
    nominal model along its own inverse kinematics of the reference p_h(t), from q(0)."""
    sample_dt = design_sample_dt(config)
    duration = config.simulation.duration
    t = np.arange(0.0, duration + 0.5 * sample_dt, sample_dt)
    motion = follow_reference(nominal.plant, human, t, initial_state.q, config.seed, restarts=0)
    plant = nominal.plant
    samples = path_samples(
        plant.mass_matrix,
        lambda q: plant.task_kinematics(q).jacobian,
        robot.kinematic.regressor,
        robot.dynamic.regressor,
        motion.q,
        motion.qdot,
        motion.qddot,
    )
    return design_gains(
        samples,
        np.array(config.bounds.k_m, dtype=float),
        config.simulation.control_dt,
        duration,
        config.icl.window,
        config.icl.stack_size,
        sample_dt,
        design_start(config, nominal, human, initial_state),
        given_gains(config),
    )


def given_gains(config: ExperimentConfig) -> dict[str, float]:
    """The ICL gains the config gives as numbers beside ``auto`` ones: the design takes
    ``k_icl`` and ``gamma_kinematic`` from here instead of designing them (a diagonal
    ``gamma_kinematic`` as its largest entry, the one a designed k must not outrun)."""
    controller = config.controller
    out = {}
    for name in ("k_icl", "gamma_kinematic"):
        value = getattr(controller, name)
        if not isinstance(value, str):  # a number or a diagonal, not ``auto``
            out[name] = float(np.max(np.asarray(value, dtype=float)))
    return out


def design_start(
    config: ExperimentConfig,
    nominal: NominalModel,
    human: HumanTrajectory,
    initial_state: PlantState,
) -> StartTransient | None:
    """The start as the gain design sees it (rule step 4c): the nominal model at q(0) and the
    delayed human sample at t = 0; None for a start outside the bounds (which the start
    checks refuse)."""
    plant = nominal.plant
    q0 = initial_state.q
    sample = build_delayed_source(config, human).delayed(0.0)
    error = np.asarray(sample.position, dtype=float) - plant.task_position(q0)
    if np.any(np.abs(error) >= np.asarray(config.bounds.k_m, dtype=float)):
        return None
    return StartTransient(
        plant.mass_matrix(q0),
        plant.task_kinematics(q0).jacobian,
        np.asarray(initial_state.v, dtype=float),
        np.asarray(sample.velocity, dtype=float),
        error,
        float(np.linalg.norm(nominal.zeta_y)),
    )


def resolve_config(
    config: ExperimentConfig,
    robot: RobotModel,
    nominal: NominalModel | None,
    human: HumanTrajectory,
    initial_state: PlantState,
) -> tuple[ExperimentConfig, DesignedGains | None]:
    """The config with every ``auto`` gain designed and every initial estimate as a list.

    This is what ``config.resolved.yaml`` records: numbers only, so the run can be repeated
    without the nominal model.
    """
    designed = None
    controller = config.controller
    if controller.auto_gains:
        if nominal is None:  # pragma: no cover - the config refuses it
            raise InputError("controller: 'auto' gains need robot.nominal")
        designed = design_controller_gains(config, robot, nominal, human, initial_state)
        values = designed.as_config()
        controller = dataclasses.replace(
            controller,
            gains=None,
            **{name: values[name] for name in controller.auto_gains},
        )
    initial = config.initial
    zeta_j = resolve_initial_vector(
        initial.zeta_j,
        robot.kinematic.names,
        None if nominal is None else nominal.zeta_j,
        "initial.zeta_j",
    )
    initial = dataclasses.replace(initial, zeta_j=tuple(zeta_j.tolist()))
    if initial.zeta_y_convention == "base":
        zeta_y = resolve_initial_vector(
            initial.zeta_y,
            robot.dynamic.names,
            None if nominal is None else nominal.zeta_y,
            "initial.zeta_y",
        )
        initial = dataclasses.replace(initial, zeta_y=tuple(zeta_y.tolist()))
    return dataclasses.replace(config, controller=controller, initial=initial), designed


def build_human(
    config: HumanConfig, window: RecordingWindow = WHOLE_RECORDING
) -> HumanTrajectory:
    """The true human trajectory p_h(t) of a config (a recording: the rows of ``window``)."""
    if config.source == "paper_circle":
        return paper_circle()
    if config.source == "circle":
        return circle(
            config.center, config.radius, config.angular_frequency, config.phase, config.plane
        )
    if config.source == "ellipse":
        return ellipse(
            config.center, config.semi_axes, config.angular_frequency, config.phase, config.plane
        )
    if config.source == "lissajous":
        return LissajousTrajectory(
            config.center, config.amplitude, config.angular_frequency, config.phase
        )
    if config.source == "recorded":
        lam = DEFAULT_SMOOTHING_LAM if config.smoothing is None else config.smoothing
        return RecordedTrajectory.from_file(
            config.file_path,
            bag=bag_topic(config),
            lam=lam,
            repair=config.repair,
            window=window,
        )
    raise InputError(f"human.source: unknown source {config.source!r}")  # pragma: no cover


def check_recording_span(config: ExperimentConfig, human: HumanTrajectory) -> None:
    """A recording must overlap the times the run asks of it, [-T, duration] [s] (p_h(t - T)
    for the controller, p_h(t) for e_p): stamps are seconds from the run's start. A recording
    stamped on another clock (Unix time, say) would otherwise be a hand at rest for the whole
    run.

    Raises:
        InputError: ``human.path: ...`` naming both spans.
    """
    if not isinstance(human, RecordedTrajectory):
        return
    first, last = -config.delay.T, config.simulation.duration
    if human.end_time < first or human.start_time > last:
        span = f"[{human.start_time:.12g}, {human.end_time:.12g}] s"
        raise InputError(
            f"human.path: the recording's stamps span {span}, "
            f"outside the [{first:g}, {last:g}] s the run needs (t - T and t from 0 to "
            "simulation.duration): stamps are seconds from the run's start; shift them (e.g. "
            "subtract the first stamp)"
        )


def build_delayed_source(config: ExperimentConfig, human: HumanTrajectory) -> DelayedSource:
    """What reaches the controller: p_h(t - T), sampled at the delay's sample rate."""
    rate = config.delay.sample_rate or config.simulation.control_rate
    return DelayedSource(human, config.delay.T, 1.0 / rate, config.delay.before_first_sample)


def initial_dynamic_estimate(config: ExperimentConfig, robot: RobotModel) -> np.ndarray:
    """zeta_y-hat(0) in safesync's base order (converted from the paper's 2-link order if asked).

    ``config`` is resolved (:func:`resolve_config`): the estimate is a list or one number."""
    if config.initial.zeta_y_convention == "paper_2link":
        values = np.array(config.initial.zeta_y, dtype=float).reshape(-1)
        if values.size != 7:
            raise InputError(
                f"initial.zeta_y: the paper_2link convention needs 7 values, got {values.size}"
            )
        return two_link_to_base_matrix(robot.dynamic) @ values
    return resolve_initial_vector(
        config.initial.zeta_y, robot.dynamic.names, None, "initial.zeta_y"
    )


def prediction_clamp(config: ExperimentConfig) -> PredictionClamp | None:
    """The clamp of the ``predictive`` variant (delta = max_shift k_m), else None."""
    if not VARIANTS[config.controller.variant].prediction:
        return None
    bounds = np.array(config.bounds.k_m, dtype=float)
    return PredictionClamp.from_fraction(bounds, config.controller.prediction.max_shift)


def build_predictor(config: ExperimentConfig) -> HumanPredictor | None:
    """The human-state predictor of the ``predictive`` variant (horizon delay.T), else None."""
    if not VARIANTS[config.controller.variant].prediction:
        return None
    p = config.controller.prediction
    if p.method == "kalman":
        return KalmanPredictor(config.delay.T, p.jerk_psd, p.position_std)
    return TaylorPredictor(config.delay.T)


def build_controller(
    config: ExperimentConfig, robot: RobotModel, initial_q: np.ndarray | None = None
) -> SynchronizationController:
    """The synchronization controller of a resolved config (:func:`resolve_config`: no ``auto``
    gain, no ``nominal`` estimate), with its initial estimates, after the switches of
    ``controller.variant`` (:mod:`safesync.settings.variants`). ``initial_q`` is q(0)
    (Pinocchio layout), the home of ``controller.null_space.posture: start``."""
    c = config.controller
    if c.auto_gains:
        raise InputError(
            f"controller: {', '.join(c.auto_gains)} still 'auto'; resolve the config first "
            "(safesync.assembly.assembly.resolve_config)"
        )
    check_joint_gain(c.k_r, robot, "controller.k_r")
    variant = VARIANTS[c.variant]
    if not variant.concurrent_learning:
        c = dataclasses.replace(c, k_icl=0.0)
    bounds = np.array(config.bounds.k_m, dtype=float)
    clamp = prediction_clamp(config)
    settings = ControllerSettings(
        controller=c,
        icl=config.icl,
        bounds=bounds if clamp is None else clamp.tightened_bounds(bounds),
        control_period_s=1.0 / config.simulation.control_rate,
        lyapunov="barrier" if variant.barrier else "quadratic",
        posture_home=posture_home(config, robot, initial_q),
        joint_limits=robot.joint_position_limits(),
    )
    zeta_j0 = resolve_initial_vector(
        config.initial.zeta_j, robot.kinematic.names, None, "initial.zeta_j"
    )
    zeta_y0 = initial_dynamic_estimate(config, robot)
    if variant.true_estimates:  # the ideal reference: numbers from the true geometry
        zeta_j0 = np.array(robot.kinematic.zeta_true, dtype=float)
        zeta_y0 = np.array(robot.dynamic.zeta_true, dtype=float)
    return SynchronizationController(robot.kinematic, robot.dynamic, settings, zeta_j0, zeta_y0)


def check_joint_gain(value: object, robot: RobotModel, key: str) -> None:
    """A per-joint gain (a number, or one entry per active joint) against the robot.

    Raises:
        InputError: A list of another length than the robot's active joints, naming ``key``,
            the expected length and the joints (located with the config's file and line by
            :func:`assemble_parts`).
    """
    if not isinstance(value, tuple | list) or len(value) == robot.dof:
        return
    names = ", ".join(robot.structure.joint_names)
    raise InputError(
        f"{key}: expected a number or {robot.dof} numbers, one per active joint ({names}), got "
        f"{len(value)}"
    )


def posture_home(
    config: ExperimentConfig, robot: RobotModel, initial_q: np.ndarray | None
) -> np.ndarray | None:
    """q_home of ``controller.null_space.posture`` as n angles [rad]: q(0) for ``start`` (None
    if q(0) is not given), else the listed angles (their count is checked by the controller)."""
    posture = config.controller.null_space.posture
    if isinstance(posture, str):
        return None if initial_q is None else robot.joint_angles(initial_q)
    return np.array(posture, dtype=float)


def initial_plant_state(config: ExperimentConfig, robot: RobotModel) -> PlantState:
    """q(0), qdot(0): from initial.q, or by inverse kinematics of initial.p on the chosen branch."""
    init = config.initial
    n = robot.dof
    if init.q is not None:
        angles = np.array(init.q, dtype=float)
        if angles.size != n:
            raise InputError(f"initial.q: expected {n} joint angles, got {angles.size}")
        q = pin.integrate(robot.plant.model, pin.neutral(robot.plant.model), angles)
    else:
        q = solve_initial_configuration(
            robot.plant,
            np.array(init.p, dtype=float),
            init.ik_branch,
            None if init.ik_seed is None else np.array(init.ik_seed, dtype=float),
            seed=config.seed,
        )
    qdot = np.zeros(n) if init.qdot is None else np.array(init.qdot, dtype=float)
    if qdot.size != n:
        raise InputError(f"initial.qdot: expected {n} joint velocities, got {qdot.size}")
    return PlantState(q, qdot)


class ExperimentParts(NamedTuple):
    """Every object of a run.

    ``config`` is the resolved config (designed gains and initial estimates as numbers: what
    ``config.resolved.yaml`` records), ``nominal`` the nominal model, ``designed_gains`` what
    the gain design chose (None without ``auto`` gains), ``simulation`` the time base (the
    ``simulation`` section) and ``plant_hold`` what integrates the plant over a control period
    (None: RK4 on ``robot.plant`` at ``simulation.plant_rate``; see
    :func:`~safesync.assembly.true_plant.build_plant_hold`).
    """

    robot: RobotModel
    human: HumanTrajectory
    delayed_human: DelayedSource
    controller: SynchronizationController
    initial_state: PlantState
    simulation: SimulationConfig
    config: ExperimentConfig | None = None
    nominal: NominalModel | None = None
    designed_gains: DesignedGains | None = None
    plant_hold: PlantHold | None = None


def start_errors(parts: ExperimentParts) -> tuple[np.ndarray, np.ndarray]:
    """e_p(0) = p_h(0) - p(0) and e_pT(0) = p_h(-T) - p(0) as the controller will see it.

    Uses a fresh delayed source with the same settings, so ``parts`` is left untouched.
    """
    p0 = parts.robot.plant.task_position(parts.initial_state.q)
    fresh = parts.delayed_human.fresh()
    return parts.human.sample(0.0).position - p0, fresh.delayed(0.0).position - p0


@located_in
def assemble_parts(config: ExperimentConfig, robot: RobotModel | None = None) -> ExperimentParts:
    """Builds every object of a run (nominal model, gain design, controller) without the start
    checks of :func:`assemble` (the preflight reports those instead of refusing).

    Args:
        config: The validated experiment.
        robot: Its robot if already built (:func:`build_robot`), else it is built here.
    """
    robot = build_robot(config.robot) if robot is None else robot
    nominal = build_nominal(config, robot)
    human = build_human(
        config.human, RecordingWindow(-config.delay.T, config.simulation.duration)
    )
    if human.dimension != robot.task_dimension:
        raise InputError(
            f"human: the trajectory has dimension {human.dimension} but the task space "
            f"{robot.task_axes!r} has dimension {robot.task_dimension}"
        )
    check_recording_span(config, human)
    initial_state = initial_plant_state(config, robot)
    resolved, designed = resolve_config(config, robot, nominal, human, initial_state)
    return ExperimentParts(
        robot=robot,
        human=human,
        delayed_human=build_delayed_source(resolved, human),
        controller=build_controller(resolved, robot, initial_state.q),
        initial_state=initial_state,
        simulation=resolved.simulation,
        config=resolved,
        nominal=nominal,
        designed_gains=designed,
        plant_hold=build_plant_hold(resolved, robot),
    )


@located_in
def assemble(config: ExperimentConfig, robot: RobotModel | None = None) -> ExperimentParts:
    """Builds every object of a run from its config (``robot``: as :func:`assemble_parts`).

    Raises:
        InputError: Any invalid combination, including a start outside the barrier bounds
            (|e_pT,i(0)| >= k_m,i), where the BLF is undefined: such a run is refused. The
            message names the config file, line and key (:mod:`.located_errors`).
    """
    parts = assemble_parts(config, robot)
    robot = parts.robot
    bounds = np.array(config.bounds.k_m, dtype=float)
    if bounds.size != robot.task_dimension:
        key = "bounds.k_m" if config.bounds.human is None else "bounds.human"
        raise InputError(
            f"{key}: expected {robot.task_dimension} bounds for task axes {robot.task_axes!r}, got "
            f"{bounds.size}"
        )
    _, delayed_error = start_errors(parts)
    if np.any(np.abs(delayed_error) >= bounds):
        key = "initial.q" if config.initial.q is not None else "initial.p"
        raise InputError(
            f"{key}: the start error e_pT(0) = {np.round(delayed_error, 6).tolist()} m is not "
            f"inside the bounds k_m = {bounds.tolist()} m; the barrier is undefined there, so the "
            "run is refused (move initial.p / initial.q, or widen the bounds)"
        )
    return parts


# ---------------------------------------------------------------------------------------------
# The control loop: ideal delay, or channel + gate + supervisor
# ---------------------------------------------------------------------------------------------

#: History a supervised loop's gate keeps behind its newest sample: at least this [s].
GATE_MIN_CAPACITY_S = 2.0


def gate_capacity_s(delay_s: float) -> float:
    """History [s] the supervised loop's gate keeps: max(2 s, 2 T + 1 s)."""
    return max(GATE_MIN_CAPACITY_S, 2.0 * delay_s + 1.0)


def recorded_series_widths(config: ExperimentConfig, robot: RobotModel) -> dict[str, int | None]:
    """The series a run of ``config`` records and their widths, from the robot's sizes alone
    (what :func:`build_control_loop` builds records the same: its loop's ``series``)."""
    dof, task = robot.dof, len(robot.task_axes)
    loop = controller_series_widths(dof, task, robot.kinematic.size, robot.dynamic.size)
    if config.supervised:
        loop = (*loop, *supervisor_series(dof))
    elif VARIANTS[config.controller.variant].prediction:
        loop = (*loop, *prediction_series(task))
    return layout_widths(robot.plant, loop)


def channel_settings(config: ExperimentConfig) -> ChannelConfig:
    """The ``channel`` section with its delay and rate filled in: ``delay_s`` from ``delay.T``,
    ``sensor_rate_hz`` from ``delay.sample_rate`` or the control rate (not with ``source:
    recorded``: the recording's stamps set the rate). Without a ``channel`` section, the ideal
    channel (delay T, every sample)."""
    c = config.channel if config.channel is not None else ChannelConfig()
    rate = c.sensor_rate_hz
    if rate is None and c.source != "recorded":
        rate = config.delay.sample_rate or config.simulation.control_rate
    delay = config.delay.T if c.delay_s is None else c.delay_s
    return dataclasses.replace(c, sensor_rate_hz=rate, delay_s=delay)


def safety_settings(config: ExperimentConfig) -> SafetyConfig:
    """The ``safety`` section of a config, or its defaults (``SafetyConfig()``) without one."""
    return config.safety if config.safety is not None else SafetyConfig()


#: Rate [Hz] of the nominal reference motion whose inertias size the velocity brake.
JOINT_SAFETY_SAMPLE_HZ = 5.0


def build_joint_safety(config: ExperimentConfig, parts: ExperimentParts) -> JointSafety | None:
    """The supervisor's velocity brake, critically damped stop and margin horizon
    (:mod:`safesync.safety.joint_safety`) from the nominal model (the URDF itself when
    ``robot.nominal`` is absent), or None with ``safety.stop_law: fixed`` (the stop of the fixed
    ``stop_kp`` / ``stop_kd``, the current margin, no brake)."""
    s = config.safety
    if s is not None and s.stop_law == "fixed":
        return None
    robot = parts.robot
    plant = parts.nominal.plant if parts.nominal is not None else robot.plant
    duration = config.simulation.duration
    t = np.linspace(0.0, duration, max(2, int(duration * JOINT_SAFETY_SAMPLE_HZ) + 1))
    motion = follow_reference(plant, parts.human, t, parts.initial_state.q, config.seed, 0)
    return joint_safety(
        np.asarray(robot.plant.model.velocityLimit, dtype=float),
        lambda q: np.diag(plant.mass_matrix(q)).copy(),
        np.vstack([parts.initial_state.q[None, :], motion.q]),
        config.simulation.control_dt,
        None if s is None else s.margin_horizon_s,
        plant.gravity_torque,
    )


def actuator_torque_limits(config: ExperimentConfig, robot: RobotModel) -> np.ndarray | None:
    """The ideal loop's actuator limits: the URDF effort limits (``simulation.torque_limits:
    urdf``, the default) or None (``none``: the paper's unlimited torque), lowered to
    ``plant.torque_limits`` where it is given (:func:`within_plant_limits`).

    Raises:
        InputError: A joint whose effort limit is zero or missing.
    """
    if config.simulation.torque_limits == "none":
        return plant_torque_limits(config, robot)
    effort = np.asarray(robot.plant.model.effortLimit, dtype=float)
    bad = [
        robot.structure.joint_names[i]
        for i in np.flatnonzero(~(np.isfinite(effort) & (effort > 0)))
    ]
    if bad:
        raise InputError(
            f"simulation.torque_limits: urdf needs effort limits > 0, and the URDF has none (or 0) "
            f"for {bad}; give robot.limits.effort, or set simulation.torque_limits: none"
        )
    return within_plant_limits(effort, config, robot)


def plant_torque_limits(config: ExperimentConfig, robot: RobotModel) -> np.ndarray | None:
    """``plant.torque_limits`` per joint [N m] (the MuJoCo plant's actuator saturation), or
    None without one."""
    limits = config.plant.torque_limits
    return None if limits is None else per_joint(limits, robot.dof, "torque_limits")


def within_plant_limits(
    limits: np.ndarray, config: ExperimentConfig, robot: RobotModel
) -> np.ndarray:
    """``limits`` [N m], lowered to ``plant.torque_limits`` where the plant saturates below
    them: the loop (and the supervisor's torque guard) then commands only what the actuator
    applies, so the anti-windup sees the saturation and the recorded ``tau`` is the applied
    torque. The actuator's rating is a datasheet number a real arm's safety layer is set up
    with, not a model error the controller should not know."""
    plant = plant_torque_limits(config, robot)
    return limits if plant is None else np.minimum(limits, plant)


def build_channel(config: ExperimentConfig, human: HumanTrajectory) -> SimulatedChannel:
    """The measurement channel of a supervised run: the human trajectory sampled at
    ``channel.sensor_rate_hz``, or with ``channel.source: recorded`` the raw rows of the
    recording (:mod:`safesync.human.recorded_stream`; derivatives the file lacks from ``human``,
    the repaired recording, when ``include_derivatives``)."""
    settings = channel_settings(config)
    c = config.channel
    seed = config.seed if c is None or c.seed is None else c.seed
    recording = None
    recorded = config.human
    if c is not None and c.source == "recorded":
        if not isinstance(recorded, HumanRecorded) or recorded.file_path is None:
            raise InputError(
                f"channel.source: recorded streams the recording of human.source: recorded; "
                f"human.source is {recorded.source!r}"
            )
        recording = RecordedStream.from_file(
            recorded.file_path,
            human if settings.include_derivatives else None,
            getattr(human, "window", WHOLE_RECORDING),
            bag_topic(recorded),
        )
    return SimulatedChannel(human, settings, seed, recording=recording)


def build_supervised_loop(config: ExperimentConfig, parts: ExperimentParts) -> SupervisedLoop:
    """Channel, sample gate and safety supervisor around ``parts.controller``.

    Raises:
        InputError: Torque limits, projection boxes or initial estimates that do not fit the
            robot (before anything runs).
    """
    robot = parts.robot
    settings = safety_settings(config)
    delay = config.delay.T
    gate = SampleGate(
        robot.task_dimension,
        delay,
        settings.resolved_max_age_s(delay),
        capacity_s=gate_capacity_s(delay),
        before_first_sample=config.delay.before_first_sample,
        extrapolate=settings.extrapolate,
    )
    limits = within_plant_limits(
        resolve_torque_limits(settings, robot.plant.model.effortLimit), config, robot
    )
    supervisor = SafetySupervisor(
        parts.controller, gate, settings, limits, build_joint_safety(config, parts)
    )
    channel = build_channel(config, parts.human)
    rearm = (
        () if config.safety is None or config.safety.rearm_at is None else config.safety.rearm_at
    )
    return SupervisedLoop(supervisor, channel, rearm)


@located_in
def build_control_loop(config: ExperimentConfig, parts: ExperimentParts) -> ControlLoop:
    """The loop of a run: the paper's ideal delay loop without ``channel``/``safety`` sections,
    else the supervised loop (:func:`build_supervised_loop`)."""
    if not config.supervised:
        return IdealDelayLoop(
            parts.controller,
            parts.delayed_human,
            predictor=build_predictor(config),
            clamp=prediction_clamp(config),
            adapt=VARIANTS[config.controller.variant].adaptation,
            torque_limits=actuator_torque_limits(config, parts.robot),
        )
    return build_supervised_loop(config, parts)
