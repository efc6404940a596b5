"""The safety supervisor: the synchronization controller behind guards that never let go.

A :class:`SafetySupervisor` wraps the paper's controller
(:class:`~safesync.control.synchronization_controller.SynchronizationController`) for a real
measurement channel: the human samples arrive as timestamped messages through a
:class:`~safesync.safety.sample_gate.SampleGate`, late, jittery, lost, duplicated, reordered
or corrupted. Per control tick :meth:`SafetySupervisor.step` takes (t, q, qdot, p) and the
messages that arrived, and returns a torque that is always finite and inside the torque and
torque-rate limits (:class:`~safesync.safety.torque_guard.TorqueGuard`).

Modes (:class:`Mode`):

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

import dataclasses
import enum
import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from safesync.control.projection import EstimateProjection, ParameterBox
from safesync.control.synchronization_controller import (
    Measurement,
    StepDiagnostics,
    SynchronizationController,
)
from safesync.control.validation import float_vector
from safesync.exceptions import BarrierViolation, InputError, RuntimeFault
from safesync.human.trajectory import HumanSample
from safesync.records import FaultRecord
from safesync.safety.joint_safety import JointSafety
from safesync.safety.safety_kernel import SafetyChecks, neutral_parameters
from safesync.safety.torque_guard import GuardedTorque, TorqueGuard, checked_limits
from safesync.settings import setting_rules
from safesync.settings.rules import is_real

#: Default extra sample age [s] allowed beyond the configured delay T (max_age_s = T + this).
DEFAULT_AGE_MARGIN_S = 0.2

#: Rounding allowance [s] of the age check (t - stamp is a difference of two floats).
AGE_TOLERANCE_S = 1e-9


class Mode(enum.IntEnum):
    """Supervisor mode (the integer is what the time series record)."""

    RUNNING = 0
    HOLDING = 1
    STOPPED = 2


class SupervisorFault(RuntimeFault):
    """Base class of the faults the supervisor detects itself."""


class NonFiniteState(SupervisorFault):
    """q, qdot or the measured task position is NaN or inf."""


class SampleTimeout(SupervisorFault):
    """No fresh human sample for more than ``max_hold`` control periods."""


class StaleSample(SupervisorFault):
    """The newest human sample is older (by its stamp) than ``max_age_s``."""


class BarrierMarginFault(BarrierViolation):
    """The delayed error came within ``barrier_margin_stop`` of its barrier bound."""


class JointSpeedFault(SupervisorFault):
    """A joint's speed, predicted one margin horizon ahead, exceeds its velocity limit."""


def _vector_or_scalar(value: float | Sequence[float], size: int, name: str) -> np.ndarray:
    array = np.array(value, dtype=float).reshape(-1)
    if array.size == 1:
        array = np.full(size, float(array[0]))
    if array.shape != (size,) or not np.all(np.isfinite(array)) or np.any(array < 0):
        raise InputError(
            f"safety.{name}: expected a number or {size} finite numbers >= 0, got "
            f"{np.asarray(value).tolist()}"
        )
    return array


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
        startup_steps: Holding steps before the first sample ever arrived (part of
            ``holding_steps``).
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


class SafetySupervisor:
    """Modes, faults, the controlled stop and re-arm around the synchronization controller.

    Args:
        controller: The controller (its state advances in place).
        gate: The sample gate (a :class:`~safesync.safety.sample_gate.SampleGate` or an object
            with the same ``receive``/``reference``/``clear`` interface and counters).
        settings: Safety settings.
        torque_limits: Per-joint torque limits [N m] actually applied (the URDF effort limits
            or ``settings.torque_limits``; see :func:`resolve_torque_limits`).

    Raises:
        InputError: Inconsistent sizes or settings.
    """

    def __init__(
        self,
        controller: SynchronizationController,
        gate: object,
        settings: SafetySettings,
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
        self.delay_s = float(gate.delay_s)  # type: ignore[attr-defined]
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
        self.stop_kp = _vector_or_scalar(settings.stop_kp, n, "stop_kp")
        self.stop_kd = _vector_or_scalar(settings.stop_kd, n, "stop_kd")
        self._fixed_stop = (self.stop_kp.copy(), self.stop_kd.copy())
        for name, box, size, initial in (
            ("zeta_j", settings.zeta_j_box, controller.kinematic.size, controller.state.zeta_j),
            ("zeta_y", settings.zeta_y_box, controller.dynamic.size, controller.state.zeta_y),
        ):
            if box is None:
                continue
            if box.lower.shape != (size,) or box.upper.shape != (size,):
                raise InputError(
                    f"safety.projection.{name}: expected {size} bounds for this robot, got "
                    f"{box.lower.size}"
                )
            if not box.contains(initial):
                raise InputError(
                    f"safety.projection.{name}: the initial estimate {initial.tolist()} is not "
                    "inside the box"
                )
        self.projection = EstimateProjection(settings.zeta_j_box, settings.zeta_y_box)
        self.counters = SupervisorCounters()
        self.faults: list[FaultRecord] = []
        self.mode = Mode.RUNNING
        self._fault: FaultRecord | None = None
        self._armed = False
        self._armed_at = 0.0
        self._start_time: float | None = None
        self._start_position: np.ndarray | None = None
        self._seen_data = False
        self._holds = 0
        self._last_used_stamp: float | None = None
        self._last_finite_q: np.ndarray | None = None
        self._q_stop: np.ndarray | None = None
        self._gravity_regressor = np.empty((n, controller.dynamic.size))
        self._zeros = np.zeros(n)
        self._nan_torque = np.full(n, np.nan)

    # ------------------------------------------------------------------ state

    @property
    def fault(self) -> FaultRecord | None:
        """The fault of the current stop (None unless STOPPED)."""
        return self._fault if self.mode == Mode.STOPPED else None

    @property
    def armed(self) -> bool:
        """Whether a stopped supervisor was re-armed and waits for fresh data."""
        return self._armed

    @property
    def q_stop(self) -> np.ndarray | None:
        """The joint position held by the current stop (None unless STOPPED)."""
        return None if self._q_stop is None else self._q_stop.copy()

    # ------------------------------------------------------------------ helpers

    def _joint_error(self, target: np.ndarray, q: np.ndarray) -> np.ndarray:
        """target (-) q per joint [rad] (wrapped to (-pi, pi] for continuous joints)."""
        if self._simple_q:
            return target - q
        error = np.empty(self._n)
        for i, k in enumerate(self._idx_q):
            if self._continuous[i]:
                angle = math.atan2(target[k + 1], target[k]) - math.atan2(q[k + 1], q[k])
                error[i] = math.remainder(angle, 2.0 * math.pi)
            else:
                error[i] = target[k] - q[k]
        return error

    def _stop_torque(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """tau = G-hat(q) + Kp (q_stop - q) - Kd qdot (NaN if q is not finite); G-hat the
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
        torque += self.stop_kp * self._joint_error(self._q_stop, q)
        torque -= self.stop_kd * qdot
        return torque

    def _enter_stop(self, t: float, error: RuntimeFault) -> None:
        record = FaultRecord(type(error).__name__, str(error), float(t))
        self.faults.append(record)
        self._fault = record
        self.mode = Mode.STOPPED
        self._armed = False
        self._holds = 0
        self.checks.reset()
        self.counters.stops += 1
        last = self._last_finite_q
        self._q_stop = None if last is None else last.copy()
        self._design_stop()

    def _design_stop(self) -> None:
        """The critically damped stop gains at q_stop (the fixed gains without a nominal model)."""
        gains = None
        if self.joint_safety is not None and self._q_stop is not None:
            gains = self.joint_safety.stop_gains(self._q_stop)
        self.stop_kp, self.stop_kd = self._fixed_stop if gains is None else (gains.kp, gains.kd)

    def _speed_fault(self, t: float, qdot: np.ndarray, joint: int) -> JointSpeedFault:
        """The fault of a joint whose predicted speed (in the checks' outputs) is over the limit."""
        p = self.checks.parameters
        predicted = self.checks.outputs.predicted_speed[joint]
        name = self.controller.kinematic.structure.joint_names[joint]
        return JointSpeedFault(
            f"joint {name!r} predicted at {predicted:.4g} rad/s in "
            f"{p.speed_horizon_s:.3g} s, above {p.speed_stop_fraction:g} of its velocity limit "
            f"{p.velocity_limits[joint]:.4g} rad/s (now {qdot[joint]:.4g} rad/s) at t = {t:.4f} s"
        )

    def _braked(self, torque: np.ndarray, engaged: bool) -> np.ndarray:
        """torque - b, the velocity brake the checks wrote (:mod:`safesync.safety.velocity_guard`),
        or the torque itself when the brake is not engaged."""
        return torque - self.checks.outputs.brake if engaged else torque

    def _sync_gate_counters(self) -> None:
        gate, c = self.gate, self.counters
        c.accepted = int(gate.accepted)  # type: ignore[attr-defined]
        c.rejected_non_finite = int(gate.rejected_non_finite)  # type: ignore[attr-defined]
        c.rejected_shape = int(gate.rejected_shape)  # type: ignore[attr-defined]
        c.rejected_stale = int(gate.rejected_stale)  # type: ignore[attr-defined]
        c.rejected_future = int(getattr(gate, "rejected_future", 0))

    def _count_guard(self, guarded: GuardedTorque) -> None:
        c = self.counters
        if guarded.saturated.any():
            c.saturated_steps += 1
        if guarded.rate_limited.any():
            c.rate_limited_steps += 1
        if guarded.non_finite.any():
            c.non_finite_torques += 1

    def _output(
        self,
        mode: Mode,
        guarded: GuardedTorque,
        unguarded: np.ndarray,
        diagnostics: StepDiagnostics | None,
        reference: HumanSample | None,
        adapted: bool,
        age: float,
        used: float | None,
    ) -> SupervisedOutput:
        c = self.counters
        if mode == Mode.RUNNING:
            c.running_steps += 1
        elif mode == Mode.HOLDING:
            c.holding_steps += 1
        else:
            c.stopped_steps += 1
        return SupervisedOutput(
            guarded.torque,
            mode,
            self.fault,
            diagnostics,
            c.snapshot(),
            reference,
            unguarded,
            guarded,
            adapted,
            age,
            used,
        )

    def _stopped_step(
        self, t: float, q: np.ndarray, qdot: np.ndarray, age: float, fresh: bool
    ) -> SupervisedOutput:
        if self._q_stop is None and np.isfinite(q).all():
            self._q_stop = np.array(q, dtype=float)
            self._design_stop()
        unguarded = self._stop_torque(q, qdot) if self._q_stop is not None else self._nan_torque
        guarded = self.guard.apply(self._braked(unguarded, self.checks.brake(qdot)))
        self._count_guard(guarded)
        self.counters.steps += 1
        return self._output(
            Mode.STOPPED, guarded, unguarded, None, None, False, age, self._last_used_stamp
        )

    # ------------------------------------------------------------------ the step

    def _checked_inputs(self, t, q, qdot, position, messages):
        """The inputs of :meth:`step` as floats and float vectors of the robot's sizes, before
        anything (Pinocchio included) sees them."""
        if not is_real(t):
            raise InputError(f"SafetySupervisor.step: t must be a real number [s], got {t!r}")
        structure = self.controller.kinematic.structure
        m = len(self.controller.kinematic.task_axes)
        q = float_vector(q, "SafetySupervisor.step: q", structure.nq)
        qdot = float_vector(qdot, "SafetySupervisor.step: qdot", self._n)
        position = float_vector(position, "SafetySupervisor.step: position", m)
        if isinstance(messages, (str, bytes)) or not isinstance(messages, Sequence):
            raise InputError(
                "SafetySupervisor.step: messages must be a sequence of HumanMessage (a list, "
                f"possibly empty), got {messages!r}"
            )
        return float(t), q, qdot, position, messages

    def step(
        self,
        t: float,
        q: np.ndarray,
        qdot: np.ndarray,
        position: np.ndarray,
        messages: Sequence[object] = (),
    ) -> SupervisedOutput:
        """One supervised control tick.

        Args:
            t: Time [s] (non-decreasing between calls).
            q: Joint configuration (Pinocchio layout).
            qdot: Joint velocities [rad/s].
            position: Measured task position p(t) [m].
            messages: The human messages that arrived since the previous tick (unvalidated).

        Returns:
            The guarded torque and what happened (see :class:`SupervisedOutput`).

        Raises:
            InputError: ``t`` not a real number, ``q``, ``qdot`` or ``position`` not numeric
                vectors of the robot's sizes, ``messages`` not a sequence; the supervisor's
                state is unchanged (NaN/inf values are not errors: they stop the arm as a
                ``NonFiniteState`` fault).
        """
        t, q, qdot, position, messages = self._checked_inputs(t, q, qdot, position, messages)
        self.gate.receive(messages, now_s=t)  # type: ignore[attr-defined]
        self._sync_gate_counters()
        finite_state = bool(
            np.isfinite(q).all() and np.isfinite(qdot).all() and np.isfinite(position).all()
        )
        if finite_state:
            if self._last_finite_q is None:
                self._last_finite_q = q.copy()
            else:
                self._last_finite_q[:] = q
        if self._start_time is None:
            self._start_time = t
            if finite_state:
                self._start_position = position.copy()
        reference = self.gate.reference(t)  # type: ignore[attr-defined]
        age = float(reference.age_s)

        if self.mode != Mode.STOPPED and not finite_state:
            self._enter_stop(
                t,
                NonFiniteState(
                    f"non-finite robot state at t = {t:.4f} s (q = {q.tolist()}, "
                    f"qdot = {qdot.tolist()})"
                ),
            )
        if self.mode == Mode.STOPPED:
            if self._armed and finite_state:
                if reference.fresh and reference.sample is not None:
                    self._armed = False
                    self.mode = Mode.RUNNING
                    self._q_stop = None
                    self._fault = None
                    self._holds = 0
                elif t - self._armed_at > self.max_age_s:
                    self._armed = False
                    self._enter_stop(
                        t,
                        SampleTimeout(
                            f"no fresh human sample within max_age_s = {self.max_age_s:g} s "
                            f"of the re-arm at t = {self._armed_at:.4f} s"
                        ),
                    )
            if self.mode == Mode.STOPPED:
                return self._stopped_step(t, q, qdot, age, reference.fresh)

        # Choose the reference: fresh data, a held/extrapolated sample, or the start pose.
        sample = reference.sample
        startup = False
        if sample is None:
            if self._seen_data or self._start_position is None:
                self._enter_stop(t, SampleTimeout(f"no human sample at t = {t:.4f} s"))
                return self._stopped_step(t, q, qdot, age, False)
            waited = t - self._start_time
            if waited > self.max_age_s:
                self._enter_stop(
                    t,
                    SampleTimeout(
                        f"no human sample received within max_age_s = {self.max_age_s:g} s of "
                        f"the start (t = {t:.4f} s)"
                    ),
                )
                return self._stopped_step(t, q, qdot, age, False)
            startup = True
            sample = HumanSample(t, self._start_position.copy(), self._zeros, self._zeros)
            fresh = True
        else:
            self._seen_data = True
            fresh = bool(reference.fresh)
            newest = reference.newest_stamp_s
            last = self._last_used_stamp
            if last is not None and newest is not None and newest < last:
                fresh = False  # the gate guarantees this never happens
            if not (
                np.isfinite(sample.position).all()
                and np.isfinite(sample.velocity).all()
                and np.isfinite(sample.acceleration).all()
            ):
                fresh = False  # defensive: the gate only serves finite samples
                sample = HumanSample(t, np.array(position, dtype=float), self._zeros, self._zeros)
        if fresh:
            self._holds = 0
            mode = Mode.RUNNING
            if startup:
                self.counters.startup_steps += 1
        else:
            self._holds += 1
            if self._holds > self.settings.max_hold:
                self._enter_stop(
                    t,
                    SampleTimeout(
                        f"no fresh human sample for {self._holds} control periods "
                        f"(max_hold = {self.settings.max_hold}) at t = {t:.4f} s"
                    ),
                )
                return self._stopped_step(t, q, qdot, age, False)
            c = self.counters
            c.max_consecutive_holds = max(c.max_consecutive_holds, self._holds)
            mode = Mode.HOLDING
        if not startup and age > self.max_age_s + AGE_TOLERANCE_S:
            self._enter_stop(
                t,
                StaleSample(
                    f"human sample age {age:.4f} s > max_age_s = {self.max_age_s:g} s at "
                    f"t = {t:.4f} s (newest stamp {reference.newest_stamp_s})"
                ),
            )
            return self._stopped_step(t, q, qdot, age, False)

        # The BLF is only evaluated well inside its domain: stop before the bound. With a
        # JointSafety record the margin is the one predicted a horizon ahead (never above the
        # current one), so the stop begins while the margin is still positive; the same call
        # tests the predicted joint speeds and computes the velocity brake.
        error = np.ascontiguousarray(sample.position - position, dtype=np.float64)
        margin, speed_joint, braking = self.checks.check(error, qdot)
        if speed_joint >= 0:
            self._enter_stop(t, self._speed_fault(t, qdot, speed_joint))
            return self._stopped_step(t, q, qdot, age, False)
        if not margin >= self.settings.barrier_margin_stop:
            what = "barrier margin" if self.joint_safety is None else "predicted barrier margin"
            with np.errstate(invalid="ignore", divide="ignore"):
                axis = int(np.argmax(np.abs(error) / self.bounds))
            self._enter_stop(
                t,
                BarrierMarginFault(
                    f"{what} {margin:.4g} < barrier_margin_stop = "
                    f"{self.settings.barrier_margin_stop:g} at t = {t:.4f} s on axis {axis}: "
                    f"|e_pT| = {abs(error[axis]):.6g} m, k_m = {self.bounds[axis]:.6g} m"
                ),
            )
            return self._stopped_step(t, q, qdot, age, False)

        # The controller's command (adaptation only while running), the guard, then the commit:
        # an adaptive step whose torque the guard limited commits without adapting.
        adapt = mode == Mode.RUNNING
        controller = self.controller
        try:
            out = controller.compute(Measurement(t, q, qdot, position, sample))
        except RuntimeFault as exc:  # BarrierViolation included; the state is unchanged
            self._enter_stop(t, exc)
            return self._stopped_step(t, q, qdot, age, False)
        braked = self._braked(out.torque, braking)
        guarded = self.guard.apply(braked)
        if braking:
            guarded = guarded._replace(saturated=guarded.saturated | (braked != out.torque))
        self._count_guard(guarded)
        c = self.counters
        if out.diagnostics.damping_squared > 0.0:
            c.singular_steps += 1
        adapted = adapt and not guarded.limited
        if adapt and not adapted:
            c.frozen_adaptive_steps += 1
        commit = controller.commit(
            adapted, projection=self.projection if self.projection.active else None
        )
        if commit.projected:
            c.projections += 1
        state = controller.state
        diagnostics = out.diagnostics._replace(
            min_eigenvalue=float(state.min_eigenvalue[0]), stack_size=int(state.stack_size[0])
        )
        if not startup and reference.newest_stamp_s is not None:
            self._last_used_stamp = float(reference.newest_stamp_s)
        c.steps += 1
        return self._output(
            mode,
            guarded,
            out.torque,
            diagnostics,
            sample,
            adapted,
            age,
            self._last_used_stamp,
        )

    # ------------------------------------------------------------------ re-arm

    def rearm(self, t: float) -> None:
        """Re-arms a stopped supervisor; it resumes on the first fresh sample stamped after t.

        Clears the gate (queued samples are dropped, stamps <= t become stale: no replay),
        resets the controller's transients (ICL window, previous qdot_r) and keeps holding
        q_stop until fresh data arrives; if none arrives within ``max_age_s``, it stops again
        with a ``SampleTimeout``.

        Args:
            t: Current time [s].

        Raises:
            InputError: If the supervisor is not stopped, or the last robot state was not
                finite (the cause of a ``NonFiniteState`` stop is still there).
        """
        if self.mode != Mode.STOPPED:
            raise InputError(
                f"rearm at t = {t:.4f} s: the supervisor is {self.mode.name}, not STOPPED"
            )
        if self._last_finite_q is None or self._q_stop is None:
            raise InputError(f"rearm at t = {t:.4f} s: no finite robot state to resume from")
        self.gate.clear(t)  # type: ignore[attr-defined]
        self.controller.reset_transients()
        self._armed = True
        self._armed_at = float(t)
        self._holds = 0
        self.counters.rearms += 1


def resolve_torque_limits(settings: SafetySettings, effort: np.ndarray) -> np.ndarray:
    """The torque limits to apply: ``settings.torque_limits`` if given, else the URDF effort.

    Args:
        settings: Safety settings.
        effort: The model's effort limits [N m] (``plant.model.effortLimit``).

    Raises:
        InputError: No usable limit (see :func:`safesync.safety.torque_guard.effort_limits`)
            or a wrong count.
    """
    effort = np.asarray(effort, dtype=float).reshape(-1)
    if settings.torque_limits is None:
        bad = [i for i, x in enumerate(effort) if not (math.isfinite(x) and x > 0)]
        if bad:
            raise InputError(
                f"the robot has no usable effort limit on joint(s) {bad} (URDF effort "
                f"{effort.tolist()}); give safety.torque_limits"
            )
        return effort.copy()
    return checked_limits(settings.torque_limits, effort.size)
