"""What the controller accepts as a measurement (the settings' rules are in
:mod:`safesync.settings.setting_rules`).

:func:`check_measurement` runs at the top of
:meth:`~safesync.control.synchronization_controller.SynchronizationController.step`, before
anything is computed or changed: every array must be real, 1-D, of the robot's size and finite;
the time finite and strictly after the last accepted step; the human stamp finite and not after
the measurement time. A violation raises :class:`MeasurementError` naming the field, with the
controller state unchanged. The compiled step is never reached with a wrong shape or dtype.
"""

from __future__ import annotations

import math
import numbers
from typing import Any, NamedTuple, cast

import numpy as np
from numba import njit

from safesync.exceptions import InputError, MeasurementError
from safesync.settings.rules import is_real, shown


class MeasurementLayout(NamedTuple):
    """The sizes a measurement must have for one robot.

    Attributes:
        nq: Configuration size (Pinocchio layout).
        nv: Velocity size (= number of actuated joints).
        task: Task-space dimension.
    """

    nq: int
    nv: int
    task: int


class StepInputs(NamedTuple):
    """The measurement of one step (all float64, C-contiguous).

    Attributes:
        q: Joint configuration (Pinocchio layout), shape (nq,).
        qdot: Joint velocity [rad/s], shape (n,).
        position: Measured task position p(t) [m], shape (n,).
        human_position: p_h(t - T) [m].
        human_velocity: pdot_h(t - T) [m/s].
        human_acceleration: pddot_h(t - T) [m/s^2].
    """

    q: np.ndarray
    qdot: np.ndarray
    position: np.ndarray
    human_position: np.ndarray
    human_velocity: np.ndarray
    human_acceleration: np.ndarray


class CheckedMeasurement(NamedTuple):
    """A measurement as contiguous float64 arrays, safe to hand to compiled code.

    Attributes:
        time: Measurement time t [s].
        inputs: Its arrays, the compiled step's record.
    """

    time: float
    inputs: StepInputs


_FLOAT64 = np.dtype(np.float64)


def float_vector(value: object, name: str, size: int | None = None) -> np.ndarray:
    """``value`` as a 1-D float64 C array (of ``size`` entries if given), for the validated
    Python wrappers of compiled laws.

    Raises:
        InputError: Not numeric, booleans or complex numbers, not 1-D, or of another size; the
            message names ``name``.
    """
    try:
        given = np.asarray(value)
        array = None if given.dtype.kind in "bc" else np.ascontiguousarray(given, np.float64)
    except (TypeError, ValueError) as error:
        raise InputError(f"{name}: expected a numeric vector, got {value!r}") from error
    if array is None:  # a bool would silently become 0/1, a complex lose its imaginary part
        raise InputError(
            f"{name}: expected a numeric vector of real numbers (int or float), got dtype "
            f"{given.dtype} ({_short(value)})"
        )
    if array.ndim != 1 or (size is not None and array.shape[0] != size):
        expected = "a vector" if size is None else f"{size} values"
        raise InputError(f"{name}: expected {expected}, got shape {array.shape}")
    return array


def _vector(value: object, size: int, field: str) -> np.ndarray:
    if (
        type(value) is np.ndarray
        and value.dtype is _FLOAT64
        and value.shape == (size,)
        and value.strides == (8,)
    ):
        return value  # the fast path: already what the compiled step takes
    try:
        array = np.asarray(value)
    except Exception as exc:  # e.g. a ragged list
        raise MeasurementError(f"measurement {field}: not an array ({exc})") from exc
    if array.dtype.kind not in "iuf":
        raise MeasurementError(
            f"measurement {field}: expected real numbers, got dtype {array.dtype} ({_short(value)})"
        )
    if array.shape != (size,):
        raise MeasurementError(
            f"measurement {field}: expected shape ({size},) for this robot, got shape {array.shape}"
        )
    return np.ascontiguousarray(array, dtype=np.float64)


def _short(value: object) -> str:
    text = shown(value)
    return text if len(text) <= 60 else text[:57] + "..."


@njit(cache=True)
def _first_non_finite(a, b, c, d, e, f):  # pragma: no cover - compiled
    """Index (0..5) of the first array with a non-finite entry, or -1."""
    for index, array in enumerate((a, b, c, d, e, f)):
        for value in array:
            if not math.isfinite(value):
                return index
    return -1


_FIELDS = (
    "q",
    "qdot",
    "position",
    "human.position",
    "human.velocity",
    "human.acceleration",
)


def _time(value: object, field: str) -> float:
    if type(value) is float and math.isfinite(value):
        return value  # the fast path
    if not is_real(value):
        raise MeasurementError(f"measurement {field}: expected a real number, got {_short(value)}")
    number = float(cast("numbers.Real", value))  # is_real: a numbers.Real
    if not math.isfinite(number):
        raise MeasurementError(f"measurement {field}: must be finite, got {shown(number)}")
    return number


STAMP_ALLOWANCE = 1e-9
"""A human stamp may exceed the measurement time by this much relative rounding [s/s]."""


def check_measurement(
    measurement: object, layout: MeasurementLayout, last_time: float
) -> CheckedMeasurement:
    """Checks a measurement before the controller uses it.

    Args:
        measurement: A :class:`~safesync.control.synchronization_controller.Measurement`.
        layout: The robot's sizes.
        last_time: Time of the last accepted step [s] (``-inf`` before the first).

    Returns:
        The measurement as contiguous float64 arrays (no copy when already so).

    Raises:
        MeasurementError: Naming the field: wrong type, dtype or shape; a NaN or inf; a time
            not after ``last_time``; a human stamp after the measurement time.
    """
    untrusted: Any = measurement  # duck-typed: any misfit below is a MeasurementError
    try:
        time, q, qdot, position, human = untrusted

        human_time = human.time
        human_arrays = (human.position, human.velocity, human.acceleration)
    except (TypeError, ValueError, AttributeError) as exc:
        raise MeasurementError(
            "measurement: expected Measurement(time, q, qdot, position, human) with a "
            f"HumanSample(time, position, velocity, acceleration), got {_short(measurement)}"
        ) from exc
    t = _time(time, "time")
    if not t > last_time:
        raise MeasurementError(
            f"measurement time: must increase from step to step, got t = {t!r} s after "
            f"t = {last_time!r} s"
        )
    stamp = _time(human_time, "human.time")
    if stamp > t + STAMP_ALLOWANCE * max(1.0, abs(t)):
        raise MeasurementError(
            f"measurement human.time: the human sample is stamped {stamp!r} s, after the "
            f"measurement time {t!r} s (a sample from the future)"
        )
    m = layout.task
    arrays = (
        _vector(q, layout.nq, "q"),
        _vector(qdot, layout.nv, "qdot"),
        _vector(position, m, "position"),
        _vector(human_arrays[0], m, "human.position"),
        _vector(human_arrays[1], m, "human.velocity"),
        _vector(human_arrays[2], m, "human.acceleration"),
    )
    bad = _first_non_finite(*arrays)
    if bad >= 0:
        raise MeasurementError(
            f"measurement {_FIELDS[bad]}: must be finite, got {shown(arrays[bad])}"
        )
    return CheckedMeasurement(t, StepInputs(*arrays))
