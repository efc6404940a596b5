"""The ``human`` section: where the human hand goes (an analytic path or a recording).

``human.source`` selects one of the section classes below (:data:`HUMAN`). Units: m, rad, s.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, ClassVar, Literal, cast

from safesync.settings.engine import (
    INVALID,
    Checker,
    Choice,
    Context,
    DumpWith,
    Flag,
    Integer,
    Nullable,
    Number,
    Section,
    Tagged,
    Text,
    Validated,
    Vector,
    ok,
)
from safesync.settings.rules import FINITE, POSITIVE, IntegerRule
from safesync.settings.yaml_source import KeyPath, format_key_path

Vector_ = tuple[float, ...]

ANY = Number(FINITE)
POS = Number(POSITIVE)
TASK_VECTOR = Vector(ANY, lengths=(2, 3))
PLANE = Vector(Integer(IntegerRule(0)), lengths=(2,), what="axis indices")


def resolve(ctx: Context, text: str) -> Path:
    """A path as written in a document, resolved against its folder."""
    return (ctx.base_dir / Path(text).expanduser()).resolve()


def check_file(ctx: Context, path: KeyPath, text: str, resolved: Path) -> bool:
    """The file exists (when the context checks files); else a problem at ``path``."""
    if ctx.check_files and not resolved.is_file():
        relative = "" if Path(text).is_absolute() else ", relative to the config file"
        ctx.report(path, f"file not found: {resolved} (from {text!r}{relative})")
        return False
    return True


def file_dump(attr: str, resolved_attr: str) -> DumpWith:
    """A file key dumped as its resolved absolute path (as written when it has none)."""

    def dump(obj: Any) -> Any:
        resolved = getattr(obj, resolved_attr)
        return str(resolved) if resolved is not None else getattr(obj, attr)

    return DumpWith(dump)


def check_plane(values: dict, raw: Mapping, ctx: Context, path: KeyPath) -> None:
    """``plane`` names two distinct components of ``center``."""
    plane, center = values["plane"], values["center"]
    if not ok(plane):
        return
    if plane[0] == plane[1]:
        ctx.report((*path, "plane"), f"must be two distinct axis indices, got {list(plane)}")
        values["plane"] = INVALID
    elif ok(center) and max(plane) >= len(center):
        ctx.report(
            (*path, "plane"),
            f"axis indices must be < {len(center)} (the length of center), got {list(plane)}",
        )
        values["plane"] = INVALID


def same_lengths(*names: str):  # noqa: ANN201 - a CrossCheck
    """A check that the vector fields ``names`` (those given and valid) have equal lengths."""

    def check(values: dict, raw: Mapping, ctx: Context, path: KeyPath) -> None:
        given = [(n, values[n]) for n in names if ok(values[n]) and values[n] is not None]
        if not given:
            return
        ref_name, ref = given[0]
        for name, vector in given[1:]:
            if len(vector) != len(ref):
                ctx.report(
                    (*path, name),
                    f"must have the same length as {format_key_path((*path, ref_name))} "
                    f"({len(ref)}), got {len(vector)}",
                )
                values[name] = INVALID

    return check


@dataclass(frozen=True, kw_only=True)
class HumanCircle(Validated):
    """Human hand on a circle: ``center + radius (cos, sin)(w t + phase)`` in axes ``plane``.

    Attributes:
        source: ``circle``.
        center: Circle center [m] (2 or 3 numbers, task-space dimension).
        radius: Radius [m], > 0.
        angular_frequency: w [rad/s] (sign = direction).
        phase: Phase at t = 0 [rad].
        plane: Indices of the two center components the circle moves in (distinct).
    """

    KEY: ClassVar[KeyPath] = ("human",)
    SECTION_CHECKS = (check_plane,)
    source: Annotated[Literal["circle"], Choice(("circle",))] = "circle"
    center: Annotated[Vector_, TASK_VECTOR]
    radius: Annotated[float, POS]
    angular_frequency: Annotated[float, ANY]
    phase: Annotated[float, ANY] = 0.0
    plane: Annotated[tuple[int, int], PLANE] = (0, 1)

    @property
    def dim(self) -> int:
        """Dimension of the generated trajectory."""
        return len(self.center)


@dataclass(frozen=True, kw_only=True)
class HumanEllipse(Validated):
    """Human hand on an ellipse with semi-axes ``semi_axes`` in the axes ``plane``.

    Attributes:
        source: ``ellipse``.
        center: Ellipse center [m] (2 or 3 numbers).
        semi_axes: The two semi-axes [m], > 0, along ``plane[0]`` and ``plane[1]``.
        angular_frequency: [rad/s].
        phase: Phase at t = 0 [rad].
        plane: Indices of the two center components the ellipse moves in (distinct).
    """

    KEY: ClassVar[KeyPath] = ("human",)
    SECTION_CHECKS = (check_plane,)
    source: Annotated[Literal["ellipse"], Choice(("ellipse",))] = "ellipse"
    center: Annotated[Vector_, TASK_VECTOR]
    semi_axes: Annotated[tuple[float, float], Vector(POS, lengths=(2,))]
    angular_frequency: Annotated[float, ANY]
    phase: Annotated[float, ANY] = 0.0
    plane: Annotated[tuple[int, int], PLANE] = (0, 1)

    @property
    def dim(self) -> int:
        """Dimension of the generated trajectory."""
        return len(self.center)


_LISSAJOUS_LENGTHS = same_lengths("center", "amplitude", "angular_frequency", "phase")


@dataclass(frozen=True, kw_only=True)
class HumanLissajous(Validated):
    """Human hand on a Lissajous curve ``center_i + amplitude_i cos(w_i t + phase_i)``.

    The vectors have the same length (2 or 3, the task dimension); a phase of -pi/2 on an axis
    makes it a sine.

    Attributes:
        source: ``lissajous``.
        center: Curve center c_i [m].
        amplitude: Amplitude a_i per axis [m].
        angular_frequency: Angular frequency w_i per axis [rad/s].
        phase: Phase phi_i per axis at t = 0 [rad].
    """

    KEY: ClassVar[KeyPath] = ("human",)
    SECTION_CHECKS = (_LISSAJOUS_LENGTHS,)
    source: Annotated[Literal["lissajous"], Choice(("lissajous",))] = "lissajous"
    center: Annotated[Vector_, TASK_VECTOR]
    amplitude: Annotated[Vector_, TASK_VECTOR]
    angular_frequency: Annotated[Vector_, TASK_VECTOR]
    phase: Annotated[Vector_, TASK_VECTOR]

    @property
    def dim(self) -> int:
        """Dimension of the generated trajectory."""
        return len(self.center)


@dataclass(frozen=True, kw_only=True)
class RecordedRepair(Validated):
    """What is repaired in a recorded trajectory with faults (what
    :meth:`safesync.human.recorded.RecordedTrajectory.from_csv` may repair).

    Attributes:
        drop_bad_rows: Drop malformed rows and rows holding NaN/inf (else: an error).
        sort: Sort the rows by stamp (else: stamps out of order are an error).
        drop_duplicate_stamps: Keep the first of rows with the same stamp (else: an error).
        max_gap_s: Largest allowed spacing of consecutive stamps [s], or null (no limit).
        gaps: A longer gap is an ``error``, or is ``flag``-ged in the summary and bridged.
    """

    KEY: ClassVar[KeyPath] = ("human", "repair")
    drop_bad_rows: Annotated[bool, Flag()] = False
    sort: Annotated[bool, Flag()] = False
    drop_duplicate_stamps: Annotated[bool, Flag()] = False
    max_gap_s: Annotated[float | None, Nullable(POS)] = None
    gaps: Annotated[Literal["error", "flag"], Choice(("error", "flag"))] = "error"


NO_REPAIR = RecordedRepair()
"""Nothing repaired: every fault of a recording is an error."""


BAG_SUFFIXES = (".mcap", ".db3")
"""File suffixes of a rosbag2 storage file (MCAP, sqlite3); a folder is a bag folder."""

BAG_KEYS = ("topic", "child_frame", "axes", "stamp_origin")
"""The keys of ``human`` (source: recorded) that only a ROS 2 bag reads."""

BAG_AXES = ("x", "y", "z")


def is_bag_path(path: str | os.PathLike[str]) -> bool:
    """Whether a recording's path names a ROS 2 bag: a folder (a rosbag2 bag folder, with its
    ``metadata.yaml``) or a file ending in ``.mcap`` or ``.db3``; anything else is a CSV."""
    candidate = Path(path)
    return candidate.is_dir() or candidate.suffix.lower() in BAG_SUFFIXES


def check_recorded_path(values: dict, raw: Mapping, ctx: Context, path: KeyPath) -> None:
    """``path`` resolved against the document's folder (and found, when files are checked: a
    file, or a bag folder); the bag keys only for a bag; ``axes`` distinct."""
    text = values["path"]
    if text is INVALID:
        values["file_path"] = INVALID
        return
    resolved = resolve(ctx, text)
    if ctx.check_files and resolved.is_dir() and not (resolved / "metadata.yaml").is_file():
        ctx.report(
            (*path, "path"),
            f"{resolved} is a folder without metadata.yaml: not a rosbag2 bag folder (a "
            "recording is a CSV file, a .mcap or .db3 bag file, or a bag folder)",
        )
        values["file_path"] = INVALID
    elif resolved.is_dir() or check_file(ctx, (*path, "path"), text, resolved):
        values["file_path"] = resolved
    else:
        values["file_path"] = INVALID
    if not is_bag_path(resolved):
        for key in BAG_KEYS:  # (a dumped config writes the defaults: null and zero)
            if raw.get(key) is not None and (key, raw.get(key)) != ("stamp_origin", "zero"):
                ctx.report(
                    (*path, key),
                    f"only for a ROS 2 bag (a .mcap or .db3 file or a bag folder); {text!r} is "
                    "read as a CSV file",
                )
                values[key] = INVALID
    axes = values.get("axes")
    if ok(axes) and axes is not None and len(set(axes)) != len(axes):
        ctx.report((*path, "axes"), f"must name distinct axes, got {list(axes)}")
        values["axes"] = INVALID


@dataclass(frozen=True, kw_only=True)
class HumanRecorded(Validated):
    """A recorded human trajectory read from a CSV file or a topic of a ROS 2 bag.

    Attributes:
        source: ``recorded``.
        path: The string written in the config: a CSV file, or a ROS 2 bag (a ``.mcap`` or
            ``.db3`` storage file, or a rosbag2 bag folder with its ``metadata.yaml``).
        file_path: Absolute path (resolved relative to the config file).
        topic: A bag's topic of the hand (``geometry_msgs/msg/PointStamped``, ``PoseStamped``,
            ``TransformStamped`` or ``tf2_msgs/msg/TFMessage``); required for a bag, only for
            a bag.
        child_frame: The ``child_frame_id`` of the hand's transform, for a transform topic
            (required for ``TFMessage``; for ``TransformStamped`` it keeps only that frame's
            messages); only for a bag.
        axes: The position components of a bag's message taken as the task axes, in order
            (2 or 3 distinct of ``x``, ``y``, ``z``); null = all three, x, y, z; only for a bag.
        stamp_origin: ``zero``: the time is the message header's stamp as recorded (seconds
            from the run's start); ``first``: the stamp minus the first message's (a bag
            recorded on the wall clock starts at t = 0); only for a bag.
        smoothing: Smoothing parameter lam [s^3] of the derivative-estimating spline, > 0;
            None = the recorded-trajectory loader's default.
        repair: What is repaired in a recording with faults (drop_bad_rows, sort,
            drop_duplicate_stamps, max_gap_s, gaps: error | flag); default: nothing, every
            fault is an error listed with its line.
    """

    KEY: ClassVar[KeyPath] = ("human",)
    source: Annotated[Literal["recorded"], Choice(("recorded",))] = "recorded"
    path: Annotated[str, Text(), file_dump("path", "file_path")] = field(compare=False)
    # Filled in by _derive at construction (from ``path``) when not given: never None on an
    # instance, hence typed Path.
    file_path: Path = cast(Path, None)
    smoothing: Annotated[float | None, Nullable(POS)] = None
    repair: Annotated[RecordedRepair, Section(RecordedRepair)] = NO_REPAIR
    topic: Annotated[str | None, Nullable(Text())] = None
    child_frame: Annotated[str | None, Nullable(Text())] = None
    axes: Annotated[
        tuple[str, ...] | None,
        Nullable(Vector(Choice(BAG_AXES), lengths=(2, 3), what="axis names")),
    ] = None
    stamp_origin: Annotated[Literal["zero", "first"], Choice(("zero", "first"))] = "zero"

    def _derive(self) -> None:
        if self.file_path is None:
            object.__setattr__(self, "file_path", Path(self.path).expanduser().resolve())


@dataclass(frozen=True, kw_only=True)
class HumanPaperCircle(Validated):
    """The human trajectory of the paper's simulation (Section IV); no parameters.

    Attributes:
        source: ``paper_circle``: p_h(t) = [0.55 + 0.2 cos 0.5t, 0.25 + 0.2 sin 0.5t] [m].
    """

    KEY: ClassVar[KeyPath] = ("human",)
    source: Annotated[Literal["paper_circle"], Choice(("paper_circle",))] = "paper_circle"


HumanConfig = HumanCircle | HumanEllipse | HumanLissajous | HumanRecorded | HumanPaperCircle


def _human(cls: type, source: str, *checks: Any) -> Section:
    return Section(cls, checks, note=f" (source: {source})")


HUMAN: Checker = Tagged(
    "source",
    {
        "circle": _human(HumanCircle, "circle"),
        "ellipse": _human(HumanEllipse, "ellipse"),
        "lissajous": _human(HumanLissajous, "lissajous"),
        "recorded": _human(HumanRecorded, "recorded", check_recorded_path),
        "paper_circle": _human(HumanPaperCircle, "paper_circle"),
    },
)
"""The checker of the ``human`` section."""
