"""Analytic human trajectories: Lissajous curves, circles, ellipses and the paper's circle.

A Lissajous trajectory moves every axis harmonically,

    p_i(t) = c_i + a_i cos(w_i t + phi_i),
    pdot_i(t) = -a_i w_i sin(w_i t + phi_i),
    pddot_i(t) = -a_i w_i^2 cos(w_i t + phi_i),

so its derivatives are exact (no finite differences). Circles and ellipses are Lissajous curves
whose second plane axis has phase phi - pi/2 (cos(x - pi/2) = sin x, to within one rounding of
the argument). The paper (Section V) uses p_h = [0.55 + 0.2 cos 0.5t, 0.25 + 0.2 sin 0.5t]^T,
available as :func:`paper_circle`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from safesync.exceptions import InputError
from safesync.human.trajectory import (
    HumanSample,
    HumanSamples,
    HumanTrajectory,
    checked_time,
    checked_times,
    checked_vector,
)

SUPPORTED_DIMENSIONS = (2, 3)
"""Task-space dimensions an analytic trajectory may have."""


def _per_axis(value: object, name: str, dimension: int) -> np.ndarray:
    """Broadcasts a scalar or a (dimension,) array to a finite (dimension,) float vector."""
    try:
        array = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise InputError(f"{name} must be a number or a vector, got {value!r}") from error
    if array.ndim == 0:
        array = np.full(dimension, float(array))
    return checked_vector(array, name, dimension)


class LissajousTrajectory(HumanTrajectory):
    """p_i(t) = c_i + a_i cos(w_i t + phi_i), i = 0..n-1, with exact derivatives.

    Instances are immutable: the parameters are stored as read-only arrays.
    """

    def __init__(
        self,
        center: object,
        amplitude: object,
        angular_frequency: object,
        phase: object = 0.0,
    ) -> None:
        """Builds the trajectory.

        Args:
            center: c, shape (n,) with n in {2, 3} [m].
            amplitude: a, scalar or shape (n,) [m]; any finite sign (a negative amplitude is a
                phase shift of pi); 0 keeps an axis still.
            angular_frequency: w, scalar or shape (n,) [rad/s]; any finite value.
            phase: phi, scalar or shape (n,) [rad].

        Raises:
            InputError: On a wrong shape, a dimension other than 2 or 3, or a non-finite value.
        """
        center_vector = checked_vector(center, "center")
        dimension = center_vector.shape[0]
        if dimension not in SUPPORTED_DIMENSIONS:
            raise InputError(
                f"center must have 2 or 3 components (a planar or spatial hand position), got "
                f"{dimension}: {center_vector!r}"
            )
        self._center = center_vector
        self._amplitude = _per_axis(amplitude, "amplitude", dimension)
        self._angular_frequency = _per_axis(angular_frequency, "angular_frequency", dimension)
        self._phase = _per_axis(phase, "phase", dimension)
        self._velocity_gain = -(self._amplitude * self._angular_frequency)
        self._acceleration_gain = self._velocity_gain * self._angular_frequency
        for array in (
            self._center,
            self._amplitude,
            self._angular_frequency,
            self._phase,
            self._velocity_gain,
            self._acceleration_gain,
        ):
            array.setflags(write=False)

    @property
    def dimension(self) -> int:
        """Task-space dimension n."""
        return self._center.shape[0]

    @property
    def center(self) -> np.ndarray:
        """c, shape (n,) [m] (read-only)."""
        return self._center

    @property
    def amplitude(self) -> np.ndarray:
        """a, shape (n,) [m] (read-only)."""
        return self._amplitude

    @property
    def angular_frequency(self) -> np.ndarray:
        """w, shape (n,) [rad/s] (read-only)."""
        return self._angular_frequency

    @property
    def phase(self) -> np.ndarray:
        """phi, shape (n,) [rad] (read-only)."""
        return self._phase

    def sample(self, t: float) -> HumanSample:
        """Evaluates p_h, pdot_h and pddot_h at ``t``.

        Args:
            t: Time [s]; any finite value.

        Returns:
            The exact state at ``t`` (new arrays).

        Raises:
            InputError: If ``t`` is not finite.
        """
        time = checked_time(t)
        return HumanSample(time, *self._evaluate(time))

    def samples(self, times: np.ndarray) -> HumanSamples:
        """:meth:`sample` at every time of ``times`` (shape (K,)), by the same function.

        Raises:
            InputError: If a time is not finite.
        """
        array = checked_times(times)
        return HumanSamples(array, *self._evaluate(array[:, np.newaxis]))

    def _evaluate(self, time: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity and acceleration at a time [s] (a float: rows (n,)) or at a
        column of K times (shape (K, 1): rows (K, n)); the same elementwise operations either
        way, so a block row equals the single evaluation bit for bit."""
        argument = self._angular_frequency * time
        argument += self._phase
        cosine = np.cos(argument)
        sine = np.sin(argument, out=argument)
        position = self._amplitude * cosine
        position += self._center
        velocity = self._velocity_gain * sine
        acceleration = np.multiply(self._acceleration_gain, cosine, out=cosine)
        return position, velocity, acceleration

    def __repr__(self) -> str:
        return (
            f"LissajousTrajectory(center={self._center.tolist()}, "
            f"amplitude={self._amplitude.tolist()}, "
            f"angular_frequency={self._angular_frequency.tolist()}, phase={self._phase.tolist()})"
        )


def _untrusted(value: object) -> Any:
    """A user's value as the checks below take it: unpacked or compared, any misfit raises
    the TypeError or ValueError that they turn into an InputError."""
    return value


def _checked_plane(plane: object, dimension: int) -> tuple[int, int]:
    """Validates a pair of distinct axis indices in range(dimension)."""
    valid = f"two distinct axis indices in 0..{dimension - 1}, e.g. (0, 1)"
    try:
        first, second = _untrusted(plane)
    except (TypeError, ValueError) as error:
        raise InputError(f"plane must be {valid}, got {plane!r}") from error
    for axis in (first, second):
        if isinstance(axis, bool) or not isinstance(axis, (int, np.integer)):
            raise InputError(f"plane must be {valid}, got {plane!r}")
        if not 0 <= axis < dimension:
            raise InputError(f"plane must be {valid}, got {plane!r}")
    if first == second:
        raise InputError(f"plane must be {valid}, got {plane!r}")
    return int(first), int(second)


def _checked_positive(value: object, name: str) -> float:
    """Validates a finite, strictly positive scalar."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InputError(f"{name} must be a finite positive number, got {value!r}")
    result = float(value)
    if not (math.isfinite(result) and result > 0.0):
        raise InputError(f"{name} must be a finite positive number, got {value!r}")
    return result


def _checked_scalar(value: object, name: str) -> float:
    """Validates a finite scalar."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InputError(f"{name} must be a finite number, got {value!r}")
    result = float(value)
    if not math.isfinite(result):
        raise InputError(f"{name} must be a finite number, got {value!r}")
    return result


def ellipse(
    center: object,
    semi_axes: object,
    angular_frequency: float,
    phase: float = 0.0,
    plane: tuple[int, int] = (0, 1),
) -> LissajousTrajectory:
    """An ellipse traversed at constant angular rate in the plane of two task axes.

    With (i, j) = ``plane`` and (A, B) = ``semi_axes``:
    p_i = c_i + A cos(w t + phi), p_j = c_j + B sin(w t + phi); the other axes stay at c.
    A positive w runs counter-clockwise from axis i towards axis j.

    Args:
        center: c, shape (n,) with n in {2, 3} [m].
        semi_axes: (A, B), both finite and > 0 [m]; A along ``plane[0]``, B along ``plane[1]``.
        angular_frequency: w [rad/s]; finite, any sign.
        phase: phi [rad].
        plane: The two distinct axis indices (i, j) spanning the ellipse's plane.

    Returns:
        The trajectory.

    Raises:
        InputError: On a bad shape, non-finite value, non-positive semi-axis or bad plane.
    """
    center_vector = checked_vector(center, "center")
    dimension = center_vector.shape[0]
    if dimension not in SUPPORTED_DIMENSIONS:
        raise InputError(f"center must have 2 or 3 components, got {dimension}: {center_vector!r}")
    first_axis, second_axis = _checked_plane(plane, dimension)
    try:
        first_semi_axis, second_semi_axis = _untrusted(semi_axes)
    except (TypeError, ValueError) as error:
        raise InputError(
            f"semi_axes must be a pair (A, B) of lengths [m], got {semi_axes!r}"
        ) from error
    first_semi_axis = _checked_positive(first_semi_axis, "semi_axes[0]")
    second_semi_axis = _checked_positive(second_semi_axis, "semi_axes[1]")
    rate = _checked_scalar(angular_frequency, "angular_frequency")
    start = _checked_scalar(phase, "phase")
    amplitude = np.zeros(dimension)
    frequency = np.zeros(dimension)
    phases = np.zeros(dimension)
    amplitude[first_axis], amplitude[second_axis] = first_semi_axis, second_semi_axis
    frequency[first_axis] = frequency[second_axis] = rate
    phases[first_axis], phases[second_axis] = start, start - 0.5 * math.pi
    return LissajousTrajectory(center_vector, amplitude, frequency, phases)


def circle(
    center: object,
    radius: float,
    angular_frequency: float,
    phase: float = 0.0,
    plane: tuple[int, int] = (0, 1),
) -> LissajousTrajectory:
    """A circle: p_i = c_i + r cos(w t + phi), p_j = c_j + r sin(w t + phi), (i, j) = plane.

    Args:
        center: c, shape (n,) with n in {2, 3} [m].
        radius: r > 0 [m].
        angular_frequency: w [rad/s]; finite, any sign (positive: counter-clockwise i -> j).
        phase: phi [rad].
        plane: The two distinct axis indices (i, j) spanning the circle's plane; the other axis
            (3-D) stays at its center value.

    Returns:
        The trajectory.

    Raises:
        InputError: On a bad shape, non-finite value, non-positive radius or bad plane.
    """
    size = _checked_positive(radius, "radius")
    return ellipse(center, (size, size), angular_frequency, phase, plane)


PAPER_CENTER_M = (0.55, 0.25)
"""Center of the paper's human circle [m] (Section V)."""

PAPER_RADIUS_M = 0.2
"""Radius of the paper's human circle [m]."""

PAPER_ANGULAR_FREQUENCY_RAD_S = 0.5
"""Angular rate of the paper's human circle [rad/s]."""


def paper_circle() -> LissajousTrajectory:
    """The paper's human trajectory p_h(t) = [0.55 + 0.2 cos 0.5t, 0.25 + 0.2 sin 0.5t]^T [m]."""
    return circle(PAPER_CENTER_M, PAPER_RADIUS_M, PAPER_ANGULAR_FREQUENCY_RAD_S)
