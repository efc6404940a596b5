"""The human hand trajectory p_h(t) seen by the controller, and the rule used between samples.

The controller of the paper needs the (delayed) human position p_h, velocity pdot_h and
acceleration pddot_h (the latter through d/dt of eta_T). A :class:`HumanTrajectory` gives all
three at any time as a :class:`HumanSample`.

Sampled sources (a recorded CSV, the delay line) store samples (t_k, p_k, v_k, a_k) and evaluate
between two stored samples with one shared rule, :func:`interpolate_between_samples`:

* position: cubic Hermite interpolation using the stored velocities as end slopes, so the
  position is C^1 and exact to O(h^4) for a smooth motion (h the sample spacing);
* velocity and acceleration: linear interpolation of the stored values, exact to O(h^2).

Velocity is deliberately *not* the derivative of the Hermite cubic: the stored velocities are
usually smoother (measured, or estimated by a smoothing spline) than a derivative of positions,
which would amplify position noise by 1/h. At a stored stamp (see :func:`same_stamp`) sampled
sources return the stored sample bit for bit.
"""

from __future__ import annotations

import abc
import math
from typing import NamedTuple

import numpy as np

from safesync.exceptions import InputError

STAMP_RELATIVE_TOLERANCE = 1e-12
"""Two times t, s [s] denote the same stamp when |t - s| <= 1e-12 * max(1 s, |s|)."""


class HumanSample(NamedTuple):
    """The human hand state at one time.

    Attributes:
        time: Time t [s] the state refers to.
        position: p_h(t), shape (n,) [m].
        velocity: pdot_h(t), shape (n,) [m/s].
        acceleration: pddot_h(t), shape (n,) [m/s^2].
    """

    time: float
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray


class HumanTrajectory(abc.ABC):
    """A human hand trajectory p_h(t) in task space, with its first two time derivatives.

    Subclasses are immutable after construction: :meth:`sample` has no side effects, so one
    trajectory can be shared by several simulations.
    """

    @property
    @abc.abstractmethod
    def dimension(self) -> int:
        """Task-space dimension n (2 or 3 for a Cartesian hand position)."""

    @abc.abstractmethod
    def sample(self, t: float) -> HumanSample:
        """Evaluates the trajectory.

        Args:
            t: Time [s]; any finite value.

        Returns:
            The state (p_h(t) [m], pdot_h(t) [m/s], pddot_h(t) [m/s^2]) with ``time == t``.

        Raises:
            InputError: If ``t`` is not a finite real number.
        """


def checked_time(value: object, name: str = "t") -> float:
    """Returns ``value`` as a float after checking that it is a finite real number.

    Args:
        value: The candidate time [s].
        name: Name used in the error message.

    Returns:
        ``float(value)`` [s].

    Raises:
        InputError: If ``value`` is not a real number or is NaN/infinite.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InputError(f"{name} must be a finite real number of seconds, got {value!r}")
    result = float(value)
    if not math.isfinite(result):
        raise InputError(f"{name} must be a finite real number of seconds, got {value!r}")
    return result


def checked_vector(value: object, name: str, length: int | None = None) -> np.ndarray:
    """Returns ``value`` as a finite float64 vector (a new array, never a view of the input).

    Args:
        value: Array-like of shape (length,).
        name: Name used in the error message.
        length: Required length; ``None`` accepts any length >= 1.

    Returns:
        A float64 array of shape (length,).

    Raises:
        InputError: If the value is not numeric, not 1-D, has the wrong length or holds NaN/inf.
    """
    try:
        array = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise InputError(f"{name} must be a numeric vector, got {value!r}") from error
    if array.ndim != 1 or array.size == 0:
        raise InputError(f"{name} must be a non-empty 1-D vector, got shape {array.shape}")
    if length is not None and array.shape[0] != length:
        raise InputError(f"{name} must have shape ({length},), got shape {array.shape}")
    if not np.isfinite(array).all():
        bad = int(np.flatnonzero(~np.isfinite(array))[0])
        raise InputError(f"{name}[{bad}] must be finite, got {array[bad]!r} (in {array!r})")
    return array


def stamp_tolerance(stamp: float) -> float:
    """Tolerance [s] within which a time equals the stamp ``stamp`` [s] (see module docstring)."""
    return STAMP_RELATIVE_TOLERANCE * max(1.0, abs(stamp))


def same_stamp(time: float, stamp: float) -> bool:
    """Whether ``time`` [s] denotes the stored stamp ``stamp`` [s] (relative tolerance 1e-12)."""
    return abs(time - stamp) <= STAMP_RELATIVE_TOLERANCE * max(1.0, abs(stamp))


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
    """Evaluates the shared between-samples rule at ``left_time <= time <= right_time``.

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

    Returns:
        The interpolated sample, with ``time == time`` (new arrays).
    """
    step = right_time - left_time
    s = (time - left_time) / step
    one_minus_s = 1.0 - s
    weight_position = s * s * (3.0 - 2.0 * s)
    weight_left_slope = step * s * one_minus_s * one_minus_s
    weight_right_slope = -step * s * s * one_minus_s
    position = right_position - left_position
    position *= weight_position
    position += left_position
    position += weight_left_slope * left_velocity
    position += weight_right_slope * right_velocity
    velocity = right_velocity - left_velocity
    velocity *= s
    velocity += left_velocity
    acceleration = right_acceleration - left_acceleration
    acceleration *= s
    acceleration += left_acceleration
    return HumanSample(time, position, velocity, acceleration)
