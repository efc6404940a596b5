"""The barrier margin and the joint speeds a horizon ahead: stop *before* the bound, not after it.

The supervisor's margin test min_i (1 - |e_pT,i| / k_m,i) < barrier_margin_stop reacts to the
error it measures now; by the next tick the error has moved by about dt edot, and a controlled
stop needs its own distance to come to rest. The predicted margin extrapolates the delayed error
linearly over a horizon h:

    e_pred = e + h (e - e_prev) / dt,     margin_pred = min(margin(e), margin(e_pred)),
    margin(e) = min_i (1 - |e_i| / k_m,i),

with the rate taken from the last two measured errors (no model needed). Stopping when
margin_pred falls below the threshold acts while the measured margin is still positive.

The joint speeds are predicted from their last four values qdot_k, qdot_k-1, qdot_k-2, qdot_k-3
(differences d_0 = qdot_k - qdot_k-1, d_1, d_2), keeping per joint the largest in magnitude of

* now, qdot_k (a decelerating joint is never reported slower than it is);
* the trend, qdot_k + h (qdot_k - qdot_k-2) / (2 dt): the rate over two periods cancels a bounded
  alternating ripple of a loop near its sampled-data limit, which a one-period rate amplifies
  into false stops (:mod:`safesync.safety.joint_safety`);
* the growing alternation: when d_2, d_1, d_0 alternate in sign and grow in magnitude
  (|d_0| > |d_1| > |d_2| > 0) and the two ratios d_0 / d_1, d_1 / d_2 agree within a factor
  RATIO_AGREEMENT = 2 (one mode), the speed is taken to follow one discrete mode,
  qdot_k = s + c lambda^k with lambda = d_0 / d_1 < -1, whose next value is
  qdot_k+1 = qdot_k + lambda d_0 (exact for such a sequence), and that next period's rate is
  held over the horizon like the trend's:

      qdot_k + (h / dt) lambda d_0       (:func:`alternation_ahead`).

  Holding the rate, rather than following the mode for h / dt periods (lambda^2 d_0 in the
  second one), is the same assumption as the trend's and the horizon's: the second period is
  the one in which the stop takes over, whose torque starts at most one rate step from the
  controller's (it does not feed the controller's unstable mode).

Both extrapolations add the stop's ramp where it is longer than the period the horizon allows
it (:func:`ramp_excess`): the torque guard changes the torque by at most R dt per period (the
torque rate limit R), so a stop cancels an acceleration a no faster than the jerk
J_i = R / max m-hat_ii (``JointSafety.stop_jerk``: (M^-1)_ii >= 1 / m_ii, and the largest
nominal diagonal along the path is the slowest), and the joint gains a_c^2 / (2 J) meanwhile,
a_c the larger of a and the last period's rate (a torque ramping up makes the last the larger).
The prediction adds sign(a) max(0, a_c^2 / (2 J) - |a| dt). Without a rate limit J = inf and
nothing is added; with a stiff arm and a small inertia a_c / J < dt and nothing is added
either. Measured on the UR5 stress run (``tests/test_safety_layer.py``) with its start moved by
up to 1 um (3 of 8 seeded starts): the elbow ran into the stop at 107 rad/s^2, its torque
came down by 10 N m per period, and it went on from 2.42 to 4.27 rad/s = 1.36 v_max; with the
ramp the stop comes a period earlier and every start stays within 0.78 v_max. It is a
diagonal, nominal-model estimate (the coupling through M^-1's off-diagonal terms and the
nominal error are not bounded), not a guarantee, and it errs both ways. Where the arm is
lighter than the largest inertia on its path, the ramp is overestimated: it stops the spatial
arm with its own k_r = 5 (a config ``check`` rejects) on the first delayed sample's one-period
kick of joint 1, 0 to 1 rad/s, predicted at 4.04 rad/s. Taking J from the jerk just shown,
|a_k - a_k-1| / dt, where larger, removed that stop but let two of eight UR5 starts moved by
up to 0.1 mm reach 1.06 and 1.13 v_max: the controller's torque was still ramping up at the
rate limit, and the acceleration of the period before the stop (111 rad/s^2) exceeded both the
trend's (74) and the last period's (87). Extrapolating the acceleration's own rise is not done.

Why the third term. A zero-order-hold loop whose velocity term is stiffer than its sampled-data
limit (k_r dt / lambda_min(M) beyond 2, or a barrier stiffness beyond its own: near a
singularity both grow) has a real eigenvalue lambda < -1: the speed flips sign every period
with a growing amplitude. The trend sees the sequence only at even distances, (qdot_k -
qdot_k-2) = c lambda^(k-2) (lambda^2 - 1), and extrapolates it *in the direction of the last
value*, while the next one swings to the other side, |lambda| times larger. Measured on the
spatial arm after a near-singular arc (``tests/test_safety_layer.py``, the stress run with a
+-10 % nominal model and ``k_r: auto``, a config ``safesync check`` accepts): qdot_3 = -0.05,
+0.48, -1.58, +4.28 rad/s on successive ticks; the trend predicted -3.11 rad/s at -1.58 (under
0.9 v_max = 3.6 rad/s), so the stop came a tick late, at 1.07 v_max; the alternation term
(lambda = -3.9) predicts 14.5 rad/s there (18.96 with the stop's ramp above), the stop comes
at -1.58 rad/s and the run's largest speed is 0.51 v_max (0.506-0.511 for six starts moved by
up to 1 mm, seeded).

Without three alternating differences each larger than the last, by consistent ratios, the
term is left out, so a bounded ripple (|lambda| <= 1), a kink (one jump of the rate, also after
a dither at rest) or a smooth extremum predict as before; on the shipped configs (with
``safety: {}``, with and without a nominal model) no stop moved. It needs no model: it works
with or without a nominal model. The alternative, the next speed from the commanded torque
through the nominal model, qdot + dt M-hat^-1 (tau - h-hat), needs the torque, hence a second
call after the controller and the guard, and a forward dynamics per tick (about 1 us for 3
joints from Python): it is not what is built (``docs/deviations.md`` 14).

One body per law: :func:`predicted_margin` and :func:`predicted_speed_into` are compiled and are
what the supervisor's per-tick kernel (:mod:`safesync.safety.safety_kernel`) calls; the Python
functions below validate their inputs and call them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numba import njit

from safesync.control.barrier import axis_margin, margin_value
from safesync.control.validation import float_vector
from safesync.exceptions import InputError

SPEED_HISTORY = 3
"""Past speeds the prediction uses (qdot_k-1 .. qdot_k-3)."""
RATIO_AGREEMENT = 2.0
"""The two estimates of a growing alternation's ratio, d0 / d1 and d1 / d2, must agree within
this factor (one mode). A jump of the speed after a numerical dither at rest (the first delayed
sample's kick) also passes the sign-and-growth test, with d0 / d1 in the millions: on the UR5
started from a gravity estimate it predicted 4142 rad/s from -0.015 rad/s and stopped the run."""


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
def alternation_ahead(now, d0, d1, d2):
    """qdot_k+1 along a growing alternation, or ``now`` when there is none (module docstring)
    [rad/s].

    Args:
        now: qdot_k [rad/s].
        d0, d1, d2: qdot_k - qdot_k-1, qdot_k-1 - qdot_k-2, qdot_k-2 - qdot_k-3 [rad/s].

    Returns:
        now + lambda d0 with lambda = d0 / d1, when d2, d1, d0 alternate in sign,
        |d0| > |d1| > |d2| > 0 (then lambda < -1) and the two estimates of lambda, d0 / d1 and
        d1 / d2, agree within the factor RATIO_AGREEMENT; else ``now``.
    """
    if not (d0 * d1 < 0.0 and d1 * d2 < 0.0 and abs(d0) > abs(d1) > abs(d2)):
        return now
    ratio, older_ratio = d0 / d1, d1 / d2
    agreement = RATIO_AGREEMENT
    if not (
        abs(ratio) <= agreement * abs(older_ratio) and abs(older_ratio) <= agreement * abs(ratio)
    ):
        return now  # not one mode: a jump after a dither at rest (a kink), not a growing swing
    return now + ratio * d0


@njit(cache=True)
def ramp_excess(rate, latest_rate, jerk, period_s):
    """What a rate-limited stop lets the speed gain beyond the horizon's own allowance for the
    period in which it takes over [rad/s] (module docstring).

    The stop's torque falls by at most R dt per period, so it cancels an acceleration a no
    faster than the jerk J and the joint gains a^2 / (2 J) meanwhile; the horizon already allows
    a dt for that period. The acceleration cancelled is the larger in magnitude of ``rate`` and
    ``latest_rate`` when they agree in sign (a torque ramping up makes the last period's the
    larger).

    Args:
        rate: The acceleration a the prediction extrapolates [rad/s^2].
        latest_rate: The last period's acceleration (qdot_k - qdot_k-1) / dt [rad/s^2].
        jerk: J [rad/s^3] (inf: no torque rate limit, nothing added).
        period_s: dt [s].

    Returns:
        sign(a) max(0, a_c^2 / (2 J) - |a| dt), a_c the acceleration cancelled.
    """
    cancelled = abs(rate)
    if latest_rate * rate > 0.0 and abs(latest_rate) > cancelled:
        cancelled = abs(latest_rate)
    excess = cancelled * cancelled / (2.0 * jerk) - abs(rate) * period_s
    if excess <= 0.0:
        return 0.0
    return excess if rate > 0.0 else -excess


@njit(cache=True)
def predicted_speed_into(qdot, history, count, period_s, horizon_s, stop_jerk, predicted):
    """qdot_pred of the module docstring, written into ``predicted`` [rad/s].

    Args:
        qdot: Joint speeds now [rad/s], (n,).
        history: Past speeds [rad/s], (>= 3, n): row r is r + 1 periods old.
        count: How many rows of ``history`` hold measurements (0 .. 3): with fewer than 2 the
            prediction is qdot, with 2 the trend, with 3 the trend and the alternation.
        period_s: Control period dt [s] (> 0).
        horizon_s: Prediction horizon h [s] (>= 0).
        stop_jerk: J_i [rad/s^3], (n,): the slowest rate at which the stop's rate-limited
            torque changes each joint's acceleration (inf: no rate limit).
        predicted: Out, (n,).
    """
    for i in range(qdot.shape[0]):
        now = qdot[i]
        best = now
        jerk = stop_jerk[i]
        if count >= 2:
            rate = (now - history[1, i]) / (2.0 * period_s)
            latest = (now - history[0, i]) / period_s
            trend = now + horizon_s * rate + ramp_excess(rate, latest, jerk, period_s)
            if abs(trend) > abs(best):
                best = trend
        if count >= 3:
            older = history[0, i]
            oldest = history[1, i]
            swing = alternation_ahead(now, now - older, older - oldest, oldest - history[2, i])
            rate = (swing - now) / period_s
            swing = now + horizon_s * rate + ramp_excess(rate, rate, jerk, period_s)
            if abs(swing) > abs(best):
                best = swing
        predicted[i] = best


def _times(period_s: float, horizon_s: float) -> tuple[float, float]:
    if not (math.isfinite(period_s) and period_s > 0):
        raise InputError(f"period_s: expected a finite period > 0 [s], got {period_s!r}")
    if not (math.isfinite(horizon_s) and horizon_s >= 0):
        raise InputError(f"horizon_s: expected a finite horizon >= 0 [s], got {horizon_s!r}")
    return float(period_s), float(horizon_s)


def predicted_speed(
    qdot: np.ndarray,
    history: Sequence[np.ndarray],
    period_s: float,
    horizon_s: float,
    stop_jerk: np.ndarray | None = None,
) -> np.ndarray:
    """Joint speeds ``horizon_s`` ahead (module docstring) [rad/s].

    Args:
        qdot: Joint speeds now [rad/s], (n,).
        history: The speeds of the previous periods, newest first (one, two, three periods
            old; more are ignored, fewer give the shorter predictions of
            :func:`predicted_speed_into`) [rad/s].
        period_s: Control period dt [s].
        horizon_s: Prediction horizon h [s] (>= 0).
        stop_jerk: J_i [rad/s^3], (n,), > 0 (inf: no torque rate limit); None: inf.

    Raises:
        InputError: Vectors of different sizes, a period <= 0, a negative horizon, a jerk
            that is not > 0.
    """
    now = float_vector(qdot, "qdot")
    period, horizon = _times(period_s, horizon_s)
    n = now.shape[0]
    if isinstance(history, np.ndarray) and history.ndim != 2:
        raise InputError(
            f"history: expected the past speeds as rows of {n} values, newest first, got an "
            f"array of shape {history.shape}"
        )
    jerk = np.full(n, np.inf) if stop_jerk is None else checked_jerk(stop_jerk, n)
    past = np.zeros((SPEED_HISTORY, n))
    count = min(len(history), SPEED_HISTORY)
    for row in range(count):
        past[row] = float_vector(history[row], f"history[{row}]", n)
    out = np.empty_like(now)
    predicted_speed_into(now, past, count, period, horizon, jerk, out)
    return out


def checked_jerk(stop_jerk: np.ndarray, size: int) -> np.ndarray:
    """``stop_jerk`` as ``size`` float64 numbers > 0 (inf allowed) [rad/s^3].

    Raises:
        InputError: Another size, NaN, or a value <= 0.
    """
    jerk = np.ascontiguousarray(stop_jerk, dtype=np.float64).reshape(-1)
    if jerk.shape != (size,) or np.any(np.isnan(jerk)) or np.any(jerk <= 0):
        raise InputError(
            f"stop_jerk: expected {size} numbers > 0 [rad/s^3] (inf: no torque rate limit), got "
            f"{np.asarray(stop_jerk).tolist()}"
        )
    return jerk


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
