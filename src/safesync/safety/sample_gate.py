"""The receiving gate: validated, monotone human samples for the controller.

Human measurements (:class:`~safesync.human.messages.HumanMessage`) come from an untrusted
network: late, out of order, duplicated, lost or corrupted. A :class:`SampleGate` runs in the
controller's process; per control tick it takes the messages that arrived (:meth:`receive`) and
answers the delayed human state p_h(t - T) for the configured delay T (:meth:`reference`).

Rules of :meth:`SampleGate.receive`, per message in arrival order (the first rule that applies):

1. malformed (not a message, a stamp that is not a real number, an array that is not numeric or
   not of shape (n,)): rejected, counted in ``rejected_shape``;
2. a stamp or an array value that is NaN or +-inf: rejected, ``rejected_non_finite``;
3. a stamp later than ``now_s`` (when given; a sender clock ahead, a corrupted stamp):
   rejected, ``rejected_future``, since one such stamp would otherwise make every true sample
   stale;
4. a stamp <= the newest stamp already accepted (within the stamp tolerance 1e-12 relative), or
   <= the ``after_time_s`` of the last :meth:`SampleGate.clear`: stale, ``rejected_stale``. This
   removes duplicates and late (reordered) messages: the gate never uses a sample older than one
   it already used, so the newest accepted stamp never decreases;
5. otherwise accepted and stored by stamp in a :class:`~safesync.human.delay_line.DelayLine`.

Missing derivatives are estimated by backward differences of the accepted samples (a message
without velocity: v_k = (p_k - p_{k-1}) / (t_k - t_{k-1}) with the previously accepted sample;
without acceleration: a_k = (v_k - v_{k-1}) / (t_k - t_{k-1})). The first sample (after
construction or :meth:`SampleGate.clear`) gets zero velocity; an acceleration is only estimated
from two informative velocities (sent, or estimated by a difference), so the zero placeholder of
the first sample never produces a spurious v/dt spike: it gets zero acceleration. Differences
amplify position noise (velocity by sqrt(2) sigma / dt, acceleration by about 2 sigma / dt^2): with
noisy positions, send filtered derivatives. An estimate that overflows is counted as non-finite.

:meth:`SampleGate.reference` at time t with tau = t - T:

* before any accepted sample: ``sample = None``, ``fresh = False``, ``age_s = inf``;
* fresh (the newest accepted stamp >= tau): the delay line's answer, i.e. the cubic Hermite
  interpolation between the accepted samples bracketing tau, bit for bit the stored sample at a
  stamp, or the delay line's ``before_first_sample`` policy before the first stamp;
* not fresh (the data ends before tau): the newest accepted sample held (its position, zero
  velocity and acceleration, ``time == tau``), or with ``extrapolate=True`` extrapolated at
  constant velocity, p_n + v_n (tau - t_n) with velocity v_n and zero acceleration. The gate
  does not limit the extrapolation time: callers stop after a bounded hold (``age_s``).

Freshness needs the data to reach past tau: the sample stamped just after tau arrives at its
stamp plus the true delay and jitter, so tau stays bracketed at every control tick only when
T >= true delay + jitter + 1 / sensor rate. With T equal to the true delay and a sensor slower
than the control loop, the ticks between two samples are holds (not fresh).

``age_s = t - t_n`` is the age of the newest accepted sample on the sender's clock; it includes
the delay, so :meth:`SampleGate.age_exceeded` against ``max_age_s`` (>= T) flags data that stopped
coming. Per message the cost is a few small-vector checks and one ring-buffer push (about 5 us);
per reference one binary search and one interpolation (about 4 us); both O(1) amortized. A
:class:`~safesync.human.messages.HumanMessage` of the step's types (a float stamp, the three
vectors as 1-D float64 C arrays) after the line's first sample takes rules 2 to 5 in one
compiled call (:func:`receive_checked`: the same :func:`admission`,
:func:`~safesync.human.delay_line.ring_push` and :func:`remember` as the Python path; a ring
that must grow, and every other message, take the Python path). What the gate remembers
between messages (the newest stamp, the stale threshold, the newest sample's position and
velocity, the counts by verdict) lives in arrays (:class:`GateMemory`) both paths write, so
that a compiled caller (the supervisor's steady tick) can receive a message in its own call.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
from numba import njit
from numba.extending import register_jitable

from safesync.compiled import entry_point
from safesync.exceptions import InputError
from safesync.human.delay_line import (
    PUSHED,
    DelayLine,
    HumanSampleBuffer,
    packed_samples,
    ring_push,
    unpacked,
)
from safesync.human.messages import HumanMessage
from safesync.human.trajectory import HumanSample, checked_time, stamp_tolerance
from safesync.safety.finite_check import all_finite3
from safesync.safety.tick_values import is_step_vector

_OK = 0  # a message's verdict, also the index of its count in receive
_NON_FINITE = 1
_SHAPE = 2  # dominates _NON_FINITE when a message has both faults
_FUTURE = 3
_STALE = 4
NOT_PUSHED = 5  # (the compiled push: the ring must grow, the Python path stores it)

VERDICTS = ("accepted", "rejected_non_finite", "rejected_shape", "rejected_future",
            "rejected_stale")  # fmt: skip
"""The counters of :attr:`GateMemory.counts`, by verdict (``_OK``, ``_NON_FINITE``, ...)."""

_NEWEST, _THRESHOLD = 0, 1  # the entries of GateMemory.stamps

_Fields = tuple[float, np.ndarray, np.ndarray | None, np.ndarray | None]
"""A checked message's (stamp [s], p [m], v [m/s] or None, a [m/s^2] or None)."""

_StepFields = tuple[float, np.ndarray, np.ndarray, np.ndarray]
"""A message of the step's types: (stamp [s], p [m], v [m/s], a [m/s^2]), 1-D float64 C."""


class GateMemory(NamedTuple):
    """What a :class:`SampleGate` remembers between messages, in arrays both of its receive
    paths write (the compiled one, :func:`receive_checked`, and the Python one).

    Attributes:
        stamps: (2,) float64: the newest accepted stamp and the stale threshold [s] (NaN:
            none, since construction or the last ``clear`` for the newest stamp).
        last_position: (n,) the newest accepted sample's position p [m] (meaningful with a
            newest stamp).
        last_velocity: (n,) its velocity [m/s] (sent, estimated, or the first sample's zero).
        informative: (1,) bool: whether that velocity is informative (sent, or a difference).
        counts: (5,) int64: messages since construction by verdict, in the order of
            :data:`VERDICTS`.
    """

    stamps: np.ndarray
    last_position: np.ndarray
    last_velocity: np.ndarray
    informative: np.ndarray
    counts: np.ndarray

    @classmethod
    def empty(cls, dimension: int) -> GateMemory:
        """A memory with nothing accepted, cleared or counted."""
        return cls(
            np.full(2, np.nan), np.zeros(dimension), np.zeros(dimension), np.zeros(1, bool),
            np.zeros(len(VERDICTS), np.int64),
        )  # fmt: skip


def _stamp(value: float) -> float | None:
    """A stamp of :attr:`GateMemory.stamps` as a float [s], or None for its NaN (none)."""
    return None if math.isnan(value) else float(value)


class ReceiveReport(NamedTuple):
    """What one :meth:`SampleGate.receive` call did with its messages.

    Attributes:
        accepted: Messages accepted and stored.
        rejected_non_finite: Messages with a NaN/inf stamp, position, velocity or acceleration.
        rejected_shape: Malformed messages (wrong type or shape).
        rejected_stale: Messages not newer than the newest accepted stamp (duplicates,
            reordered or replayed messages) or than the last ``clear`` time.
        rejected_future: Messages stamped after ``now_s`` (0 when ``now_s`` is not given).
        newest_stamp_s: The newest accepted stamp after the call [s] (``None`` if none).
    """

    accepted: int
    rejected_non_finite: int
    rejected_shape: int
    rejected_stale: int
    rejected_future: int
    newest_stamp_s: float | None

    @property
    def rejected(self) -> int:
        """All rejected messages of the call."""
        return (
            self.rejected_non_finite
            + self.rejected_shape
            + self.rejected_stale
            + self.rejected_future
        )


class GateReference(NamedTuple):
    """The delayed human state the controller should use at time t.

    Attributes:
        sample: The human state at tau = t - T (``time`` is tau, or the stored stamp at a
            stamp), finite; ``None`` before any sample was accepted (since construction or the
            last ``clear``).
        fresh: Whether the newest accepted stamp is >= tau: the sample is data (interpolated or
            stored), not a hold or an extrapolation.
        age_s: t - newest accepted stamp [s] (``inf`` before any sample).
        newest_stamp_s: The newest accepted stamp [s] (``None`` before any sample).
    """

    sample: HumanSample | None
    fresh: bool
    age_s: float
    newest_stamp_s: float | None


def _vector(value: object, dimension: int) -> tuple[np.ndarray | None, int]:
    """The value as a float64 (n,) array and a status code (no copy when it already is one)."""
    if type(value) is np.ndarray and value.dtype == np.float64:
        array = value
    else:
        if isinstance(value, np.ndarray) and value.dtype.kind not in "fiu":
            return None, _SHAPE
        try:
            array = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError):
            return None, _SHAPE
    if array.shape != (dimension,):
        return None, _SHAPE
    if not all(map(math.isfinite, array.tolist())):  # 5x faster than np.isfinite for n <= 6
        return None, _NON_FINITE
    return array, _OK


def _difference(new: np.ndarray, old: np.ndarray, step: float) -> np.ndarray | None:
    """(new - old) / step as a new array, ``None`` if it overflows.

    Python float arithmetic overflows to inf silently (no numpy RuntimeWarning) and is faster
    than numpy for n <= 6.
    """
    values = [(a - b) / step for a, b in zip(new.tolist(), old.tolist(), strict=True)]
    if not all(map(math.isfinite, values)):
        return None
    return np.array(values)


@register_jitable
def covers(newest_stamp_s: float, tau: float) -> bool:
    """Whether data stamped up to ``newest_stamp_s`` [s] covers tau = t - T [s] (within the
    stamp tolerance): the rule of a fresh reference (:meth:`SampleGate.reference_into`; also
    called from the supervisor's compiled steady tick)."""
    return tau <= newest_stamp_s + stamp_tolerance(newest_stamp_s)


@register_jitable
def future_limit_of(now_s: float) -> float:
    """The latest stamp [s] a message received at ``now_s`` [s] may carry (rule 3: now_s plus
    its stamp tolerance; the Python path and the supervisor's compiled steady tick alike)."""
    return now_s + stamp_tolerance(now_s)


@register_jitable
def admission(stamp: float, future_limit: float, threshold: float) -> int:
    """Rules 3 and 4 of :meth:`SampleGate.receive` for a well-formed finite stamp [s]:
    ``_FUTURE`` after ``future_limit`` (now_s plus its tolerance, inf without now_s),
    ``_STALE`` at or before ``threshold``, the stale threshold of :attr:`GateMemory.stamps`
    (within its tolerance; NaN: nothing accepted or cleared yet), else ``_OK`` (the Python
    path and the compiled push alike)."""
    if stamp > future_limit:
        return _FUTURE
    if not math.isnan(threshold) and stamp <= threshold + stamp_tolerance(threshold):
        return _STALE
    return _OK


@register_jitable
def remember(memory, stamp, position, velocity, informative):
    """The gate's memory of the sample just pushed (the newest stamp, the stale threshold, the
    last position and velocity for the next derivative estimates): the one body of both
    receive paths (the Python path calls it as a Python function)."""
    memory.stamps[_NEWEST] = stamp
    memory.stamps[_THRESHOLD] = stamp
    memory.last_position[:] = position
    memory.last_velocity[:] = velocity
    memory.informative[0] = informative


@njit(cache=True)
def receive_checked(  # pragma: no cover - compiled
    stamp, position, velocity, acceleration, future_limit, memory, packed_table, ring,
    capacity_s,
):  # fmt: skip
    """Rules 2 to 5 of :meth:`SampleGate.receive` for a message of the step's types (a float
    stamp, the three vectors given, 1-D float64 C arrays of the gate's dimension) in one call:
    the verdict, counted in ``memory.counts`` (``_OK``: pushed into the ring,
    :func:`~safesync.human.delay_line.ring_push`, and remembered, :func:`remember`), or
    ``NOT_PUSHED`` when the ring must grow (nothing stored or counted: the Python path
    stores it). Also called from the supervisor's compiled steady tick."""
    if not (math.isfinite(stamp) and all_finite3(position, velocity, acceleration)):
        memory.counts[_NON_FINITE] += 1
        return _NON_FINITE
    verdict = admission(stamp, future_limit, memory.stamps[_THRESHOLD])
    if verdict != _OK:
        memory.counts[verdict] += 1
        return verdict
    table = unpacked(packed_table)
    pushed = ring_push(table, ring, capacity_s, stamp, position, velocity, acceleration)
    if pushed != PUSHED:
        return NOT_PUSHED
    remember(memory, stamp, position, velocity, True)
    memory.counts[_OK] += 1
    return _OK


_RECEIVE_CHECKED = []


def _receive_checked():
    """:func:`receive_checked` resolved once for its argument types (they do not depend on the
    dimension)."""
    if not _RECEIVE_CHECKED:
        vector = np.zeros(1)
        _RECEIVE_CHECKED.append(
            entry_point(receive_checked, 0.0, vector, vector, vector, 0.0,
                        GateMemory.empty(1), packed_samples(2, 1), np.zeros(2, dtype=np.int64),
                        1.0)  # fmt: skip
        )
    return _RECEIVE_CHECKED[0]


def _positive_duration(value: object, name: str, allow_infinite: bool) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InputError(f"{name} must be a number of seconds, got {value!r}")
    result = float(value)
    if math.isnan(result) or result <= 0.0 or (math.isinf(result) and not allow_infinite):
        bound = "> 0 (inf allowed)" if allow_infinite else "finite and > 0"
        raise InputError(f"{name} must be {bound} [s], got {value!r}")
    return result


class SampleGate:
    """Validates incoming human messages and serves p_h(t - T) from the accepted ones.

    See the module docstring for the acceptance rules, the derivative estimates and the
    reference semantics. Counters are cumulative since construction (``clear`` keeps them).
    """

    def __init__(
        self,
        dimension: int,
        delay_s: float,
        max_age_s: float,
        capacity_s: float = 2.0,
        before_first_sample: str = "hold",
        extrapolate: bool = False,
    ) -> None:
        """Creates an empty gate.

        Args:
            dimension: Task-space dimension n >= 1.
            delay_s: The configured delay T >= 0 [s] the controller assumes (may differ from
                the channel's true delay).
            max_age_s: The largest acceptable sample age [s], >= ``delay_s`` and > 0
                (``inf`` disables the check); see :meth:`age_exceeded`.
            capacity_s: History kept behind the newest accepted stamp [s], >= ``delay_s``.
            before_first_sample: The delay line's policy for tau before the first accepted
                stamp, ``"hold"`` (first position at rest) or ``"first_sample"``.
            extrapolate: When the data ends before tau, extrapolate the newest sample at
                constant velocity instead of holding it.

        Raises:
            InputError: On a bad dimension, delay, age limit, capacity or policy.
        """
        self._line = DelayLine(delay_s, dimension, capacity_s, before_first_sample)
        self._dimension = self._line.dimension
        self._delay_s = self._line.delay_s
        max_age = _positive_duration(max_age_s, "max_age_s", allow_infinite=True)
        if max_age < self._delay_s:
            raise InputError(
                f"max_age_s = {max_age_s!r} s must be >= delay_s = {delay_s!r} s: a sample's "
                "age includes the delay, so a smaller limit faults on every sample"
            )
        self._max_age_s = max_age
        if not isinstance(extrapolate, (bool, np.bool_)):
            raise InputError(f"extrapolate must be a bool, got {extrapolate!r}")
        self._extrapolate = bool(extrapolate)
        self._zeros = np.zeros(self._dimension)
        self._zeros.flags.writeable = False
        self._query = HumanSampleBuffer(self._dimension)
        """The gate's own query buffer (:meth:`reference` copies its sample out)."""
        self.memory = GateMemory.empty(self._dimension)
        """What the gate remembers between messages (:class:`GateMemory`; its arrays are
        never replaced: a compiled caller may hold them)."""
        self._forget()

    def _forget(self) -> None:
        self._line.reset()
        self.memory.stamps[_NEWEST] = math.nan
        self.memory.informative[0] = False

    def _newest(self) -> float | None:
        return _stamp(self.memory.stamps[_NEWEST])

    def _threshold(self) -> float | None:
        return _stamp(self.memory.stamps[_THRESHOLD])

    # ------------------------------------------------------------------ properties

    @property
    def dimension(self) -> int:
        """Task-space dimension n."""
        return self._dimension

    @property
    def delay_s(self) -> float:
        """The configured delay T [s]."""
        return self._delay_s

    @property
    def max_age_s(self) -> float:
        """The age limit [s] of :meth:`age_exceeded`."""
        return self._max_age_s

    @property
    def capacity_s(self) -> float:
        """History kept behind the newest accepted stamp [s]."""
        return self._line.capacity_s

    @property
    def before_first_sample(self) -> str:
        """The delay line's pre-data policy."""
        return self._line.before_first_sample

    @property
    def extrapolate(self) -> bool:
        """Whether a missing tail is extrapolated (else held)."""
        return self._extrapolate

    @property
    def newest_stamp_s(self) -> float | None:
        """The newest accepted stamp [s] since construction or the last clear (or ``None``)."""
        return self._newest()

    @property
    def stale_threshold_s(self) -> float | None:
        """Stamps <= this [s] are rejected as stale (``None``: nothing accepted or cleared)."""
        return self._threshold()

    @property
    def size(self) -> int:
        """Accepted samples currently retained."""
        return self._line.size

    @property
    def accepted(self) -> int:
        """Messages accepted since construction."""
        return int(self.memory.counts[_OK])

    @property
    def rejected_non_finite(self) -> int:
        """Messages rejected for a NaN/inf value since construction."""
        return int(self.memory.counts[_NON_FINITE])

    @property
    def rejected_shape(self) -> int:
        """Malformed messages rejected since construction."""
        return int(self.memory.counts[_SHAPE])

    @property
    def rejected_stale(self) -> int:
        """Stale (duplicate, reordered, replayed) messages rejected since construction."""
        return int(self.memory.counts[_STALE])

    @property
    def rejected_future(self) -> int:
        """Messages stamped after ``now_s`` rejected since construction."""
        return int(self.memory.counts[_FUTURE])

    # ------------------------------------------------------------------ receiving

    def _classify(self, message: object) -> tuple[int, _Fields | None]:
        """Status code and (stamp, p, v, a) of a message (v, a may be ``None``)."""
        untrusted: Any = message  # duck-typed: a misfit is a _SHAPE rejection
        try:
            stamp = untrusted.stamp_s
            position = untrusted.position
            velocity = untrusted.velocity
            acceleration = untrusted.acceleration
        except AttributeError:
            return _SHAPE, None
        if isinstance(stamp, bool) or not isinstance(stamp, (int, float, np.integer, np.floating)):
            return _SHAPE, None
        dimension = self._dimension
        position, worst = _vector(position, dimension)
        if velocity is not None:
            velocity, status = _vector(velocity, dimension)
            worst = max(worst, status)
        if acceleration is not None:
            acceleration, status = _vector(acceleration, dimension)
            worst = max(worst, status)
        if worst != _OK or position is None:  # (None only with a status other than _OK)
            return worst, None
        stamp = float(stamp)

        if not math.isfinite(stamp):
            return _NON_FINITE, None
        return _OK, (stamp, position, velocity, acceleration)

    def receive(self, messages: Sequence[object], now_s: float | None = None) -> ReceiveReport:
        """Validates the messages in arrival order and stores the accepted ones.

        Args:
            messages: The messages that arrived since the previous call, in arrival order
                (:class:`~safesync.human.messages.HumanMessage` or anything with its fields:
                the gate trusts no type; a misfit is counted in ``rejected_shape``).
            now_s: The receiver's current time [s] on the sender's clock (the simulation time);
                when given, messages stamped later (beyond the stamp tolerance) are rejected as
                ``rejected_future``. Pass it whenever the clocks are shared.

        Returns:
            The per-call counts (see :class:`ReceiveReport`).

        Raises:
            InputError: If ``now_s`` is given and not a finite number.
        """
        now = None if now_s is None else checked_time(now_s, "now_s")
        future_limit = math.inf if now is None else future_limit_of(now)
        counts = [0, 0, 0, 0, 0]  # by verdict: accepted, non-finite, shape, future, stale
        for message in messages:
            verdict = self._receive_compiled(message, future_limit)  # (counted by the call)
            if verdict is None:
                verdict = self._receive_one(message, future_limit)
                self.memory.counts[verdict] += 1
            counts[verdict] += 1
        accepted, non_finite, shape, future, stale = counts
        return ReceiveReport(accepted, non_finite, shape, stale, future, self._newest())

    def _receive_one(self, message: object, future_limit: float) -> int:
        """The verdict of one message (rules 1 to 5); an accepted one is stored."""
        status, fields = self._classify(message)
        if fields is None:  # rejected: _SHAPE dominates _NON_FINITE
            return status
        stamp, position, velocity, acceleration = fields
        verdict = admission(stamp, future_limit, self.memory.stamps[_THRESHOLD])
        if verdict != _OK:
            return verdict
        return _OK if self._store(stamp, position, velocity, acceleration) else _NON_FINITE

    def step_fields(self, message: object) -> _StepFields | None:
        """(stamp, p, v, a) of a :class:`~safesync.human.messages.HumanMessage` of the step's
        types (a float stamp, the three vectors 1-D float64 C arrays of the gate's dimension):
        a message :func:`receive_checked` may take; None for any other message."""
        if type(message) is not HumanMessage:
            return None
        stamp, position, velocity, acceleration = message
        m = self._dimension
        if type(stamp) is not float or not (
            is_step_vector(position, m) and is_step_vector(velocity, m)
            and is_step_vector(acceleration, m)
        ):  # fmt: skip
            return None
        return stamp, position, velocity, acceleration

    def _receive_compiled(self, message: object, future_limit: float) -> int | None:
        """:meth:`_receive_one` in one compiled call (:func:`receive_checked`, which counts
        the verdict) for a message of :meth:`step_fields` after the line's first sample; None
        (nothing done or counted) for any other message, or a ring that must grow."""
        fields = self.step_fields(message)
        line = self._line.push_arguments()
        if fields is None or line is None:
            return None
        verdict = _receive_checked()(*fields, future_limit, self.memory, *line)
        return None if verdict == NOT_PUSHED else verdict

    def _store(
        self,
        stamp: float,
        position: np.ndarray,
        velocity: np.ndarray | None,
        acceleration: np.ndarray | None,
    ) -> bool:
        """Completes the derivatives and pushes the sample; False if an estimate overflowed."""
        previous, memory = self._newest(), self.memory
        last_position, last_velocity = memory.last_position, memory.last_velocity  # with newest
        velocity_informative = True
        if velocity is None:
            if previous is None:
                velocity = self._zeros
                velocity_informative = False
            else:
                velocity = _difference(position, last_position, stamp - previous)
                if velocity is None:
                    return False
        if acceleration is None:
            if previous is None or not (velocity_informative and memory.informative[0]):
                acceleration = self._zeros
            else:
                acceleration = _difference(velocity, last_velocity, stamp - previous)
                if acceleration is None:
                    return False
        # Validated above (shape, finite, stamp newer than the newest): the trusted push path.
        self._line._push_checked(stamp, position, velocity, acceleration)
        remember(memory, stamp, position, velocity, velocity_informative)
        return True

    def clear(self, after_time_s: float) -> None:
        """Forgets every stored sample; afterwards stamps <= ``after_time_s`` are stale.

        For a re-arm after a stop: no queued sample is replayed, the first sample accepted
        afterwards starts a new history (zero derivative estimates, the delay line's
        pre-data policy). The stale threshold never moves back: it becomes the larger of
        ``after_time_s`` and the newest stamp accepted so far. Counters are kept.

        Args:
            after_time_s: Stamps at or before this time [s] are rejected from now on.

        Raises:
            InputError: If ``after_time_s`` is not finite.
        """
        after = checked_time(after_time_s, "after_time_s")
        threshold = self._threshold()
        self.memory.stamps[_THRESHOLD] = after if threshold is None else max(threshold, after)
        self._forget()

    # ------------------------------------------------------------------ serving

    def reference(self, t: float) -> GateReference:
        """The human state the controller should use at time t (see the module docstring).

        A wrapper over :meth:`reference_into` with the gate's own query buffer, whose sample
        it copies (new arrays every call: the sample outlives the next query).

        Args:
            t: Current time t [s].

        Returns:
            The sample at tau = t - T with its freshness and age.

        Raises:
            InputError: If ``t`` is not finite.
        """
        reference = self.reference_into(t, self._query)
        sample = reference.sample
        if sample is None:
            return reference
        copied = HumanSample(
            sample.time, sample.position.copy(), sample.velocity.copy(),
            sample.acceleration.copy(),
        )  # fmt: skip
        return GateReference(copied, reference.fresh, reference.age_s, reference.newest_stamp_s)

    def new_buffer(self) -> HumanSampleBuffer:
        """A :class:`~safesync.human.delay_line.HumanSampleBuffer` of this gate's dimension,
        for :meth:`reference_into` (allocate it once, outside the control loop)."""
        return HumanSampleBuffer(self._dimension)

    def reference_into(self, t: float, buffer: HumanSampleBuffer) -> GateReference:
        """:meth:`reference` into a buffer the caller owns: the delay line's answer is one
        compiled call (:meth:`~safesync.human.delay_line.DelayLine.at_into`) and no NumPy
        array is allocated on the data and hold paths (the same answers bit for bit).

        Args:
            t: Current time t [s].
            buffer: From :meth:`new_buffer`.

        Returns:
            As :meth:`reference`; the sample's arrays are the buffer's (``buffer.position``,
            ...), overwritten by the next call into it.

        Raises:
            InputError: If ``t`` is not finite, or ``buffer`` is not a
                :class:`~safesync.human.delay_line.HumanSampleBuffer` of this dimension.
        """
        if type(buffer) is not HumanSampleBuffer or buffer.dimension != self._dimension:
            raise InputError(
                f"buffer: expected a HumanSampleBuffer of dimension {self._dimension} "
                f"(SampleGate.new_buffer()), got {buffer!r}"
            )
        time = t if type(t) is float and math.isfinite(t) else checked_time(t)
        newest = self._newest()
        if newest is None:
            return GateReference(None, False, math.inf, None)
        tau = time - self._delay_s
        age = time - newest
        line = self._line
        if covers(newest, tau):
            try:
                return GateReference(line.at_into(tau, buffer), True, age, newest)
            except InputError:
                # tau older than the retained history: only after stamps far ahead of t (a
                # sender clock ahead; pass now_s to receive) or a query back in time. That data
                # is gone: hold the oldest retained position and report it as not fresh.
                oldest_time = line.oldest_time
                if oldest_time is None:  # nothing retained: cannot be after a sample
                    raise
                oldest = line.at_into(oldest_time, buffer)
                oldest.velocity[:] = 0.0
                oldest.acceleration[:] = 0.0
                held = HumanSample(tau, oldest.position, oldest.velocity, oldest.acceleration)
                return GateReference(held, False, age, newest)
        memory = self.memory
        velocity, last_position = memory.last_velocity, memory.last_position  # set with newest
        if self._extrapolate:
            position = np.multiply(velocity, tau - newest, out=buffer.position)
            position += last_position

            if np.isfinite(position).all():
                buffer.velocity[:] = velocity
                buffer.acceleration[:] = 0.0
                return GateReference(
                    HumanSample(tau, position, buffer.velocity, buffer.acceleration),
                    False,
                    age,
                    newest,
                )
        return GateReference(line.at_into(tau, buffer), False, age, newest)

    def query_arguments(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool] | None:
        """What a fresh :meth:`reference_into` reads besides :attr:`memory`, for the
        supervisor's compiled steady tick: :meth:`DelayLine.query_arguments
        <safesync.human.delay_line.DelayLine.query_arguments>` (None before any sample: the
        line is empty exactly when there is no newest stamp). The arrays are the gate's own
        (a push that grows the ring replaces them): ask again per tick."""
        return self._line.query_arguments()

    def age_exceeded(self, reference: GateReference) -> bool:
        """Whether a reference's sample age is beyond ``max_age_s`` (always true without data)."""
        return reference.age_s > self._max_age_s

    def __repr__(self) -> str:
        return (
            f"SampleGate(dimension={self._dimension}, delay_s={self._delay_s!r}, "
            f"max_age_s={self._max_age_s!r}, capacity_s={self.capacity_s!r}, "
            f"before_first_sample={self.before_first_sample!r}, "
            f"extrapolate={self._extrapolate!r})"
        )
