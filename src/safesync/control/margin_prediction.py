"""The barrier margin one step ahead: stop *before* the bound, not after it.

The supervisor's margin test min_i (1 - |e_pT,i| / k_m,i) < barrier_margin_stop reacts to the
error it measures now; by the next tick the error has moved by about dt edot, and a controlled
stop needs its own distance to come to rest. The predicted margin extrapolates the delayed error
linearly over a horizon h (the control period plus the stop's time constant):

    e_pred = e + h (e - e_prev) / dt,     margin_pred = min_i (1 - |e_pred,i| / k_m,i),

with the rate taken from the last two measured errors (no model needed). Stopping when
margin_pred falls below the threshold acts while the measured margin is still positive.
"""

from __future__ import annotations

import numpy as np

from safesync.control.barrier import margin_value


def predicted_speed(
    qdot: np.ndarray, previous_qdot: np.ndarray | None, period_s: float, horizon_s: float
) -> np.ndarray:
    """Joint speeds ``horizon_s`` ahead by the same linear extrapolation [rad/s]; the larger
    in magnitude of now and ahead, per joint."""
    qdot = np.asarray(qdot, dtype=float)
    if previous_qdot is None:
        return qdot
    ahead = qdot + horizon_s * (qdot - np.asarray(previous_qdot, dtype=float)) / period_s
    return np.where(np.abs(ahead) > np.abs(qdot), ahead, qdot)


def relative_margin(error: np.ndarray, bounds: np.ndarray) -> float:
    """min_i (1 - |e_i| / k_m,i) (1 at e = 0, 0 on the bound, negative beyond it): the law of
    :func:`safesync.control.barrier.margin_value`, on float arrays."""
    return float(
        margin_value(
            np.ascontiguousarray(error, dtype=np.float64),
            np.ascontiguousarray(bounds, dtype=np.float64),
        )
    )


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
    """
    now = relative_margin(error, bounds)
    if previous_error is None or not np.all(np.isfinite(previous_error)):
        return now
    rate = (np.asarray(error) - np.asarray(previous_error)) / period_s
    ahead = relative_margin(np.asarray(error) + horizon_s * rate, bounds)
    return min(now, ahead)
