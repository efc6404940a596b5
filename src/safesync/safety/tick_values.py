"""Small values of one supervised tick: the type test of an input vector, the finiteness of a
sample, a float time, the diagnostics copied out of the controller's buffer.

Helpers of :class:`~safesync.safety.supervisor.SafetySupervisor`'s per-tick path (kept here
so the supervisor stays one concept: the state machine around the controller); each answers
exactly what its slower general form answers (``float_vector``, ``np.isfinite(...).all()``,
``is_real``), only without the NumPy calls when the value is already of the step's type.
"""

from __future__ import annotations

import math

import numpy as np

from safesync.control.synchronization_controller import ControlBuffer, StepDiagnostics
from safesync.exceptions import InputError
from safesync.human.trajectory import HumanSample
from safesync.safety.finite_check import all_finite3
from safesync.settings.rules import is_real, shown

__all__ = ["committed_diagnostics", "finite_sample", "finite_time", "is_step_vector"]

_FLOAT64 = np.dtype(np.float64)
_UNIT_STRIDE = (8,)


def is_step_vector(value: object, size: int) -> bool:
    """Whether ``value`` is already what :func:`~safesync.control.validation.float_vector`
    returns for it (a 1-D float64 C array of ``size`` entries: it would return it unchanged)."""
    return (
        type(value) is np.ndarray
        and value.dtype is _FLOAT64
        and value.shape == (size,)
        and value.strides == _UNIT_STRIDE
    )


def finite_sample(sample: HumanSample) -> bool:
    """Whether the sample's position, velocity and acceleration are all finite."""
    vectors = (sample.position, sample.velocity, sample.acceleration)
    if all(type(v) is np.ndarray and v.dtype is _FLOAT64 and v.ndim == 1 for v in vectors):
        return bool(all_finite3(*vectors))
    return bool(all(np.isfinite(v).all() for v in vectors))


def committed_diagnostics(
    buffer: ControlBuffer, min_eigenvalue: float, stack_size: int
) -> StepDiagnostics:
    """The diagnostics of the step in ``buffer`` (copies: they outlive the tick) with the
    history stack's values after the commit."""
    return buffer.diagnostics(min_eigenvalue, stack_size)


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
