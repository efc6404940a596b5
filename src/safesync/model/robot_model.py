"""A robot ready for safesync: the true plant and the structural regressors, side by side.

:class:`RobotModel` only *composes* its parts; each part does one thing: the plant
(:mod:`safesync.model.plant`) is the truth, the regressors (:mod:`safesync.model.
kinematic_regressor`, :mod:`safesync.model.dynamic_regressor`) know only the structure.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import pinocchio as pin

from safesync.model.dynamic_regressor import DynamicRegressor
from safesync.model.joint_locks import lock_mapping
from safesync.model.kinematic_regressor import KinematicRegressor
from safesync.model.pinocchio_loading import LoadedModel, load_pinocchio_model
from safesync.model.plant import RigidBodyPlant
from safesync.model.robot_description import (
    RobotDescription,
    resolve_robot,
)
from safesync.model.structure import ChainStructure, TrueGeometry, extract_structure
from safesync.settings.robot_sections import FrictionConfig, friction_from_mapping


@dataclasses.dataclass(frozen=True, eq=False)
class RobotModel:
    """The plant and the regressors of one robot.

    Attributes:
        description: What was loaded and how the task space is defined.
        loaded: The validated Pinocchio model.
        structure: Number-free chain structure (what the controller may know).
        geometry: The URDF's numbers (what the controller must not know).
        plant: The true dynamics.
        kinematic: W_j, J-hat and its derivative, with zeta_j.
        dynamic: W_y with zeta_y.
    """

    description: RobotDescription
    loaded: LoadedModel
    structure: ChainStructure
    geometry: TrueGeometry
    plant: RigidBodyPlant
    kinematic: KinematicRegressor
    dynamic: DynamicRegressor

    @property
    def dof(self) -> int:
        """Degrees of freedom n (every joint not locked; n >= the task dimension m)."""
        return self.structure.dof

    @property
    def task_dimension(self) -> int:
        """Task dimension m (the number of task axes, 2 or 3; m <= n)."""
        return len(self.loaded.task_axes)

    @property
    def redundant(self) -> bool:
        """Whether the arm has more joints than task axes (n > m): a null space to use."""
        return self.dof > self.task_dimension

    @property
    def task_axes(self) -> str:
        """Task axes, e.g. ``"xy"``."""
        return self.description.task_axes

    def joint_angles(self, q: np.ndarray) -> np.ndarray:
        """The n joint angles [rad] of a configuration in Pinocchio's layout (continuous joints,
        stored as cos and sin, read as atan2)."""
        s = self.structure
        q = np.asarray(q, dtype=float)
        return np.array(
            [
                np.arctan2(q[k + 1], q[k]) if s.continuous[i] else q[k]
                for i, k in enumerate(s.idx_q)
            ]
        )

    def joint_position_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) URDF position limits of the n joints [rad] (-inf, inf for a continuous
        joint or one without finite limits)."""
        model = self.plant.model
        s = self.structure
        lower = np.full(self.dof, -np.inf)
        upper = np.full(self.dof, np.inf)
        for i, k in enumerate(s.idx_q):
            lo, hi = float(model.lowerPositionLimit[k]), float(model.upperPositionLimit[k])
            if not s.continuous[i] and np.isfinite(lo) and np.isfinite(hi) and hi > lo:
                lower[i], upper[i] = lo, hi
        return lower, upper

    @property
    def gravity(self) -> np.ndarray:
        """World gravity [m/s^2]."""
        return np.array(self.description.gravity, dtype=float)


def build_robot_model(
    description: RobotDescription, estimate_all: bool = False, coulomb: bool | None = None
) -> RobotModel:
    """Loads, validates and splits a robot description into plant and regressors.

    Args:
        description: The robot description.
        estimate_all: Treat every offset and inertial component as unknown, including those that
            are exactly zero in the URDF (default: exact zeros are structure).
        coulomb: Force smooth-Coulomb regressor columns on or off (default: where the model has
            Coulomb friction).
    """
    loaded = load_pinocchio_model(description)
    structure, geometry = extract_structure(loaded)
    return RobotModel(
        description=description,
        loaded=loaded,
        structure=structure,
        geometry=geometry,
        plant=RigidBodyPlant(loaded),
        kinematic=KinematicRegressor.from_structure(
            structure, geometry, loaded.task_axes, estimate_all=estimate_all
        ),
        dynamic=DynamicRegressor.from_structure(
            structure,
            geometry,
            np.array(description.gravity, dtype=float),
            loaded.coulomb_smoothing,
            estimate_all=estimate_all,
            coulomb=coulomb,
        ),
    )


def load_robot(
    robot: str | Path | pin.Model,
    *,
    task_frame: str | None = None,
    task_offset: Sequence[float] | None = None,
    task_axes: str | None = None,
    lock: Mapping[str, float | None] | Sequence[str] | None = None,
    gravity: Sequence[float] | None = None,
    friction: Mapping[str, object] | FrictionConfig | None = None,
    effort_limits: Sequence[float] | None = None,
    velocity_limits: Sequence[float] | None = None,
    estimate_all: bool = False,
    coulomb: bool | None = None,
    search_dirs: Sequence[Path] = (Path("robots"),),
) -> RobotModel:
    """Loads a robot from a robot file, a URDF path, an example-robot-data name or a model.

    Args:
        robot: ``robots/planar_2dof.yaml``, ``my_arm.urdf``, ``ur5``, a bare name found as
            ``<dir>/<name>.yaml`` in ``search_dirs`` or shipped (``planar_2dof``), or a
            ``pinocchio.Model`` built in code (copied, not changed; give ``task_frame``,
            ``task_axes`` and ``gravity``: a model carries none of them, its own
            ``model.gravity`` is replaced; joint damping and friction come from
            ``model.damping`` and ``model.friction``).
        task_frame: Override of the task frame name.
        task_offset: Override of the task-point offset in that frame [m].
        task_axes: Override of the task axes (e.g. ``"xy"``).
        lock: Joints to lock: a mapping name -> angle [rad] (None for neutral) or a list of names.
        gravity: Override of the world gravity [m/s^2].
        friction: Override ``{viscous, coulomb, coulomb_smoothing}``.
        effort_limits: Override of the URDF effort limits [N m], one per joint.
        velocity_limits: Override of the URDF velocity limits [rad/s], one per joint.
        estimate_all: Estimate structurally zero parameters too.
        coulomb: Force smooth-Coulomb regressor columns on or off.
        search_dirs: Folders searched for bare robot names.

    Returns:
        The robot model.
    """
    description = resolve_robot(robot, search_dirs)
    if lock is not None:
        lock = lock_mapping(lock)
    if friction is not None and not isinstance(friction, FrictionConfig):
        friction = friction_from_mapping(friction)
    description = description.with_overrides(
        task_frame=task_frame,
        task_offset=None if task_offset is None else tuple(task_offset),
        task_axes=task_axes,
        locked_joints=None if lock is None else dict(lock),
        gravity=None if gravity is None else tuple(gravity),
        friction=friction,
        effort_limits=None if effort_limits is None else tuple(effort_limits),
        velocity_limits=None if velocity_limits is None else tuple(velocity_limits),
    )
    return build_robot_model(description, estimate_all=estimate_all, coulomb=coulomb)
