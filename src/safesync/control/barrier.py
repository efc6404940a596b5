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
near-bound errors. Every function raises :class:`~safesync.exceptions.BarrierViolation`
instead of returning a meaningless number (a log of a non-positive value, a division by zero)
when some |e_i| >= k_m,i; non-finite inputs and bounds <= 0 raise
:class:`~safesync.exceptions.InputError`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from safesync.exceptions import BarrierViolation, InputError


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


class _Checked(NamedTuple):
    error: np.ndarray
    bound: np.ndarray
    magnitude: np.ndarray
    gap: np.ndarray  # k - |e| > 0
    denominator: np.ndarray  # (k - |e|)(k + |e|) = k^2 - e^2 > 0


def _as_vector(value: object, name: str) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise InputError(f"{name} must be a numeric vector [m], got {value!r}") from error
    return array


def _validated_inputs(error: object, bound: object) -> tuple[np.ndarray, np.ndarray]:
    """Checks shapes and values of (e, k_m) without the barrier test."""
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
    return e, k


def _violation(axis: int, e: np.ndarray, k: np.ndarray, detail: str = "") -> BarrierViolation:
    return BarrierViolation(
        f"barrier violated on axis {axis}: |e_{axis}| = {float(abs(e[axis]))!r} m >= "
        f"k_m,{axis} = {float(k[axis])!r} m (error = {e.tolist()} m){detail}"
    )


def _checked(error: object, bound: object) -> _Checked:
    # Fast path for the control loop: a float64 vector error and a matching bound vector. One
    # test covers everything: 0 < (k - |e|)(k + |e|) < inf fails for a NaN/inf error or bound,
    # a bound <= 0 and |e| >= k; the slow path below then says which.
    if (
        type(error) is np.ndarray
        and type(bound) is np.ndarray
        and error.dtype == np.float64
        and bound.dtype == np.float64
        and error.ndim == 1
        and error.shape == bound.shape
        and error.shape[0] > 0
    ):
        magnitude = np.abs(error)
        gap = bound - magnitude
        denominator = gap * (bound + magnitude)
        if ((denominator > 0.0) & (denominator < np.inf)).all() and np.isfinite(bound).all():
            return _Checked(error, bound, magnitude, gap, denominator)
    e, k = _validated_inputs(error, bound)
    magnitude = np.abs(e)
    gap = k - magnitude
    if not (gap > 0.0).all():
        raise _violation(int(np.flatnonzero(~(gap > 0.0))[0]), e, k)
    denominator = gap * (k + magnitude)
    if not (denominator > 0.0).all():  # underflow: only for bounds below ~1e-154 m
        axis = int(np.flatnonzero(~(denominator > 0.0))[0])
        raise _violation(axis, e, k, "; k_m^2 - e^2 underflows, numerically at the bound")
    return _Checked(e, k, magnitude, gap, denominator)


def _lyapunov(checked: _Checked) -> float:
    # V_i = -1/2 log(1 - r^2), r = |e|/k. Away from the bound (r <= 1/2): log1p(-r^2), accurate
    # to a few ulps relative even for tiny r. Near it: log((k - |e|)/k) + log1p(r), because
    # k - |e| is exact there (Sterbenz) while 1 - r^2 would cancel and r itself could round to 1.
    ratio = checked.magnitude / checked.bound
    near_zero = ratio <= 0.5
    if near_zero.all():  # the usual case in a working controller
        ratio *= ratio
        return float(-0.5 * np.log1p(-ratio, out=ratio).sum())
    terms = np.log1p(-np.where(near_zero, ratio * ratio, 0.0))
    terms += np.log(np.where(near_zero, 1.0, checked.gap / checked.bound))
    terms += np.log1p(np.where(near_zero, 0.0, ratio))
    return float(-0.5 * terms.sum())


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
    return 1.0 / _checked(error, bound).denominator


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
    return _lyapunov(_checked(error, bound))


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
    checked = _checked(error, bound)
    return checked.error / checked.denominator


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
    checked = _checked(error, bound)
    gain = 1.0 / checked.denominator
    return (checked.bound * checked.bound + checked.error * checked.error) * gain * gain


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
        checked = _checked(error, bound)
        return float((checked.gap / checked.bound).min())
    e, k = _validated_inputs(error, bound)
    return float(((k - np.abs(e)) / k).min())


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
    checked = _checked(error, bound)
    gain = 1.0 / checked.denominator
    term = checked.error / checked.denominator
    jacobian = (checked.bound * checked.bound + checked.error * checked.error) * gain * gain
    return BarrierEvaluation(
        gain=gain,
        term=term,
        term_jacobian_diagonal=jacobian,
        lyapunov=_lyapunov(checked),
        margin=float((checked.gap / checked.bound).min()),
    )
