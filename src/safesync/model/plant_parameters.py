"""The true plant's dynamic base parameters: zeta_y of the MuJoCo plant with its effects, and
the parts of that plant W_y cannot hold.

The summary's ``zeta_y_true`` is what the controller's estimate zeta_y-hat is measured against.
With ``plant.engine: mujoco`` and an effect that changes the rigid body or the joint terms, the
URDF's zeta_y is no longer the plant's. The plant's is computed from a Pinocchio model of the
same chain with the effects applied as the MuJoCo plant applies them
(:mod:`safesync.model.mujoco_plant`):

* ``mass_scale`` s: every body's inertial parameters [m, m c, I_o] -> s [m, m c, I_o] (mass and
  rotational inertia about the centre of mass scaled, the centre of mass kept, so the lever
  m c and the inertia about the joint origin I_o = I_c + m [c]x^T [c]x scale by s too);
* ``payload`` (mass m_p, offset o in the axes of the task frame's link ``robot.task.frame``, as
  MuJoCo's payload body has it): a point mass at the task point plus o, inertia
  m_p [r]x^T [r]x about the task joint's origin, r = its position in that joint's frame;
* ``joint_damping`` b: viscous friction f_v + b; ``armature`` I_a: the armature's diagonal term.

Its lumped parameters (every product kept) are looked up by name in the robot's regressor table
and mapped to base parameters with the robot's base map (the chain's structure is the same, so
the regrouping is); zeta_y_true is then exact when W_y(q, qdot, qdot, qddot) zeta_y_true equals
the modified model's RNEA plus its friction (``tests/test_plant_parameters.py`` checks this and
MuJoCo's inverse dynamics). What the table has no column for is named instead of dropped
silently (:attr:`PlantParameters.unmodelled`): a lumped product the URDF's table left out as
structurally zero (a payload off the link's line of centres, an armature or damping on a joint
whose URDF has none), the plant's dry friction (MuJoCo's ``frictionloss``, a constraint,
never the smooth f_c tanh(qdot / epsilon) of W_y's Coulomb columns), saturation and contact.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from safesync.model.dynamic_regressor import build_lumped_table
from safesync.model.mujoco_plant import per_joint
from safesync.model.pinocchio_loading import LoadedModel
from safesync.model.robot_model import RobotModel
from safesync.model.structure import extract_structure
from safesync.settings.plant_section import PlantConfig

LUMPED_ZERO = 1e-12
"""A lumped product below this [SI] is zero (no column needed)."""


class PlantParameters(NamedTuple):
    """The plant's zeta_y and what it leaves out.

    Attributes:
        zeta_y: The plant's dynamic base parameters, in the robot's ``zeta_y_names``.
        unmodelled: What the plant has and W_y zeta_y does not hold, one phrase each (empty:
            W_y zeta_y is the plant's inverse dynamics).
    """

    zeta_y: np.ndarray
    unmodelled: tuple[str, ...]


def changes_parameters(settings: PlantConfig) -> bool:
    """Whether the plant's effects change zeta_y (mass scale, payload, damping, armature)."""
    return settings.engine == "mujoco" and any(
        name in settings.effects for name in ("mass_scale", "payload", "joint_damping", "armature")
    )


def plant_model(loaded: LoadedModel, settings: PlantConfig) -> LoadedModel:
    """``loaded`` with its inertias, damping and armature as the MuJoCo plant has them (module
    docstring); the robot's own Coulomb level is kept (W_y's smooth columns hold it)."""
    model = pin.Model(loaded.model)
    n = model.nv
    for joint in range(1, model.njoints):
        scaled = settings.mass_scale * model.inertias[joint].toDynamicParameters()
        model.inertias[joint] = pin.Inertia.FromDynamicParameters(scaled)
    payload = settings.payload
    if payload.mass > 0.0:
        frame = model.frames[loaded.task_frame_id]
        link = model.frames[model.getFrameId(loaded.task_parent_frame)]  # the offset's axes
        offset = link.placement.rotation @ np.array(payload.offset, dtype=float)
        position = frame.placement.translation + offset
        point = pin.Inertia(float(payload.mass), position, np.zeros((3, 3)))
        model.inertias[frame.parentJoint] = model.inertias[frame.parentJoint] + point
    model.armature = np.asarray(model.armature, dtype=float) + per_joint(
        settings.armature, n, "armature"
    )
    viscous = np.asarray(loaded.viscous, dtype=float) + per_joint(
        settings.joint_damping, n, "joint_damping"
    )
    return dataclasses.replace(loaded, model=model, viscous=viscous)


def plant_parameters(robot: RobotModel, settings: PlantConfig) -> PlantParameters:
    """zeta_y of the true plant of ``settings`` and what W_y cannot hold of it.

    With the Pinocchio plant, or a MuJoCo plant whose effects leave the rigid body and the
    joint terms alone, zeta_y is the robot's own ``robot.dynamic.zeta_true`` (the same array).
    """
    unmodelled = list(unmodelled_effects(robot, settings))
    if not changes_parameters(settings):
        return PlantParameters(robot.dynamic.zeta_true, tuple(unmodelled))
    _, geometry = extract_structure(plant_model(robot.loaded, settings))
    table = build_lumped_table(robot.structure, geometry, estimate_all=True, coulomb=True)
    lumped = dict(zip(table.names, table.true_values, strict=True))
    names = robot.dynamic.table.names
    values = np.array([lumped.get(name, 0.0) for name in names])
    known = set(names)
    missing = [
        name
        for name, value in lumped.items()
        if name not in known and abs(value) > LUMPED_ZERO and not name.endswith(".coulomb")
    ]
    if missing:
        unmodelled.append(
            "lumped parameters W_y has no column for (zero in the URDF, so structurally zero "
            "in the regressor): "
            + ", ".join(missing)
        )
    return PlantParameters(robot.dynamic.base.from_full(values), tuple(unmodelled))


def unmodelled_effects(robot: RobotModel, settings: PlantConfig) -> tuple[str, ...]:
    """The plant's terms no parameter of W_y stands for, whatever zeta_y is (module
    docstring)."""
    if settings.engine != "mujoco":
        return ()
    words = []
    if np.any(np.asarray(robot.loaded.coulomb) != 0.0):
        words.append(
            "robot.friction.coulomb is dry friction in the plant (frictionloss); W_y's Coulomb "
            "columns are smooth, f_c tanh(qdot / epsilon)"
        )
    if "coulomb_friction" in settings.effects:
        words.append("plant.coulomb_friction: dry friction (frictionloss), no parameter of W_y")
    if "torque_limits" in settings.effects:
        words.append("plant.torque_limits: actuator saturation")
    if "table" in settings.effects:
        words.append("plant.table: contact forces")
    return tuple(words)
