"""The nominal model: what an engineer has instead of the truth (a manufacturer's URDF).

A :class:`NominalModel` is a second robot of the *same structure* as the true one (same joints,
axes, fixed rotations, parents, task point), with different numbers. It comes either from
another robot file / URDF (:func:`nominal_from_description`) or from a seeded perturbation of
the true model (:func:`perturbed_nominal`), which scales each body's mass, rotational inertia
(about its centre of mass) and centre-of-mass lever, each joint origin and the task-point
offset, and optionally the friction, by factors that are given or drawn uniformly in
[1 - x, 1 + x].

What the nominal model is used for (and nothing else):

* initial estimates zeta_j-hat(0), zeta_y-hat(0) expressed in the *true robot's* base
  parameters (``initial.zeta_j: nominal``), computed by evaluating the true robot's lumped
  parameter table on the nominal numbers, name by name;
* gain design and preflight numbers that need an inertia or a Jacobian
  (:mod:`safesync.control.gain_design`): the nominal plant M-hat(q), J-hat(q).

The controller still sees only the structural regressors of the true robot and its estimates.
"""

from __future__ import annotations

import contextlib
import dataclasses
from collections.abc import Iterator, Mapping

import numpy as np
import pinocchio as pin

from safesync.exceptions import NominalModelError, RobotModelError
from safesync.model.dynamic_regressor import build_lumped_table
from safesync.model.pinocchio_loading import LoadedModel, load_pinocchio_model
from safesync.model.plant import RigidBodyPlant
from safesync.model.robot_description import RobotDescription, resolve_robot
from safesync.model.robot_model import RobotModel
from safesync.model.structure import ChainStructure, TrueGeometry, extract_structure

PERTURBED_QUANTITIES = ("mass", "inertia", "com", "length", "friction")
"""Quantities a perturbation may scale: body masses, rotational inertias about the COM, COM
levers, joint-origin and task-point translations, viscous and Coulomb friction."""


@dataclasses.dataclass(frozen=True)
class PerturbationSpec:
    """How a nominal model differs from the truth.

    For each quantity in :data:`PERTURBED_QUANTITIES`, either a fixed factor (``scale``, the same
    for every body / joint) or a relative spread x (``spread``: every body / joint draws its own
    factor uniformly in [1 - x, 1 + x]). A quantity in neither mapping is left unchanged.

    Attributes:
        scale: Quantity -> factor (> 0), e.g. ``{"mass": 1.1, "length": 0.98}``.
        spread: Quantity -> x in [0, 1), e.g. ``{"mass": 0.1}`` for +-10 %.
    """

    scale: Mapping[str, float] = dataclasses.field(default_factory=dict)
    spread: Mapping[str, float] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        for kind, values in (("scale", self.scale), ("spread", self.spread)):
            unknown = sorted(set(values) - set(PERTURBED_QUANTITIES))
            if unknown:
                raise NominalModelError(
                    f"nominal perturbation {kind}: unknown quantity {unknown}; "
                    f"valid: {list(PERTURBED_QUANTITIES)}"
                )
        for name, factor in self.scale.items():
            if not (np.isfinite(factor) and factor > 0):
                raise NominalModelError(
                    f"nominal perturbation scale.{name}: must be a finite factor > 0, got {factor}"
                )
        for name, spread in self.spread.items():
            if not (np.isfinite(spread) and 0 <= spread < 1):
                raise NominalModelError(
                    f"nominal perturbation spread.{name}: must be in [0, 1) (a relative spread, "
                    f"0.1 = +-10 %), got {spread}"
                )
        both = sorted(set(self.scale) & set(self.spread))
        if both:
            raise NominalModelError(
                f"nominal perturbation: {both} given both as a scale and as a spread; give one"
            )

    @classmethod
    def uniform(cls, spread: float) -> PerturbationSpec:
        """Every rigid-body quantity (mass, inertia, COM, length) random within +-``spread``."""
        return cls(spread={q: spread for q in ("mass", "inertia", "com", "length")})

    def factors(self, quantity: str, count: int, rng: np.random.Generator) -> np.ndarray:
        """``count`` factors for ``quantity``. The generator is always advanced by ``count``
        draws, so adding a quantity never changes the factors of the others."""
        draws = rng.uniform(-1.0, 1.0, count)
        if quantity in self.scale:
            return np.full(count, float(self.scale[quantity]))
        if quantity in self.spread:
            return 1.0 + float(self.spread[quantity]) * draws
        return np.ones(count)


@dataclasses.dataclass(frozen=True, eq=False)
class NominalModel:
    """A model of the same structure as the true robot, with its own numbers.

    Attributes:
        loaded: The nominal Pinocchio model (same joints and task point as the truth).
        plant: Its rigid-body dynamics: M-hat(q), G-hat(q), J-hat(q) for gain design.
        geometry: Its numbers (offsets, inertial parameters, friction).
        zeta_j: Nominal kinematic base parameters, in the true robot's base (its names).
        zeta_y: Nominal dynamic base parameters, in the true robot's base.
        origin: Where it came from, e.g. ``"perturbation seed 3"`` or a URDF path.
    """

    loaded: LoadedModel
    plant: RigidBodyPlant
    geometry: TrueGeometry
    zeta_j: np.ndarray
    zeta_y: np.ndarray
    origin: str


def _check_same_structure(true: ChainStructure, other: ChainStructure, where: str) -> None:
    problems = []
    if true.joint_names != other.joint_names:
        problems.append(f"joints {list(other.joint_names)} instead of {list(true.joint_names)}")
    elif true.link_names != other.link_names:
        problems.append(f"links {list(other.link_names)} instead of {list(true.link_names)}")
    else:
        if not np.array_equal(true.parent, other.parent):
            problems.append("a different joint tree (parents)")
        if not np.array_equal(true.continuous, other.continuous):
            problems.append("different continuous joints")
        if not np.allclose(true.axis, other.axis, atol=1e-9):
            problems.append("different joint axes")
        if not np.allclose(true.fixed_rotation, other.fixed_rotation, atol=1e-9):
            problems.append("different fixed joint-origin rotations")
    if problems:
        raise NominalModelError(
            f"{where}: the nominal model must have the structure of the true robot; it has "
            + "; ".join(problems)
        )


def _nominal_parameters(robot: RobotModel, geometry: TrueGeometry) -> tuple[np.ndarray, np.ndarray]:
    """zeta_j and zeta_y of ``geometry`` in the true robot's base parameters.

    Each full (lumped) parameter of the true robot's tables is looked up by name in the tables
    of the nominal numbers (built with every product kept); a product the nominal model lacks is
    structurally zero there and counts 0.
    """
    kin = robot.kinematic
    nominal_slots = dict(
        zip(
            [s.name for s in geometry.joint_slots + geometry.task_slots],
            np.concatenate([geometry.joint_slot_values, geometry.task_slot_values]),
            strict=True,
        )
    )
    slot_values = np.array([nominal_slots.get(s.name, 0.0) for s in kin.slots])
    zeta_j = kin.base.from_full(slot_values)
    table = build_lumped_table(robot.structure, geometry, estimate_all=True, coulomb=True)
    lumped = dict(zip(table.names, table.true_values, strict=True))
    values = np.array([lumped.get(name, 0.0) for name in robot.dynamic.table.names])
    zeta_y = robot.dynamic.base.from_full(values)
    return zeta_j, zeta_y


def _nominal_from_loaded(robot: RobotModel, loaded: LoadedModel, origin: str) -> NominalModel:
    structure, geometry = extract_structure(loaded)
    _check_same_structure(robot.structure, structure, origin)
    if tuple(loaded.task_axes) != tuple(robot.loaded.task_axes):
        raise NominalModelError(f"{origin}: the nominal model's task axes differ from the robot's")
    zeta_j, zeta_y = _nominal_parameters(robot, geometry)
    return NominalModel(
        loaded=loaded,
        plant=RigidBodyPlant(loaded),
        geometry=geometry,
        zeta_j=zeta_j,
        zeta_y=zeta_y,
        origin=origin,
    )


def nominal_from_description(robot: RobotModel, description: RobotDescription) -> NominalModel:
    """The nominal model given by another robot file or URDF of the same structure.

    Args:
        robot: The true robot.
        description: The nominal robot (task frame, axes, locks and gravity as for the true
            robot; see :func:`nominal_description`).

    Raises:
        NominalModelError: The file does not load, or its structure differs (the message says
            how).
    """
    with _about_the_nominal_model():
        loaded = load_pinocchio_model(description)
    return _nominal_from_loaded(robot, loaded, loaded.urdf_path)


def nominal_from_file(robot: RobotModel, source: str) -> NominalModel:
    """The nominal model of ``robot.nominal.file``: a robot file, URDF path or
    example-robot-data name (resolved as for the true robot), with the robot's task and locks.

    Raises:
        NominalModelError: The file does not resolve or load, or its structure differs.
    """
    with _about_the_nominal_model():
        description = nominal_description(robot, resolve_robot(source))
    return nominal_from_description(robot, description)


@contextlib.contextmanager
def _about_the_nominal_model() -> Iterator[None]:
    """A robot-model error while loading the nominal model is about ``robot.nominal``, not the
    robot: re-raised as :class:`NominalModelError`."""
    try:
        yield
    except NominalModelError:
        raise
    except RobotModelError as error:
        raise NominalModelError(f"nominal model: {error}") from error


def nominal_description(robot: RobotModel, source: RobotDescription) -> RobotDescription:
    """The description of a nominal URDF: its source, the true robot's task, locks and gravity.

    A robot file (``source.description_file`` set) is taken as it is (it names its own task
    frame, locks and gravity, which must give the same structure).
    """
    true = robot.description
    if source.description_file is not None:
        return source
    return dataclasses.replace(
        true, source=source.source, source_kind=source.source_kind, description_file=None
    )


def perturbed_nominal(robot: RobotModel, spec: PerturbationSpec, seed: int) -> NominalModel:
    """A seeded perturbation of the true robot, as its nominal model.

    Per body k: mass m_k, rotational inertia about the COM I_c,k and COM lever c_k scaled by
    their factors (the inertia as a whole, so it stays positive definite); per joint the origin
    translation, and the task-point offset, scaled by the length factors; viscous and Coulomb
    friction per joint by the friction factors. Factors come from :meth:`PerturbationSpec.factors`
    with ``numpy.random.default_rng(seed)``, drawn in the order mass, inertia, com, length,
    friction.

    Args:
        robot: The true robot.
        spec: What to scale and by how much.
        seed: Seed of the random factors (ignored by fixed ``scale`` factors).

    Returns:
        The nominal model (the same function of (robot, spec, seed) on every call).
    """
    rng = np.random.default_rng(seed)
    true = robot.loaded
    n = robot.dof
    factors = {
        "mass": spec.factors("mass", n, rng),
        "inertia": spec.factors("inertia", n, rng),
        "com": spec.factors("com", n, rng),
        "length": spec.factors("length", n + 1, rng),
        "friction": spec.factors("friction", n, rng),
    }
    model = pin.Model(true.model)
    for j in range(1, model.njoints):
        k = j - 1
        inertia = model.inertias[j]
        model.inertias[j] = pin.Inertia(
            inertia.mass * factors["mass"][k],
            np.array(inertia.lever) * factors["com"][k],
            np.array(inertia.inertia) * factors["inertia"][k],
        )
        placement = model.jointPlacements[j]
        model.jointPlacements[j] = pin.SE3(
            placement.rotation, np.array(placement.translation) * factors["length"][k]
        )
    task = model.frames[true.task_frame_id]
    task.placement = pin.SE3(
        task.placement.rotation, np.array(task.placement.translation) * factors["length"][n]
    )
    model.frames[true.task_frame_id] = task
    loaded = dataclasses.replace(
        true,
        model=model,
        viscous=np.array(true.viscous) * factors["friction"],
        coulomb=np.array(true.coulomb) * factors["friction"],
    )
    return _nominal_from_loaded(robot, loaded, f"perturbation of the true robot (seed {seed})")
