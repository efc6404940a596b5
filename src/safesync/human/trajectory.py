"""The human hand trajectory p_h(t) seen by the controller, and the rule used between samples.

The controller of the paper needs the (delayed) human position p_h, velocity pdot_h and
acceleration pddot_h (the latter through d/dt of eta_T). A :class:`HumanTrajectory` gives all
three at any time as a :class:`HumanSample`.

Sampled sources (a recorded CSV, the delay line) store samples (t_k, p_k, v_k, a_k) and evaluate
them with one shared, compiled rule (:mod:`safesync.human.sample_rule`); between two stored
samples (:func:`safesync.human.sample_rule.interpolate_between_samples`):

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
from numba.extending import register_jitable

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


class HumanSamples(NamedTuple):
    """The human hand state at K times (a block of :class:`HumanSample` rows).

    Attributes:
        time: Times t_k [s] the rows refer to, shape (K,).
        position: p_h(t_k), shape (K, n) [m].
        velocity: pdot_h(t_k), shape (K, n) [m/s].
        acceleration: pddot_h(t_k), shape (K, n) [m/s^2].
    """

    time: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray

    def row(self, k: int) -> HumanSample:
        """Row ``k`` as a :class:`HumanSample` (new arrays)."""
        return HumanSample(
            float(self.time[k]), self.position[k].copy(), self.velocity[k].copy(),
            self.acceleration[k].copy(),
        )  # fmt: skip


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

    def samples(self, times: np.ndarray) -> HumanSamples:
        """Evaluates the trajectory at every time of ``times`` (the block form of :meth:`sample`).

        Row k equals ``sample(times[k])`` bit for bit: this default stacks :meth:`sample`;
        subclasses that evaluate a whole block at once do it with the same function as
        :meth:`sample`.

        Args:
            times: Times [s], shape (K,); any finite values.

        Returns:
            The K states (new arrays).

        Raises:
            InputError: If a time is not finite.
        """
        rows = [self.sample(float(t)) for t in checked_times(times)]
        dimension = self.dimension
        return HumanSamples(
            np.array([row.time for row in rows], dtype=np.float64),
            np.array([row.position for row in rows], dtype=np.float64).reshape(-1, dimension),
            np.array([row.velocity for row in rows], dtype=np.float64).reshape(-1, dimension),
            np.array([row.acceleration for row in rows], dtype=np.float64).reshape(-1, dimension),
        )


def checked_times(value: object, name: str = "times") -> np.ndarray:
    """Returns ``value`` as a finite float64 vector of times [s] (a new array).

    Raises:
        InputError: If ``value`` is not a 1-D numeric array or holds NaN/inf.
    """
    try:
        array = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise InputError(
            f"{name} must be a 1-D array of finite times [s], got {value!r}"
        ) from error
    if array.ndim != 1:
        raise InputError(f"{name} must be a 1-D array of times [s], got shape {array.shape}")
    if not np.isfinite(array).all():
        bad = int(np.flatnonzero(~np.isfinite(array))[0])
        raise InputError(f"{name}[{bad}] must be a finite time [s], got {array[bad]!r}")
    return array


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


@register_jitable
def stamp_tolerance(stamp: float) -> float:
    """Tolerance [s] within which a time equals the stamp ``stamp`` [s] (see module docstring)."""
    return STAMP_RELATIVE_TOLERANCE * max(1.0, abs(stamp))


def same_stamp(time: float, stamp: float) -> bool:
    """Whether ``time`` [s] denotes the stored stamp ``stamp`` [s] (relative tolerance 1e-12)."""
    return abs(time - stamp) <= stamp_tolerance(stamp)
