"""Experiment configuration: the schema of one run's YAML file, validated before anything runs.

A run is described by one YAML file (see ``configs/``). :func:`load_experiment` reads it,
applies ``--set key.path=value`` overrides, validates *everything* and returns a frozen
:class:`ExperimentConfig`. Every problem found is reported at once, in one
:class:`~safesync.exceptions.ConfigError` whose message lists one problem per line as
``file:line: dotted.key: rule, got value`` (the list is also in ``error.problems``).

The schema is declarative: each section is a table of :class:`_Field` specs (name, checker,
default) plus a few cross-field checks, so adding a key means adding one row.

Units: lengths in m, angles in rad, times in s, rates in Hz.
"""

from __future__ import annotations

import copy
import difflib
import math
import numbers
import re
from collections.abc import Callable, Hashable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

from safesync import setting_rules as rules
from safesync.assembly.variants import PREDICTION_METHODS, VARIANTS
from safesync.exceptions import ConfigError
from safesync.experiment.yaml_source import (
    KeyPath,
    YamlDocument,
    config_error,
    format_key_path,
    load_yaml,
    load_yaml_string,
)
from safesync.rules import IntegerRule, NumberRule, format_number, is_real
from safesync.shipped import experiment_path

__all__ = [
    "BoundsConfig",
    "ChannelConfig",
    "ControllerConfig",
    "DelayConfig",
    "ExperimentConfig",
    "FrictionConfig",
    "HumanCircle",
    "HumanConfig",
    "HumanEllipse",
    "HumanLissajous",
    "HumanPaperCircle",
    "HumanRecorded",
    "IclConfig",
    "InitialConfig",
    "InverseConfig",
    "LimitsConfig",
    "NominalConfig",
    "OutputConfig",
    "PredictionConfig",
    "ProjectionBoxConfig",
    "ProjectionConfig",
    "RobotConfig",
    "SafetyConfig",
    "SimulationConfig",
    "SweepConfig",
    "SweepDistribution",
    "experiment_from_dict",
    "experiment_from_document",
    "load_experiment",
    "sweep_from_dict",
]

Vector = tuple[float, ...]
Gain = float | tuple[float, ...]
AUTO = "auto"
"""A gain written as ``auto``: designed from the nominal model
(:mod:`safesync.control.gain_design`)."""
NOMINAL = "nominal"
"""An initial estimate written as ``nominal``: the nominal model's parameters."""
InitialVector = Vector | float | dict[str, float] | str
"""An initial estimate as written: a list (base order), one number (broadcast), a mapping by
parameter name, or ``nominal``; resolved against the robot by
:func:`safesync.assembly.initial_estimates.resolve_initial_vector`."""

#: File formats ``output.figure_format`` accepts.
FIGURE_FORMATS = ("png", "svg", "pdf")

#: Relative tolerance of the check "plant_rate is an integer multiple of control_rate".
RATE_RATIO_TOLERANCE = 1e-9


# ---------------------------------------------------------------------------------------------
# Configuration dataclasses (what other modules use)
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class FrictionConfig:
    """Joint friction override (replaces the URDF ``<dynamics>`` values).

    Attributes:
        viscous: Viscous coefficients, one per unlocked joint [N m s/rad], >= 0; None = URDF.
        coulomb: Coulomb friction torques, one per unlocked joint [N m], >= 0; None = URDF.
        coulomb_smoothing: Velocity scale of the smoothed sign() [rad/s], > 0; None = the
            model's default.
    """

    viscous: Vector | None = None
    coulomb: Vector | None = None
    coulomb_smoothing: float | None = None


@dataclass(frozen=True)
class LimitsConfig:
    """Joint limits replacing the URDF's (for a URDF whose limits are zero or missing).

    Attributes:
        effort: Effort limits [N m], > 0, one per unlocked joint; None = URDF.
        velocity: Velocity limits [rad/s], > 0, one per unlocked joint; None = URDF.
    """

    effort: Vector | None = None
    velocity: Vector | None = None


@dataclass(frozen=True)
class NominalConfig:
    """The nominal model (what the engineer has instead of the truth); see
    :mod:`safesync.model.nominal`.

    Exactly one of ``file`` and a perturbation (``spread`` and/or ``scale``) is given.

    Attributes:
        file: Another robot file (``*.yaml``), URDF or example-robot-data name of the same
            structure; a URDF takes the true robot's task, locks and gravity.
        file_path: Its absolute path (None for an example-robot-data name or a perturbation).
        spread: Relative spread x per quantity (mass, inertia, com, length, friction): each
            body / joint draws a factor uniformly in [1 - x, 1 + x]; one number = the same x for
            mass, inertia, com and length.
        scale: Fixed factor per quantity (> 0).
        seed: Seed of the random factors; None = the experiment's ``seed``.
    """

    file: str | None = field(default=None, compare=False)
    file_path: Path | None = field(default=None, compare=False)
    spread: dict[str, float] | None = None
    scale: dict[str, float] | None = None
    seed: int | None = None
    source_key: str | None = field(init=False, repr=False, default=None)

    def __post_init__(self) -> None:
        key = str(self.file_path) if self.file_path is not None else self.file
        object.__setattr__(self, "source_key", key)


@dataclass(frozen=True)
class RobotConfig:
    """Which robot to control; every optional field overrides the robot file.

    Attributes:
        file: The string written in the config: a robot file (``*.yaml``), a URDF
            (``*.urdf``) or an example-robot-data name (e.g. ``ur5``).
        file_path: Absolute path of the robot file / URDF (resolved relative to the config
            file); None for an example-robot-data name.
        task_frame: Name of the controlled frame; None = robot file.
        task_offset: Point offset in the task frame [m] (3 numbers); None = robot file.
        task_axes: Controlled world axes, an ordered subset of ``"xyz"``; None = robot file.
        lock: Joint name -> locked value [rad] (None = the model's neutral value); None = robot
            file.
        gravity: Gravity in the world frame [m/s^2] (3 numbers); None = robot file.
        friction: Friction override; None = robot file / URDF.
        nominal: The nominal model, or None (then ``initial.*: nominal`` and ``auto`` gains are
            refused).
        limits: Effort / velocity limits replacing the URDF's, or None.
    """

    file: str = field(compare=False)
    file_path: Path | None = field(compare=False)
    task_frame: str | None = None
    task_offset: Vector | None = None
    task_axes: str | None = None
    lock: dict[str, float | None] | None = None
    gravity: Vector | None = None
    friction: FrictionConfig | None = None
    nominal: NominalConfig | None = None
    limits: LimitsConfig | None = None
    source_key: str = field(init=False, repr=False, default="")
    """What equality compares: the resolved path, or the model name (not the text as written,
    so a config reloaded from its run folder, with absolute paths, equals the original)."""

    def __post_init__(self) -> None:
        key = str(self.file_path) if self.file_path is not None else str(self.file)
        object.__setattr__(self, "source_key", key)

    @property
    def kind(self) -> Literal["robot_file", "urdf", "example_robot_data"]:
        """What ``file`` names: ``"robot_file"``, ``"urdf"`` or ``"example_robot_data"``."""
        return _robot_kind(self.file)  # type: ignore[return-value]

    @property
    def task_dim(self) -> int | None:
        """Task-space dimension when ``task_axes`` is given here, else None (robot file)."""
        return None if self.task_axes is None else len(self.task_axes)


@dataclass(frozen=True)
class HumanCircle:
    """Human hand on a circle: ``center + radius (cos, sin)(w t + phase)`` in axes ``plane``.

    Attributes:
        source: ``circle``.
        center: Circle center [m] (2 or 3 numbers, task-space dimension).
        radius: Radius [m], > 0.
        angular_frequency: w [rad/s] (sign = direction).
        phase: Phase at t = 0 [rad].
        plane: Indices of the two center components the circle moves in (distinct).
    """

    center: Vector
    radius: float
    angular_frequency: float
    phase: float = 0.0
    plane: tuple[int, int] = (0, 1)
    source: Literal["circle"] = "circle"

    @property
    def dim(self) -> int:
        """Dimension of the generated trajectory."""
        return len(self.center)


@dataclass(frozen=True)
class HumanEllipse:
    """Human hand on an ellipse with semi-axes ``semi_axes`` in the axes ``plane``.

    Attributes:
        source: ``ellipse``.
        center: Ellipse center [m] (2 or 3 numbers).
        semi_axes: The two semi-axes [m], > 0, along ``plane[0]`` and ``plane[1]``.
        angular_frequency: [rad/s].
        phase: Phase at t = 0 [rad].
        plane: Indices of the two center components the ellipse moves in (distinct).
    """

    center: Vector
    semi_axes: tuple[float, float]
    angular_frequency: float
    phase: float = 0.0
    plane: tuple[int, int] = (0, 1)
    source: Literal["ellipse"] = "ellipse"

    @property
    def dim(self) -> int:
        """Dimension of the generated trajectory."""
        return len(self.center)


@dataclass(frozen=True)
class HumanLissajous:
    """Human hand on a Lissajous curve ``center_i + amplitude_i cos(w_i t + phase_i)``.

    The vectors have the same length (2 or 3, the task dimension); a phase of -pi/2 on an axis
    makes it a sine.

    Attributes:
        source: ``lissajous``.
        center: Curve center c_i [m].
        amplitude: Amplitude a_i per axis [m].
        angular_frequency: Angular frequency w_i per axis [rad/s].
        phase: Phase phi_i per axis at t = 0 [rad].
    """

    center: Vector
    amplitude: Vector
    angular_frequency: Vector
    phase: Vector
    source: Literal["lissajous"] = "lissajous"

    @property
    def dim(self) -> int:
        """Dimension of the generated trajectory."""
        return len(self.center)


@dataclass(frozen=True)
class HumanRecorded:
    """A recorded human trajectory read from a file.

    Attributes:
        source: ``recorded``.
        path: The string written in the config.
        file_path: Absolute path (resolved relative to the config file).
        smoothing: Smoothing parameter lam [s^3] of the derivative-estimating spline, > 0;
            None = the recorded-trajectory loader's default.
        repair: What is repaired in a recording with faults (drop_bad_rows, sort,
            drop_duplicate_stamps, max_gap_s, gaps: error | flag); default: nothing, every
            fault is an error listed with its line.
    """

    path: str = field(compare=False)
    file_path: Path
    smoothing: float | None = None
    repair: Any = None
    source: Literal["recorded"] = "recorded"


@dataclass(frozen=True)
class HumanPaperCircle:
    """The human trajectory of the paper's simulation (Section IV); no parameters.

    Attributes:
        source: ``paper_circle``: p_h(t) = [0.55 + 0.2 cos 0.5t, 0.25 + 0.2 sin 0.5t] [m].
    """

    source: Literal["paper_circle"] = "paper_circle"


HumanConfig = HumanCircle | HumanEllipse | HumanLissajous | HumanRecorded | HumanPaperCircle


@dataclass(frozen=True)
class DelayConfig:
    """The time delay of the human information.

    Attributes:
        T: Delay [s], >= 0.
        before_first_sample: What the robot sees for t < T: ``"hold"`` (the initial human
            position) or ``"first_sample"``.
        sample_rate: Rate the human is sampled at [Hz], > 0; None = the control rate.
    """

    T: float
    before_first_sample: Literal["hold", "first_sample"] = "hold"
    sample_rate: float | None = None


@dataclass(frozen=True)
class InverseConfig:
    """Singularity-robust inverse of the estimated Jacobian J-hat.

    Attributes:
        method: ``"damped"`` (damped least squares, damping ramped in below ``threshold``,
            Nakamura-Hanafusa style) or ``"exact"``.
        damping: Maximum damping lambda_max, >= 0.
        threshold: sigma_min below which the damping ramps in, > 0.
    """

    method: Literal["damped", "exact"] = "damped"
    damping: float = 0.01
    threshold: float = 0.05


@dataclass(frozen=True)
class PredictionConfig:
    """How the ``predictive`` variant predicts the current human state (see
    :mod:`safesync.human.prediction`; unused by the other variants).

    Attributes:
        method: ``"taylor"`` (second-order extrapolation of the delayed sample) or
            ``"kalman"`` (constant-acceleration Kalman filter on the delayed positions).
        max_shift: delta as a fraction of k_m, in [0, 1): the prediction moves at most
            delta_i from the delayed sample, and the barrier acts on the predicted error with
            the bound k_m - delta (so |e_pT,i| < k_m,i still holds).
        jerk_psd: Kalman: white-jerk spectral density q [m^2/s^5], >= 0.
        position_std: Kalman: position noise standard deviation [m], > 0.
    """

    method: Literal["taylor", "kalman"] = "taylor"
    max_shift: float = 0.25
    jerk_psd: float = 0.01
    position_std: float = 0.001


@dataclass(frozen=True)
class ControllerConfig:
    """Gains of the adaptive BLF controller.

    Each gain is a number or ``"auto"`` (designed from the nominal model, the control rate and
    the bounds by :func:`safesync.control.gain_design.design_gains`); ``gains: auto`` makes
    every gain that is not written ``auto``.

    Attributes:
        gains: ``"auto"`` or None (every gain must then be given).
        k_r: Gain k_r, > 0.
        k_phi: Gain k_phi, >= 0.
        k1: Gain k1, > 0.
        k: ICL gain, >= 0.
        Gamma1: Kinematic adaptation gain, > 0: a float (times identity) or a tuple
            (diagonal; its length is checked against the model later).
        Gamma2: Dynamic adaptation gain, same form.
        alpha: Sigma-modification gain, >= 0.
        inverse: Inverse of J-hat.
        qddot_r: How the reference joint acceleration is computed: ``"analytic"`` or
            ``"finite_difference"``.
        variant: ``paper``, ``no_barrier``, ``no_icl``, ``known_model`` or ``predictive``
            (:data:`safesync.assembly.variants.VARIANTS`).
        prediction: Settings of the ``predictive`` variant.
    """

    k_r: float | str
    k_phi: float | str
    k1: float | str
    k: float | str
    Gamma1: Gain | str
    Gamma2: Gain | str
    alpha: float | str
    inverse: InverseConfig = InverseConfig()
    qddot_r: Literal["analytic", "finite_difference"] = "analytic"
    gains: str | None = None
    variant: str = "paper"
    prediction: PredictionConfig = PredictionConfig()

    @property
    def auto_gains(self) -> tuple[str, ...]:
        """Names of the gains to design (written ``auto``)."""
        return tuple(name for name in GAIN_KEYS if getattr(self, name) == AUTO)

    @property
    def idle_gains_auto(self) -> bool:
        """``gains: auto`` with every gain given a number: it designs nothing (``safesync check``
        and ``safesync run`` say so, once)."""
        return self.gains == AUTO and not self.auto_gains


GAIN_KEYS = ("k_r", "k_phi", "k1", "k", "Gamma1", "Gamma2", "alpha")
"""The controller keys that ``gains: auto`` designs."""


@dataclass(frozen=True)
class IclConfig:
    """Integral concurrent learning history stack.

    Attributes:
        N: Number of stored data points, >= 1.
        window: Integration window Delta t [s], > 0.
        min_increment: Relative increase of lambda_min(sum Y^T Y) a new point must bring to
            replace a stored one once the stack is full, >= 0 (the history stack's
            ``min_relative_gain``).
    """

    N: int
    window: float
    min_increment: float = 1e-6


@dataclass(frozen=True)
class BoundsConfig:
    """Barrier bounds |e_i| < k_m,i on the synchronization error.

    Given either as the human bounds ``human`` (k_h) and robot bounds ``robot`` (with
    ``k_m = robot - human``), or directly as ``k_m``; ``k_m`` is always the resolved value.

    Attributes:
        k_m: Resolved error bounds [m], > 0, one per task axis.
        human: Human bounds k_h [m] when given in that form, else None.
        robot: Robot bounds [m] when given in that form, else None.
    """

    k_m: Vector
    human: Vector | None = None
    robot: Vector | None = None

    @property
    def k_h(self) -> Vector | None:
        """Alias of ``human``."""
        return self.human


@dataclass(frozen=True)
class InitialConfig:
    """Initial state of the robot and of the parameter estimates.

    Exactly one of ``p`` and ``q`` is given. Lengths and names are checked against the model
    later (:mod:`safesync.assembly.initial_estimates`).

    Attributes:
        zeta_j: Initial kinematic parameter estimate: a list in base order, one number for every
            parameter, a mapping parameter name -> value (names as ``safesync inspect`` prints
            them), or ``"nominal"`` (the nominal model's values).
        zeta_y: Initial dynamic parameter estimate, same forms.
        p: Task-space start [m] (solved by IK), or None.
        q: Joint-space start [rad], or None.
        qdot: Initial joint velocities [rad/s]; None = zeros.
        ik_branch: IK branch for ``p``: ``"elbow_up"``, ``"elbow_down"`` or ``"nearest"``.
        ik_seed: Seed joint angles [rad] of the ``nearest`` branch, or None.
        zeta_y_convention: Parameterization ``zeta_y`` is written in: ``"base"`` or
            ``"paper_2link"``.
    """

    zeta_j: InitialVector
    zeta_y: InitialVector
    p: Vector | None = None
    q: Vector | None = None
    qdot: Vector | None = None
    ik_branch: Literal["elbow_up", "elbow_down", "nearest"] = "elbow_up"
    ik_seed: Vector | None = None
    zeta_y_convention: Literal["base", "paper_2link"] = "base"


@dataclass(frozen=True)
class SimulationConfig:
    """Simulation length, rates and integrator.

    Attributes:
        duration: Simulated time [s], > 0.
        plant_rate: Plant integration rate [Hz], > 0, an integer multiple of control_rate.
        control_rate: Controller rate [Hz], > 0.
        integrator: ``"rk4"`` (fixed step at plant_rate) or ``"scipy"`` (adaptive).
        rtol: Relative tolerance of the scipy integrator, > 0.
        atol: Absolute tolerance of the scipy integrator, > 0.
        torque_limits: Actuator limits of the ideal loop: ``"urdf"`` (the URDF effort limits, or
            ``robot.limits.effort``; a zero limit is an error) or ``"none"`` (the paper's
            unlimited torque; the supervised loop has its own ``safety.torque_limits``).
    """

    duration: float
    plant_rate: float = 1000.0
    control_rate: float = 100.0
    integrator: Literal["rk4", "scipy"] = "rk4"
    rtol: float = 1e-9
    atol: float = 1e-11
    torque_limits: Literal["urdf", "none"] = "urdf"

    @property
    def substeps(self) -> int:
        """Plant steps per control step, ``plant_rate / control_rate`` (an integer)."""
        return round(self.plant_rate / self.control_rate)

    @property
    def plant_dt(self) -> float:
        """Plant step [s]."""
        return 1.0 / self.plant_rate

    @property
    def control_dt(self) -> float:
        """Control period [s]."""
        return 1.0 / self.control_rate


@dataclass(frozen=True)
class OutputConfig:
    """Where and what to write.

    Attributes:
        dir: Output directory as written; None = ``runs/<name>`` (see
            :attr:`ExperimentConfig.output_dir`).
        plots: Whether to write plots.
        overwrite: Whether an existing output directory may be overwritten.
        figure_format: File formats of the figures, any of ``png``, ``svg``, ``pdf``.
        dpi: Resolution of the raster figures [dots per inch], > 0 and <= 2400.
    """

    dir: str | None = None
    plots: bool = True
    overwrite: bool = False
    figure_format: tuple[str, ...] = ("png",)
    dpi: float = 150.0


@dataclass(frozen=True)
class ChannelConfig:
    """The simulated measurement channel between the human and the controller (optional).

    When the section is present, the run uses the supervised loop: the human reaches the
    controller as timestamped messages through this channel, a sample gate and the safety
    supervisor (:mod:`safesync.simulation.supervised_loop`). Without it (and without
    ``safety``) the controller gets p_h(t - T) exactly, every tick (the paper's setting). The
    keys are the fields of :class:`safesync.human.channel.ChannelSettings`, which documents the
    model; ``delay.T`` stays the delay the *controller assumes*, ``delay_s`` is the channel's
    true delay.

    Attributes:
        source: Where the sensor samples come from. ``"sampled"``: the human trajectory sampled
            at ``sensor_rate_hz`` (a recording, repaired as ``human.repair`` says). ``"recorded"``
            (needs ``human.source: recorded``): every row of the recording's file, unrepaired,
            with its own stamps, NaN rows, repeated or out-of-order stamps and gaps, sent in file
            order (:mod:`safesync.human.recorded_stream`); the sample gate and the supervisor see
            its faults as a live channel's, and the repaired recording is only the true p_h(t) of
            e_p and the figures. The rest of the model (delay, jitter, loss, ...) applies on top.
        sensor_rate_hz: Human samples per second [Hz], > 0; None = ``delay.sample_rate`` or the
            control rate. Not with ``source: recorded`` (the stamps come from the file).
        delay_s: True constant delay [s], >= 0; None = ``delay.T``.
        jitter: ``"none"``, ``"uniform"`` or ``"gamma"`` (shifted Gamma).
        jitter_low_s, jitter_high_s: Uniform jitter bounds [s], 0 <= low <= high.
        jitter_shape: Gamma shape k, > 0.
        jitter_scale_s: Gamma scale theta [s], >= 0.
        jitter_shift_s: Gamma shift [s], >= 0.
        loss: ``"none"``, ``"bernoulli"`` or ``"gilbert_elliott"``.
        loss_probability: Bernoulli loss probability, in [0, 1].
        ge_p_good_to_bad, ge_p_bad_to_good, ge_loss_good, ge_loss_bad: Gilbert-Elliott
            probabilities, in [0, 1].
        duplicate_probability: Probability a sample is sent twice, in [0, 1].
        reorder_probability: Probability a message is held back, in [0, 1].
        reorder_extra_delay_s: Extra delay of a held-back message [s], >= 0.
        noise_std_m: Position noise standard deviation [m], >= 0.
        include_derivatives: Send velocity and acceleration (else positions only).
        corrupt_probability: Probability a position component is NaN or +-inf, in [0, 1].
        outage_start_s, outage_end_s: An outage [start, end) of arrivals [s]; both or neither.
        seed: Seed of the channel's random streams; None = the experiment's ``seed``.
    """

    source: Literal["sampled", "recorded"] = "sampled"
    sensor_rate_hz: float | None = None
    delay_s: float | None = None
    jitter: Literal["none", "uniform", "gamma"] = "none"
    jitter_low_s: float = 0.0
    jitter_high_s: float = 0.0
    jitter_shape: float = 2.0
    jitter_scale_s: float = 0.0
    jitter_shift_s: float = 0.0
    loss: Literal["none", "bernoulli", "gilbert_elliott"] = "none"
    loss_probability: float = 0.0
    ge_p_good_to_bad: float = 0.0
    ge_p_bad_to_good: float = 1.0
    ge_loss_good: float = 0.0
    ge_loss_bad: float = 1.0
    duplicate_probability: float = 0.0
    reorder_probability: float = 0.0
    reorder_extra_delay_s: float = 0.0
    noise_std_m: float = 0.0
    include_derivatives: bool = True
    corrupt_probability: float = 0.0
    outage_start_s: float | None = None
    outage_end_s: float | None = None
    seed: int | None = None


@dataclass(frozen=True)
class ProjectionBoxConfig:
    """A box lower <= zeta <= upper for one estimate (lengths are checked against the model).

    Attributes:
        lower: Lower bounds, one per base parameter (null entries: unbounded); None = none.
        upper: Upper bounds, same form.
    """

    lower: tuple[float | None, ...] | None = None
    upper: tuple[float | None, ...] | None = None


@dataclass(frozen=True)
class ProjectionConfig:
    """Optional projection of the estimates onto boxes after each adaptive step.

    Attributes:
        zeta_j: Box of zeta_j-hat [m] (base parameters, the order of ``zeta_j_names``), or None.
        zeta_y: Box of zeta_y-hat in safesync's base parameters (``zeta_y_names``), or None.
    """

    zeta_j: ProjectionBoxConfig | None = None
    zeta_y: ProjectionBoxConfig | None = None


@dataclass(frozen=True)
class SafetyConfig:
    """The safety supervisor (optional; its presence selects the supervised loop).

    See :class:`safesync.safety.supervisor.SafetySettings` for the semantics.

    Attributes:
        max_hold: Control periods a missing sample may be held before the controlled stop,
            an integer >= 0.
        max_age_s: Largest sample age t - stamp [s], >= ``delay.T``; None = T + 0.2 s.
        extrapolate: Extrapolate missing samples at constant velocity instead of holding them.
        torque_limits: Per-joint torque limits [N m] (> 0; a number or one per joint); None =
            the URDF effort limits.
        torque_rate_limit: Torque-rate limit [N m/s], > 0; null = no rate limit.
        barrier_margin_stop: Stop when min_i (1 - |e_pT,i| / k_m,i) falls below this, in
            [0, 1).
        stop_kp: Position gain of the controlled stop [N m/rad], >= 0 (number or per joint).
        stop_kd: Damping gain of the controlled stop [N m s/rad], >= 0 (number or per joint).
        projection: Boxes for the estimates, or None.
        rearm_at: Times [s] at which a stopped supervisor is re-armed (the operator's explicit
            re-arm, scheduled); None = never.
        stop_law: ``"critically_damped"`` (default: the stop's gains from the nominal model at
            the stop configuration, the velocity brake on the URDF velocity limits and the
            predicted barrier margin; :mod:`safesync.safety.joint_safety`) or ``"fixed"``
            (``stop_kp`` / ``stop_kd``, the current margin, no brake).
        margin_horizon_s: Horizon of the predicted barrier margin [s], >= 0; None = two control
            periods.
    """

    max_hold: int = 20
    max_age_s: float | None = None
    extrapolate: bool = False
    torque_limits: Gain | None = None
    torque_rate_limit: float | None = 1000.0
    barrier_margin_stop: float = 0.02
    stop_kp: Gain = 50.0
    stop_kd: Gain = 3.0
    projection: ProjectionConfig | None = None
    rearm_at: Vector | None = None
    stop_law: Literal["critically_damped", "fixed"] = "critically_damped"
    margin_horizon_s: float | None = None


@dataclass(frozen=True)
class ExperimentConfig:
    """One validated experiment (one run).

    Attributes:
        name: Name of the run (also the default output folder name).
        robot, human, delay, controller, icl, bounds, initial, simulation, output: Sections.
        channel: The simulated measurement channel, or None (the ideal delay of the paper).
        safety: The safety supervisor settings, or None. With neither ``channel`` nor
            ``safety`` the run uses the ideal delay loop; with either, the supervised loop.
        sweep: The runs ``safesync sweep`` makes from this experiment, or None; ``safesync
            run`` ignores it (it runs the experiment as written).
        seed: Random seed, >= 0.
        source_path: Absolute path of the config file; None when built from a dict.
        source_name: The config file as the user named it (in messages).
        key_lines: Line of each key path in the file (see :meth:`locate`).
        key_overrides: The ``--set`` argument that set each key path.
    """

    name: str
    robot: RobotConfig
    human: HumanConfig
    delay: DelayConfig
    controller: ControllerConfig
    icl: IclConfig
    bounds: BoundsConfig
    initial: InitialConfig
    simulation: SimulationConfig
    seed: int = 0
    output: OutputConfig = OutputConfig()
    channel: ChannelConfig | None = None
    safety: SafetyConfig | None = None
    sweep: SweepConfig | None = None
    source_path: Path | None = field(default=None, compare=False)
    source_name: str = field(default="<config>", compare=False, repr=False)
    key_lines: Mapping[KeyPath, int] = field(default_factory=dict, compare=False, repr=False)
    key_overrides: Mapping[KeyPath, str] = field(default_factory=dict, compare=False, repr=False)

    def locate(self, path: KeyPath, message: str) -> str:
        """A problem found after validation (e.g. while the run is assembled), located like
        the validator's: ``file:line: dotted.key: message`` or ``--set k=v: message``.

        Args:
            path: The key path, e.g. ``("initial", "zeta_j")``.
            message: What is wrong.
        """
        for n in range(len(path), 0, -1):
            text = self.key_overrides.get(path[:n])
            if text is not None:
                return f"--set {text}: {format_key_path(path)}: {message}"
        for n in range(len(path), 0, -1):
            line = self.key_lines.get(path[:n])
            if line is not None:
                return f"{self.source_name}:{line}: {format_key_path(path)}: {message}"
        return f"{self.source_name}: {format_key_path(path)}: {message}"

    @property
    def supervised(self) -> bool:
        """Whether the run uses the supervised loop (a ``channel`` or ``safety`` section)."""
        return self.channel is not None or self.safety is not None

    @property
    def output_dir(self) -> Path:
        """``output.dir`` if given, else ``runs/<name>`` (relative to the working directory)."""
        return Path(self.output.dir) if self.output.dir is not None else Path("runs") / self.name

    def to_dict(self) -> dict[str, Any]:
        """The configuration as plain data (dicts, lists, str, float, int, bool, None).

        File paths are written as absolute paths, so the result can be saved anywhere (e.g.
        as the resolved config of a run) and loaded again with :func:`experiment_from_dict`
        or :func:`load_experiment` to the same configuration. Bounds keep the form they were
        given in.
        """
        return _EXPERIMENT.dump(self)


# ---------------------------------------------------------------------------------------------
# Validation machinery
# ---------------------------------------------------------------------------------------------


class _Invalid:
    """Marker of a value that failed validation (its problem is already reported)."""

    def __repr__(self) -> str:
        return "<invalid>"


INVALID: Any = _Invalid()
_REQUIRED: Any = object()
_FROM_EMPTY: Any = object()  # default = the section built from an empty mapping


def _ok(*values: Any) -> bool:
    return all(v is not INVALID for v in values)


_fmt_number = format_number


def _describe(value: Any) -> str:
    """How a value is shown in messages: ``the string '0.1'``, ``-1.0``, ``null``."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return f"the boolean {str(value).lower()}"
    if isinstance(value, str):
        return f"the string {_short(repr(value))}"
    if type(value) in (int, float):
        return repr(value)
    if isinstance(value, numbers.Integral):
        return repr(int(value))
    if isinstance(value, numbers.Real):
        return repr(float(value))
    if isinstance(value, Mapping):
        return f"a mapping {_short(repr(dict(value)))}"
    if isinstance(value, list | tuple):
        return f"a list {_short(repr(list(value)))}"
    return f"a {type(value).__name__} {_short(repr(value))}"


def _short(text: str, limit: int = 60) -> str:
    return text if len(text) <= limit else text[: limit - 3] + "..."


class _Context:
    """Collects problems and knows where each key path came from (file line or --set)."""

    def __init__(
        self,
        name: str,
        line_of: Callable[[KeyPath], int | None],
        base_dir: Path,
        check_files: bool,
    ) -> None:
        self.name = name
        self.line_of = line_of
        self.base_dir = base_dir
        self.check_files = check_files
        self.origins: dict[KeyPath, tuple[str, KeyPath, int]] = {}
        self._problems: list[tuple[tuple[int, float], str]] = []

    def report(self, path: KeyPath, message: str) -> None:
        """Record a problem at ``path`` (a dotted key is prefixed when ``path`` is not root)."""
        order, prefix = self.locate(path)
        self._problems.append((order, f"{prefix}: {message}"))

    def locate(self, path: KeyPath) -> tuple[tuple[int, float], str]:
        """(sort order, ``file:line: key`` or ``--set text`` prefix) of a key path."""
        origin = self._origin(path)
        if origin is not None:
            text, override_path, index = origin
            location = f"--set {text}"
            show_path = path != override_path and bool(path)
            order: tuple[int, float] = (1, index)
        else:
            line = self._line(path)
            location = self.name if line is None else f"{self.name}:{line}"
            show_path = bool(path)
            order = (0, math.inf if line is None else line)
        return order, f"{location}: {format_key_path(path)}" if show_path else location

    def report_raw(self, order_index: int, message: str) -> None:
        """Record a problem that is already fully formatted (e.g. a bad --set argument)."""
        self._problems.append(((1, order_index), message))

    @property
    def problems(self) -> list[str]:
        """All problems, file ones in line order first, then --set ones in argument order."""
        return [message for _, message in sorted(self._problems, key=lambda item: item[0])]

    def _origin(self, path: KeyPath) -> tuple[str, KeyPath, int] | None:
        for n in range(len(path), -1, -1):
            origin = self.origins.get(path[:n])
            if origin is not None:
                return origin
        return None

    def _line(self, path: KeyPath) -> int | None:
        for n in range(len(path), -1, -1):
            line = self.line_of(path[:n])
            if line is not None:
                return line
        return None


class _Checker:
    """Validates and converts one value; reports problems and returns INVALID on failure."""

    def check(self, value: Any, ctx: _Context, path: KeyPath) -> Any:  # pragma: no cover
        raise NotImplementedError

    def dump(self, value: Any) -> Any:
        """Plain-data form of a validated value."""
        return value


_is_real = is_real


@dataclass(frozen=True)
class _Number(_Checker):
    """A finite real number, optionally bounded below (``> lo`` if strict, else ``>= lo``).

    The rule itself is a :class:`~safesync.rules.NumberRule` (``use``, or one built from the
    bounds), the same object the API's settings dataclasses check with.
    """

    lo: float | None = None
    strict: bool = False
    hi: float | None = None
    hi_strict: bool = False
    use: NumberRule | None = None

    @classmethod
    def of(cls, rule: NumberRule) -> _Number:
        """The checker of a shared rule."""
        return cls(use=rule)

    @property
    def number_rule(self) -> NumberRule:
        """The rule applied."""
        if self.use is not None:
            return self.use
        return NumberRule(self.lo, self.strict, self.hi, self.hi_strict)

    def rule(self) -> str:
        return self.number_rule.describe()

    def check(self, value: Any, ctx: _Context, path: KeyPath) -> Any:
        if not _is_real(value):
            ctx.report(path, f"expected a number, got {_describe(value)}")
            return INVALID
        try:
            number = float(value)
        except (OverflowError, ValueError):
            number = math.inf
        if not self.number_rule.accepts(number):
            ctx.report(path, f"must be {self.rule()}, got {_describe(value)}")
            return INVALID
        return number


@dataclass(frozen=True)
class _Integer(_Checker):
    """An integer (an integral float such as ``25.0`` is accepted), optionally ``>= lo``; the
    rule is a :class:`~safesync.rules.IntegerRule` (``use``, or one built from ``lo``)."""

    lo: int | None = None
    use: IntegerRule | None = None

    @classmethod
    def of(cls, rule: IntegerRule) -> _Integer:
        """The checker of a shared rule."""
        return cls(use=rule)

    def check(self, value: Any, ctx: _Context, path: KeyPath) -> Any:
        integer_rule = self.use if self.use is not None else IntegerRule(self.lo)
        rule = integer_rule.describe()
        if integer_rule.integral(value):
            number = int(value)
        elif _is_real(value):
            ctx.report(path, f"must be {rule}, got {_describe(value)}")
            return INVALID
        else:
            ctx.report(path, f"expected an integer, got {_describe(value)}")
            return INVALID
        if not integer_rule.accepts(number):
            ctx.report(path, f"must be {rule}, got {_describe(value)}")
            return INVALID
        return number


@dataclass(frozen=True)
class _Text(_Checker):
    """A non-empty string, optionally matching ``pattern`` (described by ``rule``)."""

    pattern: str | None = None
    rule: str = "a non-empty string"

    def check(self, value: Any, ctx: _Context, path: KeyPath) -> Any:
        if not isinstance(value, str):
            ctx.report(path, f"expected a string, got {_describe(value)}")
            return INVALID
        if not value.strip() or (
            self.pattern is not None and re.fullmatch(self.pattern, value) is None
        ):
            ctx.report(path, f"must be {self.rule}, got {_describe(value)}")
            return INVALID
        return value


@dataclass(frozen=True)
class _Flag(_Checker):
    """A boolean (``true``/``false``)."""

    def check(self, value: Any, ctx: _Context, path: KeyPath) -> Any:
        if not isinstance(value, bool):
            ctx.report(path, f"expected true or false, got {_describe(value)}")
            return INVALID
        return value


@dataclass(frozen=True)
class _Choice(_Checker):
    """One string out of ``options``."""

    options: tuple[str, ...]

    def check(self, value: Any, ctx: _Context, path: KeyPath) -> Any:
        if isinstance(value, str) and value in self.options:
            return value
        message = f"must be one of {', '.join(self.options)}; got {_describe(value)}"
        if isinstance(value, str):
            message += _suggestion(value, self.options)
        ctx.report(path, message)
        return INVALID


@dataclass(frozen=True)
class _Vector(_Checker):
    """A list of elements (numbers by default) of a given length (or one of ``lengths``)."""

    element: _Checker = _Number()
    lengths: tuple[int, ...] | None = None
    what: str = "numbers"

    def check(self, value: Any, ctx: _Context, path: KeyPath) -> Any:
        if hasattr(value, "tolist") and not isinstance(value, str | bytes):  # numpy arrays
            value = value.tolist()
        count = "" if self.lengths is None else " or ".join(map(str, self.lengths)) + " "
        if not isinstance(value, list | tuple):
            ctx.report(path, f"expected a list of {count}{self.what}, got {_describe(value)}")
            return INVALID
        if self.lengths is not None and len(value) not in self.lengths:
            ctx.report(
                path, f"must have {count.strip()} elements, got {len(value)}: {_describe(value)}"
            )
            return INVALID
        if not value:
            ctx.report(path, f"must be a non-empty list of {self.what}, got an empty list")
            return INVALID
        items = tuple(self.element.check(v, ctx, (*path, i)) for i, v in enumerate(value))
        return items if _ok(*items) else INVALID

    def dump(self, value: Any) -> Any:
        return [self.element.dump(v) for v in value]


@dataclass(frozen=True)
class _ScalarOrVector(_Checker):
    """A number (times identity) or a list of numbers (a diagonal)."""

    element: _Number

    def check(self, value: Any, ctx: _Context, path: KeyPath) -> Any:
        if isinstance(value, list | tuple) or (hasattr(value, "tolist") and not _is_real(value)):
            return _Vector(self.element).check(value, ctx, path)
        if not _is_real(value):
            ctx.report(path, f"expected a number or a list of numbers, got {_describe(value)}")
            return INVALID
        return self.element.check(value, ctx, path)

    def dump(self, value: Any) -> Any:
        return list(value) if isinstance(value, tuple) else value


@dataclass(frozen=True)
class _ScalarOrMapping(_Checker):
    """A number (for every name) or a mapping name -> number."""

    element: _Number

    def check(self, value: Any, ctx: _Context, path: KeyPath) -> Any:
        if isinstance(value, Mapping):
            return _MappingOf(self.element, "names").check(value, ctx, path)
        if not _is_real(value):
            ctx.report(
                path, f"expected a number or a mapping name -> number, got {_describe(value)}"
            )
            return INVALID
        return self.element.check(value, ctx, path)

    def dump(self, value: Any) -> Any:
        return dict(value) if isinstance(value, Mapping) else value


@dataclass(frozen=True)
class _Nullable(_Checker):
    """``null`` or a value accepted by ``inner``."""

    inner: _Checker

    def check(self, value: Any, ctx: _Context, path: KeyPath) -> Any:
        return None if value is None else self.inner.check(value, ctx, path)

    def dump(self, value: Any) -> Any:
        return None if value is None else self.inner.dump(value)


@dataclass(frozen=True)
class _MappingOf(_Checker):
    """A mapping from names (non-empty strings) to values accepted by ``value``."""

    value: _Checker
    what: str = "names"

    def check(self, value: Any, ctx: _Context, path: KeyPath) -> Any:
        if not isinstance(value, Mapping):
            ctx.report(path, f"expected a mapping of {self.what}, got {_describe(value)}")
            return INVALID
        result: dict[str, Any] = {}
        for key, item in value.items():
            if not isinstance(key, str) or not key.strip():
                ctx.report((*path, key), f"{self.what} must be non-empty strings, got {key!r}")
                result[str(key)] = INVALID
                continue
            result[key] = self.value.check(item, ctx, (*path, key))
        return result if _ok(*result.values()) else INVALID

    def dump(self, value: Any) -> Any:
        return {k: self.value.dump(v) for k, v in value.items()}


@dataclass(frozen=True)
class _Field:
    """One key of a section.

    Attributes:
        name: The key (also the dataclass attribute).
        checker: Validator / converter of the value.
        default: Value when the key is absent; ``_REQUIRED`` if it must be given;
            ``_FROM_EMPTY`` to build the (sub)section from an empty mapping.
        dump: Custom plain-data form, given the whole section object (None = checker.dump).
    """

    name: str
    checker: _Checker
    default: Any = _REQUIRED
    dump: Callable[[Any], Any] | None = None


# A cross-field check: (values by field name, the raw mapping, ctx, section path). It may add
# derived entries to ``values`` (passed to the dataclass) or set entries to INVALID.
_Check = Callable[[dict[str, Any], Mapping[Hashable, Any], _Context, KeyPath], None]


@dataclass(frozen=True)
class _Section(_Checker):
    """A mapping with a fixed set of keys, built into the dataclass ``cls``."""

    cls: type
    fields: tuple[_Field, ...]
    checks: tuple[_Check, ...] = ()
    note: str = ""

    def keys(self) -> list[str]:
        return [f.name for f in self.fields]

    def check(self, value: Any, ctx: _Context, path: KeyPath) -> Any:
        where = f"{format_key_path(path)}{self.note}" if path else "the top level"
        if value is None and all(f.default is not _REQUIRED for f in self.fields):
            value = {}
        if not isinstance(value, Mapping):
            ctx.report(
                path,
                f"expected a mapping with keys {', '.join(self.keys())}, got {_describe(value)}",
            )
            return INVALID
        known = {f.name: f for f in self.fields}
        valid = True
        for key in value:
            if key not in known:
                valid = False
                label = f"in {where}" if path else "at the top level"
                ctx.report(
                    (*path, key),
                    f"unknown key {key!r} {label}; valid: {', '.join(self.keys())}"
                    + _suggestion(str(key), self.keys()),
                )
        values: dict[str, Any] = {}
        for f in self.fields:
            key_path = (*path, f.name)
            if f.name in value:
                values[f.name] = f.checker.check(value[f.name], ctx, key_path)
            elif f.default is _REQUIRED:
                label = f"in {where}" if path else "at the top level"
                ctx.report(path, f"missing required key {f.name!r} {label}")
                values[f.name] = INVALID
            elif f.default is _FROM_EMPTY:
                values[f.name] = f.checker.check({}, ctx, key_path)
            else:
                values[f.name] = f.default
        for check in self.checks:
            check(values, value, ctx, path)
        if not valid or not _ok(*values.values()):
            return INVALID
        return self.cls(**values)

    def dump(self, value: Any) -> Any:
        return {
            f.name: f.dump(value) if f.dump is not None else f.checker.dump(getattr(value, f.name))
            for f in self.fields
        }


@dataclass(frozen=True)
class _Tagged(_Checker):
    """A mapping whose ``tag`` key selects one of several sections (e.g. ``human.source``)."""

    tag: str
    variants: Mapping[str, _Section]

    def check(self, value: Any, ctx: _Context, path: KeyPath) -> Any:
        where = format_key_path(path)
        if not isinstance(value, Mapping):
            ctx.report(path, f"expected a mapping with a {self.tag!r} key, got {_describe(value)}")
            return INVALID
        if self.tag not in value:
            ctx.report(
                path,
                f"missing required key {self.tag!r} in {where} (one of {', '.join(self.variants)})",
            )
            return INVALID
        kind = _Choice(tuple(self.variants)).check(value[self.tag], ctx, (*path, self.tag))
        if kind is INVALID:
            return INVALID
        return self.variants[kind].check(value, ctx, path)

    def dump(self, value: Any) -> Any:
        return self.variants[value.source].dump(value)


@dataclass(frozen=True)
class _AutoOr(_Checker):
    """The word ``auto`` or a value accepted by ``inner``."""

    inner: _Checker

    def check(self, value: Any, ctx: _Context, path: KeyPath) -> Any:
        if value == AUTO:
            return AUTO
        if isinstance(value, str):
            ctx.report(
                path,
                f"expected a number, got {_describe(value)} (or 'auto': designed from "
                "robot.nominal)",
            )
            return INVALID
        return self.inner.check(value, ctx, path)

    def dump(self, value: Any) -> Any:
        return value if value == AUTO else self.inner.dump(value)


@dataclass(frozen=True)
class _InitialVector(_Checker):
    """a list of numbers, one number, a mapping parameter name -> number, or `nominal`"""

    def check(self, value: Any, ctx: _Context, path: KeyPath) -> Any:
        if value == NOMINAL:
            return NOMINAL
        if isinstance(value, Mapping):
            if not value:
                ctx.report(path, "must name at least one parameter, got an empty mapping")
                return INVALID
            return _MappingOf(_ANY, "parameter names").check(value, ctx, path)
        if _is_real(value):
            return _ANY.check(value, ctx, path)
        if isinstance(value, str):
            ctx.report(
                path,
                f"must be a list of numbers, one number, a mapping parameter name -> number, or "
                f"'nominal'; got {_describe(value)}",
            )
            return INVALID
        return _VEC.check(value, ctx, path)

    def dump(self, value: Any) -> Any:
        if isinstance(value, tuple):
            return list(value)
        if isinstance(value, Mapping):
            return dict(value)
        return value


def _suggestion(word: str, options: Sequence[str]) -> str:
    match = difflib.get_close_matches(word, list(options), n=1, cutoff=0.6)
    if not match:
        lowered = {o.lower(): o for o in options}
        match = [lowered[word.lower()]] if word.lower() in lowered else []
    return f"; did you mean {match[0]!r}?" if match else ""


# ---------------------------------------------------------------------------------------------
# Cross-field checks
# ---------------------------------------------------------------------------------------------


def _robot_kind(file: str) -> str:
    lowered = file.lower()
    if lowered.endswith((".yaml", ".yml")):
        return "robot_file"
    if lowered.endswith(".urdf"):
        return "urdf"
    return "example_robot_data"


_ERD_NAME = re.compile(r"[A-Za-z0-9_\-]+")


def _resolve(ctx: _Context, text: str) -> Path:
    return (ctx.base_dir / Path(text).expanduser()).resolve()


def _check_file(ctx: _Context, path: KeyPath, text: str, resolved: Path) -> bool:
    if ctx.check_files and not resolved.is_file():
        relative = "" if Path(text).is_absolute() else ", relative to the config file"
        ctx.report(path, f"file not found: {resolved} (from {text!r}{relative})")
        return False
    return True


def _check_robot_file(values: dict, raw: Mapping, ctx: _Context, path: KeyPath) -> None:
    file = values["file"]
    values["file_path"] = None
    if file is INVALID:
        values["file_path"] = INVALID
        return
    kind = _robot_kind(file)
    if kind == "example_robot_data":
        if _ERD_NAME.fullmatch(file) is None:
            ctx.report(
                (*path, "file"),
                "must be a robot file (.yaml), a URDF (.urdf) or an example-robot-data name "
                f"(letters, digits, '_', '-'), got {_describe(file)}",
            )
            values["file"] = INVALID
        return
    resolved = _resolve(ctx, file)
    values["file_path"] = resolved if _check_file(ctx, (*path, "file"), file, resolved) else INVALID


def _check_recorded_path(values: dict, raw: Mapping, ctx: _Context, path: KeyPath) -> None:
    text = values["path"]
    if text is INVALID:
        values["file_path"] = INVALID
        return
    resolved = _resolve(ctx, text)
    values["file_path"] = resolved if _check_file(ctx, (*path, "path"), text, resolved) else INVALID


def _check_plane(values: dict, raw: Mapping, ctx: _Context, path: KeyPath) -> None:
    plane, center = values["plane"], values["center"]
    if not _ok(plane):
        return
    if plane[0] == plane[1]:
        ctx.report((*path, "plane"), f"must be two distinct axis indices, got {list(plane)}")
        values["plane"] = INVALID
    elif _ok(center) and max(plane) >= len(center):
        ctx.report(
            (*path, "plane"),
            f"axis indices must be < {len(center)} (the length of center), got {list(plane)}",
        )
        values["plane"] = INVALID


def _same_lengths(*names: str) -> _Check:
    """Check that the vector fields ``names`` (those given and valid) have equal lengths."""

    def check(values: dict, raw: Mapping, ctx: _Context, path: KeyPath) -> None:
        given = [(n, values[n]) for n in names if _ok(values[n]) and values[n] is not None]
        if not given:
            return
        ref_name, ref = given[0]
        for name, vector in given[1:]:
            if len(vector) != len(ref):
                ctx.report(
                    (*path, name),
                    f"must have the same length as {format_key_path((*path, ref_name))} "
                    f"({len(ref)}), got {len(vector)}",
                )
                values[name] = INVALID

    return check


def _check_bounds(values: dict, raw: Mapping, ctx: _Context, path: KeyPath) -> None:
    human, robot, k_m = (raw.get(k) for k in ("human", "robot", "k_m"))
    pair_given = human is not None or robot is not None
    if pair_given and k_m is not None:
        ctx.report((*path, "k_m"), "give either human and robot, or k_m, not both")
        values["k_m"] = INVALID
        return
    if not pair_given and k_m is None:
        ctx.report(path, "missing the bounds: give human and robot, or k_m")
        values["k_m"] = INVALID
        return
    if k_m is not None:
        return
    for name, given in (("human", human), ("robot", robot)):
        if given is None:
            other = "robot" if name == "human" else "human"
            ctx.report(path, f"missing required key {name!r} in bounds (given with {other!r})")
            values["k_m"] = INVALID
    if not _ok(values["human"], values["robot"], values["k_m"]):
        values["k_m"] = INVALID
        return
    h, r = values["human"], values["robot"]
    bad = [i for i in range(len(r)) if not r[i] > h[i]]
    if bad:
        detail = ", ".join(
            f"robot[{i}]={_fmt_number(r[i])} <= human[{i}]={_fmt_number(h[i])}" for i in bad
        )
        ctx.report(
            (*path, "robot"),
            f"must be > bounds.human elementwise (k_m = robot - human must be > 0), got {detail}",
        )
        values["k_m"] = INVALID
        return
    values["k_m"] = tuple(ri - hi for ri, hi in zip(r, h, strict=True))


def _check_initial(values: dict, raw: Mapping, ctx: _Context, path: KeyPath) -> None:
    p_given, q_given = raw.get("p") is not None, raw.get("q") is not None
    if p_given == q_given:
        message = "give exactly one of p (task space) and q (joint space)"
        ctx.report(path, message + (", not both" if p_given else ""))
        values["p"] = INVALID
        return
    if q_given:
        for name in ("ik_branch", "ik_seed"):
            if raw.get(name) is not None:
                ctx.report((*path, name), "is used only with p (the start is given as q)")
                values[name] = INVALID
        if (
            _ok(values["q"], values["qdot"])
            and values["qdot"] is not None
            and (len(values["qdot"]) != len(values["q"]))
        ):
            ctx.report(
                (*path, "qdot"),
                f"must have the same length as initial.q ({len(values['q'])}), "
                f"got {len(values['qdot'])}",
            )
            values["qdot"] = INVALID
    elif raw.get("ik_seed") is not None and values["ik_branch"] not in ("nearest", INVALID):
        ctx.report(
            (*path, "ik_seed"),
            f"is used only with ik_branch: nearest (ik_branch is {values['ik_branch']!r})",
        )
        values["ik_seed"] = INVALID


def _check_nominal(values: dict, raw: Mapping, ctx: _Context, path: KeyPath) -> None:
    """Exactly one of a file and a perturbation; the file resolved like ``robot.file``."""
    file, spread, scale = values["file"], values["spread"], values["scale"]
    values["file_path"] = None
    if not _ok(file, spread, scale):
        return
    perturbed = spread is not None or scale is not None
    if (file is not None) == perturbed:
        ctx.report(
            path,
            "give exactly one of file (another robot file / URDF of the same structure) and a "
            "perturbation of the true robot (spread and/or scale), e.g. {spread: 0.1}",
        )
        values["file"] = INVALID
        return
    if file is not None:
        if values["seed"] is not None:
            ctx.report((*path, "seed"), "is used only with a perturbation (spread / scale)")
            values["seed"] = INVALID
        if _robot_kind(file) != "example_robot_data":
            resolved = _resolve(ctx, file)
            ok = _check_file(ctx, (*path, "file"), file, resolved)
            values["file_path"] = resolved if ok else INVALID
        return
    if isinstance(spread, float):
        values["spread"] = {q: spread for q in _RIGID_BODY_QUANTITIES}
        spread = values["spread"]
    for name, table, rule in (
        ("spread", spread, lambda x: 0.0 <= x < 1.0),
        ("scale", scale, lambda x: x > 0.0),
    ):
        for quantity, number in (table or {}).items():
            if quantity not in _PERTURBED_QUANTITIES:
                ctx.report(
                    (*path, name, quantity),
                    f"unknown quantity {quantity!r}; valid: {', '.join(_PERTURBED_QUANTITIES)}"
                    + _suggestion(quantity, _PERTURBED_QUANTITIES),
                )
                values[name] = INVALID
            elif not rule(number):
                what = "in [0, 1) (0.1 = +-10 %)" if name == "spread" else "> 0"
                ctx.report((*path, name, quantity), f"must be {what}, got {_describe(number)}")
                values[name] = INVALID
    both = sorted(set(spread or {}) & set(scale or {}))
    if both:
        ctx.report((*path, "scale"), f"{both} given both in spread and in scale; give one")
        values["scale"] = INVALID


def _check_gains(values: dict, raw: Mapping, ctx: _Context, path: KeyPath) -> None:
    """``gains: auto`` fills every gain not given; without it every gain must be given."""
    auto = values["gains"] == AUTO
    for name in GAIN_KEYS:
        if values[name] is None:
            if auto:
                values[name] = AUTO
            else:
                ctx.report(
                    path,
                    f"missing required key {name!r} in controller (give a number or 'auto', or "
                    "set controller.gains: auto)",
                )
                values[name] = INVALID


def _check_nominal_needed(values: dict, raw: Mapping, ctx: _Context, path: KeyPath) -> None:
    """``nominal`` initial estimates and ``auto`` gains need ``robot.nominal``; missing initial
    estimates default to ``nominal`` when it is given."""
    robot, initial, controller = values["robot"], values["initial"], values["controller"]
    if not _ok(robot, initial):
        return
    has_nominal = robot.nominal is not None
    changes = {}
    for name in ("zeta_j", "zeta_y"):
        value = getattr(initial, name)
        if value is None and has_nominal:
            changes[name] = NOMINAL
        elif value is None:
            ctx.report(
                ("initial",),
                f"missing required key {name!r} in initial (give the values, or robot.nominal, "
                "whose parameters are then the default)",
            )
            values["initial"] = INVALID
        elif value == NOMINAL and not has_nominal:
            ctx.report(
                ("initial", name),
                "'nominal' needs a nominal model: give robot.nominal (e.g. {spread: 0.1}, a "
                "+-10 % perturbation of the robot, or file: <manufacturer URDF>)",
            )
            values["initial"] = INVALID
        elif (
            (isinstance(value, Mapping) or value == NOMINAL)
            and initial.zeta_y_convention != "base"
            and name == "zeta_y"
        ):
            ctx.report(
                ("initial", "zeta_y_convention"),
                "paper_2link applies to a list of 7 values only; with a mapping or "
                "'nominal' use base",
            )
            values["initial"] = INVALID
    if changes and _ok(values["initial"]):
        values["initial"] = replace(initial, **changes)
    if _ok(controller) and controller.auto_gains and not has_nominal:
        ctx.report(
            ("controller", controller.auto_gains[0]),
            f"'auto' ({', '.join(controller.auto_gains)}) is designed from a nominal model: give "
            "robot.nominal (e.g. {spread: 0.1} or file: <manufacturer URDF>), or numbers",
        )
        values["controller"] = INVALID


def _check_rates(values: dict, raw: Mapping, ctx: _Context, path: KeyPath) -> None:
    plant, control = values["plant_rate"], values["control_rate"]
    if not _ok(plant, control):
        return
    duration = values["duration"]
    if _ok(duration) and duration * plant > rules.MAX_PLANT_STEPS:
        message = rules.step_count_problem(duration, plant)
        ctx.report((*path, "duration"), message.split(": ", 1)[1])
        values["duration"] = INVALID
        return
    ratio = plant / control
    nearest = round(ratio)
    if nearest < 1 or abs(ratio - nearest) > RATE_RATIO_TOLERANCE * max(1.0, ratio):
        ctx.report(
            (*path, "plant_rate"),
            "must be an integer multiple of simulation.control_rate "
            f"({_fmt_number(control)} Hz), got {_fmt_number(plant)} Hz "
            f"(ratio {ratio:.6g})",
        )
        values["plant_rate"] = INVALID


def _check_name(values: dict, raw: Mapping, ctx: _Context, path: KeyPath) -> None:
    name = values["name"]
    if not _ok(name):
        return
    bad = [c for c in name if ord(c) < 32 or c == "\x7f"]
    if "/" in name or "\\" in name or name.strip() in (".", "..") or bad:
        ctx.report(
            ("name",),
            "must be usable as a folder name (no '/', '\\' or control characters such as NUL), "
            f"got {_short(repr(name))}",
        )
        values["name"] = INVALID
    elif len(name.encode()) > MAX_NAME_BYTES:
        ctx.report(
            ("name",),
            f"must be at most {MAX_NAME_BYTES} bytes (it names the run folder, and file systems "
            f"allow 255 per name), got {len(name.encode())}: {_short(repr(name))}",
        )
        values["name"] = INVALID


MAX_NAME_BYTES = 200
"""The longest run name [bytes of UTF-8]: a run folder adds ``-N`` suffixes to it."""


def _check_task_dimension(values: dict, raw: Mapping, ctx: _Context, path: KeyPath) -> None:
    """Task-space vectors agree with the task dimension (robot.task_axes, else bounds)."""
    robot, bounds, human, initial = (values[k] for k in ("robot", "bounds", "human", "initial"))
    if _ok(robot) and robot.task_axes is not None:
        dim = robot.task_dim
        source = f"the task dimension, from robot.task_axes {robot.task_axes!r}"
        if _ok(bounds):
            for name in ("human", "robot", "k_m"):
                vector = getattr(bounds, name)
                if name == "k_m" and bounds.human is not None:
                    continue
                if vector is not None and len(vector) != dim:
                    ctx.report(
                        ("bounds", name), f"must have {dim} elements ({source}), got {len(vector)}"
                    )
                    values["bounds"] = INVALID
    elif _ok(bounds):
        dim, source = len(bounds.k_m), "the task dimension, from the length of the bounds"
    else:
        return
    disagree = []
    if (
        _ok(human)
        and isinstance(human, HumanCircle | HumanEllipse | HumanLissajous)
        and (human.dim != dim)
    ):
        ctx.report(("human", "center"), f"must have {dim} elements ({source}), got {human.dim}")
        values["human"] = INVALID
        disagree.append(f"human.center has {human.dim}")
    if _ok(initial) and initial.p is not None and len(initial.p) != dim:
        ctx.report(("initial", "p"), f"must have {dim} elements ({source}), got {len(initial.p)}")
        values["initial"] = INVALID
        disagree.append(f"initial.p has {len(initial.p)}")
    if disagree and (robot is INVALID or robot.task_axes is None):
        key = "human" if bounds.human is not None else "k_m"
        ctx.report(
            ("bounds", key),
            f"has {dim} elements but {' and '.join(disagree)}: the task-space vectors disagree "
            "(robot.task_axes, e.g. xy or xyz, says which dimension is meant)",
        )


def _check_channel(values: dict, raw: Mapping, ctx: _Context, path: KeyPath) -> None:
    rate = values["sensor_rate_hz"]
    if values["source"] == "recorded" and _ok(rate) and rate is not None:
        ctx.report(
            (*path, "sensor_rate_hz"),
            "is not used with channel.source: recorded (the stamps come from the recording); "
            f"remove it, got {_fmt_number(rate)}",
        )
        values["sensor_rate_hz"] = INVALID
    low, high = values["jitter_low_s"], values["jitter_high_s"]
    if _ok(low, high) and high < low:
        ctx.report(
            (*path, "jitter_high_s"),
            f"must be >= channel.jitter_low_s ({_fmt_number(low)}), got {_fmt_number(high)}",
        )
        values["jitter_high_s"] = INVALID
    start, end = values["outage_start_s"], values["outage_end_s"]
    if not _ok(start, end):
        return
    if (start is None) != (end is None):
        missing = "outage_end_s" if end is None else "outage_start_s"
        given = "outage_start_s" if end is None else "outage_end_s"
        ctx.report((*path, given), f"needs {missing} too (an outage is [start, end))")
        values[given] = INVALID
    elif start is not None and end < start:
        ctx.report(
            (*path, "outage_end_s"),
            f"must be >= channel.outage_start_s ({_fmt_number(start)}), got {_fmt_number(end)}",
        )
        values["outage_end_s"] = INVALID


def _check_box(values: dict, raw: Mapping, ctx: _Context, path: KeyPath) -> None:
    lower, upper = values["lower"], values["upper"]
    if not _ok(lower, upper) or lower is None or upper is None:
        return
    if len(lower) != len(upper):
        ctx.report(
            (*path, "upper"),
            f"must have the same length as {format_key_path((*path, 'lower'))} ({len(lower)}), "
            f"got {len(upper)}",
        )
        values["upper"] = INVALID
        return
    bad = [
        i
        for i, (lo, hi) in enumerate(zip(lower, upper, strict=True))
        if lo is not None and hi is not None and lo > hi
    ]
    if bad:
        detail = ", ".join(
            f"lower[{i}]={_fmt_number(lower[i])} > upper[{i}]={_fmt_number(upper[i])}" for i in bad
        )
        ctx.report((*path, "upper"), f"must be >= lower elementwise, got {detail}")
        values["upper"] = INVALID


def _check_rearm(values: dict, raw: Mapping, ctx: _Context, path: KeyPath) -> None:
    times = values["rearm_at"]
    if _ok(times) and times is not None and list(times) != sorted(times):
        ctx.report((*path, "rearm_at"), f"must be in increasing order, got {list(times)}")
        values["rearm_at"] = INVALID


def _check_channel_source(values: dict, raw: Mapping, ctx: _Context, path: KeyPath) -> None:
    """channel.source: recorded sends the rows of a recording: human.source must be one."""
    channel, human = values["channel"], values["human"]
    if not _ok(channel, human) or channel is None or channel.source != "recorded":
        return
    if human.source != "recorded":
        ctx.report(
            ("channel", "source"),
            "recorded sends the rows of the human's recording, so it needs human.source: "
            f"recorded (valid here: sampled), got human.source {human.source!r}",
        )
        values["channel"] = INVALID


def _check_supervision(values: dict, raw: Mapping, ctx: _Context, path: KeyPath) -> None:
    """safety.max_age_s >= delay.T (a sample's age includes the delay); the predictive and
    known_model variants run in the ideal delay loop only (the supervised loop has no predictor
    and its supervisor decides adaptation step by step)."""
    delay, safety, controller = values["delay"], values["safety"], values["controller"]
    supervised = values["channel"] is not None or safety is not None
    if _ok(controller) and supervised and VARIANTS[controller.variant].ideal_loop_only:
        ctx.report(
            ("controller", "variant"),
            f"the {controller.variant} variant runs without a channel or safety section; "
            "valid with channel/safety: "
            + ", ".join(name for name, v in VARIANTS.items() if not v.ideal_loop_only)
            + f", got {controller.variant!r}",
        )
        values["controller"] = INVALID
    if not _ok(delay, safety) or safety is None or safety.max_age_s is None:
        return
    if safety.max_age_s < delay.T:
        ctx.report(
            ("safety", "max_age_s"),
            f"must be >= delay.T ({_fmt_number(delay.T)} s): a sample's age includes the "
            f"delay, got {_fmt_number(safety.max_age_s)}",
        )
        values["safety"] = INVALID


# ---------------------------------------------------------------------------------------------
# The schema
# ---------------------------------------------------------------------------------------------

_POS = _Number(0.0, strict=True)  # > 0
_NONNEG = _Number(0.0)  # >= 0
_ANY = _Number()  # finite
_VEC = _Vector()
_VEC3 = _Vector(lengths=(3,))
_TASK_VEC = _Vector(lengths=(2, 3))
_PLANE = _Vector(_Integer(0), lengths=(2,), what="axis indices")


def _file_dump(attr: str, resolved_attr: str) -> Callable[[Any], Any]:
    def dump(obj: Any) -> Any:
        resolved = getattr(obj, resolved_attr)
        return str(resolved) if resolved is not None else getattr(obj, attr)

    return dump


_PERTURBED_QUANTITIES = ("mass", "inertia", "com", "length", "friction")
_RIGID_BODY_QUANTITIES = ("mass", "inertia", "com", "length")

_LIMITS = _Section(
    LimitsConfig,
    (
        _Field("effort", _Nullable(_Vector(_POS)), None),
        _Field("velocity", _Nullable(_Vector(_POS)), None),
    ),
)

_NOMINAL_SECTION = _Section(
    NominalConfig,
    (
        _Field("file", _Nullable(_Text()), None, dump=_file_dump("file", "file_path")),
        _Field(
            "spread",
            _Nullable(_ScalarOrMapping(_ANY)),
            None,
        ),
        _Field("scale", _Nullable(_MappingOf(_ANY, "quantities")), None),
        _Field("seed", _Nullable(_Integer(0)), None),
    ),
    checks=(_check_nominal,),
)

_FRICTION = _Section(
    FrictionConfig,
    (
        _Field("viscous", _Nullable(_Vector(_NONNEG)), None),
        _Field("coulomb", _Nullable(_Vector(_NONNEG)), None),
        _Field("coulomb_smoothing", _Nullable(_POS), None),
    ),
)

_ROBOT = _Section(
    RobotConfig,
    (
        _Field("file", _Text(), dump=_file_dump("file", "file_path")),
        _Field("task_frame", _Nullable(_Text()), None),
        _Field("task_offset", _Nullable(_VEC3), None),
        _Field(
            "task_axes",
            _Nullable(
                _Text(
                    r"x?y?z?",
                    "a non-empty subset of 'xyz' in that order without repeats (e.g. xy, yz, xyz)",
                )
            ),
            None,
        ),
        _Field("lock", _Nullable(_MappingOf(_Nullable(_ANY), "joint names")), None),
        _Field("gravity", _Nullable(_Vector(_Number(-1000.0, hi=1000.0), lengths=(3,))), None),
        _Field("friction", _Nullable(_FRICTION), None),
        _Field("nominal", _Nullable(_NOMINAL_SECTION), None),
        _Field("limits", _Nullable(_LIMITS), None),
    ),
    checks=(_check_robot_file,),
)


def _recorded_repair(**values: Any) -> Any:
    """What is repaired in a recorded trajectory with faults (builds
    :class:`safesync.human.recorded.RecordedRepair`, imported only when a config uses it).

    Attributes:
        drop_bad_rows: Drop malformed rows and rows holding NaN/inf (else: an error).
        sort: Sort the rows by stamp (else: stamps out of order are an error).
        drop_duplicate_stamps: Keep the first of rows with the same stamp (else: an error).
        max_gap_s: Largest allowed spacing of consecutive stamps [s], or null (no limit).
        gaps: A longer gap is an ``error``, or is ``flag``-ged in the summary and bridged.
    """
    from safesync.human.recorded import RecordedRepair

    return RecordedRepair(**values)


_REPAIR = _Section(
    _recorded_repair,  # type: ignore[arg-type]
    (
        _Field("drop_bad_rows", _Flag(), False),
        _Field("sort", _Flag(), False),
        _Field("drop_duplicate_stamps", _Flag(), False),
        _Field("max_gap_s", _Nullable(_POS), None),
        _Field("gaps", _Choice(("error", "flag")), "error"),
    ),
)


def _human(cls: type, source: str, fields: tuple[_Field, ...], *checks: _Check) -> _Section:
    tag = _Field("source", _Choice((source,)))
    return _Section(cls, (tag, *fields), checks, note=f" (source: {source})")


_HUMAN = _Tagged(
    "source",
    {
        "circle": _human(
            HumanCircle,
            "circle",
            (
                _Field("center", _TASK_VEC),
                _Field("radius", _POS),
                _Field("angular_frequency", _ANY),
                _Field("phase", _ANY, 0.0),
                _Field("plane", _PLANE, (0, 1)),
            ),
            _check_plane,
        ),
        "ellipse": _human(
            HumanEllipse,
            "ellipse",
            (
                _Field("center", _TASK_VEC),
                _Field("semi_axes", _Vector(_POS, lengths=(2,))),
                _Field("angular_frequency", _ANY),
                _Field("phase", _ANY, 0.0),
                _Field("plane", _PLANE, (0, 1)),
            ),
            _check_plane,
        ),
        "lissajous": _human(
            HumanLissajous,
            "lissajous",
            (
                _Field("center", _TASK_VEC),
                _Field("amplitude", _TASK_VEC),
                _Field("angular_frequency", _TASK_VEC),
                _Field("phase", _TASK_VEC),
            ),
            _same_lengths("center", "amplitude", "angular_frequency", "phase"),
        ),
        "recorded": _human(
            HumanRecorded,
            "recorded",
            (
                _Field("path", _Text(), dump=_file_dump("path", "file_path")),
                _Field("smoothing", _Nullable(_POS), None),
                _Field("repair", _REPAIR, _FROM_EMPTY),
            ),
            _check_recorded_path,
        ),
        "paper_circle": _human(HumanPaperCircle, "paper_circle", ()),
    },
)

_DELAY = _Section(
    DelayConfig,
    (
        _Field("T", _Number.of(rules.DELAY)),
        _Field("before_first_sample", _Choice(("hold", "first_sample")), "hold"),
        _Field("sample_rate", _Nullable(_Number.of(rules.SAMPLE_RATE)), None),
    ),
)

_INVERSE = _Section(
    InverseConfig,
    (
        _Field("method", _Choice(("damped", "exact")), "damped"),
        _Field("damping", _Number.of(rules.DAMPING), 0.01),
        _Field("threshold", _Number.of(rules.THRESHOLD), 0.05),
    ),
)

_PREDICTION = _Section(
    PredictionConfig,
    (
        _Field("method", _Choice(PREDICTION_METHODS), "taylor"),
        _Field("max_shift", _Number(0.0, hi=1.0, hi_strict=True), 0.25),
        _Field("jerk_psd", _NONNEG, 0.01),
        _Field("position_std", _POS, 0.001),
    ),
)

_CONTROLLER = _Section(
    ControllerConfig,
    (
        _Field("k_r", _AutoOr(_Number.of(rules.K_R)), None),
        _Field("k_phi", _AutoOr(_Number.of(rules.K_PHI)), None),
        _Field("k1", _AutoOr(_Number.of(rules.K1)), None),
        _Field("k", _AutoOr(_Number.of(rules.K_ICL)), None),
        _Field("Gamma1", _AutoOr(_ScalarOrVector(_Number.of(rules.GAMMA))), None),
        _Field("Gamma2", _AutoOr(_ScalarOrVector(_Number.of(rules.GAMMA))), None),
        _Field("alpha", _AutoOr(_Number.of(rules.SIGMA)), None),
        _Field("inverse", _INVERSE, _FROM_EMPTY),
        _Field("qddot_r", _Choice(("analytic", "finite_difference")), "analytic"),
        _Field("gains", _Nullable(_Choice((AUTO,))), None),
        _Field("variant", _Choice(tuple(VARIANTS)), "paper"),
        _Field("prediction", _PREDICTION, _FROM_EMPTY),
    ),
    checks=(_check_gains,),
)

_ICL = _Section(
    IclConfig,
    (
        _Field("N", _Integer.of(rules.STACK_SIZE)),
        _Field("window", _Number.of(rules.ICL_WINDOW)),
        _Field("min_increment", _Number.of(rules.STACK_MIN_GAIN), 1e-6),
    ),
)

_BOUNDS = _Section(
    BoundsConfig,
    (
        _Field("human", _Nullable(_Vector(_POS)), None),
        _Field("robot", _Nullable(_Vector(_POS)), None),
        _Field(
            "k_m",
            _Nullable(_Vector(_Number.of(rules.BOUND))),
            None,
            dump=lambda b: None if b.human is not None else list(b.k_m),
        ),
    ),
    checks=(_same_lengths("human", "robot"), _check_bounds),
)

_INITIAL = _Section(
    InitialConfig,
    (
        _Field("p", _Nullable(_VEC), None),
        _Field("ik_branch", _Choice(("elbow_up", "elbow_down", "nearest")), "elbow_up"),
        _Field("ik_seed", _Nullable(_VEC), None),
        _Field("q", _Nullable(_VEC), None),
        _Field("qdot", _Nullable(_VEC), None),
        _Field("zeta_j", _Nullable(_InitialVector()), None),
        _Field("zeta_y", _Nullable(_InitialVector()), None),
        _Field("zeta_y_convention", _Choice(("base", "paper_2link")), "base"),
    ),
    checks=(_check_initial,),
)

_SIMULATION = _Section(
    SimulationConfig,
    (
        _Field("duration", _Number.of(rules.DURATION)),
        _Field("plant_rate", _Number.of(rules.PLANT_RATE), 1000.0),
        _Field("control_rate", _Number.of(rules.CONTROL_RATE), 100.0),
        _Field("integrator", _Choice(("rk4", "scipy")), "rk4"),
        _Field("rtol", _POS, 1e-9),
        _Field("atol", _POS, 1e-11),
        _Field("torque_limits", _Choice(("urdf", "none")), "urdf"),
    ),
    checks=(_check_rates,),
)

_OUTPUT = _Section(
    OutputConfig,
    (
        _Field("dir", _Nullable(_Text()), None),
        _Field("plots", _Flag(), True),
        _Field("overwrite", _Flag(), False),
        _Field(
            "figure_format",
            _Vector(_Choice(FIGURE_FORMATS), what="figure formats"),
            ("png",),
        ),
        _Field("dpi", _Number(0.0, strict=True, hi=2400.0), 150.0),
    ),
)

_PROBABILITY = _Number(0.0, hi=1.0)

_CHANNEL = _Section(
    ChannelConfig,
    (
        _Field("source", _Choice(("sampled", "recorded")), "sampled"),
        _Field("sensor_rate_hz", _Nullable(_Number.of(rules.SAMPLE_RATE)), None),
        _Field("delay_s", _Nullable(_Number.of(rules.DELAY)), None),
        _Field("jitter", _Choice(("none", "uniform", "gamma")), "none"),
        _Field("jitter_low_s", _NONNEG, 0.0),
        _Field("jitter_high_s", _NONNEG, 0.0),
        _Field("jitter_shape", _POS, 2.0),
        _Field("jitter_scale_s", _NONNEG, 0.0),
        _Field("jitter_shift_s", _NONNEG, 0.0),
        _Field("loss", _Choice(("none", "bernoulli", "gilbert_elliott")), "none"),
        _Field("loss_probability", _PROBABILITY, 0.0),
        _Field("ge_p_good_to_bad", _PROBABILITY, 0.0),
        _Field("ge_p_bad_to_good", _PROBABILITY, 1.0),
        _Field("ge_loss_good", _PROBABILITY, 0.0),
        _Field("ge_loss_bad", _PROBABILITY, 1.0),
        _Field("duplicate_probability", _PROBABILITY, 0.0),
        _Field("reorder_probability", _PROBABILITY, 0.0),
        _Field("reorder_extra_delay_s", _NONNEG, 0.0),
        _Field("noise_std_m", _NONNEG, 0.0),
        _Field("include_derivatives", _Flag(), True),
        _Field("corrupt_probability", _PROBABILITY, 0.0),
        _Field("outage_start_s", _Nullable(_ANY), None),
        _Field("outage_end_s", _Nullable(_ANY), None),
        _Field("seed", _Nullable(_Integer(0)), None),
    ),
    checks=(_check_channel,),
)

_BOX = _Section(
    ProjectionBoxConfig,
    (
        _Field("lower", _Nullable(_Vector(_Nullable(_ANY), what="numbers or nulls")), None),
        _Field("upper", _Nullable(_Vector(_Nullable(_ANY), what="numbers or nulls")), None),
    ),
    checks=(_check_box,),
)

_PROJECTION = _Section(
    ProjectionConfig,
    (
        _Field("zeta_j", _Nullable(_BOX), None),
        _Field("zeta_y", _Nullable(_BOX), None),
    ),
)

_SAFETY = _Section(
    SafetyConfig,
    (
        _Field("max_hold", _Integer.of(rules.MAX_HOLD), 20),
        _Field("max_age_s", _Nullable(_Number.of(rules.MAX_AGE)), None),
        _Field("extrapolate", _Flag(), False),
        _Field("torque_limits", _Nullable(_ScalarOrVector(_Number.of(rules.TORQUE_LIMIT))), None),
        _Field("torque_rate_limit", _Nullable(_Number.of(rules.TORQUE_RATE_LIMIT)), 1000.0),
        _Field("barrier_margin_stop", _Number.of(rules.BARRIER_MARGIN_STOP), 0.02),
        _Field("stop_kp", _ScalarOrVector(_Number.of(rules.STOP_GAIN)), 50.0),
        _Field("stop_kd", _ScalarOrVector(_Number.of(rules.STOP_GAIN)), 3.0),
        _Field("projection", _Nullable(_PROJECTION), None),
        _Field("rearm_at", _Nullable(_Vector(_NONNEG)), None),
        _Field("stop_law", _Choice(("critically_damped", "fixed")), "critically_damped"),
        _Field("margin_horizon_s", _Nullable(_NONNEG), None),
    ),
    checks=(_check_rearm,),
)

# ---------------------------------------------------------------------------------------------
# The sweep section (safesync sweep): which keys to vary, how, and how many seeds
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SweepDistribution:
    """A random swept value: uniform on [low, high], or log-uniform when ``log``.

    Written in YAML as ``{low: 0.1, high: 10, log: true}`` or as the strings ``"0.1:10"`` and
    ``"log:0.1:10"`` (the same text as ``safesync sweep --random key=log:0.1:10``).

    Attributes:
        low: Lower end (in the unit of the swept key), finite; > 0 when ``log``.
        high: Upper end, > low.
        log: Draw log(value) uniformly (for gains spanning decades).
    """

    low: float
    high: float
    log: bool = False


@dataclass(frozen=True)
class SweepConfig:
    """The ``sweep:`` section: a set of runs made from this experiment.

    The points are the Cartesian product of the ``grid`` values (keys in the order written),
    times ``samples`` random draws of the ``random`` keys (all drawn from one generator seeded by
    ``random_seed``), times the ``seeds`` (each point is run once per seed, which sets the
    experiment's ``seed``). Keys are dotted key paths of this schema (``delay.T``,
    ``controller.k_r``, ``initial.zeta_j.1``), applied like ``--set``.

    Attributes:
        grid: Key path -> the values it takes (a list, or ``{start, stop, num}`` for
            ``num`` evenly spaced numbers from start to stop inclusive).
        random: Key path -> its distribution.
        samples: Number of random draws, >= 1 (required with ``random``, refused without).
        seeds: Seeds each point is run with: a count K (seeds ``seed``, ``seed + 1``, ...,
            ``seed + K - 1``, see :meth:`seed_values`) or a tuple of distinct seeds >= 0.
            None: the experiment's ``seed`` only.
        random_seed: Seed of the random draws, >= 0.
    """

    grid: dict[str, tuple[Any, ...]] = field(default_factory=dict)
    random: dict[str, SweepDistribution] = field(default_factory=dict)
    samples: int | None = None
    seeds: tuple[int, ...] | int | None = None
    random_seed: int = 0

    @property
    def keys(self) -> tuple[str, ...]:
        """The swept key paths: grid keys, then random keys."""
        return (*self.grid, *self.random)

    def seed_values(self, base_seed: int) -> tuple[int, ...]:
        """The seeds each point runs with, given the experiment's ``seed``."""
        if self.seeds is None:
            return (base_seed,)
        if isinstance(self.seeds, int):
            return tuple(range(base_seed, base_seed + self.seeds))
        return self.seeds


SWEEP_FORBIDDEN_ROOTS = ("sweep", "output")
"""Top-level sections a sweep may not vary (a run's output place is the sweep's business)."""

_SWEEP_KEY = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z0-9_]+)*")


@dataclass(frozen=True)
class _SweepKeys(_Checker):
    """A mapping from swept key paths (dotted, not under ``sweep``/``output``) to values."""

    value: _Checker

    def check(self, value: Any, ctx: _Context, path: KeyPath) -> Any:
        if not isinstance(value, Mapping):
            ctx.report(path, f"expected a mapping of key paths, got {_describe(value)}")
            return INVALID
        result: dict[str, Any] = {}
        top_level = _EXPERIMENT.keys()
        for key, item in value.items():
            key_path = (*path, key)
            text = key if isinstance(key, str) else repr(key)
            if not isinstance(key, str) or _SWEEP_KEY.fullmatch(key) is None:
                ctx.report(
                    key_path, f"must be a dotted key path such as delay.T, got {_describe(key)}"
                )
                result[text] = INVALID
                continue
            root = key.split(".")[0]
            if root not in top_level or root in SWEEP_FORBIDDEN_ROOTS:
                valid = [k for k in top_level if k not in SWEEP_FORBIDDEN_ROOTS]
                ctx.report(
                    key_path,
                    f"cannot sweep {key!r}: its section must be one of {', '.join(valid)}"
                    + _suggestion(root, valid),
                )
                result[key] = INVALID
                continue
            result[key] = self.value.check(item, ctx, key_path)
        return result if _ok(*result.values()) else INVALID

    def dump(self, value: Any) -> Any:
        return {k: self.value.dump(v) for k, v in value.items()}


@dataclass(frozen=True)
class _GridValues(_Checker):
    """A non-empty list of values, or ``{start, stop, num}`` (num evenly spaced numbers)."""

    def check(self, value: Any, ctx: _Context, path: KeyPath) -> Any:
        if isinstance(value, Mapping):
            spaced = _Section(dict, (
                _Field("start", _ANY), _Field("stop", _ANY), _Field("num", _Integer(1))
            ))  # fmt: skip
            spec = spaced.check(value, ctx, path)
            if spec is INVALID:
                return INVALID
            start, stop, num = spec["start"], spec["stop"], spec["num"]
            if num == 1:
                return (start,)
            return tuple(start + (stop - start) * i / (num - 1) for i in range(num))
        if not isinstance(value, list | tuple) or not value:
            ctx.report(
                path,
                "expected a non-empty list of values or {start, stop, num}, got "
                f"{_describe(value)}",
            )
            return INVALID
        return tuple(value)

    def dump(self, value: Any) -> Any:
        return [list(v) if isinstance(v, tuple) else v for v in value]


def parse_distribution(text: str) -> tuple[float, float, bool] | None:
    """``"lo:hi"`` -> (lo, hi, False), ``"log:lo:hi"`` -> (lo, hi, True); None if malformed."""
    parts = [p.strip() for p in text.split(":")]
    log = len(parts) == 3 and parts[0] == "log"
    if log:
        parts = parts[1:]
    if len(parts) != 2:
        return None
    try:
        return float(parts[0]), float(parts[1]), log
    except ValueError:
        return None


@dataclass(frozen=True)
class _Distribution(_Checker):
    """``{low, high, log}`` or ``"low:high"`` / ``"log:low:high"``; low < high, low > 0 if log."""

    def check(self, value: Any, ctx: _Context, path: KeyPath) -> Any:
        if isinstance(value, str):
            parsed = parse_distribution(value)
            if parsed is None:
                ctx.report(
                    path,
                    "expected 'low:high' or 'log:low:high' (e.g. 0.1:2 or log:0.01:10), got "
                    f"{_describe(value)}",
                )
                return INVALID
            value = dict(zip(("low", "high", "log"), parsed, strict=True))
        section = _Section(SweepDistribution, (
            _Field("low", _ANY), _Field("high", _ANY), _Field("log", _Flag(), False)
        ))  # fmt: skip
        distribution = section.check(value, ctx, path)
        if distribution is INVALID:
            return INVALID
        low, high = distribution.low, distribution.high
        if not high > low:
            ctx.report(
                path, f"high must be > low, got low {_fmt_number(low)}, high {_fmt_number(high)}"
            )
            return INVALID
        if distribution.log and not low > 0:
            ctx.report(path, f"a log-uniform range needs low > 0, got {_fmt_number(low)}")
            return INVALID
        return distribution

    def dump(self, value: Any) -> Any:
        return {"low": value.low, "high": value.high, "log": value.log}


@dataclass(frozen=True)
class _Seeds(_Checker):
    """A count K >= 1 (seeds seed .. seed + K - 1) or a list of distinct integers >= 0."""

    def check(self, value: Any, ctx: _Context, path: KeyPath) -> Any:
        if isinstance(value, list | tuple):
            seeds = _Vector(_Integer(0), what="seeds").check(value, ctx, path)
            if seeds is INVALID:
                return INVALID
            if len(set(seeds)) != len(seeds):
                ctx.report(path, f"must be distinct seeds, got {list(seeds)}")
                return INVALID
            return seeds
        return _Integer(1).check(value, ctx, path)

    def dump(self, value: Any) -> Any:
        return list(value) if isinstance(value, tuple) else value


def _check_sweep(values: dict, raw: Mapping, ctx: _Context, path: KeyPath) -> None:
    grid, random, samples, seeds = (values[k] for k in ("grid", "random", "samples", "seeds"))
    if _ok(random) and random and samples is None:
        ctx.report((*path, "random"), "needs sweep.samples (how many random draws)")
        values["samples"] = INVALID
    if _ok(random, samples) and samples is not None and not random:
        ctx.report((*path, "samples"), "is used only with sweep.random")
        values["samples"] = INVALID
    if _ok(grid, random):
        for key in set(grid) & set(random):
            ctx.report((*path, "random", key), f"is also in sweep.grid; give {key!r} once")
            values["random"] = INVALID
        if seeds is not None and "seed" in (*grid, *random):
            ctx.report((*path, "seeds"), "cannot be used when 'seed' itself is swept")
            values["seeds"] = INVALID


_SWEEP = _Section(
    SweepConfig,
    (
        _Field("grid", _SweepKeys(_GridValues()), {}),
        _Field("random", _SweepKeys(_Distribution()), {}),
        _Field("samples", _Nullable(_Integer(1)), None),
        _Field("seeds", _Nullable(_Seeds()), None),
        _Field("random_seed", _Integer(0), 0),
    ),
    checks=(_check_sweep,),
)


def sweep_from_dict(data: Mapping[str, Any], source: str = "the command line") -> SweepConfig:
    """Validate a ``sweep:`` section given as plain data (e.g. built from command-line flags).

    Args:
        data: The section, same schema as in the YAML file.
        source: Name used in messages instead of a file name.

    Returns:
        The validated section.

    Raises:
        ConfigError: Listing every problem found.
    """
    ctx = _Context(source, lambda _path: None, Path.cwd(), False)
    sweep = _SWEEP.check(copy.deepcopy(dict(data)), ctx, ("sweep",))
    if ctx.problems:
        raise config_error(ctx.problems)
    return sweep


_EXPERIMENT = _Section(
    ExperimentConfig,
    (
        _Field("name", _Text()),
        _Field("seed", _Integer(0), 0),
        _Field("robot", _ROBOT),
        _Field("human", _HUMAN),
        _Field("delay", _DELAY),
        _Field("controller", _CONTROLLER),
        _Field("icl", _ICL),
        _Field("bounds", _BOUNDS),
        _Field("initial", _INITIAL),
        _Field("simulation", _SIMULATION),
        _Field("output", _OUTPUT, _FROM_EMPTY),
        _Field("channel", _Nullable(_CHANNEL), None),
        _Field("safety", _Nullable(_SAFETY), None),
        _Field("sweep", _Nullable(_SWEEP), None),
    ),
    checks=(
        _check_name,
        _check_task_dimension,
        _check_supervision,
        _check_channel_source,
        _check_nominal_needed,
    ),
)


# ---------------------------------------------------------------------------------------------
# Overrides (--set key.path=value)
# ---------------------------------------------------------------------------------------------


def _apply_overrides(data: Any, overrides: Sequence[str], ctx: _Context) -> Any:
    """Apply ``key.path=value`` overrides to a deep copy of ``data``; report bad ones."""
    if isinstance(overrides, str | bytes):
        raise TypeError("overrides must be a sequence of 'key.path=value' strings, not a string")
    for index, text in enumerate(overrides):
        if not isinstance(text, str):
            raise TypeError(f"override {index} must be a str, got {type(text).__name__}")
        key_text, sep, value_text = text.partition("=")
        segments = [s.strip() for s in key_text.split(".")]
        if not sep or not any(segments) or not all(segments):
            ctx.report_raw(
                index, f"--set {text}: expected key.path=value (e.g. controller.k_r=0.5)"
            )
            continue
        try:
            value = load_yaml_string(value_text, name=f"--set {text}").data
        except ConfigError as exc:
            # A one-line value has no useful line number: "--set k=[1:1: ..." -> "--set k=[1: ..."
            line_prefix = re.compile(re.escape(f"--set {text}") + r":1:")
            location = f"--set {text}:"  # literal text: a backslash in it is no escape

            def literal(_match: re.Match, location: str = location) -> str:
                return location

            for problem in getattr(exc, "problems", [str(exc)]):
                ctx.report_raw(index, line_prefix.sub(literal, problem, count=1))
            continue
        if data is None:
            data = {}
        if not isinstance(data, dict):
            ctx.report_raw(index, f"--set {text}: the config's top level is not a mapping")
            continue
        _set_path(data, segments, value, text, index, ctx)
    return data


def _set_path(
    data: dict, segments: list[str], value: Any, text: str, index: int, ctx: _Context
) -> None:
    node: Any = data
    path: KeyPath = ()
    planned: list[KeyPath] = []
    steps: list[tuple[Any, Hashable]] = []
    for position, segment in enumerate(segments):
        last = position == len(segments) - 1
        if isinstance(node, dict):
            key: Hashable = segment
            path = (*path, key)
            steps.append((node, key))
            if last:
                break
            child = node.get(key)
            if child is None:
                planned.append(path)
                child = {}
                node[key] = child
            node = child
        elif isinstance(node, list):
            if not segment.isdigit() or int(segment) >= len(node):
                where = format_key_path(path)
                ctx.report_raw(
                    index,
                    f"--set {text}: {where} is a list of {len(node)} elements; "
                    f"{segment!r} is not an index in 0..{len(node) - 1}",
                )
                return
            key = int(segment)
            path = (*path, key)
            steps.append((node, key))
            if last:
                break
            node = node[key]
        else:
            ctx.report_raw(
                index,
                f"--set {text}: cannot set {segment!r}: {format_key_path(path)} holds "
                f"{_describe(node)}, not a mapping",
            )
            return
    container, key = steps[-1]
    container[key] = value
    full_path = path
    for created in planned:
        ctx.origins[created] = (text, full_path, index)
    ctx.origins[full_path] = (text, full_path, index)


# ---------------------------------------------------------------------------------------------
# Public API
# ---------------------------------------------------------------------------------------------


def _validate(data: Any, ctx: _Context, overrides: Sequence[str]) -> ExperimentConfig:
    data = _apply_overrides(copy.deepcopy(data), overrides, ctx)
    config = _EXPERIMENT.check(data, ctx, ())
    problems = ctx.problems
    if problems:
        raise config_error(problems)
    return config


def experiment_from_document(
    document: YamlDocument, overrides: Sequence[str] = (), *, check_files: bool = True
) -> ExperimentConfig:
    """Validate a loaded YAML document into an :class:`ExperimentConfig`.

    Args:
        document: From :func:`~safesync.experiment.yaml_source.load_yaml`.
        overrides: ``key.path=value`` strings applied in order before validation; the value
            is parsed as YAML (``controller.k_r=0.5``, ``initial.zeta_j=[0.85,1.3]``,
            ``output.dir=null``); a list element can be addressed by index
            (``initial.zeta_j.1=1.3``).
        check_files: Whether referenced files (robot file / URDF, recorded trajectory) must
            exist.

    Returns:
        The validated configuration.

    Raises:
        ConfigError: Listing every problem found (also in its ``problems`` attribute).
    """
    if document.path is not None:
        source = Path(document.path).absolute()
        base_dir = source.parent
    else:
        source, base_dir = None, Path.cwd()
    ctx = _Context(document.name, document.line_of, base_dir, check_files)
    config = _validate(document.data, ctx, overrides)
    lines = {}
    for key_path in document.key_paths():
        line = document.line_of(key_path)
        if line is not None:
            lines[key_path] = line
    replaced = {key_path: text for key_path, (text, _, _) in ctx.origins.items()}
    return replace(
        config,
        source_path=source,
        source_name=document.name,
        key_lines=lines,
        key_overrides=replaced,
    )


def load_experiment(
    path: str | Path, overrides: Sequence[str] = (), *, check_files: bool = True
) -> ExperimentConfig:
    """Load, override and validate one experiment YAML file.

    Args:
        path: The experiment file (relative paths inside it are resolved relative to it), or
            the name of a shipped experiment (``paper_planar2dof_tuned``, see
            :func:`safesync.shipped.experiment_path`).
        overrides: ``key.path=value`` strings (see :func:`experiment_from_document`).
        check_files: Whether referenced files must exist.

    Returns:
        The validated configuration, with ``source_path`` set.

    Raises:
        ConfigError: If the file cannot be read or parsed, has duplicate keys, or fails
            validation; messages read ``file:line: dotted.key: rule, got value``.
    """
    return experiment_from_document(
        load_yaml(experiment_path(path)), overrides, check_files=check_files
    )


def experiment_from_dict(
    data: Mapping[str, Any],
    source: str = "<dict>",
    *,
    overrides: Sequence[str] = (),
    base_dir: str | Path | None = None,
    check_files: bool = True,
) -> ExperimentConfig:
    """Validate plain data (e.g. :meth:`ExperimentConfig.to_dict` output) into a config.

    Args:
        data: The configuration as a mapping, same schema as the YAML file.
        source: Name used in messages instead of a file name.
        overrides: ``key.path=value`` strings applied before validation.
        base_dir: Directory relative file paths are resolved against (default: the working
            directory).
        check_files: Whether referenced files must exist.

    Returns:
        The validated configuration (``source_path`` None).

    Raises:
        ConfigError: Listing every problem found.
    """
    base = Path(base_dir) if base_dir is not None else Path.cwd()
    ctx = _Context(source, lambda _path: None, base.absolute(), check_files)
    return _validate(data, ctx, overrides)
