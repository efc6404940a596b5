"""Small values of one supervised tick: the type test of an input vector, the finiteness of a
sample, a float time, the diagnostics copied out of the controller's buffer.

Helpers of :class:`~safesync.safety.supervisor.SafetySupervisor`'s per-tick path (kept here
so the supervisor stays one concept: the state machine around the controller); each answers
exactly what its slower general form answers (``float_vector``, ``np.isfinite(...).all()``,
``is_real``), only without the NumPy calls when the value is already of the step's type.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple, TypeGuard

import numpy as np

from safesync.control.validation import float_vector
from safesync.exceptions import InputError
from safesync.human.trajectory import HumanSample
from safesync.safety.finite_check import all_finite3
from safesync.settings.rules import is_real, shown

__all__ = [
    "TickInputs",
    "checked_tick_inputs",
    "finite_sample",
    "finite_time",
    "is_step_tick",
    "is_step_vector",
    "with_finiteness",
]

_FLOAT64 = np.dtype(np.float64)
_new_tuple = tuple.__new__
_UNIT_STRIDE = (8,)


def is_step_vector(value: object, size: int) -> TypeGuard[np.ndarray]:
    """Whether ``value`` is already what :func:`~safesync.control.validation.float_vector`
    returns for it (a 1-D float64 C array of ``size`` entries: it would return it unchanged)."""
    return _is_step_array(value, (size,))


def _is_step_array(value: object, shape: tuple[int]) -> TypeGuard[np.ndarray]:
    """:func:`is_step_vector` of the size in ``shape`` = (size,) (the one body of the test)."""
    return (
        type(value) is np.ndarray
        and value.dtype is _FLOAT64
        and value.shape == shape
        and value.strides == _UNIT_STRIDE
    )


def is_step_tick(
    t: object,
    q: object,
    qdot: object,
    position: object,
    messages: object,
    last_step_time_s: float | None,
    shapes: tuple[tuple[int], tuple[int], tuple[int]],
) -> bool:
    """Whether :func:`checked_tick_inputs` would take these inputs as they are, with nothing
    to convert or refuse: ``t`` a float after ``last_step_time_s`` (not None) and finite, q,
    qdot and p :func:`is_step_vector` of ``shapes`` = ((nq,), (n,), (m,)), ``messages`` a
    list. The supervisor's steady tick takes such inputs without building :class:`TickInputs`
    (their finiteness is the compiled call's first test); any other input goes through
    :func:`checked_tick_inputs`, which converts it or raises."""
    q_shape, qdot_shape, position_shape = shapes
    return (
        type(t) is float
        and last_step_time_s is not None
        and last_step_time_s < t < math.inf
        and type(messages) is list
        and _is_step_array(q, q_shape)
        and _is_step_array(qdot, qdot_shape)
        and _is_step_array(position, position_shape)
    )


def finite_sample(sample: HumanSample) -> bool:
    """Whether the sample's position, velocity and acceleration are all finite."""
    vectors = (sample.position, sample.velocity, sample.acceleration)
    if all(type(v) is np.ndarray and v.dtype is _FLOAT64 and v.ndim == 1 for v in vectors):
        return bool(all_finite3(*vectors))
    return bool(all(np.isfinite(v).all() for v in vectors))


def finite_time(value: float, name: str) -> float:
    """``value`` as a finite float [s].

    Raises:
        InputError: Not a real number (booleans included), or not finite; names ``name``.
    """
    if type(value) is float and math.isfinite(value):  # the common case, as below
        return value
    try:
        time = float(value) if is_real(value) else math.nan
    except OverflowError:  # an int beyond the float range
        time = math.inf
    if not math.isfinite(time):
        raise InputError(f"{name}: t must be a real number [s] (finite), got {shown(value)}")
    return time


class TickInputs(NamedTuple):
    """The checked inputs of one supervised tick (float64 vectors of the robot's sizes).

    Attributes:
        t: Time [s]; q, qdot, position: the robot's state and measured task position;
        messages: The human messages (unvalidated); finite: whether q, qdot, p are finite
        (None: not tested yet; the steady tick tests it in its compiled call, else
        :func:`with_finiteness`).
    """

    t: float
    q: np.ndarray
    qdot: np.ndarray
    position: np.ndarray
    messages: Sequence[object]
    finite: bool | None


def with_finiteness(inputs: TickInputs) -> TickInputs:
    """``inputs`` with ``finite`` tested (itself when it was)."""
    if inputs.finite is not None:
        return inputs
    return inputs._replace(finite=bool(all_finite3(inputs.q, inputs.qdot, inputs.position)))


def checked_tick_inputs(
    t: float,
    q: object,
    qdot: object,
    position: object,
    messages: object,
    last_step_time_s: float | None,
    shapes: tuple[tuple[int], tuple[int], tuple[int]],
) -> TickInputs:
    """The inputs of ``SafetySupervisor.step`` as floats and float vectors of the robot's
    sizes (``shapes`` = ((nq,), (n,), (m,)), as :func:`is_step_tick`'s), before anything
    (Pinocchio included) sees them, their finiteness tested; vectors already of the step's
    type are taken as they are (:func:`is_step_tick`: inputs this would take unchanged).

    Raises:
        InputError: As ``SafetySupervisor.step`` (its name in the message).
    """
    name = "SafetySupervisor.step"
    q_shape, qdot_shape, position_shape = shapes
    time = finite_time(t, name)
    if last_step_time_s is not None and not time > last_step_time_s:
        raise InputError(
            f"{name}: t must increase from step to step, got t = {time!r} s after the step "
            f"at t = {last_step_time_s!r} s"
        )
    q_vector = q if _is_step_array(q, q_shape) else float_vector(q, f"{name}: q", q_shape[0])
    qdot_vector = (
        qdot if _is_step_array(qdot, qdot_shape)
        else float_vector(qdot, f"{name}: qdot", qdot_shape[0])
    )  # fmt: skip
    position_vector = (
        position if _is_step_array(position, position_shape)
        else float_vector(position, f"{name}: position", position_shape[0])
    )  # fmt: skip
    if type(messages) is not list and (
        isinstance(messages, (str, bytes)) or not isinstance(messages, Sequence)
    ):
        raise InputError(
            f"{name}: messages must be a sequence of HumanMessage (a list, possibly empty), "
            f"got {messages!r}"
        )
    finite = bool(all_finite3(q_vector, qdot_vector, position_vector))
    return _new_tuple(  # TickInputs(...) of these fields (its __new__ is Python: 0.2 us)
        TickInputs, (time, q_vector, qdot_vector, position_vector, messages, finite)
    )


def joint_error(
    target: np.ndarray, q: np.ndarray, idx_q: np.ndarray, continuous: np.ndarray, simple: bool
) -> np.ndarray:
    """target (-) q per joint [rad] (the stop law's position error): wrapped to (-pi, pi] for
    continuous joints (cos, sin at ``idx_q``, ``idx_q`` + 1), a plain difference otherwise
    (``simple``: no continuous joint, nq = n)."""
    if simple:
        return target - q
    error = np.empty(idx_q.shape[0])
    for i, k in enumerate(idx_q):
        if continuous[i]:
            angle = math.atan2(target[k + 1], target[k]) - math.atan2(q[k + 1], q[k])
            error[i] = math.remainder(angle, 2.0 * math.pi)
        else:
            error[i] = target[k] - q[k]
    return error
