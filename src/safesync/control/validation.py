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
_UNIT_STRIDE = (8,)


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
    """``value`` as a 1-D float64 C array (the compiled check's type; its length, ``size``, and
    its finiteness are checked by :func:`measurement_refusal`)."""
    if (
        type(value) is np.ndarray
        and value.dtype is _FLOAT64
        and value.ndim == 1
        and value.strides == _UNIT_STRIDE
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
    if array.ndim != 1:
        raise MeasurementError(
            f"measurement {field}: expected shape ({size},) for this robot, got shape {array.shape}"
        )
    return np.ascontiguousarray(array, dtype=np.float64)


def _short(value: object) -> str:
    text = shown(value)
    return text if len(text) <= 60 else text[:57] + "..."


FIELDS = (
    "time",
    "human.time",
    "q",
    "qdot",
    "position",
    "human.position",
    "human.velocity",
    "human.acceleration",
)
"""The fields of a measurement, in the order :func:`measurement_refusal` numbers them."""

REFUSAL_NONE = -1
"""What :func:`measurement_refusal` returns for a measurement it accepts."""
REASON_NON_FINITE = 0
REASON_LENGTH = 1
REASON_ORDER = 2
REASON_FUTURE = 3
REASONS = 4
"""A refusal is ``field * REASONS + reason`` (field: an index into :data:`FIELDS`)."""

STAMP_ALLOWANCE = 1e-9
"""A human stamp may exceed the measurement time by this much relative rounding [s/s]."""


@njit(cache=True)
def _refusal(field, reason):  # pragma: no cover - compiled
    return field * REASONS + reason


@njit(cache=True)
def measurement_refusal(time, human_time, last_time, q, qdot, position, human_position,
                        human_velocity, human_acceleration, nq, nv, task):  # fmt: skip
    """The first rule a measurement breaks, after its types (float times, 1-D float64 C
    arrays) were checked: each time finite, t > ``last_time``, the human stamp not after t
    (within :data:`STAMP_ALLOWANCE`), then every array of its length (nq, nv, then ``task``)
    and every array finite, field by field in the order of :data:`FIELDS`.

    Returns:
        ``field * REASONS + reason`` (``REASON_NON_FINITE``, ``REASON_LENGTH``,
        ``REASON_ORDER``, ``REASON_FUTURE``), or ``REFUSAL_NONE``.
    """
    if not math.isfinite(time):
        return _refusal(0, REASON_NON_FINITE)
    if not time > last_time:
        return _refusal(0, REASON_ORDER)
    if not math.isfinite(human_time):
        return _refusal(1, REASON_NON_FINITE)
    if human_time > time + STAMP_ALLOWANCE * max(1.0, abs(time)):
        return _refusal(1, REASON_FUTURE)
    arrays = (q, qdot, position, human_position, human_velocity, human_acceleration)
    sizes = (nq, nv, task, task, task, task)
    for index in range(6):
        if arrays[index].shape[0] != sizes[index]:
            return _refusal(index + 2, REASON_LENGTH)
    for index in range(6):
        for value in arrays[index]:
            if not math.isfinite(value):
                return _refusal(index + 2, REASON_NON_FINITE)
    return REFUSAL_NONE


def refusal_error(
    refusal: int, checked: CheckedMeasurement, human_time: float, layout: MeasurementLayout,
    last_time: float,
) -> MeasurementError:  # fmt: skip
    """The typed error of a refusal of :func:`measurement_refusal`, naming the field, the rule
    and the value given."""
    field, reason = divmod(refusal, REASONS)
    name = FIELDS[field]
    if field == 0 and reason == REASON_ORDER:
        return MeasurementError(
            f"measurement time: must increase from step to step, got t = {checked.time!r} s "
            f"after t = {last_time!r} s"
        )
    if field == 1 and reason == REASON_FUTURE:
        return MeasurementError(
            f"measurement human.time: the human sample is stamped {human_time!r} s, after the "
            f"measurement time {checked.time!r} s (a sample from the future)"
        )
    if field < 2:
        value = checked.time if field == 0 else human_time
        return MeasurementError(f"measurement {name}: must be finite, got {shown(value)}")
    array = checked.inputs[field - 2]
    if reason == REASON_LENGTH:
        size = (layout.nq, layout.nv)[field - 2] if field < 4 else layout.task
        return MeasurementError(
            f"measurement {name}: expected shape ({size},) for this robot, got shape "
            f"{array.shape}"
        )
    return MeasurementError(f"measurement {name}: must be finite, got {shown(array)}")


def _time(value: object, field: str) -> float:
    if type(value) is float:
        return value  # the fast path (its finiteness: measurement_refusal)
    if not is_real(value):
        raise MeasurementError(f"measurement {field}: expected a real number, got {_short(value)}")
    try:
        return float(cast("numbers.Real", value))  # is_real: a numbers.Real
    except OverflowError:  # an int beyond the float range
        return math.inf


class TypedMeasurement(NamedTuple):
    """A measurement whose types are the compiled check's (its values not checked yet).

    Attributes:
        checked: Time and arrays (float, 1-D float64 C arrays; no copy when already so).
        human_time: The human sample's stamp [s].
    """

    checked: CheckedMeasurement
    human_time: float


def typed_measurement(measurement: object, layout: MeasurementLayout) -> TypedMeasurement:
    """The types of a measurement checked (and converted: lists, integer arrays) for the
    compiled check :func:`measurement_refusal`.

    Raises:
        MeasurementError: Not a Measurement of a HumanSample, a time that is not a real
            number, an array that is not of real numbers or not 1-D; naming the field.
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
    stamp = _time(human_time, "human.time")
    m = layout.task
    arrays = StepInputs(
        _vector(q, layout.nq, "q"),
        _vector(qdot, layout.nv, "qdot"),
        _vector(position, m, "position"),
        _vector(human_arrays[0], m, "human.position"),
        _vector(human_arrays[1], m, "human.velocity"),
        _vector(human_arrays[2], m, "human.acceleration"),
    )
    return TypedMeasurement(CheckedMeasurement(t, arrays), stamp)


def check_measurement(
    measurement: object, layout: MeasurementLayout, last_time: float
) -> CheckedMeasurement:
    """Checks a measurement before the controller uses it: its types
    (:func:`typed_measurement`), then its values (:func:`measurement_refusal`, the compiled
    rule that the controller's checked step also runs).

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
    typed = typed_measurement(measurement, layout)
    checked = typed.checked
    refusal = measurement_refusal(
        checked.time, typed.human_time, last_time, *checked.inputs, layout.nq, layout.nv,
        layout.task,
    )  # fmt: skip
    if refusal != REFUSAL_NONE:
        raise refusal_error(refusal, checked, typed.human_time, layout, last_time)
    return checked
