"""What a robot is made of before it is built: the source model plus the task definition.

A :class:`RobotDescription` names where the kinematic tree comes from (a URDF file or an
example-robot-data model name) and everything a URDF cannot say: the gravity vector, the task
point (a frame plus an offset expressed in that frame), the task axes, the joints to lock and an
optional friction override. It is read from a *robot file* (YAML), see ``robots/README.md``::

    urdf: planar_2dof.urdf          # or: example_robot_data: ur5
    gravity: [0.0, -9.81, 0.0]
    task: {frame: tool, offset: [0, 0, 0], axes: xy}
    lock: {}                         # joint name -> angle [rad], or null for the neutral value
    friction: {viscous: [0.05, 0.05], coulomb: [0, 0], coulomb_smoothing: 0.01}
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

from safesync.exceptions import ConfigError, RobotModelError, UrdfNotFoundError
from safesync.settings.yaml_source import load_yaml
from safesync.shipped import shipped_robot_path

DEFAULT_GRAVITY = (0.0, 0.0, -9.81)
"""Gravity used when neither the robot file nor the caller gives one [m/s^2], world frame."""

AXIS_INDEX = {"x": 0, "y": 1, "z": 2}


@dataclasses.dataclass(frozen=True)
class FrictionOverride:
    """Friction coefficients replacing the URDF ``<dynamics>`` values.

    Attributes:
        viscous: Viscous coefficients f_v,i [N m s/rad], one per actuated joint, or None to keep
            the URDF ``damping``.
        coulomb: Coulomb levels f_c,i [N m], one per actuated joint, or None to keep the URDF
            ``friction``.
        coulomb_smoothing: Velocity scale epsilon [rad/s] of the smooth Coulomb model
            f_c tanh(qdot / epsilon), or None for the default.
    """

    viscous: tuple[float, ...] | None = None
    coulomb: tuple[float, ...] | None = None
    coulomb_smoothing: float | None = None


@dataclasses.dataclass(frozen=True)
class RobotDescription:
    """Where the model comes from and how its task space is defined.

    Attributes:
        source: Absolute URDF path, an example-robot-data model name, or a label of a model
            built in code (``<pinocchio.Model NAME>``).
        source_kind: ``"urdf"``, ``"example_robot_data"`` or ``"model"``.
        gravity: Gravity vector in the world frame [m/s^2].
        task_frame: Name of the model frame carrying the task point, or None for the last frame.
        task_offset: Task point offset expressed in ``task_frame`` [m].
        task_axes: World axes the task space is made of, e.g. ``"xy"`` or ``"xyz"``.
        locked_joints: Joint name -> locked angle [rad] (None: the model's neutral value).
        friction: Optional friction override.
        description_file: The robot file this came from, if any (for error messages).
        effort_limits: Per-joint effort limits [N m] replacing the URDF's, or None.
        velocity_limits: Per-joint velocity limits [rad/s] replacing the URDF's, or None.
        model: The ``pinocchio.Model`` built in code (``source_kind == "model"``), else None;
            it is copied before locking or adding the task frame, never changed.
    """

    source: str
    source_kind: str
    gravity: tuple[float, float, float] = DEFAULT_GRAVITY
    task_frame: str | None = None
    task_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    task_axes: str = "xyz"
    locked_joints: Mapping[str, float | None] = dataclasses.field(default_factory=dict)
    friction: FrictionOverride = FrictionOverride()
    description_file: str | None = None
    effort_limits: tuple[float, ...] | None = None
    velocity_limits: tuple[float, ...] | None = None
    model: object | None = dataclasses.field(default=None, compare=False, repr=False)

    @property
    def task_axis_indices(self) -> tuple[int, ...]:
        """Indices (0 = x, 1 = y, 2 = z) of the task axes."""
        return tuple(AXIS_INDEX[a] for a in self.task_axes)

    def with_overrides(self, **changes: object) -> RobotDescription:
        """Returns a copy with the given non-None fields replaced (validated)."""
        clean = {k: v for k, v in changes.items() if v is not None}
        if "task_axes" in clean:
            clean["task_axes"] = validate_task_axes(str(clean["task_axes"]), "task_axes")
        if "gravity" in clean:
            clean["gravity"] = _vector3(clean["gravity"], "gravity", "<override>")
        if "task_offset" in clean:
            clean["task_offset"] = _vector3(clean["task_offset"], "task_offset", "<override>")
        return dataclasses.replace(self, **clean)


def validate_task_axes(axes: str, where: str) -> str:
    """Checks that ``axes`` is a non-empty ordered subset of ``"xyz"``.

    Args:
        axes: Candidate axes string, e.g. ``"xy"``.
        where: Name of the key or flag, for the error message.

    Returns:
        The validated axes string.

    Raises:
        RobotModelError: When the string is empty, repeats an axis, or has other letters.
    """
    ok = (
        len(axes) > 0
        and all(a in AXIS_INDEX for a in axes)
        and len(set(axes)) == len(axes)
        and list(axes) == sorted(axes)
    )
    if not ok:
        raise RobotModelError(
            f"{where}: task axes must be an ordered, non-empty subset of 'xyz' "
            f"(e.g. 'xy', 'yz', 'xyz'), got {axes!r}"
        )
    return axes


def _vector3(value: object, key: str, file: str) -> tuple[float, float, float]:
    if not isinstance(value, Sequence) or isinstance(value, str) or len(value) != 3:
        raise ConfigError(f"{file}: {key}: expected a list of 3 numbers, got {value!r}")
    out = []
    for x in value:
        if isinstance(x, bool) or not isinstance(x, int | float) or not math.isfinite(x):
            raise ConfigError(f"{file}: {key}: expected finite numbers, got {value!r}")
        out.append(float(x))
    return (out[0], out[1], out[2])


MAX_GRAVITY = 1000.0
"""The largest gravity magnitude a robot file may give [m/s^2] (about 100 g)."""


def _gravity(value: object, file: str) -> tuple[float, float, float]:
    gravity = _vector3(value, "gravity", file)
    if math.hypot(*gravity) > MAX_GRAVITY:
        raise ConfigError(
            f"{file}: gravity: |g| = {math.hypot(*gravity):g} m/s^2 exceeds {MAX_GRAVITY:g} m/s^2 "
            "(Earth: 9.81)"
        )
    return gravity


def _number_list(value: object, key: str, file: str) -> tuple[float, ...]:
    if not isinstance(value, Sequence) or isinstance(value, str):
        raise ConfigError(f"{file}: {key}: expected a list of numbers, got {value!r}")
    out = []
    for x in value:
        if isinstance(x, bool) or not isinstance(x, int | float) or not math.isfinite(x) or x < 0:
            raise ConfigError(f"{file}: {key}: expected finite numbers >= 0, got {value!r}")
        out.append(float(x))
    return tuple(out)


def friction_override_from_mapping(value: object, key: str, file: str) -> FrictionOverride:
    """Builds a :class:`FrictionOverride` from ``{viscous, coulomb, coulomb_smoothing}``."""
    if value is None:
        return FrictionOverride()
    if not isinstance(value, Mapping):
        raise ConfigError(f"{file}: {key}: expected a mapping, got {value!r}")
    valid = {"viscous", "coulomb", "coulomb_smoothing"}
    unknown = set(value) - valid
    if unknown:
        raise ConfigError(
            f"{file}: {key}: unknown key(s) {sorted(unknown)}; valid: {sorted(valid)}"
        )
    smoothing = value.get("coulomb_smoothing")
    if smoothing is not None and (
        isinstance(smoothing, bool)
        or not isinstance(smoothing, int | float)
        or not math.isfinite(smoothing)
        or smoothing <= 0
    ):
        raise ConfigError(
            f"{file}: {key}.coulomb_smoothing: expected a finite number > 0, got {smoothing!r}"
        )
    return FrictionOverride(
        viscous=None
        if value.get("viscous") is None
        else _number_list(value["viscous"], f"{key}.viscous", file),
        coulomb=None
        if value.get("coulomb") is None
        else _number_list(value["coulomb"], f"{key}.coulomb", file),
        coulomb_smoothing=None if smoothing is None else float(smoothing),
    )


ROBOT_FILE_KEYS = ("urdf", "example_robot_data", "gravity", "task", "lock", "friction")
TASK_KEYS = ("frame", "offset", "axes")


def load_robot_file(path: Path) -> RobotDescription:
    """Reads a robot file (YAML) into a :class:`RobotDescription`.

    Args:
        path: Path to the robot file. A ``urdf`` entry is resolved relative to its folder.

    Returns:
        The description.

    Raises:
        UrdfNotFoundError: The file does not exist.
        ConfigError: The file does not parse or has unknown, missing or mistyped keys.
    """
    if not path.is_file():
        raise UrdfNotFoundError(f"robot file not found: {path}")
    file = str(path)
    data = load_yaml(path).data  # duplicate keys refused (both lines), like experiment files
    if not isinstance(data, Mapping):
        raise ConfigError(f"{file}: expected a mapping at the top level, got {type(data).__name__}")
    unknown = set(data) - set(ROBOT_FILE_KEYS)
    if unknown:
        raise ConfigError(
            f"{file}: unknown key(s) {sorted(unknown)}; valid: {list(ROBOT_FILE_KEYS)}"
        )
    if ("urdf" in data) == ("example_robot_data" in data):
        raise ConfigError(f"{file}: give exactly one of 'urdf' (a path) or 'example_robot_data'")
    if "urdf" in data:
        urdf = (path.parent / str(data["urdf"])).resolve()
        source, kind = str(urdf), "urdf"
    else:
        source, kind = str(data["example_robot_data"]), "example_robot_data"
    task = data.get("task") or {}
    if not isinstance(task, Mapping):
        raise ConfigError(f"{file}: task: expected a mapping with keys {list(TASK_KEYS)}")
    unknown = set(task) - set(TASK_KEYS)
    if unknown:
        raise ConfigError(
            f"{file}: task: unknown key(s) {sorted(unknown)}; valid: {list(TASK_KEYS)}"
        )
    lock = data.get("lock") or {}
    if isinstance(lock, Sequence) and not isinstance(lock, str):
        lock = {str(name): None for name in lock}
    if not isinstance(lock, Mapping):
        raise ConfigError(f"{file}: lock: expected a mapping joint name -> angle or null")
    for name, angle in lock.items():
        if angle is not None and (
            isinstance(angle, bool)
            or not isinstance(angle, int | float)
            or not math.isfinite(angle)
        ):
            raise ConfigError(f"{file}: lock.{name}: expected a finite angle [rad] or null")
    try:
        axes = validate_task_axes(str(task.get("axes", "xyz")), f"{file}: task.axes")
    except RobotModelError as exc:
        raise ConfigError(str(exc)) from exc
    return RobotDescription(
        source=source,
        source_kind=kind,
        gravity=_gravity(data.get("gravity", DEFAULT_GRAVITY), file),
        task_frame=None if task.get("frame") is None else str(task["frame"]),
        task_offset=_vector3(task.get("offset", (0.0, 0.0, 0.0)), "task.offset", file),
        task_axes=axes,
        locked_joints={str(k): (None if v is None else float(v)) for k, v in lock.items()},
        friction=friction_override_from_mapping(data.get("friction"), "friction", file),
        description_file=file,
    )


def resolve_robot(robot: object, search_dirs: Sequence[Path] = ()) -> RobotDescription:
    """Turns a ROBOT argument into a description.

    ROBOT is a robot file (``.yaml``/``.yml``), a URDF path (``.urdf``), an
    example-robot-data model name (e.g. ``ur5``), or a ``pinocchio.Model`` built in code. A
    bare name that matches ``<dir>/<name>.yaml`` in one of ``search_dirs`` is taken as that
    robot file, else a shipped
    robot of that name (``planar_2dof``, :func:`safesync.shipped.shipped_robot_path`).

    Args:
        robot: The argument.
        search_dirs: Folders searched for ``<robot>.yaml`` when ``robot`` is a bare name.

    Returns:
        The description (URDF descriptions get default gravity and task settings).

    Raises:
        UrdfNotFoundError: A path that does not exist.
    """
    if hasattr(robot, "njoints") and hasattr(robot, "frames"):  # a pinocchio.Model
        name = getattr(robot, "name", "") or "model"
        return RobotDescription(
            source=f"<pinocchio.Model {name}>", source_kind="model", model=robot
        )
    text = str(robot)
    path = Path(text).expanduser()
    suffix = path.suffix.lower()
    if suffix in (".yaml", ".yml"):
        return load_robot_file(path.resolve())
    if suffix == ".urdf" or path.suffix:
        if not path.is_file():
            raise UrdfNotFoundError(f"URDF file not found: {path}")
        return RobotDescription(source=str(path.resolve()), source_kind="urdf")
    for folder in search_dirs:
        candidate = folder / f"{text}.yaml"
        if candidate.is_file():
            return load_robot_file(candidate.resolve())
    shipped = shipped_robot_path(text)
    if shipped is not None:
        return load_robot_file(shipped.resolve())
    return RobotDescription(source=text, source_kind="example_robot_data")
