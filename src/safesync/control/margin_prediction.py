"""The barrier margin and the joint speeds a horizon ahead: stop *before* the bound, not after it.

The supervisor's margin test min_i (1 - |e_pT,i| / k_m,i) < barrier_margin_stop reacts to the
error it measures now; by the next tick the error has moved by about dt edot, and a controlled
stop needs its own distance to come to rest. The predicted margin extrapolates the delayed error
linearly over a horizon h:

    e_pred = e + h (e - e_prev) / dt,     margin_pred = min(margin(e), margin(e_pred)),
    margin(e) = min_i (1 - |e_i| / k_m,i),

with the rate taken from the last two measured errors (no model needed). Stopping when
margin_pred falls below the threshold acts while the measured margin is still positive. The
joint speeds are extrapolated the same way, qdot_pred,i = qdot_i + h (qdot_i - qdot_old,i) / dt_old,
keeping per joint the larger in magnitude of now and ahead (a decelerating joint is never
reported slower than it is).

One body per law: :func:`predicted_margin` and :func:`predicted_speed_into` are compiled and are
what the supervisor's per-tick kernel (:mod:`safesync.control.safety_kernel`) calls; the Python
functions below validate their inputs and call them.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from safesync.control.barrier import axis_margin, margin_value
from safesync.control.validation import float_vector
from safesync.exceptions import InputError


@njit(cache=True)
def predicted_margin(error, previous_error, has_previous, bounds, period_s, horizon_s):
    """margin_pred of the module docstring [-] (the current margin without a finite history).

    Args:
        error: e_pT now [m], (n,).
        previous_error: e_pT one control period ago [m], (n,); read only if ``has_previous``.
        has_previous: Whether ``previous_error`` holds a measurement.
        bounds: k_m [m], (n,).
        period_s: Control period dt [s] (> 0).
        horizon_s: Prediction horizon h [s] (>= 0).

    Returns:
        min(margin(e), margin(e + h (e - e_prev) / dt)); NaN if e or k_m holds a NaN.
    """
    now = margin_value(error, bounds)
    if not has_previous:
        return now
    ahead = 1.0
    for i in range(error.shape[0]):
        previous = previous_error[i]
        if previous - previous != 0.0:  # NaN or inf: no extrapolation
            return now
        rate = (error[i] - previous) / period_s
        ahead = min(ahead, axis_margin(error[i] + horizon_s * rate, bounds[i]))
    return min(now, ahead)


@njit(cache=True)
def predicted_speed_into(qdot, older_qdot, has_older, period_s, horizon_s, predicted):
    """qdot_pred of the module docstring, written into ``predicted`` [rad/s].

    Args:
        qdot: Joint speeds now [rad/s], (n,).
        older_qdot: Joint speeds ``period_s`` ago [rad/s], (n,); read only if ``has_older``.
        has_older: Whether ``older_qdot`` holds a measurement (else predicted = qdot).
        period_s: Time between ``older_qdot`` and ``qdot`` [s] (> 0).
        horizon_s: Prediction horizon h [s] (>= 0).
        predicted: Out, (n,).
    """
    for i in range(qdot.shape[0]):
        now = qdot[i]
        if not has_older:
            predicted[i] = now
            continue
        ahead = now + horizon_s * (now - older_qdot[i]) / period_s
        predicted[i] = ahead if abs(ahead) > abs(now) else now


def _times(period_s: float, horizon_s: float) -> tuple[float, float]:
    if not (math.isfinite(period_s) and period_s > 0):
        raise InputError(f"period_s: expected a finite period > 0 [s], got {period_s!r}")
    if not (math.isfinite(horizon_s) and horizon_s >= 0):
        raise InputError(f"horizon_s: expected a finite horizon >= 0 [s], got {horizon_s!r}")
    return float(period_s), float(horizon_s)


def predicted_speed(
    qdot: np.ndarray, previous_qdot: np.ndarray | None, period_s: float, horizon_s: float
) -> np.ndarray:
    """Joint speeds ``horizon_s`` ahead by linear extrapolation from ``previous_qdot``, measured
    ``period_s`` earlier [rad/s]; the larger in magnitude of now and ahead, per joint.

    Raises:
        InputError: Vectors of different sizes, a period <= 0 or a negative horizon.
    """
    now = float_vector(qdot, "qdot")
    period, horizon = _times(period_s, horizon_s)
    has_older = previous_qdot is not None
    older = float_vector(previous_qdot, "previous_qdot", now.shape[0]) if has_older else now
    out = np.empty_like(now)
    predicted_speed_into(now, older, has_older, period, horizon, out)
    return out


def relative_margin(error: np.ndarray, bounds: np.ndarray) -> float:
    """min_i (1 - |e_i| / k_m,i) (1 at e = 0, 0 on the bound, negative beyond it): the law of
    :func:`safesync.control.barrier.margin_value`, on float arrays."""
    e = float_vector(error, "error")
    return float(margin_value(e, float_vector(bounds, "bounds", e.shape[0])))


def predicted_relative_margin(
    error: np.ndarray,
    previous_error: np.ndarray | None,
    bounds: np.ndarray,
    period_s: float,
    horizon_s: float,
) -> float:
    """The relative barrier margin ``horizon_s`` ahead, by linear extrapolation.

    Args:
        error: e_pT now [m], (n,).
        previous_error: e_pT one control period ago [m], or None (then no extrapolation).
        bounds: k_m [m], (n,).
        period_s: Control period dt [s].
        horizon_s: Prediction horizon h [s] (>= 0).

    Returns:
        min_i (1 - |e_i + h (e_i - e_prev,i) / dt| / k_m,i); never above the current margin.

    Raises:
        InputError: Vectors of different sizes, a period <= 0 or a negative horizon.
    """
    e = float_vector(error, "error")
    k = float_vector(bounds, "bounds", e.shape[0])
    period, horizon = _times(period_s, horizon_s)
    has_previous = previous_error is not None
    previous = float_vector(previous_error, "previous_error", e.shape[0]) if has_previous else e
    return float(predicted_margin(e, previous, has_previous, k, period, horizon))
