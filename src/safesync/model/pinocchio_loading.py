"""Building the true Pinocchio model of a robot description, with validation.

The result is a :class:`LoadedModel`: the reduced (joints locked) Pinocchio model, its gravity
set from the description, a task-point frame ``safesync_task_point`` added at the requested
frame plus offset, and the friction coefficients read from the URDF ``<dynamics>`` tags (or the
override). Pinocchio's ``rnea``/``aba`` ignore ``model.damping``/``model.friction``, so friction
is carried separately and added by the plant and the regressor alike.
"""

from __future__ import annotations

import dataclasses
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pinocchio as pin

from safesync.exceptions import (
    InputError,
    InvalidInertiaError,
    JointLockError,
    RobotModelError,
    TaskDimensionError,
    UnknownFrameError,
    UrdfNotFoundError,
    UrdfParseError,
)
from safesync.model.robot_description import RobotDescription
from safesync.settings.rules import POSITIVE
from safesync.shipped import shipped_robots

TASK_POINT_FRAME = "safesync_task_point"
DEFAULT_COULOMB_SMOOTHING = 0.01
"""Default velocity scale epsilon [rad/s] of the smooth Coulomb model f_c tanh(v / epsilon)."""


@dataclasses.dataclass(frozen=True)
class LoadedModel:
    """A validated Pinocchio model with its task point and friction.

    Attributes:
        model: Reduced Pinocchio model (gravity set, task-point frame added). Treat as read-only.
        urdf_path: The URDF it was built from.
        task_frame_id: Id of the ``safesync_task_point`` frame.
        task_parent_frame: Name of the frame the task point was attached to.
        task_axes: Indices of the world axes forming the task space.
        viscous: Viscous friction coefficients [N m s/rad], shape (nv,).
        coulomb: Coulomb friction levels [N m], shape (nv,).
        coulomb_smoothing: Smooth-Coulomb velocity scale [rad/s].
        link_names: Name of the link (body) carried by each joint, index 1..njoints-1 (0: universe).
    """

    model: pin.Model
    urdf_path: str
    task_frame_id: int
    task_parent_frame: str
    task_axes: tuple[int, ...]
    viscous: np.ndarray
    coulomb: np.ndarray
    coulomb_smoothing: float
    link_names: tuple[str, ...]


def urdf_path_of(description: RobotDescription) -> Path:
    """The URDF file of a description (resolving example-robot-data names)."""
    if description.source_kind == "urdf":
        path = Path(description.source)
        if not path.is_file():
            raise UrdfNotFoundError(f"URDF file not found: {path}")
        return path
    try:
        from example_robot_data.robots_loader import ROBOTS

    except ImportError as exc:  # pragma: no cover - dependency is declared
        raise RobotModelError("example-robot-data is not installed") from exc
    name = description.source
    if name not in ROBOTS:
        raise UrdfNotFoundError(
            f"unknown robot {name!r}: not a file, not a shipped robot "
            f"({', '.join(item.name for item in shipped_robots())}) and not an "
            f"example-robot-data model; known models: {', '.join(sorted(ROBOTS))}"
        )
    loader = ROBOTS[name]()
    return Path(loader.df_path).resolve()


def _parse_urdf(path: Path) -> tuple[pin.Model, dict[str, tuple[float, float]]]:
    """Parses the URDF with Pinocchio, and reads ``<dynamics>`` per joint name with ElementTree."""
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise UrdfParseError(f"{path}: not valid XML: {exc}") from exc
    if root.tag != "robot":
        raise UrdfParseError(f"{path}: root element is <{root.tag}>, expected <robot>")
    dynamics: dict[str, tuple[float, float]] = {}
    for joint in root.iter("joint"):
        dyn = joint.find("dynamics")
        if dyn is not None:
            try:
                values = (float(dyn.get("damping", 0.0)), float(dyn.get("friction", 0.0)))
            except ValueError as exc:
                raise UrdfParseError(
                    f"{path}: joint {joint.get('name')!r}: <dynamics> values must be numbers"
                ) from exc
            if not all(np.isfinite(v) and v >= 0.0 for v in values):
                raise UrdfParseError(
                    f"{path}: joint {joint.get('name')!r}: <dynamics damping={values[0]} "
                    f"friction={values[1]}> must be finite and >= 0 (negative friction injects "
                    "energy)"
                )
            dynamics[joint.get("name", "")] = values
    for link in root.iter("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        mass = inertial.find("mass")
        try:
            value = float(mass.get("value", "")) if mass is not None else 0.0  # "": no number
        except (TypeError, ValueError) as exc:
            raise UrdfParseError(
                f"{path}: link {link.get('name')!r}: mass is not a number"
            ) from exc
        tensor = inertial.find("inertia")
        if tensor is None:
            raise InvalidInertiaError(
                f"{path}: link {link.get('name')!r}: <inertial> has no <inertia>"
            )
        try:
            i = {k: float(tensor.get(k, 0.0)) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
        except ValueError as exc:
            raise UrdfParseError(
                f"{path}: link {link.get('name')!r}: inertia is not numeric"
            ) from exc
        if value < 0.0 or not np.isfinite(value):
            raise InvalidInertiaError(
                f"{path}: link {link.get('name')!r} has non-positive mass {value} "
                "(use mass > 0, or omit <inertial> for a massless frame)"
            )
        if value == 0.0:
            if any(i.values()):
                raise InvalidInertiaError(
                    f"{path}: link {link.get('name')!r} has mass 0 but a non-zero inertia tensor"
                )
            # A massless link (a frame); a moving body of zero mass is caught after merging.
            continue
        matrix = np.array(
            [
                [i["ixx"], i["ixy"], i["ixz"]],
                [i["ixy"], i["iyy"], i["iyz"]],
                [i["ixz"], i["iyz"], i["izz"]],
            ]
        )
        problem = inertia_problem(value, matrix)
        if problem is not None:
            raise InvalidInertiaError(
                f"{path}: link {link.get('name')!r}: {problem}: ixx={i['ixx']}, ixy={i['ixy']}, "
                f"ixz={i['ixz']}, iyy={i['iyy']}, iyz={i['iyz']}, izz={i['izz']}"
            )
    _check_joint_limits(root, path)
    try:
        model = pin.buildModelFromUrdf(str(path))
    except (RuntimeError, ValueError) as exc:
        raise UrdfParseError(f"{path}: Pinocchio cannot build a model: {exc}") from exc
    return model, dynamics


def _validate_inertias(model: pin.Model, path: Path) -> None:
    for j in range(1, model.njoints):
        inertia = model.inertias[j]
        if not inertia.mass > 0.0:
            moved = [model.inertias[k].mass for k in model.subtrees[j]]
            raise InvalidInertiaError(
                f"{path}: the body moved by joint {model.names[j]!r} has non-positive mass "
                f"{inertia.mass}",
                joint=model.names[j],
                massless_subtree=not any(mass > 0.0 for mass in moved),
            )
        problem = inertia_problem(inertia.mass, np.asarray(inertia.inertia))
        if problem is not None:
            raise InvalidInertiaError(
                f"{path}: the body moved by joint {model.names[j]!r}: {problem}"
            )


MAX_MASS_KG = 1e6
"""The largest mass of a link [kg] (a larger one is a unit mistake, not a robot)."""

MAX_INERTIA_KG_M2 = 1e6
"""The largest principal moment of inertia of a link [kg m^2]."""


def inertia_problem(mass: float, tensor: np.ndarray) -> str | None:
    """What is wrong with a body's mass and rotational inertia about its COM, or None.

    Accepted, as Pinocchio accepts them: 0 < mass <= 1e6 kg and a symmetric tensor whose
    principal moments are >= 0 (positive *semi*-definite: a thin rod has one zero moment) and
    satisfy the triangle inequality I_a + I_b >= I_c of a physical body, both up to a rounding
    allowance of 1e-9 of the largest moment. A negative moment stays refused.
    """
    if not (np.isfinite(mass) and 0.0 < mass <= MAX_MASS_KG):
        return f"mass {mass} kg is not in (0, {MAX_MASS_KG:g}] kg"
    if not np.all(np.isfinite(tensor)):
        return "the inertia tensor is not finite"
    moments = np.linalg.eigvalsh(tensor)
    allowance = 1e-9 * max(float(np.max(np.abs(moments))), 1e-300)
    shown = np.array2string(moments, precision=4)
    if moments.min() < -allowance:
        return (
            "the inertia tensor is not positive semi-definite: it has a negative principal "
            f"moment (eigenvalues {shown})"
        )
    if moments.max() > MAX_INERTIA_KG_M2:
        return f"a principal moment exceeds {MAX_INERTIA_KG_M2:g} kg m^2 (eigenvalues {shown})"
    a, b, c = moments  # ascending: the binding inequality is a + b >= c
    if a + b < c - allowance:
        return (
            "the principal moments violate the triangle inequality I1 + I2 >= I3 of a physical "
            f"body (eigenvalues {shown})"
        )
    return None


def _check_joint_limits(root: ET.Element, path: Path) -> None:
    """Every ``<limit>`` is numeric, lower <= upper, effort and velocity >= 0."""
    for joint in root.iter("joint"):
        limit = joint.find("limit")
        if limit is None:
            continue
        name = joint.get("name")
        try:
            values = {k: float(text) for k in ("lower", "upper", "effort", "velocity")
                      if (text := limit.get(k)) is not None}  # fmt: skip
        except ValueError as exc:
            raise UrdfParseError(f"{path}: joint {name!r}: <limit> values must be numbers") from exc
        if any(not np.isfinite(v) for v in values.values()):
            raise UrdfParseError(
                f"{path}: joint {name!r}: <limit {_attributes(values)}> must be finite"
            )
        lower, upper = values.get("lower"), values.get("upper")
        if lower is not None and upper is not None and lower > upper:
            raise UrdfParseError(
                f"{path}: joint {name!r}: <limit lower={lower:g} upper={upper:g}> has lower > upper"
            )
        for key in ("effort", "velocity"):
            if values.get(key, 0.0) < 0.0:
                raise UrdfParseError(
                    f"{path}: joint {name!r}: <limit {key}={values[key]:g}> must be >= 0"
                )


def _limit_override(key: str, values, joint_names: tuple[str, ...]) -> np.ndarray:
    """An effort or velocity limit override: one finite number > 0 per (unlocked) joint, the
    rule of the experiment file's ``robot.limits`` (:data:`safesync.settings.rules.POSITIVE`).

    Raises:
        RobotModelError: The wrong count, or a value that is not a finite number > 0 (naming
            the key and the joint).
    """
    if len(values) != len(joint_names):
        raise RobotModelError(
            f"{key}: expected {len(joint_names)} values (one per joint: "
            f"{', '.join(joint_names)}), got {len(values)}"
        )
    for joint, value in zip(joint_names, values, strict=True):
        try:
            POSITIVE.check(value, f"{key}: joint {joint!r}")
        except InputError as error:
            raise RobotModelError(str(error)) from None
    return np.array(values, dtype=float)


def _attributes(values: dict[str, float]) -> str:
    return " ".join(f"{k}={v:g}" for k, v in values.items())


def _position_limits(model: pin.Model, joint: pin.JointModel) -> tuple[float, float] | None:
    """The finite [lower, upper] position limits of a 1-DoF joint, or None (none given)."""
    lower = float(model.lowerPositionLimit[joint.idx_q])
    upper = float(model.upperPositionLimit[joint.idx_q])
    if not (np.isfinite(lower) and np.isfinite(upper)) or max(abs(lower), abs(upper)) > 1e300:
        return None
    return lower, upper


def _locked_value(model: pin.Model, jid: int, name: str, value: object, path: Path) -> None:
    """Checks the angle ``value`` (None: neutral) a joint is to be locked at."""
    if value is None:
        return
    if (
        isinstance(value, bool)
        or not isinstance(value, int | float | np.floating)
        or not np.isfinite(value)
    ):
        raise JointLockError(
            f"{path}: cannot lock joint {name!r} at {value!r}: expected a finite angle [rad] "
            "or None for the neutral value",
            joint=name,
        )
    joint = model.joints[jid]
    if joint.nq == 2 and joint.nv == 1:
        return  # a continuous joint: every angle is within its (absent) limits
    if joint.nq != 1:
        raise JointLockError(
            f"{path}: joint {name!r} has {joint.nq} configuration variables; "
            "only 1-DoF joints can be locked at a given value (use null for neutral)",
            joint=name,
        )
    limits = _position_limits(model, joint)
    if limits is not None and not limits[0] <= float(value) <= limits[1]:
        unit = "m" if joint.shortname().removeprefix("JointModel").startswith("P") else "rad"
        raise JointLockError(
            f"{path}: cannot lock joint {name!r} at {float(value):g} {unit}: outside its "
            f"position limits [{limits[0]:g}, {limits[1]:g}] {unit}",
            joint=name,
        )


def locked_joint_reference(
    model: pin.Model, locked: Mapping[str, float | None], path: Path
) -> tuple[list[int], np.ndarray]:
    """The joints to lock and the configuration they are locked at.

    Args:
        model: The full model parsed from the URDF.
        locked: Joint name -> angle [rad] (None: the neutral value), see
            :func:`~safesync.model.joint_locks.lock_mapping`.
        path: The URDF (for messages).

    Returns:
        The sorted joint ids and the reference configuration q_ref (shape (model.nq,)) to pass
        to ``pin.buildReducedModel`` (for the kinematic model and its geometry models alike).

    Raises:
        JointLockError: An empty or unknown joint name (the message lists the joints), an angle
            that is not finite or lies outside the joint's position limits (the message gives
            them), or an angle for a joint of more than one configuration variable.
    """
    names = list(model.names)
    joints = ", ".join(n for n in names if n != "universe")
    ids = []
    reference = pin.neutral(model)
    for name, value in locked.items():
        if not str(name).strip():
            raise JointLockError(
                f"{path}: cannot lock a joint of empty name; name one of the joints: {joints}"
            )
        if name not in names or name == "universe":
            raise JointLockError(
                f"{path}: cannot lock joint {name!r}: no such joint; joints: {joints}", joint=name
            )
        jid = names.index(name)
        _locked_value(model, jid, name, value, path)
        ids.append(jid)
        if value is not None:
            joint = model.joints[jid]
            if joint.nq == 1:
                reference[joint.idx_q] = value
            else:
                reference[joint.idx_q : joint.idx_q + 2] = (np.cos(value), np.sin(value))
    return sorted(ids), reference


def reduced_model(
    model: pin.Model,
    joint_ids: list[int],
    reference: np.ndarray,
    geometry_models: tuple[pin.GeometryModel, ...] = (),
) -> tuple[pin.Model, tuple[pin.GeometryModel, ...]]:
    """``pin.buildReducedModel``, also for a URDF that gives a link and a joint one name.

    While it reduces a model, Pinocchio (4.1) looks frames up by name without their type, and
    raises "Several frames match the filter" on a name two frames share: the SO-100's URDF names
    both its last link and the joint after it ``gripper``, so locking that joint, or any joint
    before it, failed. The frames whose names are shared are renamed to unique names for the
    call and given their names back afterwards (the reduced model has the same frames, at the
    same places, as a reduction of the model with unique names; nothing else changes).

    Args:
        model: The full model.
        joint_ids: Joints to lock (sorted ids of ``model``).
        reference: The configuration they are locked at, shape (model.nq,).
        geometry_models: Geometry models of ``model`` to reduce along (e.g. the visual one).

    Returns:
        The reduced model and the reduced geometry models (in the order given).
    """
    names = [frame.name for frame in model.frames]
    shared = {name for name in names if names.count(name) > 1}
    work, original = model, {}
    if shared:
        work = pin.Model(model)
        for index, name in enumerate(names):
            if name not in shared:
                continue
            unique = f"{name}@frame{index}"
            while unique in names:
                unique += "_"
            original[unique] = name
            frame = work.frames[index]
            if frame.type == pin.FrameType.JOINT and work.names[frame.parentJoint] == name:
                work.names[frame.parentJoint] = unique
            frame.name = unique
            work.frames[index] = frame
    if geometry_models:
        reduced, geometries = pin.buildReducedModel(
            work, list(geometry_models), joint_ids, reference
        )
        geometries = tuple(geometries)
    else:
        reduced, geometries = pin.buildReducedModel(work, joint_ids, reference), ()
    for index in range(len(reduced.frames)):
        frame = reduced.frames[index]
        if frame.name in original:
            frame.name = original[frame.name]
            reduced.frames[index] = frame
    for index in range(reduced.njoints):
        if reduced.names[index] in original:
            reduced.names[index] = original[reduced.names[index]]
    return reduced, geometries


def frame_index(model: pin.Model, name: str, path: Path | str) -> int:
    """The id of the frame ``name``: the only frame of that name, or, when a link and a joint
    share the name (as ``gripper`` on the SO-100), the link's (BODY) frame.

    Raises:
        UnknownFrameError: No frame of that name, or several and none of them (or more than one)
            a link; the message lists the frames.
    """
    matches = [i for i, frame in enumerate(model.frames) if frame.name == name]
    links = [i for i in matches if model.frames[i].type == pin.FrameType.BODY]
    if len(matches) == 1 or len(links) == 1:
        return matches[0] if len(matches) == 1 else links[0]
    frames = ", ".join(f"{f.name} ({f.type.name})" for f in model.frames)
    problem = "does not exist" if not matches else "is ambiguous (several frames, not one link)"
    raise UnknownFrameError(f"{path}: task frame {name!r} {problem}; frames: {frames}")


def _lock_joints(model: pin.Model, locked: dict, path: Path) -> pin.Model:
    if not locked:
        return model
    ids, reference = locked_joint_reference(model, locked, path)
    return reduced_model(model, ids, reference)[0]


def _link_names(model: pin.Model) -> tuple[str, ...]:
    names = ["universe"]
    for j in range(1, model.njoints):
        body = [f.name for f in model.frames if f.type == pin.FrameType.BODY and f.parentJoint == j]
        names.append(body[0] if body else model.names[j])
    return tuple(names)


def _from_code(
    description: RobotDescription,
) -> tuple[Path, pin.Model, dict[str, tuple[float, float]]]:
    """A model built in code: a copy of it, and its per-joint damping and friction (what
    ``<dynamics>`` gives for a URDF), read from ``model.damping`` and ``model.friction``."""
    if not isinstance(description.model, pin.Model):
        raise RobotModelError(f"expected a pinocchio.Model, got {type(description.model).__name__}")
    model = pin.Model(description.model)
    dynamics = {}
    for j in range(1, model.njoints):
        if model.joints[j].nv == 1:
            idx = model.joints[j].idx_v
            dynamics[model.names[j]] = (float(model.damping[idx]), float(model.friction[idx]))
    return Path(description.source), model, dynamics


def _add_task_frame(model: pin.Model, description: RobotDescription, path: Path) -> tuple[int, str]:
    """Adds the task point frame (``TASK_POINT_FRAME``, at ``description.task_offset`` [m] in
    the task frame, by default the model's last frame) to ``model``.

    Returns:
        The new frame's id and the name of the frame it is attached to.

    Raises:
        UnknownFrameError: The task frame does not exist (the message lists those that do).
    """
    frame_names = [f.name for f in model.frames]
    parent_name = description.task_frame or frame_names[-1]
    if parent_name not in frame_names:
        raise UnknownFrameError(
            f"{path}: task frame {parent_name!r} does not exist; frames: {', '.join(frame_names)}"
        )
    parent_id = frame_index(model, parent_name, path)
    parent = model.frames[parent_id]
    offset = pin.SE3(np.eye(3), np.array(description.task_offset, dtype=float))
    task_frame = pin.Frame(
        TASK_POINT_FRAME,
        parent.parentJoint,
        parent_id,
        parent.placement * offset,
        pin.FrameType.OP_FRAME,
    )
    return model.addFrame(task_frame, False), parent_name


def _friction(
    model: pin.Model, description: RobotDescription, dynamics: dict
) -> tuple[np.ndarray, np.ndarray]:
    """The viscous [N m s/rad] and Coulomb [N m] friction per joint: the URDF's ``<dynamics
    damping friction>`` (``dynamics``: joint name -> (damping, friction)), replaced by the
    description's friction override where it gives values.

    Raises:
        RobotModelError: An override with other than one value per joint.
    """
    viscous = np.zeros(model.nv)
    coulomb = np.zeros(model.nv)
    for j in range(1, model.njoints):
        damping, friction = dynamics.get(model.names[j], (0.0, 0.0))
        viscous[model.joints[j].idx_v] = damping
        coulomb[model.joints[j].idx_v] = friction
    override = description.friction
    for name, values, target in (
        ("viscous", override.viscous, viscous),
        ("coulomb", override.coulomb, coulomb),
    ):
        if values is not None:
            if len(values) != model.nv:
                raise RobotModelError(
                    f"friction.{name}: expected {model.nv} values (one per joint), "
                    f"got {len(values)}"
                )
            target[:] = values
    return viscous, coulomb


def _override_limits(model: pin.Model, description: RobotDescription) -> None:
    """Replaces the model's effort [N m] and velocity [rad/s] limits by the description's,
    where it gives them.

    Raises:
        RobotModelError: A list with other than one value per joint, or a value that is not a
            finite number > 0.
    """
    for name, values, target in (
        ("robot.limits.effort", description.effort_limits, model.effortLimit),
        ("robot.limits.velocity", description.velocity_limits, model.velocityLimit),
    ):
        if values is not None:
            target[:] = _limit_override(name, values, tuple(model.names[1:]))


def load_pinocchio_model(description: RobotDescription) -> LoadedModel:
    """Builds and validates the true model of a robot description.

    Args:
        description: What to load and how to define its task space.

    Returns:
        The loaded model.

    Raises:
        UrdfNotFoundError: Missing file or unknown model name.
        UrdfParseError: The URDF does not parse.
        InvalidInertiaError: A link with mass <= 0 or a non positive definite inertia.
        JointLockError: A joint to lock does not exist or cannot be locked as asked.
        UnknownFrameError: The task frame does not exist (the message lists those that do).
        TaskDimensionError: Fewer degrees of freedom than task axes (n >= m is needed).
        RobotModelError: A friction or limit override with other than one value per joint.
    """
    if description.source_kind == "model":
        path, model, dynamics = _from_code(description)
    else:
        path = urdf_path_of(description)
        model, dynamics = _parse_urdf(path)
    model = _lock_joints(model, dict(description.locked_joints), path)
    _validate_inertias(model, path)
    model.gravity = pin.Motion(np.array(description.gravity, dtype=float), np.zeros(3))
    task_frame_id, parent_name = _add_task_frame(model, description, path)

    axes = description.task_axis_indices
    if model.nv < len(axes):
        raise TaskDimensionError(
            f"{path}: the model has {model.nv} degrees of freedom (joints: "
            f"{', '.join(model.names[1:])}) but the task space {description.task_axes!r} has "
            f"dimension {len(axes)}: at least as many joints as task axes are needed; choose "
            "fewer task axes or unlock joints",
            joints=tuple(model.names[1:]),
        )
    viscous, coulomb = _friction(model, description, dynamics)
    _override_limits(model, description)
    smoothing = description.friction.coulomb_smoothing or DEFAULT_COULOMB_SMOOTHING
    return LoadedModel(
        model=model,
        urdf_path=str(path),
        task_frame_id=task_frame_id,
        task_parent_frame=parent_name,
        task_axes=axes,
        viscous=viscous,
        coulomb=coulomb,
        coulomb_smoothing=float(smoothing),
        link_names=_link_names(model),
    )
