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
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np

from safesync import setting_rules


@dataclasses.dataclass(frozen=True)
class InverseSettings:
    """How J-hat is inverted.

    Attributes:
        method: ``"damped"`` (singularity-robust, default) or ``"exact"`` (the paper's inverse).
        damping: lambda_max, the damping at sigma_min = 0 [m/rad].
        threshold: epsilon, the smallest singular value below which damping ramps in [m/rad].
    """

    method: str = "damped"
    damping: float = 0.01
    threshold: float = 0.05

    def __post_init__(self) -> None:
        setting_rules.check_inverse_settings(self)


class RobustInverse(NamedTuple):
    """J# and its derivative.

    Attributes:
        inverse: J#, shape (n, m) [rad/m].
        rate: d/dt J#, shape (n, m) [rad/(m s)].
        sigma_min: Smallest singular value of J-hat [m/rad].
        damping_squared: lambda^2 in use (0 away from singularities).
    """

    inverse: np.ndarray
    rate: np.ndarray
    sigma_min: float
    damping_squared: float


def robust_inverse(
    jacobian: np.ndarray, jacobian_rate: np.ndarray, settings: InverseSettings
) -> RobustInverse:
    """Computes J# and d/dt J# for a square J-hat.

    Args:
        jacobian: J-hat, shape (n, n) [m/rad].
        jacobian_rate: d/dt J-hat, shape (n, n) [m/(rad s)].
        settings: Inverse settings.

    Returns:
        The inverse, its rate, sigma_min and lambda^2.
    """
    U, sigma, Vt = np.linalg.svd(jacobian)
    sigma_min = float(sigma[-1])
    damping_sq = 0.0
    damping_sq_rate = 0.0
    if settings.method == "damped" and sigma_min < settings.threshold:
        ratio = sigma_min / settings.threshold
        gap = 1.0 - ratio * ratio
        damping_sq = settings.damping**2 * gap * gap
        sigma_rate = float(U[:, -1] @ jacobian_rate @ Vt[-1])
        damping_sq_rate = -4.0 * settings.damping**2 * gap * ratio * sigma_rate / settings.threshold
    if damping_sq == 0.0:
        inverse = (Vt.T / sigma) @ U.T
        rate = -inverse @ jacobian_rate @ inverse
        return RobustInverse(inverse, rate, sigma_min, 0.0)
    n = jacobian.shape[1]
    JtJ = jacobian.T @ jacobian
    A = JtJ + damping_sq * np.eye(n)
    inverse = np.linalg.solve(A, jacobian.T)
    A_rate = jacobian_rate.T @ jacobian + jacobian.T @ jacobian_rate + damping_sq_rate * np.eye(n)
    rate = np.linalg.solve(A, jacobian_rate.T - A_rate @ inverse)
    return RobustInverse(inverse, rate, sigma_min, damping_sq)
