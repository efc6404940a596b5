"""The true plant: Pinocchio's rigid-body dynamics of the URDF, plus friction.

The controller never sees this object. The simulator integrates :meth:`RigidBodyPlant.
forward_dynamics` and measures :meth:`RigidBodyPlant.task_position`; tests compare the
structural regressors against :meth:`mass_matrix`, :meth:`coriolis_matrix` and
:meth:`gravity_torque`. Pinocchio's ``rnea``/``aba`` include ``model.armature``; so does the
dynamic regressor (armature columns), so forward dynamics and regressor agree.

A plant owns one ``pinocchio.Data`` work buffer: use one plant per thread.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin

from safesync.model.friction import FrictionModel
from safesync.model.pinocchio_loading import LoadedModel

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class TaskKinematics(NamedTuple):
    """Task point position and Jacobian.

    Attributes:
        position: p(q) on the task axes, shape (m,) [m].
        jacobian: J_p(q), shape (m, n) [m/rad]: pdot = J_p qdot.
    """

    position: np.ndarray
    jacobian: np.ndarray


class RigidBodyPlant:
    """M, C, G, J, p and forward dynamics of the true model.

    Args:
        loaded: The validated Pinocchio model with its task point and friction.
    """

    def __init__(self, loaded: LoadedModel) -> None:
        self.model = loaded.model
        self.data = self.model.createData()
        self.task_frame_id = loaded.task_frame_id
        self.task_axes = np.array(loaded.task_axes, dtype=np.int64)
        self.friction = FrictionModel(
            viscous=np.array(loaded.viscous, dtype=float),
            coulomb=np.array(loaded.coulomb, dtype=float),
            smoothing=loaded.coulomb_smoothing,
        )

    @property
    def nq(self) -> int:
        """Size of the configuration vector (Pinocchio layout)."""
        return self.model.nq

    @property
    def nv(self) -> int:
        """Number of degrees of freedom."""
        return self.model.nv

    def neutral(self) -> np.ndarray:
        """The neutral configuration."""
        return pin.neutral(self.model)

    def task_position(self, q: np.ndarray) -> np.ndarray:
        """p(q) [m] on the task axes."""
        pin.forwardKinematics(self.model, self.data, q)
        placement = pin.updateFramePlacement(self.model, self.data, self.task_frame_id)
        return placement.translation[self.task_axes]

    def task_positions(self, qs: np.ndarray, out: np.ndarray) -> None:
        """:meth:`task_position` of each row of ``qs`` (K, nq), written into the rows of ``out``
        (K, m) [m]: the same Pinocchio calls, with the per-call lookups made once."""
        model, data, frame, axes = self.model, self.data, self.task_frame_id, self.task_axes
        kinematics, frame_placement = pin.forwardKinematics, pin.updateFramePlacement
        for k, q in enumerate(qs):
            kinematics(model, data, q)
            out[k] = frame_placement(model, data, frame).translation[axes]

    def task_position_3d(self, q: np.ndarray) -> np.ndarray:
        """The task point in 3-D world coordinates [m] (all three axes)."""
        pin.forwardKinematics(self.model, self.data, q)
        return pin.updateFramePlacement(
            self.model, self.data, self.task_frame_id
        ).translation.copy()

    def task_kinematics(self, q: np.ndarray) -> TaskKinematics:
        """p(q) and J_p(q) (``LOCAL_WORLD_ALIGNED`` linear rows) on the task axes."""
        jac = pin.computeFrameJacobian(self.model, self.data, q, self.task_frame_id, _LWA)
        position = self.data.oMf[self.task_frame_id].translation[self.task_axes]
        # A 1-DoF model's (6, 1) Jacobian comes back from Pinocchio as a (6,) vector.
        jac = jac.reshape(6, self.model.nv)
        return TaskKinematics(position.copy(), jac[self.task_axes, :])

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q) [kg m^2], symmetric (armature included)."""
        M = pin.crba(self.model, self.data, q)
        return np.triu(M) + np.triu(M, 1).T

    def coriolis_matrix(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """Christoffel-consistent C(q, qdot) [kg m^2/s]."""
        return pin.computeCoriolisMatrix(self.model, self.data, q, qdot).copy()

    def gravity_torque(self, q: np.ndarray) -> np.ndarray:
        """G(q) [N m]."""
        return pin.computeGeneralizedGravity(self.model, self.data, q).copy()

    def friction_torque(self, qdot: np.ndarray) -> np.ndarray:
        """f(qdot) [N m]."""
        return self.friction.torque(qdot)

    def inverse_dynamics(self, q: np.ndarray, qdot: np.ndarray, qddot: np.ndarray) -> np.ndarray:
        """tau = M qddot + C qdot + G + f(qdot) [N m]."""
        return pin.rnea(self.model, self.data, q, qdot, qddot) + self.friction.torque(qdot)

    def forward_dynamics(self, q: np.ndarray, qdot: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """qddot [rad/s^2] solving M qddot + C qdot + G + f(qdot) = tau (Pinocchio ABA)."""
        return pin.aba(self.model, self.data, q, qdot, tau - self.friction.torque(qdot))

    def integrate(self, q: np.ndarray, displacement: np.ndarray) -> np.ndarray:
        """q (+) displacement on the configuration manifold (handles continuous joints)."""
        return pin.integrate(self.model, q, displacement)
