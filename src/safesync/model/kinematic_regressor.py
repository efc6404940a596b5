"""The kinematic regressor W_j (paper Property 3, eq. (kinematic_pramet)): J_p(q) qdot = W_j zeta_j.

The task point is p(q) = sum over offset slots s of d_s b_s(q) plus a constant, where
b_s = R_{f_s}(q) e_{c_s} is the world direction of slot s. Differentiating,
pdot = sum_s d_s (w_{f_s} x b_s): linear in the constant offsets d_s. Column s of the full
regressor is w_{f_s} x b_s restricted to the task axes; zeta_j collects the offsets that are not
structurally zero, reduced to base parameters (for the planar arm, the two link lengths).

The same structure gives the estimated Jacobian J-hat(q, zeta_hat) (column i is
z_i x sum_{s moved by i} zeta_hat_s b_s) and its exact time derivative.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np

from safesync.model.base_parameters import BaseParameters, reduce_to_base
from safesync.model.kernels import jacobian_estimate_kernel, kinematic_regressor_kernel
from safesync.model.structure import ChainStructure, OffsetSlot, TrueGeometry, random_configurations

REDUCTION_SEED = 20240613
"""Seed of the random states used for the base-parameter reduction (structure only)."""


class JacobianEstimate(NamedTuple):
    """J-hat and its time derivative.

    Attributes:
        jacobian: J-hat(q, zeta_hat), shape (m, n) [m/rad].
        rate: d/dt J-hat along (qdot, zeta_hat_dot), shape (m, n) [m/(rad s)].
    """

    jacobian: np.ndarray
    rate: np.ndarray


@dataclasses.dataclass(frozen=True, eq=False)
class KinematicRegressor:
    """W_j(q, qdot) with base parameters zeta_j, and the estimated Jacobian.

    Build it with :meth:`from_structure`. Instances are immutable and thread-safe: every method
    takes the state explicitly.

    Attributes:
        structure: The chain structure.
        task_axes: World axes of the task space (indices).
        slots: The candidate offset slots (full parameter set).
        base: Map from the slot values to the base parameters zeta_j.
        zeta_true: The true zeta_j of the URDF this was built from (for evaluation only; the
            regressor itself never uses it).
    """

    structure: ChainStructure
    task_axes: tuple[int, ...]
    slots: tuple[OffsetSlot, ...]
    base: BaseParameters
    zeta_true: np.ndarray
    _slot_frame: np.ndarray
    _slot_component: np.ndarray
    _rows: np.ndarray

    @classmethod
    def from_structure(
        cls,
        structure: ChainStructure,
        geometry: TrueGeometry,
        task_axes: tuple[int, ...],
        estimate_all: bool = False,
        samples: int = 40,
    ) -> KinematicRegressor:
        """Builds the regressor.

        Args:
            structure: Chain structure.
            geometry: True numbers; used only to decide which offsets are structurally zero
                (exactly 0.0 in the URDF, unless ``estimate_all``) and to report zeta_true.
            task_axes: Indices of the world axes forming the task space.
            estimate_all: Treat every offset component as unknown, zero or not.
            samples: Random states stacked for the base-parameter reduction.
        """
        candidates = geometry.joint_slots + geometry.task_slots
        values = np.concatenate([geometry.joint_slot_values, geometry.task_slot_values])
        keep = [i for i, value in enumerate(values) if estimate_all or value != 0.0]
        slots = tuple(candidates[i] for i in keep)
        slot_values = values[keep]
        slot_frame = np.array([s.frame for s in slots], dtype=np.int64)
        slot_component = np.array([s.component for s in slots], dtype=np.int64)
        rows = np.array(task_axes, dtype=np.int64)
        rng = np.random.default_rng(REDUCTION_SEED)
        qs = random_configurations(structure, samples, rng)
        vs = rng.standard_normal((samples, structure.dof))
        stacked = np.zeros((samples * rows.size, len(slots)))
        block = np.zeros((rows.size, len(slots)))
        for k in range(samples):
            kinematic_regressor_kernel(
                qs[k],
                vs[k],
                structure.idx_q,
                structure.continuous,
                structure.parent,
                structure.fixed_rotation,
                structure.axis,
                slot_frame,
                slot_component,
                rows,
                block,
            )
            stacked[k * rows.size : (k + 1) * rows.size] = block
        base = reduce_to_base(stacked, tuple(s.name for s in slots))
        kept = base.kept
        return cls(
            structure=structure,
            task_axes=tuple(task_axes),
            slots=slots,
            base=base,
            zeta_true=base.from_full(slot_values),
            _slot_frame=slot_frame[kept].copy(),
            _slot_component=slot_component[kept].copy(),
            _rows=rows,
        )

    @property
    def kernel_arrays(self) -> tuple[
        np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray,
        np.ndarray, np.ndarray,
    ]:  # fmt: skip

        """Structure arrays of the compiled kernels, in their argument order after the state:
        (idx_q, continuous, parent, fixed_rotation, axis, support, slot_frame, slot_component,
        rows). For callers that fuse W_j / J-hat into their own numba code."""
        s = self.structure
        return (
            s.idx_q,
            s.continuous,
            s.parent,
            s.fixed_rotation,
            s.axis,
            s.support,
            self._slot_frame,
            self._slot_component,
            self._rows,
        )

    @property
    def size(self) -> int:
        """Number of kinematic base parameters m_1."""
        return self.base.size

    @property
    def names(self) -> tuple[str, ...]:
        """Readable names of the base parameters."""
        return self.base.names

    def regressor(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """W_j(q, qdot) of eq. (kinematic_pramet).

        Args:
            q: Configuration in Pinocchio's layout, shape (nq,) [rad, or cos/sin].
            qdot: Joint velocities, shape (n,) [rad/s].

        Returns:
            W_j, shape (m, m_1) [rad/s], with W_j zeta_j = J_p qdot [m/s].
        """
        out = np.empty((self._rows.size, self.size))
        s = self.structure
        kinematic_regressor_kernel(
            np.asarray(q, dtype=float),
            np.asarray(qdot, dtype=float),
            s.idx_q,
            s.continuous,
            s.parent,
            s.fixed_rotation,
            s.axis,
            self._slot_frame,
            self._slot_component,
            self._rows,
            out,
        )
        return out

    def jacobian(self, q: np.ndarray, zeta: np.ndarray) -> np.ndarray:
        """J-hat(q, zeta): the Jacobian the estimate zeta implies.

        Args:
            q: Configuration, shape (nq,).
            zeta: Kinematic parameter estimate, shape (m_1,) [m].

        Returns:
            J-hat, shape (m, n) [m/rad], with J-hat qdot = W_j(q, qdot) zeta.
        """
        jac = np.empty((self._rows.size, self.structure.dof))
        self._jacobian_kernel(q, q, zeta, zeta, jac, jac, False)
        return jac

    def jacobian_and_rate(
        self, q: np.ndarray, qdot: np.ndarray, zeta: np.ndarray, zeta_rate: np.ndarray
    ) -> JacobianEstimate:
        """J-hat and its time derivative d/dt J-hat(q(t), zeta(t)).

        Args:
            q: Configuration, shape (nq,).
            qdot: Joint velocities, shape (n,) [rad/s].
            zeta: Kinematic parameter estimate, shape (m_1,) [m].
            zeta_rate: d zeta / dt, shape (m_1,) [m/s].

        Returns:
            J-hat [m/rad] and its rate [m/(rad s)], each (m, n).
        """
        jac = np.empty((self._rows.size, self.structure.dof))
        rate = np.empty_like(jac)
        self._jacobian_kernel(q, qdot, zeta, zeta_rate, jac, rate, True)
        return JacobianEstimate(jac, rate)

    def _jacobian_kernel(self, q, qdot, zeta, zeta_rate, jac, rate, with_rate):
        jacobian_estimate_kernel(
            np.asarray(q, dtype=float),
            np.asarray(qdot, dtype=float),
            np.asarray(zeta, dtype=float),
            np.asarray(zeta_rate, dtype=float),
            *self.kernel_arrays,
            jac,
            rate,
            with_rate,
        )
