"""``safesync inspect ROBOT``: what safesync makes of a robot, and whether its model is consistent.

Loads ROBOT (a robot file, a URDF path, an example-robot-data name or a bare name found in
``robots/``), prints its degrees of freedom, task definition, gravity, the true kinematic and
dynamic base parameters zeta_j and zeta_y with their names, the friction, the task-space extent
swept by random configurations, and then checks the model identities of
:mod:`safesync.model.identities` on seeded random states. Exit status 0 when every identity
holds, 1 when one fails, 2 for bad input.

``--json`` prints one JSON object instead; ``--export FILE.npz`` also writes the sampled states
and the regressors evaluated on them (written atomically).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

from safesync.exceptions import InputError, JointLockError

if TYPE_CHECKING:  # imported inside the functions, so that ``safesync inspect --help`` is fast
    import numpy as np

    from safesync.model import RobotModel
    from safesync.model.identities import IdentityResult, ReachableExtent, SampledStates

DEFAULT_SAMPLES = 200
DEFAULT_SEED = 0
SEARCH_DIRS = (Path("robots"),)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Registers the flags of ``safesync inspect``."""
    parser.add_argument(
        "robot",
        metavar="ROBOT",
        help="robot file (.yaml), URDF path, example-robot-data name (e.g. ur5) or a bare name "
        "found as robots/<name>.yaml",
    )
    parser.add_argument("--task-frame", metavar="F", help="frame carrying the task point")
    parser.add_argument(
        "--task-offset", metavar="x,y,z", help="task-point offset in the task frame [m]"
    )
    parser.add_argument("--task-axes", metavar="AXES", help="controlled world axes, e.g. xy, xyz")
    parser.add_argument(
        "--lock",
        metavar="j1,j2",
        help="joints to lock, comma separated; NAME locks at the neutral value, NAME=ANGLE at "
        "ANGLE [rad]",
    )
    parser.add_argument("--gravity", metavar="x,y,z", help="world gravity [m/s^2]")
    parser.add_argument(
        "--estimate-all",
        action="store_true",
        help="treat structurally zero offsets and inertial components as unknown too",
    )
    parser.add_argument(
        "--samples",
        metavar="N",
        default=str(DEFAULT_SAMPLES),
        help=f"random states for the identity checks and the export (default {DEFAULT_SAMPLES})",
    )
    parser.add_argument(
        "--seed",
        metavar="S",
        default=str(DEFAULT_SEED),
        help=f"random seed (default {DEFAULT_SEED})",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument(
        "--export",
        metavar="FILE.npz",
        help="write the sampled states, W_j and W_y stacked over the samples, zeta_j and zeta_y",
    )


# --------------------------------------------------------------------------------------------
# Flag parsing


def parse_vector3(text: str, flag: str) -> tuple[float, float, float]:
    """Parses ``"x,y,z"`` into three finite floats.

    Raises:
        InputError: Naming ``flag`` and the value when it is not three finite numbers.
    """
    parts = [p.strip() for p in str(text).split(",")]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise InputError(f"{flag}: expected 3 comma-separated finite numbers x,y,z, got {text!r}")
    return (values[0], values[1], values[2])


def parse_lock(text: str) -> dict[str, float | None]:
    """Parses ``"j1,j2=0.5"`` into ``{"j1": None, "j2": 0.5}`` (None: the neutral value).

    Raises:
        InputError: An angle that is not a finite number.
        JointLockError: A joint given twice (:func:`~safesync.model.joint_locks.lock_mapping`;
            an empty name is refused by the loader, which lists the model's joints).
    """
    from safesync.model.joint_locks import lock_mapping

    pairs: list[tuple[str, float | None]] = []
    for item in str(text).split(","):
        name, sep, angle = item.partition("=")
        name = name.strip()
        if not sep or not name:
            pairs.append((name, None))
            continue
        try:
            value = float(angle)
        except ValueError:
            value = math.nan
        if not math.isfinite(value):
            raise InputError(
                f"--lock: joint {name!r}: expected NAME or NAME=ANGLE with a finite angle [rad], "
                f"got {item.strip()!r}"
            )
        pairs.append((name, value))
    return lock_mapping(pairs, "--lock")


@contextlib.contextmanager
def lock_flag_errors(lock: object) -> Iterator[None]:
    """Names ``--lock`` in a :class:`JointLockError` of the model loaded under it: when the
    flag is given (``lock`` not None), its list replaces the robot file's, so the error is
    about the flag's joint."""
    try:
        yield
    except JointLockError as error:
        if lock is None:
            raise
        raise JointLockError(f"--lock: {error}", joint=error.joint) from error


def parse_int(text: str, flag: str, minimum: int, maximum: int | None = None) -> int:
    """Parses an integer in [minimum, maximum]; raises :class:`InputError` naming ``flag``."""
    from safesync.settings.rules import IntegerRule

    try:
        value = int(str(text).strip())
    except ValueError:
        value = None
    rule = IntegerRule(minimum, maximum)
    if value is None or not rule.accepts(value):
        raise InputError(f"{flag}: expected {rule.describe()}, got {text!r}")
    return value


MAX_SAMPLES = 100_000
"""The largest ``--samples`` (the stacked regressors of 10^5 states take about 0.1-1 GB)."""


def _export_path(text: str) -> Path:
    path = Path(text).expanduser()
    if path.is_dir():
        raise InputError(f"--export: {text!r} is a folder; give a file name such as states.npz")
    if not path.parent.is_dir():
        raise InputError(f"--export: folder of {text!r} does not exist: {path.parent}")
    return path


# --------------------------------------------------------------------------------------------
# Export


def export_arrays(robot: RobotModel, states: SampledStates) -> dict[str, np.ndarray]:
    """The arrays written by ``--export``: states, W_j and W_y stacked over the samples, etc."""
    import numpy as np

    kin, dyn = robot.kinematic, robot.dynamic
    count = states.q.shape[0]
    W_j = np.empty((count, len(kin.task_axes), kin.size))
    W_y = np.empty((count, robot.dof, dyn.size))
    for k in range(count):
        W_j[k] = kin.regressor(states.q[k], states.v[k])
        dyn.regressor_into(states.q[k], states.v[k], states.vr[k], states.ar[k], W_y[k])
    return {
        "q": states.q,
        "v": states.v,
        "vr": states.vr,
        "ar": states.ar,
        "W_j": W_j,
        "W_y": W_y,
        "zeta_j": np.array(kin.zeta_true, dtype=float),
        "zeta_y": np.array(dyn.zeta_true, dtype=float),
        "gravity": robot.gravity,
        "task_frame": np.array(robot.loaded.task_parent_frame),
        "task_offset": np.array(robot.description.task_offset, dtype=float),
        "task_axes": np.array(robot.task_axes),
        "joint_names": np.array(robot.structure.joint_names, dtype=str),
        "zeta_j_names": np.array(kin.names, dtype=str),
        "zeta_y_names": np.array(dyn.names, dtype=str),
    }


def write_npz_atomically(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """Writes ``arrays`` to ``path`` (.npz) through a temporary file in the same folder.

    Readers never see a partial file: the temporary file is moved over ``path`` with
    ``os.replace`` only once it is complete.
    """
    import numpy as np

    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as handle:
            np.savez(handle, allow_pickle=True, **arrays)  # numpy's default, named for the types

            handle.flush()
            os.fsync(handle.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


# --------------------------------------------------------------------------------------------
# Report


def _fmt(x: float) -> str:
    return f"{x:.6g}"


def _vec(values) -> str:
    return "[" + ", ".join(_fmt(float(v)) for v in values) + "]"


def _json_float(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def _has_coulomb_columns(robot: RobotModel) -> bool:
    import numpy as np

    from safesync.model import kernels as _kernels

    return bool(np.any(robot.dynamic.table.rows[:, 0] == _kernels.KIND_COULOMB))


def _robot_summary(robot: RobotModel, argument: str) -> dict[str, object]:
    description = robot.description
    return {
        "argument": argument,
        "source": description.source,
        "source_kind": description.source_kind,
        "robot_file": description.description_file,
        "urdf": str(Path(robot.loaded.urdf_path).resolve()),
        "locked_joints": dict(description.locked_joints),
    }


def _joint_limit_rows(robot: RobotModel) -> list[list[float] | None]:
    """[lower, upper] position limits [rad] per joint (None: unlimited or continuous)."""
    import numpy as np

    lower, upper = robot.joint_position_limits()
    return [
        [float(lo), float(hi)] if np.isfinite(lo) and np.isfinite(hi) else None
        for lo, hi in zip(lower, upper, strict=True)
    ]


def build_report(
    robot: RobotModel,
    argument: str,
    extent: ReachableExtent,
    results: tuple[IdentityResult, ...],
    samples: int,
    seed: int,
    estimate_all: bool,
    export: str | None,
) -> dict[str, Any]:
    """The JSON-ready summary of one inspection."""
    friction = robot.plant.friction
    return {
        "robot": _robot_summary(robot, argument),
        "dof": robot.dof,
        "joint_names": list(robot.structure.joint_names),
        "task_frame": robot.loaded.task_parent_frame,
        "task_offset": [float(x) for x in robot.description.task_offset],
        "task_axes": robot.task_axes,
        "gravity": [float(x) for x in robot.gravity],
        "estimate_all": estimate_all,
        "zeta_j": {
            "names": list(robot.kinematic.names),
            "values": [float(x) for x in robot.kinematic.zeta_true],
        },
        "zeta_y": {
            "names": list(robot.dynamic.names),
            "values": [float(x) for x in robot.dynamic.zeta_true],
        },
        "friction": {
            "viscous": [float(x) for x in friction.viscous],
            "coulomb": [float(x) for x in friction.coulomb],
            "coulomb_smoothing": float(friction.smoothing),
            "coulomb_columns": _has_coulomb_columns(robot),
        },
        "reachable_extent": {
            "samples": extent.samples,
            "axes": {
                axis: [float(lo), float(hi)]
                for axis, lo, hi in zip(extent.axes, extent.minimum, extent.maximum, strict=True)
            },
            "first_joint": robot.structure.joint_names[0],
            "distance_from_first_joint": [extent.min_distance, extent.max_distance],
            "jacobian_singular_value": {
                "min": extent.sigma_min_lowest,
                "median": extent.sigma_min_median,
            },
        },
        "task_dimension": robot.task_dimension,
        "joint_limits": _joint_limit_rows(robot),
        "samples": samples,
        "seed": seed,
        "identities": {r.name: _json_float(r.worst_residual) for r in results},
        "tolerances": {r.name: r.tolerance for r in results},
        "failed": [r.name for r in results if not r.passed],
        "passed": all(r.passed for r in results),
        "export": export,
    }


def _parameter_lines(names, values) -> list[str]:
    width = len(str(len(names) - 1)) if names else 1
    text = [f"{v: .9g}" for v in values]
    value_width = max((len(t) for t in text), default=1)
    return [
        f"  {i:>{width}}  {t:>{value_width}}  {name}"
        for i, (t, name) in enumerate(zip(text, names, strict=True))
    ]


def format_report(report: dict[str, Any]) -> str:
    """The human-readable report of :func:`build_report`'s summary."""
    sections = (_robot_lines, _parameter_sections, _extent_lines, _identity_lines)
    return "\n".join(line for section in sections for line in section(report))


def _robot_lines(report: dict[str, Any]) -> list[str]:
    """What was loaded: the source, locks, joints, task, gravity and friction."""
    robot = report["robot"]
    lines: list[str] = []
    label = 10

    def row(key: str, value: str) -> None:
        lines.append(f"{key:<{label}} {value}")

    source = f"{robot['source_kind']} {robot['source']}"
    if robot["robot_file"]:
        source = f"{robot['robot_file']} ({source})"
    row("robot", source)
    if robot["source_kind"] != "urdf":
        row("urdf", str(robot["urdf"]))
    if robot["locked_joints"]:
        locked = ", ".join(
            f"{name}={'neutral' if angle is None else _fmt(angle)}"
            for name, angle in robot["locked_joints"].items()
        )
        row("locked", locked)
    redundancy = report["dof"] - report["task_dimension"]
    row(
        "dof",
        f"{report['dof']}"
        + (f" (redundant: a {redundancy}-D null space for {report['task_dimension']} task axes)"
           if redundancy > 0 else ""),
    )
    row("joints", ", ".join(report["joint_names"]))
    row(
        "task",
        f"frame {report['task_frame']}, offset {_vec(report['task_offset'])} m, "
        f"axes {report['task_axes']}",
    )
    row("gravity", f"{_vec(report['gravity'])} m/s^2")
    friction = report["friction"]
    coulomb = f"coulomb {_vec(friction['coulomb'])} N m"
    if friction["coulomb_columns"] or any(friction["coulomb"]):
        coulomb += f" (tanh smoothing {_fmt(friction['coulomb_smoothing'])} rad/s)"
    row("friction", f"viscous {_vec(friction['viscous'])} N m s/rad, {coulomb}")
    if report["estimate_all"]:
        row("estimate", "all parameters (structural zeros included)")
    return lines


def _parameter_sections(report: dict[str, Any]) -> list[str]:
    """The kinematic and dynamic base parameters with their true values."""
    zj, zy = report["zeta_j"], report["zeta_y"]
    return [
        "",
        f"zeta_j: {len(zj['values'])} kinematic base parameters [m]",
        *_parameter_lines(zj["names"], zj["values"]),
        "",
        f"zeta_y: {len(zy['values'])} dynamic base parameters [SI units]",
        *_parameter_lines(zy["names"], zy["values"]),
    ]


def _extent_lines(report: dict[str, Any]) -> list[str]:
    """The reachable task-space extent, sigma_min(J_p) and the joint position limits."""
    extent = report["reachable_extent"]
    lines = [
        "",
        f"reachable task-space extent ({extent['samples']} random configurations within the "
        "joint limits)",
    ]
    for axis, (lo, hi) in extent["axes"].items():
        lines.append(f"  {axis}  [{lo: .4f}, {hi: .4f}] m")
    d_lo, d_hi = extent["distance_from_first_joint"]
    lines.append(f"  distance from the {extent['first_joint']} origin  [{d_lo:.4f}, {d_hi:.4f}] m")
    sigma = extent["jacobian_singular_value"]
    lines.append(
        f"  sigma_min(J_p) over them: min {sigma['min']:.4f}, median {sigma['median']:.4f} m/rad"
    )
    lines.append("joint position limits [rad]")
    for name, limits in zip(report["joint_names"], report["joint_limits"], strict=True):
        lines.append(f"  {name}  " + ("unlimited" if limits is None else _vec(limits)))
    return lines


def _identity_lines(report: dict[str, Any]) -> list[str]:
    """The identity checks' table, the verdict and the export."""
    names = list(report["identities"])
    width = max(len(n) for n in names)
    lines = [
        "",
        f"identities ({report['samples']} random states, seed {report['seed']})",
        f"  {'identity':<{width}}  {'worst residual':>14}  {'tolerance':>9}  result",
    ]
    for name in names:
        residual = report["identities"][name]
        shown = "nan" if residual is None else f"{residual:.2e}"
        verdict = "FAIL" if name in report["failed"] else "PASS"
        tol = report["tolerances"][name]
        lines.append(f"  {name:<{width}}  {shown:>14}  {tol:>9.0e}  {verdict}")
    lines.append("")
    if report["passed"]:
        lines.append(f"all {len(names)} identities PASS")
    else:
        lines.append(
            f"{len(report['failed'])} of {len(names)} identities FAIL: "
            + ", ".join(report["failed"])
        )
    if report["export"]:
        lines.append(f"exported {report['samples']} states to {report['export']}")
    return lines


# --------------------------------------------------------------------------------------------
# Command


def execute(args: argparse.Namespace) -> int:
    """Runs ``safesync inspect``; returns 0 when every identity passes, 1 otherwise."""
    from safesync.model import load_robot
    from safesync.model.identities import check_identities, reachable_extent, sample_states
    from safesync.model.robot_description import validate_task_axes

    samples = parse_int(args.samples, "--samples", 1, MAX_SAMPLES)
    seed = parse_int(args.seed, "--seed", 0)
    task_offset = gravity = lock = task_axes = export = None
    if args.task_offset is not None:
        task_offset = parse_vector3(args.task_offset, "--task-offset")
    if args.gravity is not None:
        gravity = parse_vector3(args.gravity, "--gravity")
    if args.lock is not None:
        lock = parse_lock(args.lock)
    if args.task_axes is not None:
        task_axes = validate_task_axes(args.task_axes, "--task-axes")
    if args.export is not None:
        export = _export_path(args.export)

    with lock_flag_errors(lock):
        robot = load_robot(
            args.robot,
            task_frame=args.task_frame,
            task_offset=task_offset,
            task_axes=task_axes,
            lock=lock,
            gravity=gravity,
            estimate_all=bool(args.estimate_all),
            search_dirs=SEARCH_DIRS,
        )
    states = sample_states(robot, samples, seed)
    results = check_identities(robot, samples, seed, states=states)
    extent = reachable_extent(robot, samples, seed)
    if export is not None:
        try:
            write_npz_atomically(export, export_arrays(robot, states))
        except OSError as exc:
            raise InputError(f"--export: cannot write {str(export)!r}: {exc}") from exc
    report = build_report(
        robot,
        str(args.robot),
        extent,
        results,
        samples,
        seed,
        bool(args.estimate_all),
        None if export is None else str(export),
    )
    if args.json:
        print(json.dumps(report, allow_nan=False))
    else:
        print(format_report(report))
    return 0 if report["passed"] else 1
