"""The sampled-source rule, compiled: the human state at query times from stamped samples.

Every sampled human source (the delay line, a recorded trajectory, the delayed source of a
simulation, one query at a time or a block of them) evaluates its stored samples
(t_i, p_i, v_i, a_i), i = 0..count-1 with strictly increasing stamps, by this one rule
(:func:`samples_at`), in this order, at each query time tau [s]:

1. before the first sample ever stored (tau < t_first - tol(t_first)): the ``hold`` policy
   gives the first position with zero velocity and acceleration (``time == tau``), the
   ``first_sample`` policy the first sample as stored;
2. at the first sample's stamp (|tau - t_first| <= tol): the first sample as stored;
3. older than the oldest retained sample (by more than its tol): *unavailable* (the caller
   raises, the history was dropped);
4. at or after the newest stamp: the newest sample as stored within tol, beyond it the newest
   position with zero velocity and acceleration (the safe "human stopped" hold);
5. between two stored samples t_0 <= tau < t_1 (binary search): the stored sample when tau is
   within tol of t_0 or t_1, otherwise :func:`interpolate_row` (cubic Hermite position, linear
   velocity and acceleration).

tol(s) = 1e-12 max(1 s, |s|) (:func:`safesync.human.trajectory.stamp_tolerance`). The first
sample is passed apart from the table because a delay line keeps it after it dropped it from
its history. The table may be a ring buffer: logical sample i lives in slot (head + i) mod
slots, so a delay line's storage is evaluated in place; a plain table has head = 0 and
count = its rows.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from safesync.human.trajectory import HumanSample, HumanSamples, stamp_tolerance

UNAVAILABLE_NONE = -1
"""What :func:`samples_at` returns when every query was answered."""


@njit(cache=True)
def interpolate_row(
    time, left_time, right_time, left_position, left_velocity, left_acceleration,
    right_position, right_velocity, right_acceleration, position, velocity, acceleration,
):  # fmt: skip
    """The between-samples rule at ``left_time <= time <= right_time``, into three rows.

    With h = t_1 - t_0 and s = (t - t_0)/h in [0, 1]:

        p(t) = p_0 + s^2 (3 - 2 s) (p_1 - p_0) + h [s (1 - s)^2 v_0 + s^2 (s - 1) v_1]

    (the cubic Hermite form, written so that no basis weight multiplies a large position twice),
    v(t) = v_0 + s (v_1 - v_0) and a(t) = a_0 + s (a_1 - a_0). For a motion with bounded
    derivatives the errors are |p - p_true| <= h^4/384 max|p''''|,
    |v - v_true| <= h^2/8 max|v''| and |a - a_true| <= h^2/8 max|a''|.

    Args:
        time: Evaluation time t [s].
        left_time: Stamp t_0 [s] of the left sample.
        right_time: Stamp t_1 > t_0 [s] of the right sample.
        left_position: p_0, shape (n,) [m].
        left_velocity: v_0, shape (n,) [m/s].
        left_acceleration: a_0, shape (n,) [m/s^2].
        right_position: p_1, shape (n,) [m].
        right_velocity: v_1, shape (n,) [m/s].
        right_acceleration: a_1, shape (n,) [m/s^2].
        position: Out, p(t), shape (n,) [m].
        velocity: Out, v(t), shape (n,) [m/s].
        acceleration: Out, a(t), shape (n,) [m/s^2].
    """
    step = right_time - left_time
    s = (time - left_time) / step
    one_minus_s = 1.0 - s
    weight_position = s * s * (3.0 - 2.0 * s)
    weight_left_slope = step * s * one_minus_s * one_minus_s
    weight_right_slope = -step * s * s * one_minus_s
    for i in range(position.shape[0]):
        p = (right_position[i] - left_position[i]) * weight_position + left_position[i]
        p += weight_left_slope * left_velocity[i]
        position[i] = p + weight_right_slope * right_velocity[i]
        velocity[i] = (right_velocity[i] - left_velocity[i]) * s + left_velocity[i]
        acceleration[i] = (right_acceleration[i] - left_acceleration[i]) * s + left_acceleration[i]


@njit(cache=True)
def _copy_stored(table, slot, out, k):
    """Row ``k`` of ``out`` = sample ``slot`` of ``table``, as stored (its stamp as time)."""
    out.time[k] = table.time[slot]
    out.position[k] = table.position[slot]
    out.velocity[k] = table.velocity[slot]
    out.acceleration[k] = table.acceleration[slot]


@njit(cache=True)
def _copy_at_rest(time, position, out, k):
    """Row ``k`` of ``out`` = the human at rest at ``position`` at ``time``."""
    out.time[k] = time
    out.position[k] = position
    out.velocity[k] = 0.0
    out.acceleration[k] = 0.0


@njit(cache=True)
def samples_at(table, head, count, first, hold_before_first, times, out):
    """The rule of the module docstring at every query time, into ``out``.

    Args:
        table: The stored samples (:class:`~safesync.human.trajectory.HumanSamples` of
            ``slots`` rows, a ring buffer: logical sample i in slot (head + i) mod slots).
        head: Slot of the oldest retained sample.
        count: Retained samples (>= 1).
        first: The first sample ever stored, a one-row ``HumanSamples``.
        hold_before_first: The ``hold`` policy (True) or ``first_sample`` (False).
        times: Query times tau [s], shape (K,).
        out: Out, ``HumanSamples`` of K rows.

    Returns:
        The index of the first query older than the retained history (rule 3; rows from it on
        are not written), or ``UNAVAILABLE_NONE``.
    """
    slots = table.time.shape[0]
    first_time = first.time[0]
    first_tolerance = stamp_tolerance(first_time)
    oldest = table.time[head]
    oldest_tolerance = stamp_tolerance(oldest)
    last = count - 1
    newest_slot = (head + last) % slots
    newest = table.time[newest_slot]
    newest_tolerance = stamp_tolerance(newest)
    for k in range(times.shape[0]):
        tau = times[k]
        if tau < first_time - first_tolerance:
            if hold_before_first:
                _copy_at_rest(tau, first.position[0], out, k)
            else:
                _copy_stored(first, 0, out, k)
            continue
        if tau <= first_time + first_tolerance:
            _copy_stored(first, 0, out, k)
            continue
        if tau < oldest - oldest_tolerance:
            return k
        if tau >= newest - newest_tolerance:
            if tau > newest + newest_tolerance:
                _copy_at_rest(tau, table.position[newest_slot], out, k)
            else:
                _copy_stored(table, newest_slot, out, k)
            continue
        # Last logical index with a stamp <= tau, clipped to [0, last - 1].
        low, high = 0, last
        while low < high:  # invariant: stamp(low - 1) <= tau < stamp(high) (by the checks above)
            middle = (low + high) // 2
            if table.time[(head + middle) % slots] <= tau:
                low = middle + 1
            else:
                high = middle
        left = min(max(low - 1, 0), last - 1)
        left_slot = (head + left) % slots
        right_slot = (left_slot + 1) % slots
        left_time = table.time[left_slot]
        right_time = table.time[right_slot]
        if tau - left_time <= stamp_tolerance(left_time):
            _copy_stored(table, left_slot, out, k)
        elif right_time - tau <= stamp_tolerance(right_time):
            _copy_stored(table, right_slot, out, k)
        else:
            out.time[k] = tau
            interpolate_row(
                tau, left_time, right_time, table.position[left_slot],
                table.velocity[left_slot], table.acceleration[left_slot],
                table.position[right_slot], table.velocity[right_slot],
                table.acceleration[right_slot], out.position[k], out.velocity[k],
                out.acceleration[k],
            )  # fmt: skip
    return UNAVAILABLE_NONE


def interpolate_between_samples(
    time: float,
    left_time: float,
    right_time: float,
    left_position: np.ndarray,
    left_velocity: np.ndarray,
    left_acceleration: np.ndarray,
    right_position: np.ndarray,
    right_velocity: np.ndarray,
    right_acceleration: np.ndarray,
) -> HumanSample:
    """The between-samples rule (:func:`interpolate_row`, whose arguments these are, without
    the three outputs) at ``left_time <= time <= right_time``, for Python callers.

    Returns:
        The interpolated sample, with ``time == time`` (new arrays).
    """
    left_p, left_v, left_a, right_p, right_v, right_a = (
        np.ascontiguousarray(row, dtype=np.float64)
        for row in (left_position, left_velocity, left_acceleration, right_position,
                    right_velocity, right_acceleration)
    )  # fmt: skip
    n = left_p.shape[0]
    position, velocity, acceleration = np.empty(n), np.empty(n), np.empty(n)
    interpolate_row(
        float(time), float(left_time), float(right_time), left_p, left_v, left_a, right_p,
        right_v, right_a, position, velocity, acceleration,
    )  # fmt: skip

    return HumanSample(float(time), position, velocity, acceleration)


def empty_samples(rows: int, dimension: int) -> HumanSamples:
    """Uninitialized :class:`HumanSamples` of ``rows`` rows (an output of :func:`samples_at`)."""
    return HumanSamples(
        np.empty(rows), np.empty((rows, dimension)), np.empty((rows, dimension)),
        np.empty((rows, dimension)),
    )  # fmt: skip
