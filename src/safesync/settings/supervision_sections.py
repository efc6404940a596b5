"""The sections of the supervised loop: the measurement ``channel`` and the ``safety``
supervisor (with its projection boxes).

:class:`ChannelConfig` is also what :class:`safesync.human.channel.SimulatedChannel` takes:
the YAML section and the API object are one class, checked by the same rules.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Annotated, ClassVar, Literal

from safesync.settings import setting_rules as rules
from safesync.settings.engine import (
    INVALID,
    Choice,
    Context,
    Flag,
    Integer,
    Nullable,
    Number,
    ScalarOrVector,
    Section,
    Validated,
    Vector,
    ok,
)
from safesync.settings.rules import (
    FINITE,
    FRACTION,
    NON_NEGATIVE,
    POSITIVE,
    IntegerRule,
    format_number,
)
from safesync.settings.yaml_source import KeyPath, format_key_path

Vector_ = tuple[float, ...]
Gain = float | tuple[float, ...]
ANY = Number(FINITE)
NONNEG = Number(NON_NEGATIVE)
PROBABILITY = Number(FRACTION)
JITTER_MODELS = ("none", "uniform", "gamma")
"""The extra-delay models of the channel."""
LOSS_MODELS = ("none", "bernoulli", "gilbert_elliott")
"""The loss models of the channel."""
CHANNEL_SOURCES = ("sampled", "recorded")
"""Where a channel's sensor samples come from: the trajectory sampled at ``sensor_rate_hz``, or
the rows of a recording."""


def check_channel(values: dict, raw: Mapping, ctx: Context, path: KeyPath) -> None:
    """No rate with a recorded source; jitter and outage bounds in order."""
    rate = values["sensor_rate_hz"]
    if values["source"] == "recorded" and ok(rate) and rate is not None:
        ctx.report(
            (*path, "sensor_rate_hz"),
            "is not used with channel.source: recorded (the stamps come from the recording); "
            f"remove it, got {format_number(rate)}",
        )
        values["sensor_rate_hz"] = INVALID
    low, high = values["jitter_low_s"], values["jitter_high_s"]
    if ok(low, high) and high < low:
        ctx.report(
            (*path, "jitter_high_s"),
            f"must be >= channel.jitter_low_s ({format_number(low)}), got {format_number(high)}",
        )
        values["jitter_high_s"] = INVALID
    start, end = values["outage_start_s"], values["outage_end_s"]
    if not ok(start, end):
        return
    if (start is None) != (end is None):
        missing = "outage_end_s" if end is None else "outage_start_s"
        given = "outage_start_s" if end is None else "outage_end_s"
        ctx.report((*path, given), f"needs {missing} too (an outage is [start, end))")
        values[given] = INVALID
    elif start is not None and end < start:
        ctx.report(
            (*path, "outage_end_s"),
            f"must be >= channel.outage_start_s ({format_number(start)}), got {format_number(end)}",
        )
        values["outage_end_s"] = INVALID


@dataclass(frozen=True, kw_only=True)
class ChannelConfig(Validated):
    """The simulated measurement channel between the human and the controller (optional).

    When the section is present, the run uses the supervised loop: the human reaches the
    controller as timestamped messages through this channel, a sample gate and the safety
    supervisor (:mod:`safesync.simulation.supervised_loop`). Without it (and without
    ``safety``) the controller gets p_h(t - T) exactly, every tick (the paper's setting). The
    model is documented in :mod:`safesync.human.channel`; ``delay.T`` stays the delay the
    *controller assumes*, ``delay_s`` is the channel's true delay. Parameters of a model that is
    not selected (e.g. ``jitter_low_s`` with ``jitter: none``) are validated but unused.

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
        jitter_scale_s: Gamma scale theta [s], >= 0; mean k theta.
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

    KEY: ClassVar[KeyPath] = ("channel",)
    SECTION_CHECKS = (check_channel,)
    source: Annotated[Literal["sampled", "recorded"], Choice(CHANNEL_SOURCES)] = "sampled"
    sensor_rate_hz: Annotated[float | None, Nullable(Number(rules.SAMPLE_RATE))] = None
    delay_s: Annotated[float | None, Nullable(Number(rules.DELAY))] = None
    jitter: Annotated[Literal["none", "uniform", "gamma"], Choice(JITTER_MODELS)] = "none"
    jitter_low_s: Annotated[float, NONNEG] = 0.0
    jitter_high_s: Annotated[float, NONNEG] = 0.0
    jitter_shape: Annotated[float, Number(POSITIVE)] = 2.0
    jitter_scale_s: Annotated[float, NONNEG] = 0.0
    jitter_shift_s: Annotated[float, NONNEG] = 0.0
    loss: Annotated[Literal["none", "bernoulli", "gilbert_elliott"], Choice(LOSS_MODELS)] = "none"
    loss_probability: Annotated[float, PROBABILITY] = 0.0
    ge_p_good_to_bad: Annotated[float, PROBABILITY] = 0.0
    ge_p_bad_to_good: Annotated[float, PROBABILITY] = 1.0
    ge_loss_good: Annotated[float, PROBABILITY] = 0.0
    ge_loss_bad: Annotated[float, PROBABILITY] = 1.0
    duplicate_probability: Annotated[float, PROBABILITY] = 0.0
    reorder_probability: Annotated[float, PROBABILITY] = 0.0
    reorder_extra_delay_s: Annotated[float, NONNEG] = 0.0
    noise_std_m: Annotated[float, NONNEG] = 0.0
    include_derivatives: Annotated[bool, Flag()] = True
    corrupt_probability: Annotated[float, PROBABILITY] = 0.0
    outage_start_s: Annotated[float | None, Nullable(ANY)] = None
    outage_end_s: Annotated[float | None, Nullable(ANY)] = None
    seed: Annotated[int | None, Nullable(Integer(IntegerRule(0)))] = None

    @property
    def min_extra_delay_s(self) -> float:
        """Smallest possible jitter [s]: 0, ``jitter_low_s`` or ``jitter_shift_s``."""
        if self.jitter == "uniform":
            return self.jitter_low_s
        if self.jitter == "gamma":
            return self.jitter_shift_s
        return 0.0


def check_box(values: dict, raw: Mapping, ctx: Context, path: KeyPath) -> None:
    """``upper`` as long as ``lower`` and >= it elementwise."""
    lower, upper = values["lower"], values["upper"]
    if not ok(lower, upper) or lower is None or upper is None:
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
            f"lower[{i}]={format_number(lower[i])} > upper[{i}]={format_number(upper[i])}"
            for i in bad
        )
        ctx.report((*path, "upper"), f"must be >= lower elementwise, got {detail}")
        values["upper"] = INVALID


_BOUND_LIST = Nullable(Vector(Nullable(ANY), what="numbers or nulls"))


@dataclass(frozen=True, kw_only=True)
class ProjectionBoxConfig(Validated):
    """A box lower <= zeta <= upper for one estimate (lengths are checked against the model).

    Attributes:
        lower: Lower bounds, one per base parameter (null entries: unbounded); None = none.
        upper: Upper bounds, same form.
    """

    KEY: ClassVar[KeyPath] = ("safety", "projection")
    SECTION_CHECKS = (check_box,)
    lower: Annotated[tuple[float | None, ...] | None, _BOUND_LIST] = None
    upper: Annotated[tuple[float | None, ...] | None, _BOUND_LIST] = None


_BOX = Nullable(Section(ProjectionBoxConfig))


@dataclass(frozen=True, kw_only=True)
class ProjectionConfig(Validated):
    """Optional projection of the estimates onto boxes after each adaptive step.

    Attributes:
        zeta_j: Box of zeta_j-hat [m] (base parameters, the order of ``zeta_j_names``), or None.
        zeta_y: Box of zeta_y-hat in safesync's base parameters (``zeta_y_names``), or None.
    """

    KEY: ClassVar[KeyPath] = ("safety", "projection")
    zeta_j: Annotated[ProjectionBoxConfig | None, _BOX] = None
    zeta_y: Annotated[ProjectionBoxConfig | None, _BOX] = None


def check_rearm(values: dict, raw: Mapping, ctx: Context, path: KeyPath) -> None:
    """The re-arm times in increasing order."""
    times = values["rearm_at"]
    if ok(times) and times is not None and list(times) != sorted(times):
        ctx.report((*path, "rearm_at"), f"must be in increasing order, got {list(times)}")
        values["rearm_at"] = INVALID


#: Default extra sample age [s] allowed beyond the configured delay T (max_age_s = T + this).
DEFAULT_AGE_MARGIN_S = 0.2


@dataclass(frozen=True, kw_only=True)
class SafetyConfig(Validated):
    """The safety supervisor (optional; its presence selects the supervised loop); the object
    :class:`~safesync.safety.supervisor.SafetySupervisor` takes (``SafetyConfig()`` gives the
    defaults of a config without the section).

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

    KEY: ClassVar[KeyPath] = ("safety",)
    SECTION_CHECKS = (check_rearm,)
    max_hold: Annotated[int, Integer(rules.MAX_HOLD)] = 20
    max_age_s: Annotated[float | None, Nullable(Number(rules.MAX_AGE))] = None
    extrapolate: Annotated[bool, Flag()] = False
    torque_limits: Annotated[Gain | None, Nullable(ScalarOrVector(Number(rules.TORQUE_LIMIT)))] = (
        None
    )
    torque_rate_limit: Annotated[float | None, Nullable(Number(rules.TORQUE_RATE_LIMIT))] = 1000.0
    barrier_margin_stop: Annotated[float, Number(rules.BARRIER_MARGIN_STOP)] = 0.02
    stop_kp: Annotated[Gain, ScalarOrVector(Number(rules.STOP_GAIN))] = 50.0
    stop_kd: Annotated[Gain, ScalarOrVector(Number(rules.STOP_GAIN))] = 3.0
    projection: Annotated[ProjectionConfig | None, Nullable(Section(ProjectionConfig))] = None
    rearm_at: Annotated[Vector_ | None, Nullable(Vector(NONNEG))] = None
    stop_law: Annotated[
        Literal["critically_damped", "fixed"], Choice(("critically_damped", "fixed"))
    ] = "critically_damped"
    margin_horizon_s: Annotated[float | None, Nullable(NONNEG)] = None

    def resolved_max_age_s(self, delay_s: float) -> float:
        """``max_age_s`` [s], or T + :data:`DEFAULT_AGE_MARGIN_S` when not given.

        Args:
            delay_s: The configured delay T [s].
        """
        return delay_s + DEFAULT_AGE_MARGIN_S if self.max_age_s is None else float(self.max_age_s)
