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

from safesync.control.damped_inverse import InverseSettings
from safesync.control.projection import ParameterBox
from safesync.control.sample_gate import SampleGate
from safesync.control.supervisor import (
    SafetySettings,
    SafetySupervisor,
    resolve_torque_limits,
)
from safesync.control.synchronization_controller import (
    ControllerGains,
    ControllerSettings,
    SynchronizationController,
)
from safesync.exceptions import InputError
from safesync.experiment.config import ExperimentConfig, HumanConfig, RobotConfig
from safesync.human.analytic import LissajousTrajectory, circle, ellipse, paper_circle
from safesync.human.channel import ChannelSettings, SimulatedChannel
from safesync.human.delay_line import DelayedSource
from safesync.human.recorded import DEFAULT_SMOOTHING_LAM, RecordedTrajectory
from safesync.human.trajectory import HumanTrajectory
from safesync.model.robot_model import RobotModel, load_robot
from safesync.model.two_link_convention import two_link_to_base_matrix
from safesync.simulation.closed_loop import SimulationSettings
from safesync.simulation.control_loops import ControlLoop, IdealDelayLoop
from safesync.simulation.initial_conditions import solve_initial_configuration
from safesync.simulation.integrators import PlantState
from safesync.simulation.supervised_loop import SupervisedLoop


def build_robot(config: RobotConfig) -> RobotModel:
    """Loads the robot of a config (robot file, URDF or example-robot-data name, plus overrides)."""
    friction = None
    if config.friction is not None:
        friction = {
            key: value
            for key, value in (
                ("viscous", config.friction.viscous),
                ("coulomb", config.friction.coulomb),
                ("coulomb_smoothing", config.friction.coulomb_smoothing),
            )
            if value is not None
        }
    return load_robot(
        str(config.file_path) if config.file_path is not None else config.file,
        task_frame=config.task_frame,
        task_offset=config.task_offset,
        task_axes=config.task_axes,
        lock=config.lock,
        gravity=config.gravity,
        friction=friction,
    )


def build_human(config: HumanConfig) -> HumanTrajectory:
    """The true human trajectory p_h(t) of a config."""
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
        return RecordedTrajectory.from_csv(config.file_path, lam=lam)
    raise InputError(f"human.source: unknown source {config.source!r}")  # pragma: no cover


def build_delayed_source(config: ExperimentConfig, human: HumanTrajectory) -> DelayedSource:
    """What reaches the controller: p_h(t - T), sampled at the delay's sample rate."""
    rate = config.delay.sample_rate or config.simulation.control_rate
    return DelayedSource(human, config.delay.T, 1.0 / rate, config.delay.before_first_sample)


def _diagonal(value: float | tuple[float, ...], size: int, key: str) -> np.ndarray:
    if isinstance(value, tuple):
        if len(value) != size:
            raise InputError(
                f"{key}: expected {size} diagonal entries for this robot, got {len(value)}"
            )
        return np.array(value, dtype=float)
    return float(value) * np.ones(size)


def initial_dynamic_estimate(config: ExperimentConfig, robot: RobotModel) -> np.ndarray:
    """zeta_y-hat(0) in safesync's base order (converted from the paper's 2-link order if asked)."""
    values = np.array(config.initial.zeta_y, dtype=float)
    if config.initial.zeta_y_convention == "paper_2link":
        if values.size != 7:
            raise InputError(
                f"initial.zeta_y: the paper_2link convention needs 7 values, got {values.size}"
            )
        return two_link_to_base_matrix(robot.dynamic) @ values
    if values.size != robot.dynamic.size:
        raise InputError(
            f"initial.zeta_y: this robot has {robot.dynamic.size} dynamic base parameters "
            f"({', '.join(robot.dynamic.names)}), got {values.size} values"
        )
    return values


def build_controller(config: ExperimentConfig, robot: RobotModel) -> SynchronizationController:
    """The synchronization controller of a config, with its initial estimates."""
    c = config.controller
    gains = ControllerGains(
        k_r=c.k_r,
        k_phi=c.k_phi,
        k1=c.k1,
        k_icl=c.k,
        gamma_kinematic=_diagonal(c.Gamma1, robot.kinematic.size, "controller.Gamma1"),
        gamma_dynamic=_diagonal(c.Gamma2, robot.dynamic.size, "controller.Gamma2"),
        sigma=c.alpha,
    )
    settings = ControllerSettings(
        gains=gains,
        bounds=np.array(config.bounds.k_m, dtype=float),
        control_period_s=1.0 / config.simulation.control_rate,
        stack_size=config.icl.N,
        stack_min_relative_gain=config.icl.min_increment,
        icl_window_s=config.icl.window,
        inverse=InverseSettings(c.inverse.method, c.inverse.damping, c.inverse.threshold),
        reference_acceleration=c.qddot_r,
    )
    zeta_j0 = np.array(config.initial.zeta_j, dtype=float)
    if zeta_j0.size != robot.kinematic.size:
        raise InputError(
            f"initial.zeta_j: this robot has {robot.kinematic.size} kinematic base parameters "
            f"({', '.join(robot.kinematic.names)}), got {zeta_j0.size} values"
        )
    return SynchronizationController(
        robot.kinematic, robot.dynamic, settings, zeta_j0, initial_dynamic_estimate(config, robot)
    )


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


def simulation_settings(config: ExperimentConfig) -> SimulationSettings:
    """The time base of a config."""
    s = config.simulation
    return SimulationSettings(
        s.duration, s.plant_rate, s.control_rate, s.integrator, s.rtol, s.atol
    )


class ExperimentParts(NamedTuple):
    """Every object of a run."""

    robot: RobotModel
    human: HumanTrajectory
    delayed_human: DelayedSource
    controller: SynchronizationController
    initial_state: PlantState
    simulation: SimulationSettings


def start_errors(parts: ExperimentParts) -> tuple[np.ndarray, np.ndarray]:
    """e_p(0) = p_h(0) - p(0) and e_pT(0) = p_h(-T) - p(0) as the controller will see it.

    Uses a fresh delayed source with the same settings, so ``parts`` is left untouched.
    """
    p0 = parts.robot.plant.task_position(parts.initial_state.q)
    source = parts.delayed_human
    fresh = DelayedSource(
        parts.human, source.delay_s, source.sample_period_s, source.delay_line.before_first_sample
    )
    return parts.human.sample(0.0).position - p0, fresh.delayed(0.0).position - p0


def assemble(config: ExperimentConfig) -> ExperimentParts:
    """Builds every object of a run from its config.

    Raises:
        InputError: Any invalid combination, including a start outside the barrier bounds
            (|e_pT,i(0)| >= k_m,i), where the BLF is undefined: such a run is refused.
    """
    robot = build_robot(config.robot)
    human = build_human(config.human)
    if human.dimension != robot.dof:
        raise InputError(
            f"human: the trajectory has dimension {human.dimension} but the task space "
            f"{robot.task_axes!r} has dimension {robot.dof}"
        )
    parts = ExperimentParts(
        robot=robot,
        human=human,
        delayed_human=build_delayed_source(config, human),
        controller=build_controller(config, robot),
        initial_state=initial_plant_state(config, robot),
        simulation=simulation_settings(config),
    )
    bounds = np.array(config.bounds.k_m, dtype=float)
    if bounds.size != robot.dof:
        raise InputError(f"bounds: expected {robot.dof} bounds for task axes {robot.task_axes!r}")
    _, delayed_error = start_errors(parts)
    if np.any(np.abs(delayed_error) >= bounds):
        raise InputError(
            f"initial: the start error e_pT(0) = {np.round(delayed_error, 6).tolist()} m is not "
            f"inside the bounds k_m = {bounds.tolist()} m; the barrier is undefined there, so the "
            "run is refused (move initial.p / initial.q, or widen the bounds)"
        )
    return parts


# ---------------------------------------------------------------------------------------------
# The control loop: ideal delay, or channel + gate + supervisor
# ---------------------------------------------------------------------------------------------

#: History a supervised loop's gate keeps behind its newest sample: at least this [s].
GATE_MIN_CAPACITY_S = 2.0


def channel_settings(config: ExperimentConfig) -> ChannelSettings:
    """The channel of a config; without a ``channel`` section the ideal one (delay T, every
    sample, at ``delay.sample_rate`` or the control rate)."""
    rate = config.delay.sample_rate or config.simulation.control_rate
    c = config.channel
    if c is None:
        return ChannelSettings(sensor_rate_hz=rate, delay_s=config.delay.T)
    # Every channel field of the config carries over by name (the config adds only ``seed``).
    values = {
        f.name: getattr(c, f.name)
        for f in dataclasses.fields(ChannelSettings)
        if f.name not in ("sensor_rate_hz", "delay_s")
    }
    return ChannelSettings(
        sensor_rate_hz=rate if c.sensor_rate_hz is None else c.sensor_rate_hz,
        delay_s=config.delay.T if c.delay_s is None else c.delay_s,
        **values,
    )


def safety_settings(config: ExperimentConfig, robot: RobotModel) -> SafetySettings:
    """The supervisor settings of a config (defaults without a ``safety`` section); the
    projection boxes are checked against the robot's parameter counts."""
    s = config.safety
    if s is None:
        return SafetySettings()
    boxes: dict[str, ParameterBox | None] = {"zeta_j": None, "zeta_y": None}
    if s.projection is not None:
        for name, size in (("zeta_j", robot.kinematic.size), ("zeta_y", robot.dynamic.size)):
            box = getattr(s.projection, name)
            if box is not None:
                boxes[name] = ParameterBox.from_lists(
                    box.lower, box.upper, size, f"safety.projection.{name}"
                )
    return SafetySettings(
        max_hold=s.max_hold,
        max_age_s=s.max_age_s,
        extrapolate=s.extrapolate,
        torque_limits=s.torque_limits,
        torque_rate_limit=s.torque_rate_limit,
        barrier_margin_stop=s.barrier_margin_stop,
        stop_kp=s.stop_kp,
        stop_kd=s.stop_kd,
        zeta_j_box=boxes["zeta_j"],
        zeta_y_box=boxes["zeta_y"],
    )


def build_supervised_loop(config: ExperimentConfig, parts: ExperimentParts) -> SupervisedLoop:
    """Channel, sample gate and safety supervisor around ``parts.controller``.

    Raises:
        InputError: Torque limits, projection boxes or initial estimates that do not fit the
            robot (before anything runs).
    """
    robot = parts.robot
    settings = safety_settings(config, robot)
    delay = config.delay.T
    gate = SampleGate(
        robot.dof,
        delay,
        settings.resolved_max_age_s(delay),
        capacity_s=max(GATE_MIN_CAPACITY_S, 2.0 * delay + 1.0),
        before_first_sample=config.delay.before_first_sample,
        extrapolate=settings.extrapolate,
    )
    limits = resolve_torque_limits(settings, robot.plant.model.effortLimit)
    supervisor = SafetySupervisor(parts.controller, gate, settings, limits)
    seed = config.seed
    if config.channel is not None and config.channel.seed is not None:
        seed = config.channel.seed
    channel = SimulatedChannel(parts.human, channel_settings(config), seed)
    rearm = (
        () if config.safety is None or config.safety.rearm_at is None else config.safety.rearm_at
    )
    return SupervisedLoop(supervisor, channel, rearm)


def build_control_loop(config: ExperimentConfig, parts: ExperimentParts) -> ControlLoop:
    """The loop of a run: the paper's ideal delay loop without ``channel``/``safety`` sections,
    else the supervised loop (:func:`build_supervised_loop`)."""
    if not config.supervised:
        return IdealDelayLoop(parts.controller, parts.delayed_human)
    return build_supervised_loop(config, parts)
