"""Joint friction f(qdot) of eq. (robot_EL_eq): viscous plus optional smooth Coulomb.

f_i(qdot_i) = f_v,i qdot_i + f_c,i tanh(qdot_i / epsilon). The smooth (tanh) Coulomb term keeps
the closed loop Lipschitz, as the paper's analysis needs; epsilon is configurable. Pinocchio's
``rnea``/``aba`` ignore URDF ``<dynamics>``, so the plant adds this torque explicitly and the
dynamic regressor has matching columns.
"""

from __future__ import annotations

import dataclasses

import numpy as np


@dataclasses.dataclass(frozen=True, eq=False)
class FrictionModel:
    """Per-joint friction coefficients.

    Attributes:
        viscous: f_v,i [N m s/rad], shape (n,).
        coulomb: f_c,i [N m], shape (n,).
        smoothing: epsilon [rad/s] of tanh(qdot / epsilon).
    """

    viscous: np.ndarray
    coulomb: np.ndarray
    smoothing: float

    def torque(self, qdot: np.ndarray) -> np.ndarray:
        """Friction torque f(qdot) [N m] for joint velocities qdot [rad/s]."""
        torque = self.viscous * qdot
        if self.coulomb.any():
            torque = torque + self.coulomb * np.tanh(qdot / self.smoothing)
        return torque
