"""The safety supervisor: the synchronization controller behind guards that never let go.

A :class:`SafetySupervisor` wraps the paper's controller
(:class:`~safesync.control.synchronization_controller.SynchronizationController`) for a real
measurement channel: the human samples arrive as timestamped messages through a
:class:`~safesync.safety.sample_gate.SampleGate`, late, jittery, lost, duplicated, reordered
or corrupted. Per control tick :meth:`SafetySupervisor.step` takes (t, q, qdot, p) and the
messages that arrived, and returns a torque that is always finite and inside the torque and
torque-rate limits (:class:`~safesync.safety.torque_guard.TorqueGuard`).

It is an explicit state machine: the states STARTING, RUNNING, HOLDING, STOPPED and ARMED, the
events with their guards and the table of transitions are data in
:mod:`safesync.safety.supervisor_states` (printed in docs/reliability.md); every state change is
a row of that table taken through :meth:`SafetySupervisor._take`, which runs the row's action
(one method each). Each state reports one of three modes (:class:`Mode`, the series ``mode``):
STARTING and RUNNING run, HOLDING holds, STOPPED and ARMED are stopped.

Modes:

* ``RUNNING``: the gate has fresh data for t - T; the controller steps with adaptation on
  (unless the torque saturates, see below). Start-up counts as running: before the first
  sample ever arrives (the first one is due T after the start) the reference is the robot's
  own task position at the first tick, at rest, a set-point as legitimate as the paper's
  pre-delay hold of p_h(0) (which the robot cannot know before it arrives); the controller
  regulates it adaptively, as in the paper. The wait is bounded by ``max_age_s`` from the
  start, then ``SampleTimeout``.
* ``HOLDING``: no fresh sample (the data ends before t - T): the gate holds (or, with
  ``extrapolate``, extrapolates at constant velocity) the last valid sample and the controller
  steps with adaptation frozen. Consecutive periods without a fresh sample are counted; the
  one after ``max_hold`` such periods begins the controlled stop (``SampleTimeout``). Data
  that keeps arriving but late (a true delay or a jitter beyond the configured T) is not fresh
  either: configure T to cover the channel, or the supervisor stops after ``max_hold`` periods
  (a long hold with frozen estimates is not safe: measured, the tuned planar arm and the UR5
  leave their bounds within a second of frozen adaptation at the start of a run).
* ``STOPPED``: a controlled stop. The controller is no longer stepped (so the estimates are
  frozen and no barrier function is evaluated); the torque holds the joint position q_stop where
  the stop began, tau = G-hat(q) + Kp (q_stop - q) - Kd qdot (a gravity feed-forward plus a PD
  hold), through the same guard; G-hat is the nominal model's gravity with a joint safety record
  (:mod:`safesync.safety.joint_safety`), else the controller's own estimate
  W_y(q, 0, 0, 0) zeta_y-hat. The fault that caused the stop
  is recorded (:class:`~safesync.records.FaultRecord`: kind, reason, time).

Faults, each a stop (their ``kind`` is the class name of the typed exceptions below):

* ``NonFiniteState``: q, qdot or p is NaN/inf (q_stop is then the last finite q);
* ``SampleTimeout``: more than ``max_hold`` periods without a fresh sample, or no first sample
  within ``max_age_s`` of the start (or of a re-arm);
* ``StaleSample``: the age of the newest sample (t - its stamp) exceeds ``max_age_s``;
* ``BarrierMarginFault`` (a :class:`~safesync.exceptions.BarrierViolation`): the barrier margin
  min_i (1 - |e_pT,i| / k_m,i) of the reference about to be used is below
  ``barrier_margin_stop``: the supervisor stops *before* the bound, so the BLF is only ever
  evaluated strictly inside its domain;
* ``OperatorStop``: the operator's :meth:`SafetySupervisor.stop` (``safesync live`` on a
  signal);
* ``BarrierViolation`` / ``RuntimeFault``: raised by the controller itself (it leaves its state
  unchanged), caught and turned into a stop.

Anti-windup: adaptation is on only while RUNNING. The supervisor asks the controller for its
command (``compute``, which changes no state), guards it, then commits the step
(``commit(adapt)``): when the guard limits the torque of an adaptive step (magnitude or rate,
on any joint), the step is committed with ``adapt=False`` (``adapt`` only gates the integration
of the two update laws), so the estimates never integrate while the applied torque differs from
the commanded one. The optional box projection
(:class:`~safesync.control.projection.EstimateProjection`) runs after each kept adaptive step.

Resuming: only through an explicit :meth:`SafetySupervisor.rearm` *and* fresh data. ``rearm(t)``
clears the gate (every queued sample is dropped and samples stamped at or before t are stale
from then on: nothing is replayed), calls ``controller.reset_transients()`` (empty ICL window,
no previous qdot_r) and arms the supervisor; it keeps holding q_stop until a fresh sample
stamped after t arrives, then runs again. The torque guard keeps its previous torque through all
of this, so the first running torque is at most ``rate * dt`` away from the last hold torque: no
lunge.

Near-singular J-hat (the damped inverse active, ``damping_squared > 0``) is counted, not a
fault: the singularity-robust inverse handles it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from functools import partial
from typing import NamedTuple

import numpy as np

from safesync.control.projection import EstimateProjection
from safesync.control.synchronization_controller import (
    Measurement,
    SynchronizationController,
)
from safesync.exceptions import InputError, RuntimeFault
from safesync.human.delay_line import HumanSampleBuffer
from safesync.human.trajectory import HumanSample
from safesync.records import FaultRecord
from safesync.safety.joint_safety import JointSafety
from safesync.safety.safety_kernel import SafetyChecks, neutral_parameters
from safesync.safety.sample_gate import GateReference, SampleGate
from safesync.safety.steady_path import SteadyTick
from safesync.safety.steady_tick import STEADY
from safesync.safety.stop_law_design import fixed_stop_gain
from safesync.safety.supervised_buffer import SupervisedBuffer
from safesync.safety.supervisor_records import (
    BarrierMarginFault,
    HumanSampleGate,
    JointSpeedFault,
    NonFiniteState,
    OperatorStop,
    SampleTimeout,
    StaleSample,
    SupervisedOutput,
    SupervisorCounters,
    SupervisorFault,
    SupervisorStatus,
)
from safesync.safety.supervisor_states import (
    CONTROLLED_STATES,
    SUPERVISOR_TABLE,
    Action,
    Event,
    IllegalTransition,
    Mode,
    State,
    Transition,
)
from safesync.safety.tick_values import (
    TickInputs,
    checked_tick_inputs,
    finite_sample,
    finite_time,
    is_step_tick,
    joint_error,
    with_finiteness,
)
from safesync.safety.torque_guard import TorqueGuard, resolve_torque_limits
from safesync.settings.supervision_sections import SafetyConfig

__all__ = [  # the supervisor, and the records and states it re-exports (one name each)
    "AGE_TOLERANCE_S",
    "BarrierMarginFault",
    "HumanSampleGate",
    "IllegalTransition",
    "JointSpeedFault",
    "Mode",
    "NonFiniteState",
    "SafetySupervisor",
    "SampleTimeout",
    "StaleSample",
    "State",
    "SupervisedOutput",
    "SupervisorCounters",
    "SupervisorFault",
    "SupervisorStatus",
    "Transition",
    "resolve_torque_limits",
]

#: Rounding allowance [s] of the age check (t - stamp is a difference of two floats).
AGE_TOLERANCE_S = 1e-9

_RUNNING, _HOLDING = Mode.RUNNING, Mode.HOLDING  # (per tick: an Enum's class lookup is ~60 ns)


class _Checked(NamedTuple):
    """A reference that passed the checks: whether the velocity brake is engaged."""

    braking: bool


class _Choice(NamedTuple):
    """The reference a controlled tick uses.

    Attributes:
        sample: p_h(t - T) (or the start pose, or p itself for a non-finite held sample).
        startup: The start pose before the first sample (no age check, no stamp).
    """

    sample: HumanSample
    startup: bool


class SafetySupervisor:
    """States, faults, the controlled stop and re-arm around the synchronization controller.

    An explicit state machine (:mod:`safesync.safety.supervisor_states`): every state change
    is a row of :data:`~safesync.safety.supervisor_states.TRANSITIONS`, taken through
    :meth:`_take`, which runs the row's action (one method per :class:`Action`).

    Args:
        controller: The controller (its state advances in place).
        gate: The sample gate (a :class:`~safesync.safety.sample_gate.SampleGate`, or any
            :class:`HumanSampleGate`).
        settings: The ``safety`` section (``SafetyConfig()``: its defaults); the supervisor
            reads ``max_hold``, ``max_age_s``, ``extrapolate`` (through the gate),
            ``torque_limits`` (through ``torque_limits`` below), ``torque_rate_limit``,
            ``barrier_margin_stop``, ``stop_kp``, ``stop_kd`` and ``projection``; the stop law
            and margin horizon reach it as ``joint_safety``, the re-arm times through its
            caller.
        torque_limits: Per-joint torque limits [N m] actually applied (the URDF effort limits
            or ``settings.torque_limits``; see :func:`resolve_torque_limits`).
        joint_safety: Velocity limits, brake, stop law and margin horizon, or None (the
            current margin, no speed test, no brake, the fixed stop gains).

    Raises:
        InputError: Inconsistent sizes or settings.
    """

    def __init__(
        self,
        controller: SynchronizationController,
        gate: HumanSampleGate,
        settings: SafetyConfig,
        torque_limits: np.ndarray,
        joint_safety: JointSafety | None = None,
    ) -> None:
        self.controller = controller
        self.joint_safety = joint_safety
        self.gate = gate
        self.settings = settings
        structure = controller.kinematic.structure
        n = structure.dof
        self._n = n
        self._idx_q = np.array(structure.idx_q, dtype=np.int64)
        self._continuous = np.array(structure.continuous, dtype=bool)
        self._simple_q = structure.nq == n and not self._continuous.any()
        self.period_s = float(controller.settings.control_period_s)
        self.bounds = np.array(controller.settings.bounds, dtype=float)
        self.checks = SafetyChecks(
            neutral_parameters(self.bounds, n, self.period_s)
            if joint_safety is None
            else joint_safety.check_parameters(
                self.bounds, self.period_s, settings.torque_rate_limit
            ),
            n,
        )
        """The per-tick predicted margin, speed stop test and velocity brake (one compiled
        call, :mod:`safesync.safety.safety_kernel`); without ``joint_safety`` the current
        margin, no speed test, no brake."""
        self.delay_s = float(gate.delay_s)
        self.max_age_s = settings.resolved_max_age_s(self.delay_s)
        if self.max_age_s < self.delay_s:
            raise InputError(
                f"safety.max_age_s: must be >= the delay T = {self.delay_s} s (a sample's age "
                f"includes the delay), got {self.max_age_s}"
            )
        self.guard = TorqueGuard(torque_limits, settings.torque_rate_limit, self.period_s)
        if self.guard.limits.size != n:
            raise InputError(
                f"safety.torque_limits: expected {n} limits, got {self.guard.limits.size}"
            )
        fixed_kp = fixed_stop_gain(settings.stop_kp, n, "stop_kp")
        fixed_kd = fixed_stop_gain(settings.stop_kd, n, "stop_kd")
        self._fixed_stop = (fixed_kp.copy(), fixed_kd.copy())
        state = controller.state
        self.projection = EstimateProjection.from_config(
            settings.projection, state.zeta_j, state.zeta_y
        )
        self.counters = SupervisorCounters()
        self.faults: list[FaultRecord] = []
        self.table = SUPERVISOR_TABLE
        """The transition table the supervisor takes every state change through."""
        self.status = SupervisorStatus(State.STARTING, fixed_kp, fixed_kd)
        """The supervisor's memory between ticks (the state of the machine included)."""
        self._taken: list[Transition] = []
        self._actions: dict[Action, Callable[[float, RuntimeFault | None], None]] = {
            Action.STOP: self._stop,
            Action.REARM: self._rearm,
            Action.RESUME: self._resume,
            Action.WAIT: self._wait,
            Action.RUN: self._run,
            Action.HOLD: self._hold,
        }
        self._nq = int(structure.nq)
        self._m = len(controller.kinematic.task_axes)
        self._buffer = controller.new_buffer()
        """The controller's outputs of the tick (``compute_into``; copied into the output)."""
        self._gravity_regressor = np.empty((n, controller.dynamic.size))
        self._zeros, self._nan_torque = np.zeros(n), np.full(n, np.nan)
        self._fast_paths()

    # ------------------------------------------------------------------ state

    @property
    def state(self) -> State:
        """The state of the machine."""
        return self.status.state

    @property
    def mode(self) -> Mode:
        """The mode of the state (what the series ``mode`` records)."""
        return self.status.state.mode

    @property
    def fault(self) -> FaultRecord | None:
        """The fault of the current stop (None unless STOPPED or ARMED)."""
        return self.status.fault if self.status.state.stopped else None

    @property
    def armed(self) -> bool:
        """Whether a stopped supervisor was re-armed and waits for fresh data (ARMED)."""
        return self.status.state is State.ARMED

    @property
    def q_stop(self) -> np.ndarray | None:
        """The joint position held by the current stop (None unless stopped)."""
        q_stop = self.status.q_stop
        return None if q_stop is None else q_stop.copy()

    @property
    def stop_kp(self) -> np.ndarray:
        """Position gains of the controlled stop [N m/rad]."""
        return self.status.stop_kp

    @property
    def stop_kd(self) -> np.ndarray:
        """Damping gains of the controlled stop [N m s/rad]."""
        return self.status.stop_kd

    # ------------------------------------------------------------------ transitions

    def _take(self, event: Event, t: float, fault: RuntimeFault | None = None) -> None:
        """Takes the table's row of ``event`` in the current state: the state becomes the
        row's target and the row's action runs (``fault``: the cause of a stop).

        Raises:
            IllegalTransition: No such row (a defect of the supervisor, not of its input).
        """
        self._take_row(self.table.take(self.status.state, event), t, fault)

    def _take_row(self, row: Transition, t: float, fault: RuntimeFault | None = None) -> None:
        """:meth:`_take` of a row already looked up in the table (the steady tick's)."""
        self.status.state = row.target
        self._taken.append(row)
        self._actions[row.action](t, fault)

    def _stop(self, t: float, fault: RuntimeFault | None) -> None:
        """Action STOP: records the fault and holds the last finite q (q_stop)."""
        if fault is None:
            raise IllegalTransition("a stop needs its fault")
        status = self.status
        record = FaultRecord(type(fault).__name__, str(fault), float(t))
        self.faults.append(record)
        status.fault = record
        status.holds = 0
        self.checks.reset()
        self.counters.stops += 1
        last = status.last_finite_q
        status.q_stop = None if last is None else last.copy()
        self._design_stop()

    def _rearm(self, t: float, fault: RuntimeFault | None) -> None:
        """Action REARM: clears the gate (stamps <= t stale: no replay) and the controller's
        transients (ICL window, previous qdot_r)."""
        self.gate.clear(t)
        self.controller.reset_transients()
        self.status.armed_at_s = float(t)
        self.status.holds = 0
        self.counters.rearms += 1

    def _resume(self, t: float, fault: RuntimeFault | None) -> None:
        """Action RESUME: the stop is over (q_stop and the fault forgotten)."""
        status = self.status
        status.q_stop = None
        status.fault = None
        status.holds = 0

    def _wait(self, t: float, fault: RuntimeFault | None) -> None:
        """Action WAIT: a start-up tick on the start pose."""
        self.status.holds = 0
        self.counters.startup_steps += 1

    def _run(self, t: float, fault: RuntimeFault | None) -> None:
        """Action RUN: a tick on fresh data ends any run of holds."""
        self.status.holds = 0

    def _hold(self, t: float, fault: RuntimeFault | None) -> None:
        """Action HOLD: one more consecutive period without a fresh sample."""
        self.status.holds += 1
        c = self.counters
        c.max_consecutive_holds = max(c.max_consecutive_holds, self.status.holds)

    # ------------------------------------------------------------------ helpers

    def _stop_torque(self, q_stop: np.ndarray, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """tau = G-hat(q) + Kp (q_stop - q) - Kd qdot [N m] (NaN if q is not finite); G-hat the
        nominal gravity of the joint safety record, else the controller's estimate
        W_y(q, 0, 0, 0) zeta_y-hat."""
        if not (np.isfinite(q).all() and np.isfinite(qdot).all()):
            return self._nan_torque.copy()
        safety = self.joint_safety
        if safety is not None and safety.gravity_torque is not None:
            torque = np.array(safety.gravity_torque(q), dtype=float)
        else:
            zeros = self._zeros
            self.controller.dynamic.regressor_into(q, zeros, zeros, zeros, self._gravity_regressor)
            torque = self._gravity_regressor @ self.controller.state.zeta_y
        torque += self.status.stop_kp * joint_error(
            q_stop, q, self._idx_q, self._continuous, self._simple_q
        )
        torque -= self.status.stop_kd * qdot
        return torque

    def _design_stop(self) -> None:
        """The critically damped stop gains at q_stop (the fixed gains without a nominal model)."""
        gains = None
        status = self.status
        if self.joint_safety is not None and status.q_stop is not None:
            gains = self.joint_safety.stop_gains(status.q_stop)
        status.stop_kp, status.stop_kd = self._fixed_stop if gains is None else (gains.kp, gains.kd)

    def _margin_fault(self, t: float, margin: float, error: np.ndarray) -> BarrierMarginFault:
        """The fault of a (predicted) barrier margin below ``barrier_margin_stop``."""
        what = "barrier margin" if self.joint_safety is None else "predicted barrier margin"
        with np.errstate(invalid="ignore", divide="ignore"):
            axis = int(np.argmax(np.abs(error) / self.bounds))
        return BarrierMarginFault(
            f"{what} {margin:.4g} < barrier_margin_stop = "
            f"{self.settings.barrier_margin_stop:g} at t = {t:.4f} s on axis {axis}: "
            f"|e_pT| = {abs(error[axis]):.6g} m, k_m = {self.bounds[axis]:.6g} m"
        )

    def _braked(self, torque: np.ndarray, engaged: bool) -> np.ndarray:
        """torque - b, the velocity brake the checks wrote (:mod:`safesync.safety.velocity_guard`),
        or the torque itself when the brake is not engaged."""
        if not engaged:
            return torque
        return np.subtract(torque, self.checks.outputs.brake, out=self._braked_torque)

    def _finish(
        self,
        out: SupervisedBuffer,
        unguarded: np.ndarray,
        reference: HumanSample | None,
        adapted: bool,
        age: float,
    ) -> SupervisedBuffer:
        """Copies the unguarded torque and the reference into ``out``, then :meth:`_record`."""
        np.copyto(out.unguarded_torque, unguarded)
        out.keep_reference(reference)
        return self._record(out, adapted, age)

    def _record(self, out: SupervisedBuffer, adapted: bool, age: float) -> SupervisedBuffer:
        """Counts the tick's mode and writes the rest of the tick into ``out`` (the guard, the
        unguarded torque and the reference are written; ``out.controlled`` is set by the
        caller)."""
        c = self.counters
        state = self.status.state
        mode = state.mode
        if mode is _RUNNING:
            c.running_steps += 1
        elif mode is _HOLDING:
            c.holding_steps += 1
        else:
            c.stopped_steps += 1
        c.steps += 1
        out.mode = mode
        out.fault = self.fault
        out.counters = c
        out.adapted = adapted
        out.sample_age_s = age
        out.used_stamp_s = self.status.last_used_stamp_s
        out.state = state
        out.transitions = tuple(self._taken)
        return out

    def _stopped_step(
        self, inputs: TickInputs, age: float, out: SupervisedBuffer
    ) -> SupervisedBuffer:
        """A tick of the controlled stop: the stop law through the brake and the guard."""
        status = self.status
        q, qdot = inputs.q, inputs.qdot
        if status.q_stop is None and np.isfinite(q).all():
            status.q_stop = np.array(q, dtype=float)
            self._design_stop()
        q_stop = status.q_stop
        unguarded = self._nan_torque if q_stop is None else self._stop_torque(q_stop, q, qdot)
        guarded = self.guard.apply_into(self._braked(unguarded, self.checks.brake(qdot)), out.guard)
        self.counters.count_guard(guarded)
        out.controlled = False
        return self._finish(out, unguarded, None, False, age)

    # ------------------------------------------------------------------ the step

    def step(
        self,
        t: float,
        q: np.ndarray,
        qdot: np.ndarray,
        position: np.ndarray,
        messages: Sequence[object] = (),
    ) -> SupervisedOutput:
        """One supervised control tick.

        A thin wrapper over :meth:`step_into` with the supervisor's own buffer, copied out
        (new arrays every tick; the own-loop form that allocates none is :meth:`step_into`).

        Args:
            t: Time [s], finite, increasing from call to call.
            q: Joint configuration (Pinocchio layout), real numbers.
            qdot: Joint velocities [rad/s], real numbers.
            position: Measured task position p(t) [m], real numbers.
            messages: The human messages that arrived since the previous tick (unvalidated).

        Returns:
            The guarded torque and what happened (see :class:`SupervisedOutput`).

        Raises:
            InputError: ``t`` not a finite real number or not after the previous step's, ``q``,
                ``qdot`` or ``position`` not vectors of real numbers (int or float: booleans and
                complex numbers are refused) of the robot's sizes, ``messages`` not a sequence;
                the supervisor's state is unchanged (NaN/inf values in q, qdot or p are not
                errors: they stop the arm as a ``NonFiniteState`` fault).
        """
        out = self._own_buffer
        if out is None:
            out = self._own_buffer = self.new_buffer()
        return self.step_into(t, q, qdot, position, messages, out).output()

    def new_buffer(self) -> SupervisedBuffer:
        """A :class:`~safesync.safety.supervised_buffer.SupervisedBuffer` for
        :meth:`step_into` (allocate it once, outside the control loop)."""
        return SupervisedBuffer(self.controller.new_buffer(), self._m)

    def step_into(
        self,
        t: float,
        q: np.ndarray,
        qdot: np.ndarray,
        position: np.ndarray,
        messages: Sequence[object],
        out: SupervisedBuffer,
    ) -> SupervisedBuffer:
        """:meth:`step` into a buffer the caller owns: a running or holding tick allocates no
        NumPy array once warm (q, qdot and p 1-D float64 C arrays, e.g. reused; with t a
        float and messages a list, a steady RUNNING tick is one compiled call,
        :mod:`safesync.safety.steady_tick`, any other input is checked as by :meth:`step`)::

            out = supervisor.new_buffer()            # once
            for each tick:
                supervisor.step_into(t, q, qdot, p, messages, out)
                send(out.torque)                     # overwritten by the next step

        Args:
            t, q, qdot, position, messages: As :meth:`step`.
            out: From :meth:`new_buffer`; overwritten (see
                :class:`~safesync.safety.supervised_buffer.SupervisedBuffer`).

        Returns:
            ``out``: the guarded torque and what happened (``out.output()`` copies it into
            the :class:`SupervisedOutput` :meth:`step` returns).

        Raises:
            InputError: As :meth:`step`; ``out`` not a buffer of this supervisor's sizes.
        """
        if out is not self._checked_out:  # (a buffer's sizes never change)
            if type(out) is not SupervisedBuffer or out.control.sizes != self._buffer.sizes:
                raise InputError(
                    "out: expected a SupervisedBuffer of this supervisor "
                    f"(SafetySupervisor.new_buffer()), got {out!r}"
                )
            self._checked_out = out
        status, steady = self.status, self.steady
        last_finite_q = status.last_finite_q
        if (
            steady is not None and status.state is State.RUNNING and not self._guard_limited
            and last_finite_q is not None
            and is_step_tick(t, q, qdot, position, messages, status.last_step_time_s,
                             self._input_shapes)
        ):  # fmt: skip  # the steady tick's case (see _fast_paths): inputs taken as they are
            self._taken.clear()
            status.last_step_time_s = t
            if self._steady_step(steady, t, q, qdot, position, messages, last_finite_q, out):
                return out
            inputs = TickInputs(t, q, qdot, position, messages, None)  # (received)
        else:
            inputs = self._received_inputs(t, q, qdot, position, messages)
        return self._python_step(with_finiteness(inputs), out)

    def _received_inputs(
        self, t: float, q: object, qdot: object, position: object, messages: object
    ) -> TickInputs:
        """The tick's inputs checked (:func:`checked_tick_inputs`), the tick begun (its time
        kept) and its messages received by the gate."""
        status = self.status
        inputs = checked_tick_inputs(
            t, q, qdot, position, messages, status.last_step_time_s, self._input_shapes
        )
        self._taken.clear()
        status.last_step_time_s = inputs.t
        if inputs.messages or not self._plain_gate or not self.counters.steps:  # (_fast_paths)
            self.gate.receive(inputs.messages, now_s=inputs.t)
            self.counters.take_gate_counts(self.gate, self._gate_counts)
        return inputs

    def _python_step(self, inputs: TickInputs, out: SupervisedBuffer) -> SupervisedBuffer:
        """The tick in Python (its messages received): every state, event and fault."""
        t = inputs.t
        self._note_robot_state(inputs)
        reference = self._gate_reference(t)
        age = float(reference.age_s)
        self._supervise_the_stop(inputs, reference)
        if self.status.state.stopped:
            return self._stopped_step(inputs, age, out)
        choice = self._choose_reference(inputs, reference)
        checked = None if choice is None else self._check_reference(inputs, choice, reference)
        if choice is None or checked is None:
            return self._stopped_step(inputs, age, out)
        return self._controlled_step(inputs, choice, checked, reference, out)

    def _fast_paths(self) -> None:
        """Per tick: a :class:`SampleGate` answers into the supervisor's buffer and is not asked
        to receive an empty list (after the first tick); ``step``'s own output buffer."""
        gate = self.gate
        self._plain_gate = type(gate) is SampleGate
        query = HumanSampleBuffer(self._m)
        self._gate_reference: Callable[[float], GateReference] = (
            partial(gate.reference_into, buffer=query) if type(gate) is SampleGate
            else gate.reference
        )  # fmt: skip
        self._own_buffer: SupervisedBuffer | None = None
        self._braked_torque = np.empty(self._n)
        self._error = np.empty(self._m)
        self._input_shapes = ((self._nq,), (self._n,), (self._m,))
        self._guard_limited = False  # the last controlled tick's guard limited its torque
        self._checked_out: object = object()  # the last buffer step_into checked (none yet)
        self.steady: SteadyTick | None = None
        """The compiled steady tick (:mod:`safesync.safety.steady_tick`), with a SampleGate."""
        self._gate_counts = gate.memory.counts if type(gate) is SampleGate else None
        self._steady_row = self.table.take(State.RUNNING, Event.FRESH_SAMPLE)  # (RUNNING)
        if type(gate) is SampleGate:
            self.steady = SteadyTick(
                self.controller, gate, self.checks, self.guard, query,
                self.max_age_s + AGE_TOLERANCE_S, self.settings.barrier_margin_stop, self._nq,
            )  # fmt: skip

    def _steady_step(
        self, steady: SteadyTick, t: float, q: np.ndarray, qdot: np.ndarray,
        position: np.ndarray, messages: Sequence[object], last_finite_q: np.ndarray,
        out: SupervisedBuffer,
    ) -> bool:  # fmt: skip
        """A RUNNING tick on fresh data no guard stops, in one compiled call, its row
        (FRESH_SAMPLE), counters, projection and scalars; False (nothing changed but the
        messages received) for any other tick, which the Python path then runs whole. The
        inputs are :func:`is_step_tick`'s."""
        status = self.status
        result, age, newest, damping_squared, min_eigenvalue, stack_size = steady.run(
            t, q, qdot, position, messages, status.last_used_stamp_s, last_finite_q, out
        )
        if messages:
            self.counters.take_gate_counts(self.gate, self._gate_counts)
        if result != STEADY:
            return False
        self._take_row(self._steady_row, t)
        c, projection = self.counters, self.projection
        if damping_squared > 0.0:
            c.singular_steps += 1
        if projection.active:
            state = self.controller.state
            c.projections += projection.apply(state.zeta_j, state.zeta_y)
        out.controlled = out.has_reference = True
        out.min_eigenvalue, out.stack_size, status.last_used_stamp_s = (
            min_eigenvalue, stack_size, newest
        )
        self._record(out, True, age)
        return True

    def _note_robot_state(self, inputs: TickInputs) -> None:
        """Keeps the last finite q (the stop holds it) and, at the first tick, the start pose."""
        status = self.status
        if inputs.finite:
            if status.last_finite_q is None:
                status.last_finite_q = inputs.q.copy()
            else:
                np.copyto(status.last_finite_q, inputs.q)
        if status.start_time_s is None:
            status.start_time_s = inputs.t
            if inputs.finite:
                status.start_position = inputs.position.copy()

    def _supervise_the_stop(self, inputs: TickInputs, reference: GateReference) -> None:
        """NON_FINITE_STATE in a controlled state; RESUME or REARM_TIMEOUT when ARMED."""
        t, status = inputs.t, self.status
        if status.state in CONTROLLED_STATES and not inputs.finite:
            fault = NonFiniteState(
                f"non-finite robot state at t = {t:.4f} s (q = {inputs.q.tolist()}, "
                f"qdot = {inputs.qdot.tolist()})"
            )
            self._take(Event.NON_FINITE_STATE, t, fault)
        if status.state is not State.ARMED or not inputs.finite:
            return
        if reference.fresh and reference.sample is not None:
            self._take(Event.RESUME, t)
        elif t - status.armed_at_s > self.max_age_s:
            fault = SampleTimeout(
                f"no fresh human sample within max_age_s = {self.max_age_s:g} s of the re-arm "
                f"at t = {status.armed_at_s:.4f} s"
            )
            self._take(Event.REARM_TIMEOUT, t, fault)

    def _choose_reference(self, inputs: TickInputs, reference: GateReference) -> _Choice | None:
        """The reference of a controlled tick: the start pose (STARTING, AWAITING_FIRST_SAMPLE),
        fresh data (FRESH_SAMPLE) or a held sample (NO_FRESH_SAMPLE); None after a stop
        (SAMPLE_LOST, STARTUP_TIMEOUT, HOLD_TIMEOUT)."""
        t, status = inputs.t, self.status
        sample = reference.sample
        if sample is None:
            return self._start_pose(t)
        fresh = bool(reference.fresh)
        newest, last = reference.newest_stamp_s, status.last_used_stamp_s
        if last is not None and newest is not None and newest < last:
            fresh = False  # the gate guarantees this never happens
        if not finite_sample(sample):
            fresh = False  # defensive: the gate only serves finite samples
            sample = HumanSample(
                t, np.array(inputs.position, dtype=float), self._zeros, self._zeros
            )
        if fresh:
            self._take(Event.FRESH_SAMPLE, t)
        elif status.holds + 1 > self.settings.max_hold:
            fault = SampleTimeout(
                f"no fresh human sample for {status.holds + 1} control periods "
                f"(max_hold = {self.settings.max_hold}) at t = {t:.4f} s"
            )
            self._take(Event.HOLD_TIMEOUT, t, fault)
            return None
        else:
            self._take(Event.NO_FRESH_SAMPLE, t)
        return _Choice(sample, startup=False)

    def _start_pose(self, t: float) -> _Choice | None:
        """Without a sample: the start pose while STARTING within ``max_age_s`` of the start,
        else a stop (SAMPLE_LOST after data, STARTUP_TIMEOUT)."""
        status = self.status
        start_time, start_position = status.start_time_s, status.start_position
        if status.state is not State.STARTING or start_time is None or start_position is None:
            # after data (the gate was cleared), or STARTING without a finite first tick, which
            # NON_FINITE_STATE has already stopped: no row, so _take refuses it
            self._take(Event.SAMPLE_LOST, t, SampleTimeout(f"no human sample at t = {t:.4f} s"))
            return None
        if t - start_time > self.max_age_s:
            fault = SampleTimeout(
                f"no human sample received within max_age_s = {self.max_age_s:g} s of the start "
                f"(t = {t:.4f} s)"
            )
            self._take(Event.STARTUP_TIMEOUT, t, fault)
            return None
        self._take(Event.AWAITING_FIRST_SAMPLE, t)
        return _Choice(HumanSample(t, start_position.copy(), self._zeros, self._zeros), True)

    def _check_reference(
        self, inputs: TickInputs, choice: _Choice, reference: GateReference
    ) -> _Checked | None:
        """The checks of the reference about to be used; None after a stop (STALE_SAMPLE,
        JOINT_SPEED, BARRIER_MARGIN).

        The BLF is only evaluated well inside its domain: stop before the bound. With a
        JointSafety record the margin is the one predicted a horizon ahead (never above the
        current one), so the stop begins while the margin is still positive; the same call
        tests the predicted joint speeds and computes the velocity brake (in the checks'
        outputs).
        """
        t = inputs.t
        age = float(reference.age_s)
        if not choice.startup and age > self.max_age_s + AGE_TOLERANCE_S:
            fault = StaleSample(
                f"human sample age {age:.4f} s > max_age_s = {self.max_age_s:g} s at "
                f"t = {t:.4f} s (newest stamp {reference.newest_stamp_s})"
            )
            self._take(Event.STALE_SAMPLE, t, fault)
            return None
        error = np.subtract(choice.sample.position, inputs.position, out=self._error)
        margin, speed_joint, braking = self.checks.check(error, inputs.qdot)
        if speed_joint >= 0:
            name = self.controller.kinematic.structure.joint_names[speed_joint]
            reason = self.checks.speed_reason(t, inputs.qdot, speed_joint, name)
            self._take(Event.JOINT_SPEED, t, JointSpeedFault(reason))
            return None
        if not margin >= self.settings.barrier_margin_stop:
            self._take(Event.BARRIER_MARGIN, t, self._margin_fault(t, margin, error))
            return None
        return _Checked(braking)

    def _controlled_step(
        self,
        inputs: TickInputs,
        choice: _Choice,
        checked: _Checked,
        reference: GateReference,
        out: SupervisedBuffer,
    ) -> SupervisedBuffer:
        """The controller's command (adaptation only while RUNNING or STARTING), the brake and
        the guard, then the commit: an adaptive step whose torque the guard limited commits
        without adapting (anti-windup). A controller fault stops (CONTROLLER_FAULT)."""
        t, sample = inputs.t, choice.sample
        adapt = self.status.state.mode == Mode.RUNNING
        controller = self.controller
        buffer = out.control
        try:
            measurement = Measurement(t, inputs.q, inputs.qdot, inputs.position, sample)
            controller.compute_into(measurement, buffer)
        except RuntimeFault as exc:  # BarrierViolation included; the state is unchanged
            self._take(Event.CONTROLLER_FAULT, t, exc)
            return self._stopped_step(inputs, float(reference.age_s), out)
        torque = buffer.torque
        braking = checked.braking
        braked = self._braked(torque, braking)
        guarded = self.guard.apply_into(braked, out.guard)
        if braking:
            np.logical_or(guarded.saturated, braked != torque, out=guarded.saturated)
        limited = self._guard_limited = self.counters.count_guard(guarded)
        c = self.counters
        if buffer.damping_squared > 0.0:
            c.singular_steps += 1
        adapted = adapt and not limited
        if adapt and not adapted:
            c.frozen_adaptive_steps += 1
        commit = controller.commit(
            adapted, projection=self.projection if self.projection.active else None
        )
        if commit.projected:
            c.projections += 1
        state = controller.state
        out.controlled = True
        out.min_eigenvalue = float(state.min_eigenvalue[0])
        out.stack_size = int(state.stack_size[0])
        if not choice.startup and reference.newest_stamp_s is not None:
            self.status.last_used_stamp_s = float(reference.newest_stamp_s)
        return self._finish(out, torque, sample, adapted, float(reference.age_s))

    # ------------------------------------------------------------------ re-arm

    def rearm(self, t: float) -> Transition:
        """Re-arms a stopped supervisor (STOPPED -> ARMED); it resumes on the first fresh
        sample stamped after t.

        Clears the gate (queued samples are dropped, stamps <= t become stale: no replay),
        resets the controller's transients (ICL window, previous qdot_r) and keeps holding
        q_stop until fresh data arrives; if none arrives within ``max_age_s``, it stops again
        with a ``SampleTimeout``.

        Args:
            t: Current time [s]: finite, not before the last step (the time of the step it
                precedes, or of the last one).

        Returns:
            The transition taken (REARM).

        Raises:
            InputError: ``t`` not a finite real number or before the last step; the supervisor
                not STOPPED (or already ARMED); no finite robot state to hold (the cause of a
                ``NonFiniteState`` stop is still there). The state is unchanged.
        """
        name = "SafetySupervisor.rearm"
        time = finite_time(t, name)
        status = self.status
        last = status.last_step_time_s
        if last is not None and time < last:
            raise InputError(
                f"{name}: t = {time!r} s is before the last step at t = {last!r} s; re-arm at "
                "the current time (>= the last step's)"
            )
        if not status.state.stopped:
            raise InputError(
                f"{name} at t = {time:.4f} s: the supervisor is {status.state.name} (mode "
                f"{self.mode.name}), not STOPPED or ARMED: only a stopped supervisor can be "
                "re-armed"
            )
        if status.last_finite_q is None or status.q_stop is None:
            raise InputError(f"{name} at t = {time:.4f} s: no finite robot state to resume from")
        self._taken.clear()
        self._take(Event.REARM, time)
        return self._taken[0]

    def stop(self, t: float, reason: str) -> Transition | None:
        """The operator's stop: begins the controlled stop now (an ``OperatorStop`` fault).

        ``safesync live`` calls it on SIGINT/SIGTERM/SIGHUP and keeps stepping the supervisor
        (which then holds q_stop) until the arm has settled, before it writes the data.

        Args:
            t: Current time [s]: finite, not before the last step.
            reason: Why, in words (the fault's reason).

        Returns:
            The transition taken (OPERATOR_STOP), or None when already stopped (STOPPED or
            ARMED: nothing changes).

        Raises:
            InputError: ``t`` not a finite real number or before the last step.
        """
        name = "SafetySupervisor.stop"
        time = finite_time(t, name)
        last = self.status.last_step_time_s
        if last is not None and time < last:
            raise InputError(f"{name}: t = {time!r} s is before the last step at t = {last!r} s")
        if self.status.state.stopped:
            return None
        self._taken.clear()
        self._take(Event.OPERATOR_STOP, time, OperatorStop(f"{reason} at t = {time:.4f} s"))
        return self._taken[0]
