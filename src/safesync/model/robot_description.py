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
from safesync.settings.robot_sections import FrictionConfig, robot_file_from_document
from safesync.settings.yaml_source import load_yaml
from safesync.shipped import shipped_robot_path

DEFAULT_GRAVITY = (0.0, 0.0, -9.81)
"""Gravity used when neither the robot file nor the caller gives one [m/s^2], world frame."""

AXIS_INDEX = {"x": 0, "y": 1, "z": 2}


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
        friction: Friction override (the robot file's ``friction`` section).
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
    friction: FrictionConfig = FrictionConfig()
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


def load_robot_file(path: Path) -> RobotDescription:
    """Reads a robot file (YAML) into a :class:`RobotDescription`.

    Args:
        path: Path to the robot file. A ``urdf`` entry is resolved relative to its folder.

    Returns:
        The description.

    Raises:
        UrdfNotFoundError: The file does not exist.
        ConfigError: The file does not parse or has unknown, missing or mistyped keys (every
            problem at once, ``file:line: key: rule``: the robot file is the settings
            section :class:`~safesync.settings.RobotFile`).
    """
    if not path.is_file():
        raise UrdfNotFoundError(f"robot file not found: {path}")
    robot_file = robot_file_from_document(load_yaml(path))  # every problem, with its line
    if robot_file.urdf_path is not None:
        source, kind = str(robot_file.urdf_path), "urdf"
    else:
        source, kind = str(robot_file.example_robot_data), "example_robot_data"
    task = robot_file.task
    return RobotDescription(
        source=source,
        source_kind=kind,
        gravity=robot_file.gravity,
        task_frame=task.frame,
        task_offset=task.offset,
        task_axes=task.axes,
        locked_joints=dict(robot_file.lock),
        friction=FrictionConfig() if robot_file.friction is None else robot_file.friction,
        description_file=str(path),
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
