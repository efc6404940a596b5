"""The ``robot`` section of an experiment and the robot file (a settings document too).

:class:`RobotConfig` says which robot an experiment controls and what it overrides;
:class:`RobotFile` is the schema of a robot file (``robots/*.yaml``), validated by the same
engine (every problem at once, with file:line and did-you-mean) and turned into a
:class:`safesync.model.robot_description.RobotDescription` by the model layer.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, ClassVar, Literal

from safesync.settings.engine import (
    INVALID,
    Context,
    Integer,
    MappingOf,
    Nullable,
    Number,
    ScalarOrMapping,
    Section,
    Text,
    Validated,
    Vector,
    describe,
    ok,
    suggestion,
)
from safesync.settings.human_sections import check_file, file_dump, resolve
from safesync.settings.rules import FINITE, NON_NEGATIVE, POSITIVE, IntegerRule, NumberRule
from safesync.settings.yaml_source import KeyPath, YamlDocument

Vector_ = tuple[float, ...]
ANY = Number(FINITE)
VECTOR3 = Vector(ANY, lengths=(3,))
MAX_GRAVITY = 1000.0
"""The largest gravity magnitude (and component) a robot may have [m/s^2] (about 100 g)."""
TASK_AXES = Text(
    r"x?y?z?", "a non-empty subset of 'xyz' in that order without repeats (e.g. xy, yz, xyz)"
)
PERTURBED_QUANTITIES = ("mass", "inertia", "com", "length", "friction")
RIGID_BODY_QUANTITIES = ("mass", "inertia", "com", "length")
ERD_NAME = re.compile(r"[A-Za-z0-9_\-]+")


RobotKind = Literal["robot_file", "urdf", "example_robot_data"]
"""What a robot string names (:func:`robot_kind`)."""


def robot_kind(file: str) -> RobotKind:
    """What a robot string names: ``robot_file``, ``urdf`` or ``example_robot_data``."""
    lowered = file.lower()
    if lowered.endswith((".yaml", ".yml")):
        return "robot_file"
    if lowered.endswith(".urdf"):
        return "urdf"
    return "example_robot_data"


@dataclass(frozen=True, kw_only=True)
class FrictionConfig(Validated):
    """Joint friction override (replaces the URDF ``<dynamics>`` values).

    Attributes:
        viscous: Viscous coefficients f_v,i, one per unlocked joint [N m s/rad], >= 0; None =
            URDF ``damping``.
        coulomb: Coulomb friction torques f_c,i, one per unlocked joint [N m], >= 0; None = URDF
            ``friction``.
        coulomb_smoothing: Velocity scale epsilon of the smoothed sign() f_c tanh(qdot /
            epsilon) [rad/s], > 0; None = the model's default.
    """

    KEY: ClassVar[KeyPath] = ("friction",)
    viscous: Annotated[Vector_ | None, Nullable(Vector(Number(NON_NEGATIVE)))] = None
    coulomb: Annotated[Vector_ | None, Nullable(Vector(Number(NON_NEGATIVE)))] = None
    coulomb_smoothing: Annotated[float | None, Nullable(Number(POSITIVE))] = None


@dataclass(frozen=True, kw_only=True)
class LimitsConfig(Validated):
    """Joint limits replacing the URDF's (for a URDF whose limits are zero or missing).

    Attributes:
        effort: Effort limits [N m], > 0, one per unlocked joint; None = URDF.
        velocity: Velocity limits [rad/s], > 0, one per unlocked joint; None = URDF.
    """

    KEY: ClassVar[KeyPath] = ("robot", "limits")
    effort: Annotated[Vector_ | None, Nullable(Vector(Number(POSITIVE)))] = None
    velocity: Annotated[Vector_ | None, Nullable(Vector(Number(POSITIVE)))] = None


def _check_perturbation(values: dict, ctx: Context, path: KeyPath) -> None:
    spread, scale = values["spread"], values["scale"]
    if isinstance(spread, float):
        values["spread"] = {q: spread for q in RIGID_BODY_QUANTITIES}
        spread = values["spread"]
    for name, table, rule in (
        ("spread", spread, lambda x: 0.0 <= x < 1.0),
        ("scale", scale, lambda x: x > 0.0),
    ):
        for quantity, number in (table or {}).items():
            if quantity not in PERTURBED_QUANTITIES:
                ctx.report(
                    (*path, name, quantity),
                    f"unknown quantity {quantity!r}; valid: {', '.join(PERTURBED_QUANTITIES)}"
                    + suggestion(quantity, PERTURBED_QUANTITIES),
                )
                values[name] = INVALID
            elif not rule(number):
                what = "in [0, 1) (0.1 = +-10 %)" if name == "spread" else "> 0"
                ctx.report((*path, name, quantity), f"must be {what}, got {describe(number)}")
                values[name] = INVALID
    both = sorted(set(spread or {}) & set(scale or {}))
    if both:
        ctx.report((*path, "scale"), f"{both} given both in spread and in scale; give one")
        values["scale"] = INVALID


def check_nominal(values: dict, raw: Mapping, ctx: Context, path: KeyPath) -> None:
    """Exactly one of a file and a perturbation; the file resolved like ``robot.file``."""
    file, spread, scale = values["file"], values["spread"], values["scale"]
    values.setdefault("file_path", None)
    if not ok(file, spread, scale):
        return
    if (file is not None) == (spread is not None or scale is not None):
        ctx.report(
            path,
            "give exactly one of file (another robot file / URDF of the same structure) and a "
            "perturbation of the true robot (spread and/or scale), e.g. {spread: 0.1}",
        )
        values["file"] = INVALID
        return
    if file is None:
        _check_perturbation(values, ctx, path)
        return
    if values["seed"] is not None:
        ctx.report((*path, "seed"), "is used only with a perturbation (spread / scale)")
        values["seed"] = INVALID
    if robot_kind(file) != "example_robot_data" and values["file_path"] is None:
        resolved = resolve(ctx, file)
        values["file_path"] = (
            resolved if check_file(ctx, (*path, "file"), file, resolved) else INVALID
        )


@dataclass(frozen=True, kw_only=True)
class NominalConfig(Validated):
    """The nominal model (what the engineer has instead of the truth); see
    :mod:`safesync.model.nominal`.

    Exactly one of ``file`` and a perturbation (``spread`` and/or ``scale``) is given.

    Attributes:
        file: Another robot file (``*.yaml``), URDF or example-robot-data name of the same
            structure; a URDF takes the true robot's task, locks and gravity.
        file_path: Its absolute path (None for an example-robot-data name or a perturbation).
        spread: Relative spread x per quantity (mass, inertia, com, length, friction): each
            body / joint draws a factor uniformly in [1 - x, 1 + x]; one number = the same x for
            mass, inertia, com and length.
        scale: Fixed factor per quantity (> 0).
        seed: Seed of the random factors; None = the experiment's ``seed``.
    """

    KEY: ClassVar[KeyPath] = ("robot", "nominal")
    SECTION_CHECKS = (check_nominal,)
    file: Annotated[str | None, Nullable(Text()), file_dump("file", "file_path")] = field(
        default=None, compare=False
    )
    file_path: Path | None = field(default=None, compare=False)
    spread: Annotated[dict[str, float] | None, Nullable(ScalarOrMapping(ANY))] = None
    scale: Annotated[dict[str, float] | None, Nullable(MappingOf(ANY, "quantities"))] = None
    seed: Annotated[int | None, Nullable(Integer(IntegerRule(0)))] = None
    source_key: str | None = field(init=False, repr=False, default=None)

    def _derive(self) -> None:
        key = str(self.file_path) if self.file_path is not None else self.file
        object.__setattr__(self, "source_key", key)


def check_robot_file(values: dict, raw: Mapping, ctx: Context, path: KeyPath) -> None:
    """``robot.file``: an example-robot-data name, or a file resolved against the document."""
    file = values["file"]
    values["file_path"] = None
    if file is INVALID:
        values["file_path"] = INVALID
        return
    if robot_kind(file) == "example_robot_data":
        if ERD_NAME.fullmatch(file) is None:
            ctx.report(
                (*path, "file"),
                "must be a robot file (.yaml), a URDF (.urdf) or an example-robot-data name "
                f"(letters, digits, '_', '-'), got {describe(file)}",
            )
            values["file"] = INVALID
        return
    resolved = resolve(ctx, file)
    values["file_path"] = resolved if check_file(ctx, (*path, "file"), file, resolved) else INVALID


@dataclass(frozen=True, kw_only=True)
class RobotConfig(Validated):
    """Which robot to control; every optional field overrides the robot file.

    Attributes:
        file: The string written in the config: a robot file (``*.yaml``), a URDF
            (``*.urdf``) or an example-robot-data name (e.g. ``ur5``).
        file_path: Absolute path of the robot file / URDF (resolved relative to the config
            file); None for an example-robot-data name.
        task_frame: Name of the controlled frame; None = robot file.
        task_offset: Point offset in the task frame [m] (3 numbers); None = robot file.
        task_axes: Controlled world axes, an ordered subset of ``"xyz"``; None = robot file.
        lock: Joint name -> locked value [rad] (None = the model's neutral value); None = robot
            file.
        gravity: Gravity in the world frame [m/s^2] (3 numbers); None = robot file.
        friction: Friction override; None = robot file / URDF.
        nominal: The nominal model, or None (then ``initial.*: nominal`` and ``auto`` gains are
            refused).
        limits: Effort / velocity limits replacing the URDF's, or None.
    """

    KEY: ClassVar[KeyPath] = ("robot",)
    file: Annotated[str, Text(), file_dump("file", "file_path")] = field(compare=False)
    file_path: Path | None = field(default=None, compare=False)
    task_frame: Annotated[str | None, Nullable(Text())] = None
    task_offset: Annotated[Vector_ | None, Nullable(VECTOR3)] = None
    task_axes: Annotated[str | None, Nullable(TASK_AXES)] = None
    lock: Annotated[
        dict[str, float | None] | None, Nullable(MappingOf(Nullable(ANY), "joint names"))
    ] = None
    gravity: Annotated[
        Vector_ | None,
        Nullable(Vector(Number(NumberRule(-MAX_GRAVITY, hi=MAX_GRAVITY)), lengths=(3,))),
    ] = None
    friction: Annotated[FrictionConfig | None, Nullable(Section(FrictionConfig))] = None
    nominal: Annotated[NominalConfig | None, Nullable(Section(NominalConfig))] = None
    limits: Annotated[LimitsConfig | None, Nullable(Section(LimitsConfig))] = None
    source_key: str = field(init=False, repr=False, default="")
    """What equality compares: the resolved path, or the model name (not the text as written,
    so a config reloaded from its run folder, with absolute paths, equals the original)."""

    def _derive(self) -> None:
        if self.file_path is None and robot_kind(self.file) != "example_robot_data":
            object.__setattr__(self, "file_path", Path(self.file).expanduser().resolve())
        key = str(self.file_path) if self.file_path is not None else str(self.file)
        object.__setattr__(self, "source_key", key)

    @property
    def kind(self) -> RobotKind:
        """What ``file`` names: ``"robot_file"``, ``"urdf"`` or ``"example_robot_data"``."""
        return robot_kind(self.file)

    @property
    def task_dim(self) -> int | None:
        """Task-space dimension when ``task_axes`` is given here, else None (robot file)."""
        return None if self.task_axes is None else len(self.task_axes)


ROBOT = Section(RobotConfig, (check_robot_file,))
"""The checker of the ``robot`` section."""

# ---------------------------------------------------------------------------------------------
# The robot file
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class TaskConfig(Validated):
    """The task space of a robot file.

    Attributes:
        frame: Name of the model frame carrying the task point; None = the last frame.
        offset: Task point offset expressed in ``frame`` [m] (3 numbers).
        axes: World axes the task space is made of, an ordered subset of ``xyz``.
    """

    KEY: ClassVar[KeyPath] = ("task",)
    frame: Annotated[str | None, Nullable(Text())] = None
    offset: Annotated[tuple[float, float, float], VECTOR3] = (0.0, 0.0, 0.0)
    axes: Annotated[str, TASK_AXES] = "xyz"


def _check_robot_source(values: dict, raw: Mapping, ctx: Context, path: KeyPath) -> None:
    """Exactly one of ``urdf`` and ``example_robot_data``; the URDF resolved and found."""
    urdf, name = values["urdf"], values["example_robot_data"]
    values["urdf_path"] = None
    if not ok(urdf, name):
        return
    if (urdf is None) == (name is None):
        ctx.report(path, "give exactly one of 'urdf' (a path) or 'example_robot_data'")
        values["urdf"] = INVALID
    elif urdf is not None:
        resolved = resolve(ctx, urdf)
        values["urdf_path"] = (
            resolved if check_file(ctx, (*path, "urdf"), urdf, resolved) else INVALID
        )


def _check_gravity_magnitude(values: dict, raw: Mapping, ctx: Context, path: KeyPath) -> None:
    gravity = values["gravity"]
    if ok(gravity) and math.hypot(*gravity) > MAX_GRAVITY:
        ctx.report(
            (*path, "gravity"),
            f"|g| = {math.hypot(*gravity):g} m/s^2 exceeds {MAX_GRAVITY:g} m/s^2 (Earth: 9.81)",
        )
        values["gravity"] = INVALID


@dataclass(frozen=True, kw_only=True)
class RobotFile(Validated):
    """A robot file: where the kinematic tree comes from and what a URDF cannot say.

    Attributes:
        urdf: A URDF path, relative to the robot file; or null.
        urdf_path: Its absolute path (derived).
        example_robot_data: An example-robot-data model name (instead of ``urdf``).
        gravity: Gravity in the world frame [m/s^2] (3 numbers, |g| <= 1000).
        task: The task point and axes.
        lock: Joints to lock: joint name -> angle [rad], or null for the neutral value.
        friction: Friction override, or null.
    """

    KEY: ClassVar[KeyPath] = ()
    SECTION_CHECKS = (_check_gravity_magnitude,)
    urdf: Annotated[str | None, Nullable(Text())] = None
    urdf_path: Path | None = None
    example_robot_data: Annotated[str | None, Nullable(Text())] = None
    gravity: Annotated[tuple[float, float, float], VECTOR3] = (0.0, 0.0, -9.81)
    task: Annotated[TaskConfig, Section(TaskConfig)] = TaskConfig()
    lock: Annotated[dict[str, float | None], MappingOf(Nullable(ANY), "joint names")] = field(
        default_factory=dict
    )
    friction: Annotated[FrictionConfig | None, Nullable(Section(FrictionConfig))] = None


ROBOT_FILE = Section(RobotFile, (_check_robot_source,))
"""The checker of a robot file."""


def robot_file_from_document(document: YamlDocument) -> RobotFile:
    """Validate a loaded robot file (a list of joint names under ``lock`` means the neutral
    value of each).

    Raises:
        ConfigError: Listing every problem, each ``file:line: key: rule, got value``.
    """
    base = Path(document.path).absolute().parent if document.path is not None else Path.cwd()
    ctx = Context(document.name, document.line_of, base, check_files=False)
    data: Any = document.data
    if isinstance(data, Mapping) and isinstance(data.get("lock"), list):
        data = {**data, "lock": {str(name): None for name in data["lock"]}}
    if isinstance(data, Mapping) and data.get("task") is None and "task" in data:
        data = {k: v for k, v in data.items() if k != "task"}
    robot_file = ROBOT_FILE.check(data, ctx, ())
    ctx.raise_problems()
    return robot_file


FRICTION = Section(FrictionConfig)
"""The checker of a friction override."""


def friction_from_mapping(value: Mapping[str, Any] | None) -> FrictionConfig:
    """A friction override given in Python as ``{viscous, coulomb, coulomb_smoothing}``,
    checked like the robot file's ``friction`` section.

    Raises:
        ConfigError: Listing every problem (``friction.viscous[1]: must be ...``).
    """
    ctx = Context(None)
    friction = FRICTION.check(value, ctx, ("friction",))
    ctx.raise_problems()
    return friction
