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
        self._table = empty_samples(slots, self._dimension)
        self._times, self._positions, self._velocities, self._accelerations = self._table
        self._head = 0
        self._count = 0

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
        return self._count

    def __len__(self) -> int:
        return self._count

    @property
    def first_time(self) -> float | None:
        """Stamp of the first sample ever pushed [s] (``None`` when empty)."""
        return None if self._first is None else self._first.time

    @property
    def oldest_time(self) -> float | None:
        """Stamp of the oldest retained sample [s] (``None`` when empty)."""
        return None if self._count == 0 else float(self._times[self._head])

    @property
    def newest_time(self) -> float | None:
        """Stamp of the newest sample [s] (``None`` when empty)."""
        if self._count == 0:
            return None
        return float(self._times[(self._head + self._count - 1) % self._times.shape[0]])

    def reset(self) -> None:
        """Forgets every sample (including the first one)."""
        self._head = 0
        self._count = 0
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
        """:meth:`push` after validation (also the path of trusted, already valid sources)."""
        slots = self._times.shape[0]
        if self._count:
            newest = float(self._times[(self._head + self._count - 1) % slots])
            if time <= newest + stamp_tolerance(newest):
                raise InputError(
                    f"sample.time = {time!r} s must be greater than the newest stored time "
                    f"{newest!r} s (out-of-order or duplicate samples are not supported)"
                )
            horizon = time - self._capacity_s
            while self._count >= 2 and self._times[(self._head + 1) % slots] <= horizon:
                self._head = (self._head + 1) % slots
                self._count -= 1
            if self._count == slots:
                self._grow()
                slots = self._times.shape[0]
        else:
            self._head = 0
        if self._first is None:
            self._first = HumanSample(time, position.copy(), velocity.copy(), acceleration.copy())
            self._first_row = HumanSamples(
                np.array([time]), position[np.newaxis].copy(), velocity[np.newaxis].copy(),
                acceleration[np.newaxis].copy(),
            )  # fmt: skip
        slot = (self._head + self._count) % slots
        self._times[slot] = time
        self._positions[slot] = position
        self._velocities[slot] = velocity
        self._accelerations[slot] = acceleration
        self._count += 1

    def _grow(self) -> None:
        slots = self._times.shape[0]
        order = (self._head + np.arange(self._count)) % slots
        arrays = (self._times, self._positions, self._velocities, self._accelerations)
        count = self._count
        self._allocate(2 * slots)
        for new, old in zip(
            (self._times, self._positions, self._velocities, self._accelerations),
            arrays,
            strict=True,
        ):
            new[:count] = old[order]
        self._count = count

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
        unavailable = samples_at(
            self._table, self._head, self._count, self._first_row, self._policy == "hold",
            np.array([tau]), out,
        )  # fmt: skip
        if unavailable != UNAVAILABLE_NONE:
            oldest = float(self._times[self._head])
            raise InputError(
                f"time {tau!r} s is older than the retained history (oldest sample "
                f"{oldest!r} s, capacity_s = {self._capacity_s!r} s); increase capacity_s"
            )
        return out.row(0)

    def __repr__(self) -> str:
        return (
            f"DelayLine(delay_s={self._delay_s!r}, dimension={self._dimension}, "
            f"capacity_s={self._capacity_s!r}, before_first_sample={self._policy!r}, "
            f"size={self._count})"
        )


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
        self._next_tick = self._first_tick
        self._start_time_s = start
        history = delay + 4.0 * period if capacity_s is None else capacity_s
        self._line = DelayLine(delay, trajectory.dimension, history, before_first_sample)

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

    def delayed(self, t: float) -> HumanSample:
        """The delayed human state p_h(t - T), pdot_h(t - T), pddot_h(t - T).

        Args:
            t: Current time t [s].

        Returns:
            The delay line's answer after feeding it up to t - T (see :class:`DelayLine`).

        Raises:
            InputError: If ``t`` is not finite or t - T is older than the retained history.
        """
        time = checked_time(t)
        tau = time - self._line.delay_s
        last_needed = max(math.floor(tau / self._sample_period_s) + 1, self._first_tick)
        while self._next_tick <= last_needed:
            # The trajectory's samples are valid by construction (finite, right shape, ticks
            # strictly increasing): skip the per-sample validation of the public push.
            sample = self._trajectory.sample(self.tick_time(self._next_tick))
            self._line._push_checked(
                sample.time, sample.position, sample.velocity, sample.acceleration
            )
            self._next_tick += 1
        return self._line._at(tau)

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
