"""What the safety supervisor counts, remembers and returns, as typed records.

What it is given is the settings layer's
:class:`~safesync.settings.supervision_sections.SafetyConfig` (the ``safety`` section). Here: the
faults it detects itself (each a :class:`~safesync.exceptions.RuntimeFault`, recorded by class
name), :class:`SupervisorCounters`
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

from safesync.control.synchronization_controller import StepDiagnostics
from safesync.exceptions import BarrierViolation, RuntimeFault
from safesync.human.trajectory import HumanSample
from safesync.records import FaultRecord
from safesync.safety.sample_gate import GateReference, ReceiveReport
from safesync.safety.supervisor_states import Mode, State, Transition
from safesync.safety.torque_guard import GuardedTorque, any_each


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

    def count_guard(self, guarded: GuardedTorque) -> bool:
        """Counts the guard's interventions of one tick; returns ``guarded.limited`` (one
        compiled call for the three masks)."""
        saturated, rate_limited, non_finite = any_each(
            guarded.saturated, guarded.rate_limited, guarded.non_finite
        )
        if saturated:
            self.saturated_steps += 1
        if rate_limited:
            self.rate_limited_steps += 1
        if non_finite:
            self.non_finite_torques += 1
        return saturated or rate_limited or non_finite

    def take_gate_counts(self, gate: HumanSampleGate, counts: np.ndarray | None) -> None:
        """The gate's counts of received messages: a SampleGate's ``memory.counts`` array
        (``counts``, in the order of :data:`~safesync.safety.sample_gate.VERDICTS`), else the
        gate's own attributes (``counts`` None)."""
        (self.accepted, self.rejected_non_finite, self.rejected_shape, self.rejected_future,
         self.rejected_stale) = counts.tolist() if counts is not None else (
            int(gate.accepted), int(gate.rejected_non_finite), int(gate.rejected_shape),
            int(gate.rejected_future), int(gate.rejected_stale))  # fmt: skip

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
