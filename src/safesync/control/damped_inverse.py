"""Singularity-robust inverse of the estimated Jacobian, and its exact time derivative.

The paper assumes J-hat invertible (Assumption 3). On the paper's own scenario the reference
leaves the workspace once a cycle and J-hat becomes singular there, so safesync replaces
J-hat^{-1} by damped least squares (Nakamura & Hanafusa 1986; Maciejewski & Klein 1988):

    J# = (J^T J + lambda^2 I)^{-1} J^T,
    lambda^2 = lambda_max^2 (1 - (sigma_min / epsilon)^2)^2   if sigma_min < epsilon, else 0,

so J# equals J^{-1} exactly away from singularities (sigma_min >= epsilon) and stays bounded
(||J#|| <= 1 / (2 lambda)) near them. The squared ramp makes lambda^2 continuously
differentiable in sigma_min (slope 0 at epsilon), so d/dt J#, and with it qddot_r and the torque,
stay continuous when sigma_min crosses epsilon; the plain ramp (1 - r^2) would make them jump.
This is a deliberate deviation, configurable (``controller.inverse``), documented in
``docs/deviations.md``.

For qddot_r the controller needs d/dt J#. With A = J^T J + lambda^2 I,

    d/dt J# = A^{-1} (Jdot^T - Adot J#),  Adot = Jdot^T J + J^T Jdot + d(lambda^2)/dt I,

and d(lambda^2)/dt = -4 lambda_max^2 (1 - r^2) r sigmadot_min / epsilon (r = sigma_min / epsilon)
inside the damping zone,
with sigmadot_min = u_min^T Jdot v_min (the derivative of a simple singular value).

One body: :func:`damped_inverse` (compiled, allocation-free apart from the SVD,
:func:`~safesync.control.linear_algebra.svd_into`: LAPACK's dgesdd as ``np.linalg.svd``
calls it, bit for bit, without its per-call overhead) is what the
control step calls; :func:`robust_inverse` validates and wraps it for Python callers. Both
inverses are formed from the SVD J = U diag(sigma) V^T: J^-1 = V diag(1/sigma) U^T and
A^-1 = V diag(1/(sigma^2 + lambda^2)) V^T.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from safesync.control.linear_algebra import matmul_into, svd_into
from safesync.exceptions import InputError
from safesync.settings.control_sections import InverseConfig


class RobustInverse(NamedTuple):
    """J# and its derivative.

    Attributes:
        inverse: J#, shape (n, m) [rad/m] (n joints, m task axes).
        rate: d/dt J#, shape (n, m) [rad/(m s)].
        sigma_min: Smallest singular value of J-hat [m/rad].
        damping_squared: lambda^2 in use (0 away from singularities).
    """

    inverse: np.ndarray
    rate: np.ndarray
    sigma_min: float
    damping_squared: float


@njit(cache=True)
def damped_inverse(jacobian, jacobian_rate, damped, damping, threshold, inverse, inverse_rate):
    """J# and d/dt J# of J-hat (module docstring), written into the two outputs.

    A square J-hat (n = m, the paper's case) takes :func:`square_inverse`, unchanged from the
    paper's law; a wide one (n > m joints for m task axes) takes the right inverse
    :func:`right_inverse`. Same arguments and return value as both.
    """
    if jacobian.shape[0] == jacobian.shape[1]:
        return square_inverse(
            jacobian, jacobian_rate, damped, damping, threshold, inverse, inverse_rate
        )
    return right_inverse(jacobian, jacobian_rate, damped, damping, threshold, inverse, inverse_rate)


@njit(cache=True)
def damping_ramp(sigma_min, sigma_rate, damped, damping, threshold):
    """(lambda^2, d(lambda^2)/dt) of the C1 ramp of the module docstring.

    Args:
        sigma_min: Smallest singular value of J-hat [m/rad].
        sigma_rate: Its time derivative [m/(rad s)].
        damped: False: no damping (0, 0).
        damping: lambda_max [m/rad].
        threshold: epsilon > 0 [m/rad].
    """
    if not (damped and sigma_min < threshold):
        return 0.0, 0.0
    r = sigma_min / threshold
    gap = 1.0 - r * r
    return (
        damping * damping * gap * gap,
        -4.0 * damping * damping * gap * r * sigma_rate / threshold,
    )


@njit(cache=True)
def right_inverse(jacobian, jacobian_rate, damped, damping, threshold, inverse, inverse_rate):
    """J# and d/dt J# of a wide J-hat, (m, n) with n > m (a redundant arm), in place.

    With B = J J^T + lambda^2 I (m x m, its eigen-decomposition B_0 = U diag(s) U^T from the SVD
    of the symmetric J J^T, sigma_i = sqrt(s_i)):

        J#          = J^T B^{-1}                     (J J# = I when lambda = 0)
        d/dt J#     = Jdot^T B^{-1} - J# Bdot B^{-1},  Bdot = Jdot J^T + J Jdot^T + d(lambda^2)/dt I
        sigmadot_min = u_min^T Jdot J^T u_min / sigma_min

    J^T (J J^T + lambda^2 I)^{-1} = (J^T J + lambda^2 I)^{-1} J^T: the same damped least squares
    as the square case, formed on the m x m side. lambda^2 follows the same ramp
    (:func:`damping_ramp`) in the smallest singular value.

    Args:
        jacobian: J-hat, (m, n) [m/rad].
        jacobian_rate: d/dt J-hat, (m, n) [m/(rad s)].
        damped, damping, threshold: As :func:`square_inverse`.
        inverse: Out, J#, (n, m) [rad/m].
        inverse_rate: Out, d/dt J#, (n, m) [rad/(m s)].

    Returns:
        (sigma_min [m/rad], lambda^2 [m^2/rad^2]).
    """
    m: int = jacobian.shape[0]
    n: int = jacobian.shape[1]
    square = np.empty((6, m, m))
    gram, left, right_t, b_inv, b_rate, tmp = (
        square[0], square[1], square[2], square[3], square[4], square[5]
    )
    for i in range(m):
        for j in range(m):
            acc = 0.0
            for k in range(n):
                acc += jacobian[i, k] * jacobian[j, k]
            gram[i, j] = acc
    eigen = np.empty(m)
    svd_into(gram, left, eigen, right_t)
    sigma_min = np.sqrt(max(eigen[m - 1], 0.0))
    sigma_rate = 0.0
    if sigma_min > 0.0:
        for i in range(m):  # u_min^T Jdot J^T u_min / sigma_min
            for j in range(m):
                acc = 0.0
                for k in range(n):
                    acc += jacobian_rate[i, k] * jacobian[j, k]
                sigma_rate += left[i, m - 1] * acc * left[j, m - 1]
        sigma_rate /= sigma_min
    damping_sq, damping_sq_rate = damping_ramp(sigma_min, sigma_rate, damped, damping, threshold)
    for i in range(m):  # B^-1 = U diag(1 / (s + lambda^2)) U^T
        for j in range(m):
            acc = 0.0
            for k in range(m):
                acc += left[i, k] * left[j, k] / (eigen[k] + damping_sq)
            b_inv[i, j] = acc
    for i in range(n):  # J# = J^T B^-1
        for j in range(m):
            acc = 0.0
            for k in range(m):
                acc += jacobian[k, i] * b_inv[k, j]
            inverse[i, j] = acc
    for i in range(m):  # Bdot
        for j in range(m):
            acc = 0.0
            for k in range(n):
                acc += jacobian_rate[i, k] * jacobian[j, k] + jacobian[i, k] * jacobian_rate[j, k]
            b_rate[i, j] = acc + (damping_sq_rate if i == j else 0.0)
    matmul_into(b_rate, b_inv, tmp)  # Bdot B^-1
    for i in range(n):  # Jdot^T B^-1 - J# (Bdot B^-1)
        for j in range(m):
            acc = 0.0
            for k in range(m):
                acc += jacobian_rate[k, i] * b_inv[k, j] - inverse[i, k] * tmp[k, j]
            inverse_rate[i, j] = acc
    return sigma_min, damping_sq


@njit(cache=True)
def square_inverse(jacobian, jacobian_rate, damped, damping, threshold, inverse, inverse_rate):
    """J# and d/dt J# of a square J-hat (module docstring), written into the two outputs.

    Args:
        jacobian: J-hat, shape (n, n) [m/rad].
        jacobian_rate: d/dt J-hat, shape (n, n) [m/(rad s)].
        damped: True for the singularity-robust inverse, False for the exact inverse.
        damping: lambda_max [m/rad].
        threshold: epsilon > 0 [m/rad].
        inverse: Out, J#, shape (n, n) [rad/m].
        inverse_rate: Out, d/dt J#, shape (n, n) [rad/(m s)].

    Returns:
        (sigma_min [m/rad], lambda^2 [m^2/rad^2]); lambda^2 = 0 means the exact inverse.
    """
    n: int = jacobian.shape[0]

    factors = np.empty((2, n, n))
    left, right_t = factors[0], factors[1]
    sigma = np.empty(n)
    svd_into(jacobian, left, sigma, right_t)
    sigma_min = sigma[n - 1]
    damping_sq = 0.0
    damping_sq_rate = 0.0
    if damped and sigma_min < threshold:
        r = sigma_min / threshold
        gap = 1.0 - r * r
        damping_sq = damping * damping * gap * gap  # the C1 ramp of the module docstring
        sigma_rate = 0.0  # u_min^T Jdot v_min
        for i in range(n):
            for j in range(n):
                sigma_rate += left[i, n - 1] * jacobian_rate[i, j] * right_t[n - 1, j]
        damping_sq_rate = -4.0 * damping * damping * gap * r * sigma_rate / threshold
    work = np.empty((4, n, n))
    A_inv, A_rate, tmp, tmp2 = work[0], work[1], work[2], work[3]
    if damping_sq == 0.0:
        for i in range(n):  # J^-1 = V diag(1 / sigma) U^T
            for j in range(n):
                acc = 0.0
                for k in range(n):
                    acc += right_t[k, i] * left[j, k] / sigma[k]
                inverse[i, j] = acc
        matmul_into(inverse, jacobian_rate, tmp)  # d/dt J^-1 = -J^-1 Jdot J^-1
        matmul_into(tmp, inverse, inverse_rate)
        for i in range(n):
            for j in range(n):
                inverse_rate[i, j] = -inverse_rate[i, j]
        return sigma_min, damping_sq
    weights = np.empty(n)
    for i in range(n):
        weights[i] = 1.0 / (sigma[i] * sigma[i] + damping_sq)
    for i in range(n):  # A^-1 = V diag(1 / (sigma^2 + lambda^2)) V^T
        for j in range(n):
            acc = 0.0
            for k in range(n):
                acc += right_t[k, i] * weights[k] * right_t[k, j]
            A_inv[i, j] = acc
    for i in range(n):  # J# = A^-1 J^T
        for j in range(n):
            acc = 0.0
            for k in range(n):
                acc += A_inv[i, k] * jacobian[j, k]
            inverse[i, j] = acc
    for i in range(n):  # Adot = Jdot^T J + J^T Jdot + d(lambda^2)/dt I
        for j in range(n):
            acc = 0.0
            for k in range(n):
                acc += jacobian_rate[k, i] * jacobian[k, j] + jacobian[k, i] * jacobian_rate[k, j]
            A_rate[i, j] = acc + (damping_sq_rate if i == j else 0.0)
    matmul_into(A_rate, inverse, tmp)
    for i in range(n):  # Jdot^T - Adot J#
        for j in range(n):
            tmp2[i, j] = jacobian_rate[j, i] - tmp[i, j]
    matmul_into(A_inv, tmp2, inverse_rate)  # d/dt J# = A^-1 (Jdot^T - Adot J#)
    return sigma_min, damping_sq


def robust_inverse(
    jacobian: np.ndarray, jacobian_rate: np.ndarray, settings: InverseConfig
) -> RobustInverse:
    """Computes J# and d/dt J# for J-hat, square or wide (the compiled :func:`damped_inverse`).

    Args:
        jacobian: J-hat, shape (m, n), n >= m [m/rad].
        jacobian_rate: d/dt J-hat, shape (m, n) [m/(rad s)].
        settings: Inverse settings.

    Returns:
        The inverse, its rate, sigma_min and lambda^2.

    Raises:
        InputError: If the matrices are not of one shape (m, n) with n >= m, or not finite.
    """
    J = np.ascontiguousarray(jacobian, dtype=np.float64)
    J_rate = np.ascontiguousarray(jacobian_rate, dtype=np.float64)
    if J.ndim != 2 or J.shape[0] > J.shape[1] or J.shape[0] == 0 or J_rate.shape != J.shape:
        raise InputError(
            f"jacobian and jacobian_rate must be matrices of one shape (m, n) with n >= m "
            f"(square or wide), got {J.shape} and {J_rate.shape}"
        )
    if not (np.isfinite(J).all() and np.isfinite(J_rate).all()):
        raise InputError(f"jacobian and jacobian_rate must be finite, got {J.tolist()}")
    inverse = np.empty((J.shape[1], J.shape[0]))
    rate = np.empty((J.shape[1], J.shape[0]))
    sigma_min, damping_sq = damped_inverse(
        J,
        J_rate,
        settings.method == "damped",
        float(settings.damping),
        float(settings.threshold),
        inverse,
        rate,
    )
    return RobustInverse(inverse, rate, float(sigma_min), float(damping_sq))
