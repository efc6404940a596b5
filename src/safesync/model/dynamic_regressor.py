"""The Slotine-Li dynamic regressor W_y (paper eq. (open_loop_eta)).

W_y(q, qdot, qdot_r, qddot_r) zeta_y = M(q) qddot_r + C(q, qdot) qdot_r + f(qdot) + G(q), with the
Christoffel-consistent C. The rigid-body dynamics are linear in each body's inertial parameters
(m, m c, I about the joint origin, joint frame) and at most quadratic in the joint-origin offsets
d_s, so the unknowns are lumped products: I_c, h_c = (m c)_c, h_c d_s, m d_s and m d_s d_t (like
the textbook m2 l1 lc2), plus friction (viscous f_v,i qdot_i and optional smooth Coulomb
f_c,i tanh(qdot_i / eps)) and armature. Their coefficients follow from a Newton-Euler recursion
written over the structure only (see :func:`safesync.model.kernels._lumped_torques`), polarized
into the Slotine-Li form. Products with a structurally zero factor are dropped (unless
``estimate_all``), and the rest is reduced to base parameters numerically.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np

from safesync.model import kernels
from safesync.model.base_parameters import BaseParameters, reduce_to_base
from safesync.model.kinematic_regressor import REDUCTION_SEED
from safesync.model.structure import (
    AXIS_NAMES,
    INERTIA_NAMES,
    ChainStructure,
    OffsetSlot,
    TrueGeometry,
    random_configurations,
)
from safesync.settings.setting_rules import FRICTION_VELOCITIES, check_choice


class DynamicKernelArrays(NamedTuple):
    """The arrays the compiled W_y kernel reads besides the chain's (no mass, no inertia).

    Attributes:
        gravity: Gravity g in the base frame [m/s^2], (3,).
        dynamic_slot_frame: Frame of each offset slot, int (S,).
        dynamic_slot_component: Axis (0, 1, 2) of each offset slot, int (S,).
        dynamic_slot_joint: Joint whose frame each offset slot lies in, int (S,).
        dynamic_parameter_rows: The kept rows of :attr:`LumpedParameterTable.rows`, int (m_2, 5).
        coulomb_smoothing: Velocity scale of the tanh Coulomb friction [rad/s].
    """

    gravity: np.ndarray
    dynamic_slot_frame: np.ndarray
    dynamic_slot_component: np.ndarray
    dynamic_slot_joint: np.ndarray
    dynamic_parameter_rows: np.ndarray
    coulomb_smoothing: float


@dataclasses.dataclass(frozen=True, eq=False)
class LumpedParameterTable:
    """The full list of lumped dynamic parameters of a structure.

    Attributes:
        rows: (P, 5) int table: kind, body/joint k, component c, slot s, slot t.
        names: Readable name of each lumped parameter.
        true_values: Their values for the URDF the table was built from.
        slots: The joint-origin offset slots that the table refers to.
    """

    rows: np.ndarray
    names: tuple[str, ...]
    true_values: np.ndarray
    slots: tuple[OffsetSlot, ...]


def _add_body_parameters(add, structure, geometry, k, slots, d) -> None:
    """Offers ``add(row, name, value)`` the lumped products of body k: its inertia entries I_c
    [kg m^2], first moment components h_c [kg m], h_c d_s, m d_s and m d_s d_t for the offset
    slots s, t (lengths ``d`` [m]) between the base and joint k."""
    link = structure.link_names[k]
    params = geometry.inertial_parameters[k]
    mass, h, inertia = params[0], params[1:4], params[4:10]
    own = [s for s, slot in enumerate(slots) if structure.support[k, slot.joint]]
    for c in range(6):
        add((kernels.KIND_INERTIA, k, c, 0, 0), f"{link}.{INERTIA_NAMES[c]}", inertia[c])
    for c in range(3):
        add((kernels.KIND_FIRST_MOMENT, k, c, 0, 0), f"{link}.mc_{AXIS_NAMES[c]}", h[c])
    for c in range(3):
        for s in own:
            add(
                (kernels.KIND_FIRST_MOMENT_OFFSET, k, c, s, 0),
                f"{link}.mc_{AXIS_NAMES[c]}*{slots[s].name}",
                h[c] * d[s],
            )
    for s in own:
        add((kernels.KIND_MASS_OFFSET, k, 0, s, 0), f"{link}.m*{slots[s].name}", mass * d[s])
    for a, s in enumerate(own):
        for t in own[a:]:
            label = f"{slots[s].name}^2" if s == t else f"{slots[s].name}*{slots[t].name}"
            add(
                (kernels.KIND_MASS_OFFSET_OFFSET, k, 0, s, t),
                f"{link}.m*{label}",
                mass * d[s] * d[t],
            )


def _add_joint_parameters(add, structure, geometry, use_coulomb: bool) -> None:
    """Offers ``add`` the joints' parameters: viscous friction [N m s/rad] of every joint, then
    the Coulomb levels [N m] (kept even when zero, with ``use_coulomb``), then the armature
    [kg m^2]."""
    n = structure.dof
    for k in range(n):
        joint = structure.joint_names[k]
        add((kernels.KIND_VISCOUS, k, 0, 0, 0), f"{joint}.viscous", geometry.viscous[k])
    if use_coulomb:
        for k in range(n):
            add(
                (kernels.KIND_COULOMB, k, 0, 0, 0),
                f"{structure.joint_names[k]}.coulomb",
                geometry.coulomb[k],
                keep_zero=True,
            )
    for k in range(n):
        add(
            (kernels.KIND_ARMATURE, k, 0, 0, 0),
            f"{structure.joint_names[k]}.armature",
            geometry.armature[k],
        )


def build_lumped_table(
    structure: ChainStructure,
    geometry: TrueGeometry,
    estimate_all: bool = False,
    coulomb: bool | None = None,
) -> LumpedParameterTable:
    """Lists the lumped parameters whose factors are not structurally zero.

    Args:
        structure: Chain structure.
        geometry: True numbers (decide structural zeros, give true values).
        estimate_all: Keep every product, zero or not.
        coulomb: Force the smooth-Coulomb columns on (True) or off (False); default: on where the
            model has a non-zero Coulomb level (or everywhere with ``estimate_all``).

    Returns:
        The table.
    """
    n = structure.dof
    slot_values = geometry.joint_slot_values
    live = [i for i, v in enumerate(slot_values) if estimate_all or v != 0.0]
    slots = tuple(geometry.joint_slots[i] for i in live)
    d = slot_values[live]
    rows: list[tuple[int, int, int, int, int]] = []
    names: list[str] = []
    values: list[float] = []

    def add(row, name, value, keep_zero=False):
        if keep_zero or estimate_all or value != 0.0:
            rows.append(row)
            names.append(name)
            values.append(float(value))

    for k in range(n):
        _add_body_parameters(add, structure, geometry, k, slots, d)
    use_coulomb = (
        coulomb if coulomb is not None else (estimate_all or bool(np.any(geometry.coulomb)))
    )
    _add_joint_parameters(add, structure, geometry, use_coulomb)
    return LumpedParameterTable(
        rows=np.array(rows, dtype=np.int64).reshape(-1, 5),
        names=tuple(names),
        true_values=np.array(values),
        slots=slots,
    )


@dataclasses.dataclass(frozen=True, eq=False)
class DynamicRegressor:
    """W_y(q, qdot, qdot_r, qddot_r) with base parameters zeta_y.

    Attributes:
        structure: The chain structure.
        gravity: World gravity [m/s^2] (known to the controller: it is not a robot parameter).
        coulomb_smoothing: Velocity scale epsilon [rad/s] of the smooth Coulomb columns.
        table: The full lumped-parameter table.
        base: Map from the lumped parameters to the base parameters zeta_y.
        zeta_true: True zeta_y of the URDF this was built from (evaluation only).
    """

    structure: ChainStructure
    gravity: np.ndarray
    coulomb_smoothing: float
    table: LumpedParameterTable
    base: BaseParameters
    zeta_true: np.ndarray
    _kept_rows: np.ndarray
    _slot_frame: np.ndarray
    _slot_component: np.ndarray
    _slot_joint: np.ndarray

    @classmethod
    def from_structure(
        cls,
        structure: ChainStructure,
        geometry: TrueGeometry,
        gravity: np.ndarray,
        coulomb_smoothing: float,
        estimate_all: bool = False,
        coulomb: bool | None = None,
    ) -> DynamicRegressor:
        """Builds the regressor (lumped table, base reduction on random states).

        Args:
            structure: Chain structure.
            geometry: True numbers, used only for structural zeros and for zeta_true.
            gravity: World gravity vector [m/s^2].
            coulomb_smoothing: Smooth-Coulomb velocity scale [rad/s].
            estimate_all: Estimate every lumped product, zero or not.
            coulomb: Force Coulomb columns on/off (default: where the model has Coulomb friction).
        """
        table = build_lumped_table(structure, geometry, estimate_all, coulomb)
        gravity = np.asarray(gravity, dtype=float).copy()
        slot_frame = np.array([s.frame for s in table.slots], dtype=np.int64)
        slot_component = np.array([s.component for s in table.slots], dtype=np.int64)
        slot_joint = np.array([s.joint for s in table.slots], dtype=np.int64)
        n = structure.dof
        count = table.rows.shape[0]
        samples = max(60, (3 * count) // n + 10)
        rng = np.random.default_rng(REDUCTION_SEED + 1)
        qs = random_configurations(structure, samples, rng)
        stacked = np.zeros((samples * n, count))
        block = np.zeros((n, count))
        for k in range(samples):
            v, vr, ar = rng.standard_normal((3, n))
            kernels.slotine_li_regressor_kernel(
                qs[k],
                v,
                vr,
                ar,
                False,
                gravity,
                structure.idx_q,
                structure.continuous,
                structure.parent,
                structure.fixed_rotation,
                structure.axis,
                structure.support,
                slot_frame,
                slot_component,
                slot_joint,
                table.rows,
                coulomb_smoothing,
                block,
            )
            stacked[k * n : (k + 1) * n] = block
        base = reduce_to_base(stacked, table.names)
        return cls(
            structure=structure,
            gravity=gravity,
            coulomb_smoothing=float(coulomb_smoothing),
            table=table,
            base=base,
            zeta_true=base.from_full(table.true_values),
            _kept_rows=np.ascontiguousarray(table.rows[base.kept]),
            _slot_frame=slot_frame,
            _slot_component=slot_component,
            _slot_joint=slot_joint,
        )

    @property
    def kernel_arrays(self) -> DynamicKernelArrays:
        """The arrays of the compiled W_y kernel besides the chain's, by name (for callers
        that fuse W_y into their own numba code, such as the control step)."""
        return DynamicKernelArrays(
            gravity=self.gravity,
            dynamic_slot_frame=self._slot_frame,
            dynamic_slot_component=self._slot_component,
            dynamic_slot_joint=self._slot_joint,
            dynamic_parameter_rows=self._kept_rows,
            coulomb_smoothing=self.coulomb_smoothing,
        )

    @property
    def size(self) -> int:
        """Number of dynamic base parameters m_2."""
        return self.base.size

    @property
    def names(self) -> tuple[str, ...]:
        """Readable names of the base parameters."""
        return self.base.names

    def regressor(
        self,
        q: np.ndarray,
        qdot: np.ndarray,
        qdot_r: np.ndarray,
        qddot_r: np.ndarray,
        friction_velocity: str = "measured",
    ) -> np.ndarray:
        """W_y with W_y zeta_y = M qddot_r + C(q, qdot) qdot_r + f(v_f) + G, v_f = qdot
        (``friction_velocity="measured"``, the paper's) or qdot_r (``"reference"``).

        Args:
            q: Configuration in Pinocchio's layout, shape (nq,).
            qdot: Joint velocities, shape (n,) [rad/s].
            qdot_r: Reference velocities, shape (n,) [rad/s].
            qddot_r: Reference accelerations, shape (n,) [rad/s^2].
            friction_velocity: ``controller.friction_velocity``: ``measured`` or ``reference``.

        Returns:
            W_y, shape (n, m_2); W_y zeta_y is a joint torque [N m].

        Raises:
            InputError: ``friction_velocity`` is neither (the message names the two).
        """
        out = np.empty((self.structure.dof, self.size))
        self.regressor_into(q, qdot, qdot_r, qddot_r, out, friction_velocity)
        return out

    def regressor_into(
        self, q, qdot, qdot_r, qddot_r, out: np.ndarray, friction_velocity: str = "measured"
    ) -> None:
        """Same as :meth:`regressor`, writing into a preallocated (n, m_2) float array."""
        s = self.structure
        at_reference = (
            check_choice(friction_velocity, FRICTION_VELOCITIES, "controller.friction_velocity")
            == "reference"
        )
        kernels.slotine_li_regressor_kernel(
            np.asarray(q, dtype=float),
            np.asarray(qdot, dtype=float),
            np.asarray(qdot_r, dtype=float),
            np.asarray(qddot_r, dtype=float),
            at_reference,
            self.gravity,
            s.idx_q,
            s.continuous,
            s.parent,
            s.fixed_rotation,
            s.axis,
            s.support,
            self._slot_frame,
            self._slot_component,
            self._slot_joint,
            self._kept_rows,
            self.coulomb_smoothing,
            out,
        )
