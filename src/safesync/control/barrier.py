"""The barrier Lyapunov function (BLF) of the paper, eqs. (phi) and (BLF).

For the synchronization error e = e_p [m] and the bounds k_m [m] (|e_i| < k_m,i, the safe set
Z of Section III):

    phi_i(e_i) = 1 / (k_m,i^2 - e_i^2)                           [1/m^2]   (eq. phi)
    V_1(e)     = 1/2 sum_i log(k_m,i^2 / (k_m,i^2 - e_i^2))      [-]       (eq. BLF)
    (phi(e) e)_i = e_i / (k_m,i^2 - e_i^2)                       [1/m]
    d(phi_i e_i)/de_i = (k_m,i^2 + e_i^2) / (k_m,i^2 - e_i^2)^2  [1/m^2]

and dV_1/dt = e^T phi(e) edot. V_1 is 0 at e = 0, positive elsewhere in Z and grows without
bound as any |e_i| -> k_m,i, which is what keeps the error inside Z.

Numerics: k^2 - e^2 is evaluated as (k - |e|)(k + |e|), accurate to a few ulps even next to
the bound (no cancellation), and V_1 uses log1p(-r^2) for r = |e|/k <= 1/2 and
log((k - |e|)/k) + log1p(r) above, so it keeps full relative accuracy both for tiny and for
near-bound errors (``docs/deviations.md``, "V_1 near the bound").

One body: :func:`barrier_terms` (compiled) computes every barrier quantity and is what the
control step (:mod:`safesync.control.step_kernel`) calls; the Python functions below validate
their inputs, call it and turn its violated axis into an exception. Every Python function
raises :class:`~safesync.exceptions.BarrierViolation` instead of returning a meaningless number
(a log of a non-positive value, a division by zero) when some |e_i| >= k_m,i; non-finite inputs
and bounds <= 0 raise :class:`~safesync.exceptions.InputError`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from safesync.exceptions import BarrierViolation, InputError


@njit(cache=True, inline="always")
def lyapunov_term(magnitude, bound):
    """V_1,i = -1/2 log(1 - r^2), r = |e_i| / k_m,i < 1 (one axis of eq. BLF) [-].

    Away from the bound (r <= 1/2): log1p(-r^2), accurate to a few ulps relative even for tiny
    r. Near it: log((k - |e|)/k) + log1p(r), because k - |e| is exact there (Sterbenz) while
    1 - r^2 would cancel and r itself could round to 1.

    Args:
        magnitude: |e_i| [m], < bound.
        bound: k_m,i > 0 [m].
    """
    ratio = magnitude / bound
    if ratio <= 0.5:
        return -0.5 * np.log1p(-ratio * ratio)
    return -0.5 * (np.log((bound - magnitude) / bound) + np.log1p(ratio))


@njit(cache=True, inline="always")
def axis_margin(error, bound):
    """1 - |e_i| / k_m,i, the relative distance of one axis to its bound [-] (scalars)."""
    return 1.0 - abs(error) / bound


@njit(cache=True, inline="always")
def margin_value(error, bound):
    """min_i (1 - |e_i| / k_m,i), capped at 1 [-]: <= 0 outside the safe set, no exception.

    NaN if any e_i or k_m,i is NaN (so that a ``margin >= limit`` test fails on it).
    """
    margin = 1.0
    for i in range(error.shape[0]):
        value = axis_margin(error[i], bound[i])
        if value != value:
            return np.nan
        margin = min(margin, value)
    return margin


@njit(cache=True)
def barrier_terms(error, bound, gain, term, term_slope):
    """Every barrier quantity at e (eqs. phi and BLF), in one pass over the axes.

    Args:
        error: e, shape (n,) [m].
        bound: k_m, shape (n,), each > 0 [m].
        gain: Out, phi_i = 1 / (k_m,i^2 - e_i^2), shape (n,) [1/m^2].
        term: Out, (phi e)_i = e_i / (k_m,i^2 - e_i^2), shape (n,) [1/m].
        term_slope: Out, d(phi_i e_i)/de_i = (k_m,i^2 + e_i^2) / (k_m,i^2 - e_i^2)^2 [1/m^2].

    Returns:
        (violated_axis, V_1, margin): violated_axis is -1 inside the safe set, else the first
        axis with |e_i| >= k_m,i (or k_m,i^2 - e_i^2 underflowing to 0), and then V_1, the
        margin and the outputs of later axes are not computed. margin = min_i (1 - |e_i|/k_m,i).
    """
    value = 0.0
    for i in range(error.shape[0]):
        e = error[i]
        k = bound[i]
        magnitude = abs(e)
        if not magnitude < k:
            return i, np.nan, np.nan
        gap = (k - magnitude) * (k + magnitude)  # k^2 - e^2 without cancellation
        if not gap > 0.0:  # underflow: only for bounds below ~1e-154 m
            return i, np.nan, np.nan
        gain[i] = 1.0 / gap
        term[i] = e / gap
        term_slope[i] = (k * k + e * e) / (gap * gap)
        value += lyapunov_term(magnitude, k)
    return -1, value, margin_value(error, bound)


@njit(cache=True)
def quadratic_terms(error, bound, gain, term, term_slope):
    """The ``no_barrier`` variant's terms: phi = I, the quadratic V_1 = 1/2 e^T e.

    Same outputs as :func:`barrier_terms` with phi_i = 1 (numerically, in 1/m^2), so
    (phi e)_i = e_i and d(phi_i e_i)/de_i = 1. Nothing is violated: the errors may leave the
    bounds (which is what this variant shows); the margin min_i (1 - |e_i|/k_m,i) is still
    reported and goes negative outside them.

    Returns:
        (-1, V_1, margin).
    """
    value = 0.0
    for i in range(error.shape[0]):
        gain[i] = 1.0
        term[i] = error[i]
        term_slope[i] = 1.0
        value += 0.5 * error[i] * error[i]
    return -1, value, margin_value(error, bound)


class BarrierEvaluation(NamedTuple):
    """All barrier quantities at one error, from one validation (for the control loop).

    Attributes:
        gain: phi(e), the diagonal of the matrix phi, shape (n,) [1/m^2].
        term: phi(e) e, shape (n,) [1/m].
        term_jacobian_diagonal: d(phi_i e_i)/de_i, shape (n,) [1/m^2].
        lyapunov: V_1(e) [-].
        margin: min_i (1 - |e_i|/k_m,i) in (0, 1] [-].
    """

    gain: np.ndarray
    term: np.ndarray
    term_jacobian_diagonal: np.ndarray
    lyapunov: float
    margin: float


def _as_vector(value: object, name: str) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise InputError(f"{name} must be a numeric vector [m], got {value!r}") from error
    return array


def _validated_inputs(error: object, bound: object) -> tuple[np.ndarray, np.ndarray]:
    """Checks shapes and values of (e, k_m) without the barrier test; float64 C arrays."""
    e = _as_vector(error, "error")
    if e.ndim != 1 or e.shape[0] == 0:
        raise InputError(f"error must be a non-empty vector of shape (n,) [m], got shape {e.shape}")
    k = _as_vector(bound, "bound")
    if k.ndim == 0:
        k = np.full(e.shape, float(k))
    elif k.shape != e.shape:
        raise InputError(
            f"bound must be a scalar or have the error's shape {e.shape}, got shape {k.shape}"
        )
    if not np.isfinite(e).all():
        axis = int(np.flatnonzero(~np.isfinite(e))[0])
        raise InputError(f"error[{axis}] must be finite, got {e[axis]!r} m")
    if not (np.isfinite(k).all() and (k > 0.0).all()):
        axis = int(np.flatnonzero(~(np.isfinite(k) & (k > 0.0)))[0])
        raise InputError(f"bound[{axis}] (k_m,{axis}) must be finite and > 0, got {k[axis]!r} m")
    return np.ascontiguousarray(e), np.ascontiguousarray(k)


def _evaluated(error: object, bound: object) -> BarrierEvaluation:
    """Validates (e, k_m), runs :func:`barrier_terms` and raises on a violation."""
    e, k = _validated_inputs(error, bound)
    gain = np.empty_like(e)
    term = np.empty_like(e)
    slope = np.empty_like(e)
    axis, value, margin = barrier_terms(e, k, gain, term, slope)
    if axis >= 0:
        underflow = abs(e[axis]) < k[axis]
        detail = "; k_m^2 - e^2 underflows, numerically at the bound" if underflow else ""
        raise BarrierViolation(
            f"barrier violated on axis {axis}: |e_{axis}| = {float(abs(e[axis]))!r} m >= "
            f"k_m,{axis} = {float(k[axis])!r} m (error = {e.tolist()} m){detail}"
        )
    return BarrierEvaluation(gain, term, slope, float(value), float(margin))


def barrier_gain(error: object, bound: object) -> np.ndarray:
    """phi_i(e_i) = 1/(k_m,i^2 - e_i^2): the diagonal of phi(e) (eq. phi).

    Args:
        error: Synchronization error e, shape (n,) [m].
        bound: Bounds k_m, scalar or shape (n,), each finite and > 0 [m].

    Returns:
        phi(e), shape (n,) [1/m^2].

    Raises:
        InputError: On bad shapes, non-finite values or a bound <= 0.
        BarrierViolation: If some |e_i| >= k_m,i.
    """
    return _evaluated(error, bound).gain


def barrier_lyapunov(error: object, bound: object) -> float:
    """V_1(e) = 1/2 sum_i log(k_m,i^2 / (k_m,i^2 - e_i^2)) (eq. BLF).

    Args:
        error: Synchronization error e, shape (n,) [m].
        bound: Bounds k_m, scalar or shape (n,), each finite and > 0 [m].

    Returns:
        V_1 >= 0 [-]; 0 exactly at e = 0.

    Raises:
        InputError: On bad shapes, non-finite values or a bound <= 0.
        BarrierViolation: If some |e_i| >= k_m,i.
    """
    return _evaluated(error, bound).lyapunov


def barrier_term(error: object, bound: object) -> np.ndarray:
    """phi(e) e, the barrier-shaped error of eta, eta_T and the torque (eqs. eta, robot_input).

    Args:
        error: Synchronization error e, shape (n,) [m].
        bound: Bounds k_m, scalar or shape (n,), each finite and > 0 [m].

    Returns:
        (phi(e) e)_i = e_i / (k_m,i^2 - e_i^2), shape (n,) [1/m].

    Raises:
        InputError: On bad shapes, non-finite values or a bound <= 0.
        BarrierViolation: If some |e_i| >= k_m,i.
    """
    return _evaluated(error, bound).term


def barrier_term_jacobian_diagonal(error: object, bound: object) -> np.ndarray:
    """d(phi_i(e_i) e_i)/de_i = (k_m,i^2 + e_i^2)/(k_m,i^2 - e_i^2)^2 (the Jacobian is diagonal).

    Used for d/dt (phi(e) e) = diag(this) edot.

    Args:
        error: Synchronization error e, shape (n,) [m].
        bound: Bounds k_m, scalar or shape (n,), each finite and > 0 [m].

    Returns:
        The diagonal, shape (n,) [1/m^2], each entry >= 1/k_m,i^2.

    Raises:
        InputError: On bad shapes, non-finite values or a bound <= 0.
        BarrierViolation: If some |e_i| >= k_m,i.
    """
    return _evaluated(error, bound).term_jacobian_diagonal


def barrier_margin(error: object, bound: object, *, raise_on_violation: bool = True) -> float:
    """min_i (1 - |e_i|/k_m,i): 1 at e = 0, -> 0 at the boundary of the safe set.

    Args:
        error: Synchronization error e, shape (n,) [m].
        bound: Bounds k_m, scalar or shape (n,), each finite and > 0 [m].
        raise_on_violation: If ``False``, return the margin (<= 0) instead of raising when the
            error is outside the bounds, for monitoring.

    Returns:
        The smallest relative distance to a bound [-], in (0, 1] inside the safe set.

    Raises:
        InputError: On bad shapes, non-finite values or a bound <= 0.
        BarrierViolation: If some |e_i| >= k_m,i and ``raise_on_violation``.
    """
    if raise_on_violation:
        return _evaluated(error, bound).margin
    e, k = _validated_inputs(error, bound)
    return float(margin_value(e, k))


def evaluate_barrier(error: object, bound: object) -> BarrierEvaluation:
    """All barrier quantities at once (one validation, shared intermediate results).

    Args:
        error: Synchronization error e, shape (n,) [m].
        bound: Bounds k_m, scalar or shape (n,), each finite and > 0 [m].

    Returns:
        phi(e), phi(e) e, the Jacobian diagonal, V_1 and the margin.

    Raises:
        InputError: On bad shapes, non-finite values or a bound <= 0.
        BarrierViolation: If some |e_i| >= k_m,i.
    """
    return _evaluated(error, bound)
