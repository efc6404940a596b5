"""The ``plant:`` section: which simulator is the true plant, and what it adds that the
controller's regressors do not model.

``plant.engine: pinocchio`` (the default) is the rigid-body model of the URDF the regressors come
from (:mod:`safesync.model.plant`). ``plant.engine: mujoco`` compiles the same URDF with MuJoCo's
own parser and integrates it with MuJoCo (:mod:`safesync.model.mujoco_plant`); only then can the
plant-only effects below be switched on. Each is off by default and each one switched on is
named in the summary's ``plant_effects``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Annotated, ClassVar, Literal

import numpy as np

from safesync.settings.engine import (
    INVALID,
    Choice,
    Context,
    Nullable,
    Number,
    ScalarOrVector,
    Section,
    Validated,
    Vector,
    ok,
)
from safesync.settings.rules import FINITE, NON_NEGATIVE, POSITIVE
from safesync.settings.yaml_source import KeyPath

PerJoint = float | tuple[float, ...]
"""One number for every joint, or one per (unlocked) joint."""

PLANT_ENGINES = ("pinocchio", "mujoco")
"""The simulators ``plant.engine`` names."""
PINOCCHIO_INTEGRATORS = ("rk4", "scipy")
"""``plant.integrator`` of the Pinocchio plant: safesync's fixed-step RK4 at the plant step, or
scipy's adaptive ``solve_ivp`` (``simulation.rtol``, ``simulation.atol``)."""
MUJOCO_INTEGRATORS = ("rk4", "euler", "implicit", "implicitfast")
"""``plant.integrator`` of the MuJoCo plant: MuJoCo's integrators (``mjINT_*``)."""
PLANT_INTEGRATORS = ("rk4", "scipy", "euler", "implicit", "implicitfast")
"""Every value of ``plant.integrator`` (which ones an engine takes: the two above)."""
ENGINE_INTEGRATORS = {"pinocchio": PINOCCHIO_INTEGRATORS, "mujoco": MUJOCO_INTEGRATORS}
"""The integrators of each ``plant.engine``."""
EFFECT_NAMES = (
    "joint_damping",
    "armature",
    "coulomb_friction",
    "payload",
    "mass_scale",
    "torque_limits",
    "table",
)
"""The plant-only effects, in the order the summary's ``plant_effects`` lists them."""


@dataclass(frozen=True, kw_only=True)
class PayloadConfig(Validated):
    """A point mass carried at the task point (plant only: the controller does not know it).

    Attributes:
        mass: The payload's mass [kg], >= 0; 0 = no payload.
        offset: Its position relative to the task point, in the task frame [m].
    """

    KEY: ClassVar[KeyPath] = ("plant", "payload")
    mass: Annotated[float, Number(NON_NEGATIVE)] = 0.0
    offset: Annotated[tuple[float, ...], Vector(Number(FINITE), lengths=(3,))] = (0.0, 0.0, 0.0)


@dataclass(frozen=True, kw_only=True)
class TableConfig(Validated):
    """A table plane the task point can touch (contacts are on only with it).

    The plane is normal to gravity: {x : n . x = ``height``} with n = -g / |g| (up), so z =
    height for gravity along -z, y = height for the planar arm's gravity along -y. The contact
    is between the plane and a sphere of ``radius`` around the task point; the links have no
    collision geometry.

    Attributes:
        height: Height of the table plane along n = -g / |g| [m] (world frame).
        radius: Radius of the task point's contact sphere [m], > 0.
    """

    KEY: ClassVar[KeyPath] = ("plant", "table")
    height: Annotated[float, Number(FINITE)]
    radius: Annotated[float, Number(POSITIVE)] = 0.01


def check_plant(values: dict, raw: Mapping, ctx: Context, path: KeyPath) -> None:
    """An integrator of the engine; the effects need ``engine: mujoco``."""
    engine = values["engine"]
    if not ok(engine):
        return
    integrator, valid = values["integrator"], ENGINE_INTEGRATORS[engine]
    if ok(integrator) and integrator not in valid:
        other = next(name for name, names in ENGINE_INTEGRATORS.items() if integrator in names)
        ctx.report(
            (*path, "integrator"),
            f"{integrator!r} integrates the {other} plant: it needs plant.engine: {other} "
            f"(valid with plant.engine {engine!r}: {', '.join(valid)})",
        )
        values["integrator"] = INVALID
    if engine == "mujoco":
        return
    for name in EFFECT_NAMES:
        if name in raw and ok(values[name]) and effect_is_on(name, values[name]):
            ctx.report(
                (*path, name),
                "is a plant-only effect of the MuJoCo plant: it needs plant.engine: mujoco "
                f"(valid engines: {', '.join(PLANT_ENGINES)}), got plant.engine {engine!r}",
            )
            values[name] = INVALID


def effect_is_on(name: str, value: object) -> bool:
    """Whether the effect ``name`` with this value changes the plant (0, 1 and None do not)."""
    if value is None:
        return False
    if name == "payload":
        return isinstance(value, PayloadConfig) and value.mass > 0.0
    if name == "mass_scale":
        return value != 1.0
    if name == "table":
        return True
    if name == "torque_limits":
        return True
    return bool(np.any(np.asarray(value, dtype=float) != 0.0))


@dataclass(frozen=True, kw_only=True)
class PlantConfig(Validated):
    """The true plant: its simulator, its integrator and the effects the controller does not
    model.

    Attributes:
        engine: ``"pinocchio"`` (default: the rigid-body model the regressors come from) or
            ``"mujoco"`` (MuJoCo compiles the same URDF; needs the package's optional
            ``mujoco`` extra).
        integrator: The plant's integrator at ``simulation.plant_rate``: ``"rk4"`` (default:
            fixed step, safesync's for Pinocchio, MuJoCo's for MuJoCo); for ``engine:
            pinocchio`` also ``"scipy"`` (adaptive, ``simulation.rtol`` / ``atol``), for
            ``engine: mujoco`` MuJoCo's ``euler``, ``implicit``, ``implicitfast``. Old
            spelling: ``simulation.integrator``.
        joint_damping: Extra viscous damping per joint [N m s/rad], >= 0, added to the robot's
            own (URDF ``<dynamics damping>`` or ``robot.friction.viscous``).
        armature: Rotor inertia per joint [kg m^2], >= 0, added to M(q)'s diagonal.
        coulomb_friction: Extra dry friction per joint [N m], >= 0 (MuJoCo's ``frictionloss``),
            added to the robot's own (URDF ``<dynamics friction>`` or
            ``robot.friction.coulomb``, which the MuJoCo plant renders as dry friction too).
        payload: A point mass at the task point (``mass`` [kg], ``offset`` [m]).
        mass_scale: Factor on every link's mass and rotational inertia, > 0 (1 = the URDF's).
        torque_limits: Actuator saturation [N m], > 0, one number or one per joint: the plant
            applies clip(tau, -limit, limit); None = no saturation in the plant.
        table: A table plane the task point can touch (``height``, ``radius`` [m]); None = no
            table and no contacts.
    """

    KEY: ClassVar[KeyPath] = ("plant",)
    SECTION_CHECKS = (check_plant,)
    engine: Annotated[Literal["pinocchio", "mujoco"], Choice(PLANT_ENGINES)] = "pinocchio"
    integrator: Annotated[
        Literal["rk4", "scipy", "euler", "implicit", "implicitfast"], Choice(PLANT_INTEGRATORS)
    ] = "rk4"
    joint_damping: Annotated[PerJoint, ScalarOrVector(Number(NON_NEGATIVE))] = 0.0
    armature: Annotated[PerJoint, ScalarOrVector(Number(NON_NEGATIVE))] = 0.0
    coulomb_friction: Annotated[PerJoint, ScalarOrVector(Number(NON_NEGATIVE))] = 0.0
    payload: Annotated[PayloadConfig, Section(PayloadConfig)] = PayloadConfig()
    mass_scale: Annotated[float, Number(POSITIVE)] = 1.0
    torque_limits: Annotated[PerJoint | None, Nullable(ScalarOrVector(Number(POSITIVE)))] = None
    table: Annotated[TableConfig | None, Nullable(Section(TableConfig))] = None

    @property
    def effects(self) -> tuple[str, ...]:
        """The plant-only effects switched on, in :data:`EFFECT_NAMES` order (the summary's
        ``plant_effects``)."""
        return tuple(name for name in EFFECT_NAMES if effect_is_on(name, getattr(self, name)))
