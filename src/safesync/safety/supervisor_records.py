"""What the safety supervisor is given, counts, remembers and returns, as typed records.

:class:`SafetySettings` (what it guards and how it stops), the faults it detects itself (each a
:class:`~safesync.exceptions.RuntimeFault`, recorded by class name), :class:`SupervisorCounters`
(cumulative counts), :class:`HumanSampleGate` (what it needs of its sample gate),
:class:`SupervisorStatus` (its memory between ticks, the state of its machine included) and
:class:`SupervisedOutput` (one tick's result). The machine itself is
:mod:`safesync.safety.supervisor_states`; the supervisor that runs it is
:mod:`safesync.safety.supervisor`, which re-exports these names.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import NamedTuple, Protocol

import numpy as np

from safesync.control.projection import ParameterBox
from safesync.control.synchronization_controller import StepDiagnostics
from safesync.exceptions import BarrierViolation, RuntimeFault
from safesync.human.trajectory import HumanSample
from safesync.records import FaultRecord
from safesync.safety.sample_gate import GateReference, ReceiveReport
from safesync.safety.supervisor_states import Mode, State, Transition
from safesync.safety.torque_guard import GuardedTorque
from safesync.settings import setting_rules

#: Default extra sample age [s] allowed beyond the configured delay T (max_age_s = T + this).
DEFAULT_AGE_MARGIN_S = 0.2


class SupervisorFault(RuntimeFault):
    """Base class of the faults the supervisor detects itself."""


class NonFiniteState(SupervisorFault):
    """q, qdot or the measured task position is NaN or inf."""


class SampleTimeout(SupervisorFault):
    """No fresh human sample for more than ``max_hold`` control periods."""


class OperatorStop(SupervisorFault):
    """The operator asked for a stop (``SafetySupervisor.stop``: a signal to ``safesync live``)."""


class StaleSample(SupervisorFault):
    """The newest human sample is older (by its stamp) than ``max_age_s``."""


class BarrierMarginFault(BarrierViolation):
    """The delayed error came within ``barrier_margin_stop`` of its barrier bound."""


class JointSpeedFault(SupervisorFault):
    """A joint's speed, predicted one margin horizon ahead, exceeds its velocity limit."""


def _check_safety_settings(settings: SafetySettings) -> None:
    """The rules of :class:`~safesync.safety.supervisor.SafetySettings`."""
    s = settings
    setting_rules.MAX_HOLD.check(s.max_hold, "safety.max_hold")
    if s.max_age_s is not None:
        setting_rules.MAX_AGE.check(s.max_age_s, "safety.max_age_s")
    if s.torque_limits is not None:
        setting_rules.check_scalar_or_each(
            setting_rules.TORQUE_LIMIT, s.torque_limits, "safety.torque_limits"
        )
    if s.torque_rate_limit is not None:
        setting_rules.TORQUE_RATE_LIMIT.check(s.torque_rate_limit, "safety.torque_rate_limit")
    setting_rules.BARRIER_MARGIN_STOP.check(s.barrier_margin_stop, "safety.barrier_margin_stop")
    setting_rules.check_scalar_or_each(setting_rules.STOP_GAIN, s.stop_kp, "safety.stop_kp")
    setting_rules.check_scalar_or_each(setting_rules.STOP_GAIN, s.stop_kd, "safety.stop_kd")


@dataclasses.dataclass(frozen=True)
class SafetySettings:
    """What the supervisor guards and how it stops.

    Attributes:
        max_hold: Consecutive control periods without a fresh sample that are bridged by
            holding (or extrapolating) the last one before the controlled stop, >= 0 (default
            20, like Franka's 20 lost 1 kHz packets).
        max_age_s: Largest sample age t - stamp [s] (it includes the delay, so >= T); None =
            T + 0.2 s.
        extrapolate: Extrapolate a missing sample at constant velocity instead of holding it.
        torque_limits: Per-joint torque limits [N m] (a number or one per joint); None = the
            URDF effort limits.
        torque_rate_limit: Torque-rate limit [N m/s], > 0 (libfranka's 1000 N m/s); None = off.
        barrier_margin_stop: Stop when min_i (1 - |e_pT,i| / k_m,i) falls below this, in
            [0, 1) (0 = only at the bound itself).
        stop_kp: Position gain of the controlled stop [N m/rad] (a number or one per joint).
        stop_kd: Damping gain of the controlled stop [N m s/rad] (a number or one per joint).
        zeta_j_box: Projection box of zeta_j-hat, or None.
        zeta_y_box: Projection box of zeta_y-hat, or None.
    """

    max_hold: int = 20
    max_age_s: float | None = None
    extrapolate: bool = False
    torque_limits: float | tuple[float, ...] | None = None
    torque_rate_limit: float | None = 1000.0
    barrier_margin_stop: float = 0.02
    stop_kp: float | tuple[float, ...] = 50.0
    stop_kd: float | tuple[float, ...] = 3.0
    zeta_j_box: ParameterBox | None = None
    zeta_y_box: ParameterBox | None = None

    def __post_init__(self) -> None:
        _check_safety_settings(self)

    def resolved_max_age_s(self, delay_s: float) -> float:
        """``max_age_s``, or T + 0.2 s when not given."""
        return delay_s + DEFAULT_AGE_MARGIN_S if self.max_age_s is None else float(self.max_age_s)


@dataclasses.dataclass
class SupervisorCounters:
    """Cumulative counts since the supervisor was built.

    Attributes:
        steps: Calls of :meth:`SafetySupervisor.step`.
        running_steps, holding_steps, stopped_steps: Steps spent in each mode.
        startup_steps: Steps on the start pose before the first sample ever arrived (state
            STARTING, mode running: part of ``running_steps``).
        max_consecutive_holds: Longest run of consecutive periods without a fresh sample.
        accepted: Samples accepted by the gate.
        rejected_non_finite, rejected_shape, rejected_stale, rejected_future: Samples the
            gate rejected, by reason.
        stops: Controlled stops begun.
        rearms: Successful re-arms.
        saturated_steps: Steps whose torque hit a magnitude limit on some joint.
        rate_limited_steps: Steps whose torque change was clipped by the rate limit.
        non_finite_torques: Steps where the commanded torque had a NaN/inf entry.
        frozen_adaptive_steps: Running steps whose estimate update was undone (anti-windup).
        singular_steps: Controller steps with the damped inverse active (J-hat near-singular).
        projections: Adaptive steps where the box projection changed an estimate.
    """

    steps: int = 0
    running_steps: int = 0
    holding_steps: int = 0
    stopped_steps: int = 0
    startup_steps: int = 0
    max_consecutive_holds: int = 0
    accepted: int = 0
    rejected_non_finite: int = 0
    rejected_shape: int = 0
    rejected_stale: int = 0
    rejected_future: int = 0
    stops: int = 0
    rearms: int = 0
    saturated_steps: int = 0
    rate_limited_steps: int = 0
    non_finite_torques: int = 0
    frozen_adaptive_steps: int = 0
    singular_steps: int = 0
    projections: int = 0

    def as_dict(self) -> dict[str, int]:
        """The counters as a plain dict."""
        return dict(self.__dict__)

    def snapshot(self) -> SupervisorCounters:
        """A copy (cheap: the counters are plain ints)."""
        copy = object.__new__(SupervisorCounters)
        copy.__dict__.update(self.__dict__)
        return copy


class HumanSampleGate(Protocol):
    """What the supervisor needs of its sample gate
    (:class:`~safesync.safety.sample_gate.SampleGate` is one): the configured delay, the message
    counters, ``receive``, ``reference`` and ``clear``."""

    @property
    def delay_s(self) -> float:
        """The configured delay T [s]."""
        ...

    @property
    def accepted(self) -> int:
        """Messages accepted since construction."""
        ...

    @property
    def rejected_non_finite(self) -> int:
        """Messages rejected for a NaN/inf value."""
        ...

    @property
    def rejected_shape(self) -> int:
        """Malformed messages rejected."""
        ...

    @property
    def rejected_stale(self) -> int:
        """Duplicate, reordered or replayed messages rejected."""
        ...

    @property
    def rejected_future(self) -> int:
        """Messages stamped after the receive time rejected."""
        ...

    def receive(self, messages: Sequence[object], now_s: float | None = None) -> ReceiveReport:
        """Validates and stores the messages that arrived by ``now_s`` [s]."""
        ...

    def reference(self, t: float) -> GateReference:
        """The human state to use at t [s]: p_h(t - T), its freshness and age."""
        ...

    def clear(self, after_time_s: float) -> None:
        """Forgets the stored samples; stamps <= ``after_time_s`` [s] are stale from then on."""
        ...


@dataclasses.dataclass(slots=True)
class SupervisorStatus:
    """The supervisor's own memory between ticks (the controller, gate, guard and checks keep
    theirs): the state of the machine and what its transitions need.

    Attributes:
        state: The state (see :mod:`safesync.safety.supervisor_states`).
        fault: The fault of the current (or last) stop.
        armed_at_s: Time of the last re-arm [s].
        start_time_s: Time of the first tick [s] (None before it).
        start_position: Task position p at the first tick [m], the start-up reference (None
            before it, or when it was not finite).
        holds: Consecutive periods without a fresh sample.
        last_step_time_s: Time of the last accepted :meth:`SafetySupervisor.step` [s].
        last_used_stamp_s: Newest stamp behind a reference the controller used [s].
        last_finite_q: The last finite joint configuration.
        q_stop: The configuration the stop holds (None unless stopped, or no finite q yet).
        stop_kp: Position gains of the stop [N m/rad] (designed at q_stop, or the fixed ones).
        stop_kd: Damping gains of the stop [N m s/rad].
    """

    state: State
    stop_kp: np.ndarray
    stop_kd: np.ndarray
    fault: FaultRecord | None = None
    armed_at_s: float = 0.0
    start_time_s: float | None = None
    start_position: np.ndarray | None = None
    holds: int = 0
    last_step_time_s: float | None = None
    last_used_stamp_s: float | None = None
    last_finite_q: np.ndarray | None = None
    q_stop: np.ndarray | None = None


class SupervisedOutput(NamedTuple):
    """Result of one :meth:`SafetySupervisor.step`.

    Attributes:
        torque: The guarded torque to apply [N m]: finite, inside the limits.
        mode: The mode this step ran in.
        fault: The fault of the current stop while STOPPED (None otherwise).
        diagnostics: The controller's step diagnostics if it ran this step, else None.
        counters: A snapshot of the cumulative counters.
        reference: The delayed human sample the controller used (None when it did not run).
        unguarded_torque: The torque before the guard (the controller's or the stop law's).
        guard: What the guard did (which joints saturated, were rate-limited, non-finite).
        adapted: Whether the estimates were updated this step.
        sample_age_s: t - newest accepted stamp [s] (inf before any sample).
        used_stamp_s: Newest stamp of the data behind the reference used (None if no data);
            never decreases.
        state: The state after the step.
        transitions: The rows of the transition table taken during the step, in order (empty
            while stopped and nothing happens).
    """

    torque: np.ndarray
    mode: Mode
    fault: FaultRecord | None
    diagnostics: StepDiagnostics | None
    counters: SupervisorCounters
    reference: HumanSample | None
    unguarded_torque: np.ndarray
    guard: GuardedTorque
    adapted: bool
    sample_age_s: float
    used_stamp_s: float | None
    state: State
    transitions: tuple[Transition, ...]
