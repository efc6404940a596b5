"""The delay line: the human state p_h(t - T) the robot sees T seconds late.

The paper's controller only has the delayed human state p_h(t_T) = p_h(t - T) with its
derivatives (Section III). A :class:`DelayLine` stores timestamped :class:`HumanSample` s as they
are produced and answers ``delayed(t)`` = the human state at t - T by evaluating its history
with the shared, compiled rule of :func:`safesync.human.sample_rule.samples_at` (cubic Hermite
position using the stored velocities; linear velocity and acceleration). When t - T is a
stored stamp (within 1e-12 s relative, see :func:`safesync.human.trajectory.same_stamp`) the stored
sample is returned bit for bit.

:class:`DelayedSource` feeds a delay line from a :class:`HumanTrajectory` on demand, at exact
multiples of a sample period, for simulation; :meth:`DelayedSource.delayed_samples` gives the
same answers for a whole block of times at once (the same rule on the same grid samples).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numba.extending import register_jitable

from safesync.compiled import entry_point
from safesync.exceptions import InputError, RuntimeFault
from safesync.human.sample_rule import UNAVAILABLE_NONE, empty_samples, samples_at
from safesync.human.trajectory import (
    HumanSample,
    HumanSamples,
    HumanTrajectory,
    checked_time,
    checked_times,
    checked_vector,
    stamp_tolerance,
)

BEFORE_FIRST_SAMPLE_POLICIES = ("hold", "first_sample")
"""Valid values of ``before_first_sample`` (see :class:`DelayLine`)."""

_INITIAL_SLOTS = 64

PUSHED = 0
"""What :func:`ring_push` returns when the sample was stored."""
RING_FULL = 1
"""What :func:`ring_push` returns when the ring must grow first (nothing stored; the samples
that fell out of the history were dropped)."""
OUT_OF_ORDER = 2
"""What :func:`ring_push` returns for a sample not newer than the newest (nothing changed)."""

FED = -1
"""What :func:`feed_and_query` returns when every due tick was pushed and ``out`` written."""
NEED_BLOCK = -2
"""What :func:`feed_and_query` returns when the block of trajectory samples ran out."""
NEED_ROOM = -3
"""What :func:`feed_and_query` returns when the ring is full (grow it and call again)."""
BAD_TIME = -4
"""What :func:`feed_and_query` returns for a time that is not finite or beyond the tick range."""

_TICK_RANGE = 2.0**62
"""|t - T| / h beyond this has no int64 tick (:func:`feed_and_query` refuses it)."""

SOURCE_BLOCK_TICKS = 1024
"""Trajectory samples a :class:`DelayedSource` evaluates at once for
:meth:`~DelayedSource.delayed_into` (the trajectory's block form, bit for bit its per-sample
form)."""


def packed_samples(rows: int, dimension: int) -> np.ndarray:
    """Storage for ``rows`` samples packed in one array, (rows, 1 + 3 n): per row the stamp,
    then position, velocity and acceleration (:func:`unpacked` gives the record of views)."""
    return np.zeros((rows, 1 + 3 * dimension))


@register_jitable
def unpacked(packed):
    """The :class:`~safesync.human.trajectory.HumanSamples` of views of a packed table (the
    record the rule :func:`~safesync.human.sample_rule.samples_at` reads; one array to pass to
    a compiled call instead of four)."""
    n = (packed.shape[1] - 1) // 3
    return HumanSamples(
        packed[:, 0], packed[:, 1 : 1 + n], packed[:, 1 + n : 1 + 2 * n],
        packed[:, 1 + 2 * n : 1 + 3 * n],
    )  # fmt: skip


@njit(cache=True)
def ring_push(table, ring, capacity_s, time, position, velocity, acceleration):
    """Appends a sample to the ring buffer of a :class:`DelayLine` (the one body of
    :meth:`DelayLine.push` and of the delayed source's feed).

    Logical sample i lives in slot (head + i) mod slots, ``ring = [head, count]``. Before the
    sample is stored, the samples no longer needed are dropped: a sample is kept while the
    next one is newer than ``time - capacity_s``.

    Returns:
        ``PUSHED``; ``RING_FULL`` (grow the table and push again); ``OUT_OF_ORDER`` when
        ``time`` is not after the newest stamp by more than its tolerance (nothing changed).
    """
    slots = table.time.shape[0]
    head, count = ring[0], ring[1]
    if count:
        newest = table.time[(head + count - 1) % slots]
        if time <= newest + stamp_tolerance(newest):
            return OUT_OF_ORDER
        horizon = time - capacity_s
        while count >= 2 and table.time[(head + 1) % slots] <= horizon:
            head = (head + 1) % slots
            count -= 1
        ring[0], ring[1] = head, count
        if count == slots:
            return RING_FULL
    else:
        head = 0
        ring[0] = 0
    slot = (head + count) % slots
    table.time[slot] = time
    table.position[slot] = position
    table.velocity[slot] = velocity
    table.acceleration[slot] = acceleration
    ring[1] = count + 1
    return PUSHED


@njit(cache=True)
def feed_and_query(packed_table, ring, capacity_s, packed_block, block_first_tick, next_tick,
                   packed_first, hold_before_first, delay_s, period_s, first_tick, t,
                   packed_out):  # fmt: skip
    """The delayed source's tick in one call: tau = t - T; the trajectory samples of ticks
    ``next_tick[0]`` .. max(floor(tau / h) + 1, ``first_tick``) pushed from ``block`` (row i:
    tick ``block_first_tick + i``) into the ring (:func:`ring_push`), then the rule
    :func:`~safesync.human.sample_rule.samples_at` at tau into the one row of ``out`` (the
    query time is passed in ``out.time`` itself: ``samples_at`` reads a query before it writes
    its row).

    The four tables arrive packed (:func:`packed_samples`): an argument of a compiled call
    costs its unboxing, about the same for one array as for one field of a record.

    Returns:
        ``FED``, ``NEED_BLOCK`` or ``NEED_ROOM`` (``next_tick`` counts what was pushed; call
        again after refilling the block or growing the ring), ``BAD_TIME``, or the
        ``samples_at`` code of a query older than the retained history (0).
    """
    tau = t - delay_s
    ticks = tau / period_s
    if not abs(ticks) < _TICK_RANGE:  # NaN included
        return BAD_TIME
    last_tick = max(math.floor(ticks) + 1, first_tick)
    table, block = unpacked(packed_table), unpacked(packed_block)
    first, out = unpacked(packed_first), unpacked(packed_out)
    while next_tick[0] <= last_tick:
        row = next_tick[0] - block_first_tick
        if row < 0 or row >= block.time.shape[0]:
            return NEED_BLOCK
        pushed = ring_push(
            table, ring, capacity_s, block.time[row], block.position[row], block.velocity[row],
            block.acceleration[row],
        )  # fmt: skip
        if pushed == RING_FULL:
            return NEED_ROOM
        next_tick[0] += 1
    out.time[0] = tau
    unavailable = samples_at(table, ring[0], ring[1], first, hold_before_first, out.time, out)
    return FED if unavailable == UNAVAILABLE_NONE else unavailable


@njit(cache=True)
def query_packed(packed_table, ring, packed_first, hold_before_first, tau, packed_out):
    """The rule :func:`~safesync.human.sample_rule.samples_at` at one time tau [s] into the one
    row of ``packed_out`` (the query passed in ``out.time`` itself, as in
    :func:`feed_and_query`): :meth:`DelayLine.at_into`, one compiled call on packed tables.

    Returns:
        ``UNAVAILABLE_NONE``, or 0 when tau is older than the retained history (nothing
        written but the query).
    """
    table, first, out = unpacked(packed_table), unpacked(packed_first), unpacked(packed_out)
    out.time[0] = tau
    return samples_at(table, ring[0], ring[1], first, hold_before_first, out.time, out)


def _checked_policy(policy: object) -> str:
    if policy not in BEFORE_FIRST_SAMPLE_POLICIES:
        raise InputError(
            f"before_first_sample must be one of {BEFORE_FIRST_SAMPLE_POLICIES}, got {policy!r}"
        )
    return str(policy)


def _checked_duration(value: object, name: str, allow_zero: bool) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InputError(f"{name} must be a finite number of seconds, got {value!r}")
    result = float(value)
    if not math.isfinite(result) or result < 0.0 or (result == 0.0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise InputError(f"{name} must be finite and {bound} [s], got {value!r}")
    return result


class DelayLine:
    """An interpolating history buffer that returns the human state T seconds in the past.

    Storage is a ring buffer of numpy arrays (time, position, velocity, acceleration): ``push``
    is O(1) amortized and ``delayed`` is a binary search plus one interpolation. On every push
    the samples no longer needed are dropped: a sample is kept while the next one is newer than
    ``newest_time - capacity_s``, so any time in [newest - capacity_s, newest] stays
    interpolable. The storage grows geometrically until it holds ``capacity_s`` of history, then
    stays fixed. The very first sample is always kept aside for the pre-delay policy.

    Where ``tau = t - T`` falls:

    * before the first sample ever pushed, the ``before_first_sample`` policy applies:
      ``"hold"`` (default) returns the first sample's position with zero velocity and
      acceleration, i.e. the robot sees a human at rest at the first known pose until the
      delayed data starts (t < t_first + T); ``"first_sample"`` returns the first sample as
      stored (with its velocity and acceleration), as if the human had been seen moving;
    * at a stored stamp: that sample, bit for bit (its ``time`` is the stored stamp);
    * between two stored samples: the interpolated state with ``time == tau``;
    * after the newest sample (the feed is late): the newest position with zero velocity and
      acceleration, the safe "human stopped" hold; check :attr:`newest_time` to detect this;
    * older than the retained history (but after the first sample): :class:`InputError`, since
      the data was dropped; increase ``capacity_s``.
    """

    def __init__(
        self,
        delay_s: float,
        dimension: int,
        capacity_s: float,
        before_first_sample: str = "hold",
    ) -> None:
        """Creates an empty delay line.

        Args:
            delay_s: The delay T >= 0 [s].
            dimension: Task-space dimension n >= 1 of the samples.
            capacity_s: History kept behind the newest sample [s]; must be >= ``delay_s`` and
                > 0. Queries ``delayed(t)`` with t up to the newest stamp need
                ``capacity_s >= delay_s``; leave a few sample periods of margin for queries at
                slightly earlier times (integrator stages).
            before_first_sample: ``"hold"`` or ``"first_sample"`` (see the class docstring).

        Raises:
            InputError: On a negative or non-finite delay, a capacity below the delay, a bad
                dimension or an unknown policy.
        """
        self._delay_s = _checked_duration(delay_s, "delay_s", allow_zero=True)
        capacity = _checked_duration(capacity_s, "capacity_s", allow_zero=False)
        if capacity < self._delay_s:
            raise InputError(
                f"capacity_s = {capacity_s!r} s must be >= delay_s = {delay_s!r} s, otherwise "
                "the delayed samples are dropped before they are used"
            )
        if isinstance(dimension, bool) or not isinstance(dimension, (int, np.integer)):
            raise InputError(f"dimension must be a positive integer, got {dimension!r}")
        if dimension < 1:
            raise InputError(f"dimension must be a positive integer, got {dimension!r}")
        self._capacity_s = capacity
        self._dimension = int(dimension)
        self._policy = _checked_policy(before_first_sample)
        self._allocate(_INITIAL_SLOTS)
        self._first: HumanSample | None = None

    def _allocate(self, slots: int) -> None:
        self._query_arguments: tuple[np.ndarray, np.ndarray, np.ndarray, bool] | None = None
        self._packed = packed_samples(slots, self._dimension)
        self._table = unpacked(self._packed)
        self._times = self._table.time
        self._ring = np.zeros(2, dtype=np.int64)
        """[head, count]: the slot of the oldest retained sample, and how many are retained."""

    @property
    def delay_s(self) -> float:
        """The delay T [s]."""
        return self._delay_s

    @property
    def dimension(self) -> int:
        """Task-space dimension n."""
        return self._dimension

    @property
    def capacity_s(self) -> float:
        """History kept behind the newest sample [s]."""
        return self._capacity_s

    @property
    def before_first_sample(self) -> str:
        """The pre-delay policy, ``"hold"`` or ``"first_sample"``."""
        return self._policy

    @property
    def size(self) -> int:
        """Number of samples currently retained."""
        return int(self._ring[1])

    def __len__(self) -> int:
        return int(self._ring[1])

    @property
    def first_time(self) -> float | None:
        """Stamp of the first sample ever pushed [s] (``None`` when empty)."""
        return None if self._first is None else self._first.time

    @property
    def oldest_time(self) -> float | None:
        """Stamp of the oldest retained sample [s] (``None`` when empty)."""
        head, count = self._ring
        return None if count == 0 else float(self._times[head])

    @property
    def newest_time(self) -> float | None:
        """Stamp of the newest sample [s] (``None`` when empty)."""
        head, count = self._ring
        if count == 0:
            return None
        return float(self._times[(head + count - 1) % self._times.shape[0]])

    def reset(self) -> None:
        """Forgets every sample (including the first one)."""
        self._ring[:] = 0
        self._first = None

    def push(self, sample: HumanSample) -> None:
        """Appends a sample; its time must exceed the newest stored time.

        Args:
            sample: The human state at ``sample.time`` [s]: position [m], velocity [m/s] and
                acceleration [m/s^2], each of shape (n,). The arrays are copied.

        Raises:
            InputError: If the time is not finite or not greater than the newest stored stamp
                by more than the stamp tolerance (out-of-order samples are not supported), or if
                an array has the wrong shape or holds NaN/inf.
        """
        time = checked_time(sample.time, "sample.time")
        position = checked_vector(sample.position, "sample.position", self._dimension)
        velocity = checked_vector(sample.velocity, "sample.velocity", self._dimension)
        acceleration = checked_vector(sample.acceleration, "sample.acceleration", self._dimension)
        self._push_checked(time, position, velocity, acceleration)

    def _push_checked(
        self, time: float, position: np.ndarray, velocity: np.ndarray, acceleration: np.ndarray
    ) -> None:
        """:meth:`push` after validation (:func:`ring_push`, growing the ring when full)."""
        if self._first is None:
            self._first = HumanSample(time, position.copy(), velocity.copy(), acceleration.copy())
            self._first_packed = packed_samples(1, self._dimension)
            self._query_arguments = None  # (a new first sample's array)
            self._first_row = unpacked(self._first_packed)
            self._first_row.time[0] = time
            self._first_row.position[0] = position
            self._first_row.velocity[0] = velocity
            self._first_row.acceleration[0] = acceleration
        pushed = ring_push(
            self._table, self._ring, self._capacity_s, time, position, velocity, acceleration
        )
        if pushed == RING_FULL:
            self._grow()
            pushed = ring_push(
                self._table, self._ring, self._capacity_s, time, position, velocity, acceleration
            )
        if pushed == OUT_OF_ORDER:
            newest = self.newest_time
            raise InputError(
                f"sample.time = {time!r} s must be greater than the newest stored time "
                f"{newest!r} s (out-of-order or duplicate samples are not supported)"
            )

    def _grow(self) -> None:
        """Doubles the ring's storage, the retained samples moved to slots 0..count-1."""
        slots = self._times.shape[0]
        head, count = (int(v) for v in self._ring)
        order = (head + np.arange(count)) % slots
        old = self._table
        self._allocate(2 * slots)
        for new_field, old_field in zip(self._table, old, strict=True):
            new_field[:count] = old_field[order]
        self._ring[1] = count

    def delayed(self, t: float) -> HumanSample:
        """The human state at t - T (see the class docstring for every case).

        Args:
            t: Current time t [s].

        Returns:
            p_h(t - T) [m], pdot_h(t - T) [m/s], pddot_h(t - T) [m/s^2] (new arrays).

        Raises:
            InputError: If ``t`` is not finite, or t - T is older than the retained history.
            RuntimeFault: If no sample has been pushed yet.
        """
        return self._at(checked_time(t) - self._delay_s)

    def at(self, time: float) -> HumanSample:
        """The stored human state at an absolute time ``time`` [s] (no delay applied).

        Args:
            time: The time tau [s] to evaluate; ``delayed(t)`` is ``at(t - T)``.

        Returns:
            The sample at ``tau`` under the rules of the class docstring (new arrays).

        Raises:
            InputError: If ``time`` is not finite or older than the retained history.
            RuntimeFault: If no sample has been pushed yet.
        """
        return self._at(checked_time(time, "time"))

    def _at(self, tau: float) -> HumanSample:
        if self._first is None:
            raise RuntimeFault("the delay line is empty: push a human sample before querying it")
        out = empty_samples(1, self._dimension)
        head, count = (int(v) for v in self._ring)
        unavailable = samples_at(
            self._table, head, count, self._first_row, self._policy == "hold",
            np.array([tau]), out,
        )  # fmt: skip
        if unavailable != UNAVAILABLE_NONE:
            raise self._unavailable(tau)
        return out.row(0)

    def at_into(self, tau: float, buffer: HumanSampleBuffer) -> HumanSample:
        """:meth:`at` into a buffer the caller owns, for a tau already checked (a finite
        float): one compiled call (:func:`query_packed`), no NumPy array allocated; the same
        answer bit for bit.

        Args:
            tau: The time [s] to evaluate (finite; the caller checked it).
            buffer: A :class:`HumanSampleBuffer` of this line's dimension (the caller's).

        Returns:
            The sample at tau, its arrays the buffer's (``buffer.position``, ...), overwritten
            by the next call into the same buffer.

        Raises:
            InputError: tau older than the retained history.
            RuntimeFault: If no sample has been pushed yet.
        """
        if self._first is None:
            raise RuntimeFault("the delay line is empty: push a human sample before querying it")
        unavailable = _query_packed()(
            self._packed, self._ring, self._first_packed, self._policy == "hold", tau,
            buffer.packed,
        )  # fmt: skip
        if unavailable != UNAVAILABLE_NONE:
            raise self._unavailable(tau)
        return _new_sample(HumanSample, (buffer.times.item(0), *buffer.arrays))

    def query_arguments(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool] | None:
        """What :func:`query_packed` reads of this line, for a caller's own compiled call
        (the supervisor's steady tick): (packed table, ring, packed first sample, hold before
        the first), or None while the line is empty. The arrays are the line's own (a push
        that grows the ring replaces them: ask again per query); the tuple is the same object
        until one of them is replaced, so a caller that holds them may compare it by identity."""
        if self._first is None:
            return None
        arguments = self._query_arguments
        if arguments is None:
            arguments = self._query_arguments = (
                self._packed, self._ring, self._first_packed, self._policy == "hold"
            )
        return arguments

    def push_arguments(self) -> tuple[np.ndarray, np.ndarray, float] | None:
        """What :func:`ring_push` needs of this line, packed, for a caller's own compiled push
        of a checked sample (the sample gate's receive): (packed table, ring, capacity_s [s]),
        or None while the line is empty (its first sample takes :meth:`_push_checked`). The
        arrays are the line's own (growing replaces them: ask again per push)."""
        if self._first is None:
            return None
        return self._packed, self._ring, self._capacity_s

    def _unavailable(self, tau: float) -> InputError:
        """The error of a query older than the retained history."""
        oldest = self.oldest_time
        return InputError(
            f"time {tau!r} s is older than the retained history (oldest sample "
            f"{oldest!r} s, capacity_s = {self._capacity_s!r} s); increase capacity_s"
        )

    def __repr__(self) -> str:
        return (
            f"DelayLine(delay_s={self._delay_s!r}, dimension={self._dimension}, "
            f"capacity_s={self._capacity_s!r}, before_first_sample={self._policy!r}, "
            f"size={self.size})"
        )


class HumanSampleBuffer:
    """The delayed human of one tick, in arrays the caller owns: what
    :meth:`DelayedSource.delayed_into` writes, preallocated once
    (:meth:`DelayedSource.new_buffer`) and **overwritten by the next call**.

    Attributes:
        dimension: Task-space dimension n.
        packed: The answer packed in one array, (1, 1 + 3 n) (:func:`packed_samples`).
        row: The :class:`~safesync.human.trajectory.HumanSamples` of views of ``packed`` the
            compiled rule writes.
        position: p_h(t - T) [m], (n,), a view of ``row``.
        velocity: pdot_h(t - T) [m/s], (n,), a view of ``row``.
        acceleration: pddot_h(t - T) [m/s^2], (n,), a view of ``row``.
        times: The time of the answer [s], (1,) (``row.time``).
        arrays: (position, velocity, acceleration).
    """

    __slots__ = (
        "acceleration", "arrays", "dimension", "packed", "position", "row", "times", "velocity"
    )

    def __init__(self, dimension: int) -> None:
        self.dimension = int(dimension)
        self.packed = packed_samples(1, self.dimension)
        self.row = unpacked(self.packed)
        self.position = self.row.position[0]
        self.velocity = self.row.velocity[0]
        self.acceleration = self.row.acceleration[0]
        self.times = self.row.time
        self.arrays = (self.position, self.velocity, self.acceleration)

    def __repr__(self) -> str:
        return f"HumanSampleBuffer(dimension={self.dimension})"


_new_sample = tuple.__new__
"""Builds a named tuple from a tuple without its Python ``__new__`` (the per-tick answer)."""

_FEED_AND_QUERY = []


_QUERY_PACKED = []


def _query_packed():
    """:func:`query_packed` resolved once for its argument types (they do not depend on the
    dimension)."""
    if not _QUERY_PACKED:
        table = packed_samples(2, 1)
        _QUERY_PACKED.append(
            entry_point(query_packed, table, np.zeros(2, dtype=np.int64), table, True, 0.0, table)
        )
    return _QUERY_PACKED[0]


def _feed_and_query():
    """:func:`feed_and_query` resolved once for its argument types (the types do not depend on
    the dimension): the dispatcher's type look-up of its records costs more than the call."""
    if not _FEED_AND_QUERY:
        table = packed_samples(2, 1)
        ring, tick = np.zeros(2, dtype=np.int64), np.zeros(1, dtype=np.int64)
        _FEED_AND_QUERY.append(
            entry_point(feed_and_query, table, ring, 1.0, table, 0, tick, table, True, 0.0, 1.0, 0,
                        0.0, table)
        )
    return _FEED_AND_QUERY[0]


class DelayedSource:
    """Feeds a :class:`DelayLine` from a :class:`HumanTrajectory`, sampled on a fixed grid.

    Sample k (an integer tick) has the time t_k = k * h exactly as ``float(k) * h``, never an
    accumulated sum, with h = ``sample_period_s``; ticks start at ``ceil(start_time_s / h)``.
    ``delayed(t)`` first pushes every tick up to floor((t - T)/h) + 1, so that t - T is
    bracketed, then queries the line. With T >= h every sample used has t_k <= t, i.e. it
    already happened at time t (with T < h the interpolation looks up to one period ahead,
    harmless in simulation). Ticks are pushed one by one: time is expected to advance in
    control steps, not jump by hours.
    """

    def __init__(
        self,
        trajectory: HumanTrajectory,
        delay_s: float,
        sample_period_s: float,
        before_first_sample: str = "hold",
        *,
        start_time_s: float = 0.0,
        capacity_s: float | None = None,
    ) -> None:
        """Creates the source.

        Args:
            trajectory: The true human trajectory p_h(t).
            delay_s: The delay T >= 0 [s].
            sample_period_s: Sample period h > 0 [s] of the human measurements.
            before_first_sample: Pre-delay policy of the line, ``"hold"`` or ``"first_sample"``.
            start_time_s: Time [s] of the first measurement (rounded up to the tick grid).
            capacity_s: History kept by the line [s]; default T + 4 h.

        Raises:
            InputError: On a bad delay, period, start time, capacity or policy.
        """
        if not isinstance(trajectory, HumanTrajectory):
            raise InputError(f"trajectory must be a HumanTrajectory, got {trajectory!r}")
        period = _checked_duration(sample_period_s, "sample_period_s", allow_zero=False)
        delay = _checked_duration(delay_s, "delay_s", allow_zero=True)
        start = checked_time(start_time_s, "start_time_s")
        self._trajectory = trajectory
        self._sample_period_s = period
        # Smallest k with float(k) * h >= start; the quotient start / h may be off by a rounding.
        first_tick = math.ceil(start / period)
        if float(first_tick - 1) * period >= start:
            first_tick -= 1
        elif float(first_tick) * period < start:
            first_tick += 1
        self._first_tick = first_tick
        self._next_tick = np.full(1, first_tick, dtype=np.int64)
        """The next tick to push into the line."""
        self._block = packed_samples(0, trajectory.dimension)
        self._block_first_tick = first_tick
        self._start_time_s = start
        history = delay + 4.0 * period if capacity_s is None else capacity_s
        self._line = DelayLine(delay, trajectory.dimension, history, before_first_sample)
        line = self._line
        self._dimension, self._delay_s, self._capacity_s = (
            line.dimension, line.delay_s, line.capacity_s
        )  # fmt: skip
        self._hold = line.before_first_sample == "hold"
        self._feed_and_query = _feed_and_query()
        self._arguments: tuple = (None,)

    def fresh(self) -> DelayedSource:
        """A new source of the same trajectory with the same delay, period, policy, start and
        capacity, nothing fed yet: what a look ahead uses so as not to move this one's line."""
        line = self._line
        return DelayedSource(
            self._trajectory,
            line.delay_s,
            self._sample_period_s,
            line.before_first_sample,
            start_time_s=self._start_time_s,
            capacity_s=line.capacity_s,
        )

    @property
    def trajectory(self) -> HumanTrajectory:
        """The true (undelayed) human trajectory."""
        return self._trajectory

    @property
    def delay_line(self) -> DelayLine:
        """The fed delay line."""
        return self._line

    @property
    def delay_s(self) -> float:
        """The delay T [s]."""
        return self._line.delay_s

    @property
    def sample_period_s(self) -> float:
        """Sample period h [s]."""
        return self._sample_period_s

    def tick_time(self, tick: int) -> float:
        """Time [s] of sample ``tick``: ``float(tick) * h``."""
        return float(tick) * self._sample_period_s

    def new_buffer(self) -> HumanSampleBuffer:
        """A :class:`HumanSampleBuffer` of this source's dimension, for :meth:`delayed_into`
        (allocate it once, outside the control loop)."""
        return HumanSampleBuffer(self._line.dimension)

    def delayed(self, t: float) -> HumanSample:
        """The delayed human state p_h(t - T), pdot_h(t - T), pddot_h(t - T).

        A thin wrapper over :meth:`delayed_into` with a new buffer (new arrays every call; the
        own-loop form that allocates nothing per tick is :meth:`delayed_into`).

        Args:
            t: Current time t [s].

        Returns:
            The delay line's answer after feeding it up to t - T (see :class:`DelayLine`).

        Raises:
            InputError: If ``t`` is not finite or t - T is older than the retained history.
        """
        return self.delayed_into(t, self.new_buffer())

    def delayed_into(self, t: float, buffer: HumanSampleBuffer) -> HumanSample:
        """:meth:`delayed` into a buffer the caller owns: one compiled call feeds the line up
        to t - T and evaluates it (:func:`feed_and_query`), and no NumPy array is allocated
        but once per :data:`SOURCE_BLOCK_TICKS` ticks, when the next block of the trajectory
        is evaluated (its block form, bit for bit the per-sample one)::

            reference = source.new_buffer()            # once
            for each tick:
                human = source.delayed_into(t, reference)   # arrays overwritten next tick

        Args:
            t: Current time t [s].
            buffer: From :meth:`new_buffer`.

        Returns:
            p_h(t - T), pdot_h(t - T), pddot_h(t - T) as a :class:`HumanSample` whose arrays
            are the buffer's (``buffer.position``, ...), overwritten by the next call.

        Raises:
            InputError: ``t`` not finite, t - T older than the retained history, or
                ``buffer`` not a :class:`HumanSampleBuffer` of this source's dimension.
        """
        if type(buffer) is not HumanSampleBuffer or buffer.dimension != self._dimension:
            raise InputError(
                f"buffer: expected a HumanSampleBuffer of dimension {self._dimension} "
                f"(DelayedSource.new_buffer()), got {buffer!r}"
            )
        if type(t) is not float:
            t = checked_time(t)
        arguments = self._arguments
        if arguments[0] is not self._line._packed or self._line._first is None:
            checked_time(t)  # before the first sample is pushed: a bad t changes nothing
            arguments = self._refresh_arguments()
        code = self._feed_and_query(*arguments, t, buffer.packed)
        if code != FED:
            self._feed_slowly(code, t, buffer)
        return _new_sample(HumanSample, (buffer.times.item(0), *buffer.arrays))

    def _refresh_arguments(self) -> tuple:
        """The leading arguments of :func:`feed_and_query` (the line's table, ring and first
        sample, the block and the tick), kept between ticks and refreshed when one of them is
        replaced (the first sample pushed, a new block, the ring grown)."""
        line = self._line
        if line._first is None:
            self._push_first_tick()
        self._arguments = (
            line._packed, line._ring, self._capacity_s, self._block, self._block_first_tick,
            self._next_tick, line._first_packed, self._hold, self._delay_s,
            self._sample_period_s, self._first_tick,
        )  # fmt: skip
        return self._arguments

    def _feed_slowly(self, code: int, t: float, buffer: HumanSampleBuffer) -> None:
        """The rest of :meth:`delayed_into` after a call that needed a new block of the
        trajectory or a larger ring (or found the query older than the retained history)."""
        line = self._line
        while code != FED:
            if code == NEED_BLOCK:
                self._evaluate_block(int(self._next_tick[0]))
            elif code == NEED_ROOM:
                line._grow()
            elif code == BAD_TIME:
                checked_time(t)  # not finite: its InputError
                raise InputError(f"t = {t!r} s is beyond the range of the source's ticks")
            else:
                raise line._unavailable(t - self._delay_s)
            code = self._feed_and_query(*self._refresh_arguments(), t, buffer.packed)

    def _evaluate_block(self, first_tick: int) -> None:
        """The trajectory's samples at the next :data:`SOURCE_BLOCK_TICKS` ticks from
        ``first_tick``, in its block form (:meth:`HumanTrajectory.samples`: bit for bit
        :meth:`HumanTrajectory.sample` at ``float(k) * h``)."""
        ticks = first_tick + np.arange(SOURCE_BLOCK_TICKS, dtype=np.int64)
        samples = self._trajectory.samples(ticks.astype(np.float64) * self._sample_period_s)
        self._block = packed_samples(SOURCE_BLOCK_TICKS, self._dimension)
        for packed_field, field in zip(unpacked(self._block), samples, strict=True):
            packed_field[:] = field
        self._block_first_tick = first_tick

    def _push_first_tick(self) -> None:
        """The first tick's sample into the empty line (it keeps the first sample aside)."""
        tick = int(self._next_tick[0])
        row = tick - self._block_first_tick
        if not 0 <= row < self._block.shape[0]:
            self._evaluate_block(tick)
            row = 0
        block = unpacked(self._block)
        self._line._push_checked(
            float(block.time[row]), block.position[row], block.velocity[row],
            block.acceleration[row],
        )  # fmt: skip
        self._next_tick[0] = tick + 1

    def delayed_samples(self, times: np.ndarray) -> HumanSamples:
        """:meth:`delayed` at every time of a block (the block form, without feeding the line).

        Row k equals ``delayed(times[k])`` bit for bit: the same rule
        (:func:`~safesync.human.sample_rule.samples_at`) on the same grid samples (the
        trajectory's :meth:`~safesync.human.trajectory.HumanTrajectory.samples` at the ticks
        that bracket each t_k - T). Nothing is stored between calls, so blocks may come in any
        order and memory is O(K): this is how a simulation precomputes the reference of an
        open-loop human (``safesync.simulation.human_reference``).

        Args:
            times: Current times t_k [s], shape (K,).

        Returns:
            p_h(t_k - T), pdot_h(t_k - T), pddot_h(t_k - T) (new arrays).

        Raises:
            InputError: If a time is not finite.
        """
        taus = checked_times(times) - self._line.delay_s
        period = self._sample_period_s
        # Ticks bracketing each tau (floor(tau / h) may be off by one rounding either way),
        # and the first tick (the pre-delay policy's sample); never before the first tick.
        nearest = np.floor(taus / period)
        ticks = np.unique(np.concatenate([(nearest + offset) for offset in (-1.0, 0.0, 1.0, 2.0)]))
        ticks = np.concatenate([[self._first_tick], ticks[ticks > self._first_tick]])
        table = self._trajectory.samples(ticks * period)
        first = self._trajectory.samples(np.array([self.tick_time(self._first_tick)]))
        out = empty_samples(taus.shape[0], self._line.dimension)
        samples_at(
            table, 0, ticks.shape[0], first, self._line.before_first_sample == "hold", taus, out
        )  # every query is at or after the table's first stamp or before the first sample
        return out

    def __repr__(self) -> str:
        return (
            f"DelayedSource(trajectory={self._trajectory!r}, delay_s={self.delay_s!r}, "
            f"sample_period_s={self._sample_period_s!r})"
        )
