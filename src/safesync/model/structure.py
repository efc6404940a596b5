"""The structure of an arm, separated from its numbers.

The controller of the paper knows neither the kinematics nor the dynamics of the robot. What it
may know is the *structure*: the topology, the joint axes, the fixed rotation of every joint
origin, and which constant parameters are structurally zero. :class:`ChainStructure` holds
exactly that and nothing else; :class:`TrueGeometry` holds the URDF's numbers (offsets and
inertial parameters), which only the plant and the computation of the true parameter vectors use.

Offsets are organised in *slots*: slot ``s`` is the component ``c_s`` (x, y or z) of a constant
translation expressed in the frame of chain joint ``f_s``. There is one slot per component of
every joint-origin translation whose frame moves (the first joint's origin is fixed in the world
and never enters velocities or torques) and one per component of the task-point offset
(expressed in the frame of the joint that carries the task point).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin

from safesync.exceptions import TaskDimensionError, UnsupportedJointError
from safesync.model.pinocchio_loading import LoadedModel

AXIS_NAMES = ("x", "y", "z")
INERTIA_NAMES = ("Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")


@dataclasses.dataclass(frozen=True)
class OffsetSlot:
    """One component of a constant translation.

    Attributes:
        name: Readable name, e.g. ``joint2.x`` (origin of joint2) or ``task.x``.
        frame: Chain index of the joint frame the translation is expressed in.
        component: 0, 1, 2 for x, y, z of that frame.
        joint: Chain index of the joint whose origin this translation locates, or ``n`` (the DoF
            count) for the task point.
    """

    name: str
    frame: int
    component: int
    joint: int


@dataclasses.dataclass(frozen=True, eq=False)
class ChainStructure:
    """Number-free description of a serial chain of revolute joints.

    Attributes:
        joint_names: Joint names in chain order.
        link_names: Name of the link moved by each joint.
        nq: Size of Pinocchio's configuration vector.
        idx_q: Index in q of each joint's angle (or of its cos, for continuous joints).
        continuous: 1 where the joint is continuous (q holds cos, sin), else 0.
        parent: Chain index of each joint's parent, -1 for the world.
        fixed_rotation: Rotation of each joint origin in its parent frame, (n, 3, 3).
        axis: Unit joint axis in the joint frame, (n, 3).
        support: ``support[j, i]`` is 1 when joint i moves joint j's frame (i is j or an ancestor).
    """

    joint_names: tuple[str, ...]
    link_names: tuple[str, ...]
    nq: int
    idx_q: np.ndarray
    continuous: np.ndarray
    parent: np.ndarray
    fixed_rotation: np.ndarray
    axis: np.ndarray
    support: np.ndarray

    @property
    def dof(self) -> int:
        """Number of joints (degrees of freedom)."""
        return len(self.joint_names)


def structure_difference(a: ChainStructure, b: ChainStructure) -> str | None:
    """None when two structures describe the same chain; otherwise how they differ first.

    Compared: the joint names, Pinocchio's configuration layout (``nq``, ``idx_q``,
    ``continuous``), the topology (``parent``, ``support``), the joint axes and the fixed
    rotations of the joint origins (to 1e-12). A structure and its copy are the same chain.
    """
    if a is b:
        return None
    if a.joint_names != b.joint_names:
        return f"joints {list(a.joint_names)} against {list(b.joint_names)}"
    arrays = (
        ("configuration size nq", np.asarray(a.nq), np.asarray(b.nq)),
        ("configuration layout", a.idx_q, b.idx_q),
        ("continuous joints", a.continuous, b.continuous),
        ("topology (parents)", a.parent, b.parent),
        ("topology (supports)", a.support, b.support),
        ("joint axes", a.axis, b.axis),
        ("joint-origin rotations", a.fixed_rotation, b.fixed_rotation),
    )
    for what, first, second in arrays:
        if first.shape != second.shape or not np.allclose(first, second, rtol=0.0, atol=1e-12):
            return f"the same joints but different {what}"
    return None


@dataclasses.dataclass(frozen=True, eq=False)
class TrueGeometry:
    """The URDF's numbers: every candidate offset slot and every body's inertial parameters.

    Attributes:
        joint_slots: All 3 components of every moving joint-origin translation.
        joint_slot_values: Their values [m].
        task_slots: The 3 components of the task-point offset in the task joint's frame.
        task_slot_values: Their values [m].
        inertial_parameters: (n, 10) per body, Pinocchio's order
            [m, mc_x, mc_y, mc_z, Ixx, Ixy, Iyy, Ixz, Iyz, Izz], joint frame, inertia about the
            joint origin [kg, kg m, kg m^2].
        armature: Rotor armature per joint [kg m^2].
        viscous: Viscous friction per joint [N m s/rad].
        coulomb: Coulomb friction per joint [N m].
    """

    joint_slots: tuple[OffsetSlot, ...]
    joint_slot_values: np.ndarray
    task_slots: tuple[OffsetSlot, ...]
    task_slot_values: np.ndarray
    inertial_parameters: np.ndarray
    armature: np.ndarray
    viscous: np.ndarray
    coulomb: np.ndarray


def _revolute_axis(model: pin.Model, jid: int) -> tuple[np.ndarray, bool]:
    joint = model.joints[jid]
    if joint.nv != 1 or joint.nq not in (1, 2):
        raise UnsupportedJointError(
            f"joint {model.names[jid]!r} ({joint.shortname()}) is not a 1-DoF revolute joint; "
            "the structural regressors support revolute and continuous joints only"
        )
    data = joint.createData()
    joint.calc(data, pin.neutral(model))
    subspace = np.array(data.S).reshape(6)
    linear, angular = subspace[:3], subspace[3:]
    if not np.all(np.isfinite(subspace)) or np.linalg.norm(subspace) <= 1e-12:
        raise UnsupportedJointError(
            f"joint {model.names[jid]!r} ({joint.shortname()}) has a zero axis (URDF "
            "<axis xyz='0 0 0'>): give it a unit direction, e.g. xyz='0 0 1'"
        )
    if np.linalg.norm(linear) > 1e-12 or abs(np.linalg.norm(angular) - 1.0) > 1e-9:
        raise UnsupportedJointError(
            f"joint {model.names[jid]!r} ({joint.shortname()}) is not revolute (motion subspace "
            f"{np.array2string(subspace, precision=3)}); prismatic and helical joints are not "
            "supported by the structural regressors (lock it: robot.lock)",
            joint=model.names[jid],
            prismatic=True,
        )
    return angular / np.linalg.norm(angular), joint.nq == 2


def extract_structure(loaded: LoadedModel) -> tuple[ChainStructure, TrueGeometry]:
    """Splits a loaded model into its structure and its numbers.

    Args:
        loaded: The validated model.

    Returns:
        The structure (no lengths, masses or inertias) and the true geometry.

    Raises:
        UnsupportedJointError: A joint that is not revolute or continuous.
        TaskDimensionError: A joint that does not move the task point.
    """
    model = loaded.model
    n = model.njoints - 1
    parent = np.array([model.parents[j] - 1 for j in range(1, n + 1)], dtype=np.int64)
    fixed_rotation = np.array([model.jointPlacements[j].rotation for j in range(1, n + 1)])
    axis = np.zeros((n, 3))
    continuous = np.zeros(n, dtype=np.int64)
    for j in range(1, n + 1):
        axis[j - 1], is_continuous = _revolute_axis(model, j)
        continuous[j - 1] = int(is_continuous)
    support = np.zeros((n, n), dtype=np.int64)
    for j in range(n):
        i = j
        while i >= 0:
            support[j, i] = 1
            i = parent[i]
    task_frame = model.frames[loaded.task_frame_id]
    task_joint = task_frame.parentJoint - 1
    if task_joint < 0 or not np.all(support[task_joint]):
        moving = [
            model.names[i + 1] for i in range(n) if task_joint >= 0 and support[task_joint, i]
        ]
        raise TaskDimensionError(
            f"{loaded.urdf_path}: not every joint moves the task point (frame "
            f"{loaded.task_parent_frame!r}); joints that do: {moving}; lock the others",
            off_task=tuple(
                model.names[i + 1] for i in range(n) if model.names[i + 1] not in moving
            ),
        )
    joint_slots = []
    joint_values = []
    for j in range(1, n):  # the first joint's origin is fixed in the world frame
        translation = model.jointPlacements[j + 1].translation
        for c in range(3):
            joint_slots.append(OffsetSlot(f"{model.names[j + 1]}.{AXIS_NAMES[c]}", parent[j], c, j))
            joint_values.append(translation[c])
    task_slots = tuple(OffsetSlot(f"task.{AXIS_NAMES[c]}", task_joint, c, n) for c in range(3))
    structure = ChainStructure(
        joint_names=tuple(model.names[1:]),
        link_names=tuple(loaded.link_names[1:]),
        nq=model.nq,
        idx_q=np.array([model.joints[j].idx_q for j in range(1, n + 1)], dtype=np.int64),
        continuous=continuous,
        parent=parent,
        fixed_rotation=np.ascontiguousarray(fixed_rotation),
        axis=axis,
        support=support,
    )
    geometry = TrueGeometry(
        joint_slots=tuple(joint_slots),
        joint_slot_values=np.array(joint_values, dtype=float).reshape(-1),
        task_slots=task_slots,
        task_slot_values=np.array(task_frame.placement.translation, dtype=float),
        inertial_parameters=np.array(
            [model.inertias[j].toDynamicParameters() for j in range(1, n + 1)]
        ),
        armature=np.array(model.armature, dtype=float),
        viscous=np.array(loaded.viscous, dtype=float),
        coulomb=np.array(loaded.coulomb, dtype=float),
    )
    return structure, geometry


def random_configurations(
    structure: ChainStructure, count: int, rng: np.random.Generator
) -> np.ndarray:
    """Random configurations (count, nq) in Pinocchio's layout, angles uniform in [-pi, pi)."""
    angles = rng.uniform(-np.pi, np.pi, size=(count, structure.dof))
    q = np.zeros((count, structure.nq))
    for i in range(structure.dof):
        k = structure.idx_q[i]
        if structure.continuous[i]:
            q[:, k] = np.cos(angles[:, i])
            q[:, k + 1] = np.sin(angles[:, i])
        else:
            q[:, k] = angles[:, i]
    return q
