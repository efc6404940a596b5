"""A finished run, read back for replay: the frames an animation shows.

A run folder (``safesync run``) holds the resolved config and the control-rate series. A
:class:`RunReplay` picks the samples an animation at ``fps`` frames per second of playback and
``speed`` simulated seconds per playback second shows, and rebuilds the robot (the true model:
a replay shows what the plant did) so the arm can be drawn at every frame.

Geometry of the drawing, per frame k:

* the arm as a chain of points: the origin of every joint frame ``oMi[j]`` (j = 1 .. njoints-1)
  and the task point, in world coordinates [m];
* the human ``p_h(t_k)``, the delayed reference ``p_h(t_k - T)`` that the controller sees, and the
  robot's task point ``p(t_k)`` on the task axes [m];
* the barrier's box around the delayed reference: ``|e_pT,i| = |p_hT,i - p_i| < k_m,i``, so the
  task point must stay inside ``p_hT +- k_m`` (one half-width per task axis).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from safesync.exceptions import InputError
from safesync.model.pinocchio_loading import LoadedModel, load_pinocchio_model
from safesync.model.robot_description import RobotDescription, resolve_robot

RESOLVED_CONFIG = "config.resolved.yaml"
SUMMARY_FILE = "summary.json"


class RunFolderError(InputError):
    """A run folder cannot be replayed (missing or incomplete files)."""


class ReplayRobot(NamedTuple):
    """The robot as a replay draws it: the run's kinematics (true model), no regressors.

    A replay needs forward kinematics and the URDF's visual geometry, not W_j or W_y, so the
    regressors (and their compiled kernels) are not built: what
    :func:`safesync.model.robot_model.build_robot_model` adds on top of ``loaded``.

    Attributes:
        description: The robot file and task definition, with the config's overrides.
        loaded: The Pinocchio model, reduced by the locked joints, with the task frame.
    """

    description: RobotDescription
    loaded: LoadedModel

    @property
    def model(self):
        """The Pinocchio model (``pinocchio.Model``)."""
        return self.loaded.model

    @property
    def task_axes(self) -> str:
        """Task axes, e.g. ``"xy"``."""
        return self.description.task_axes


def replay_robot(config) -> ReplayRobot:
    """The kinematics of a config's robot (``robot:`` section, a ``RobotConfig``): the same file,
    task frame, task offset, task axes and locked joints as
    :func:`safesync.assembly.assembly.build_robot` gives the run, and its gravity; friction and
    limits do not change a drawing and are left as the robot file has them.
    """
    source = str(config.file_path) if config.file_path is not None else config.file
    lock = None if config.lock is None else dict(config.lock)
    description = resolve_robot(source, (Path("robots"),)).with_overrides(
        task_frame=config.task_frame,
        task_offset=None if config.task_offset is None else tuple(config.task_offset),
        task_axes=config.task_axes,
        locked_joints=lock,
        gravity=None if config.gravity is None else tuple(config.gravity),
    )
    return ReplayRobot(description, load_pinocchio_model(description))


@dataclasses.dataclass(frozen=True, eq=False)
class RunReplay:
    """The frames of a run to animate.

    Attributes:
        name: The run's name (``name:`` of its config).
        robot: The robot (true model) the run simulated, as drawn.
        delay_s: The delay T [s].
        bounds: k_m per task axis [m], shape (m,).
        time_s: Simulated time of each frame [s], shape (F,).
        q: Joint configuration of each frame, shape (F, nq).
        robot_position: Task point p(t) on the task axes [m], shape (F, m).
        human_position: The human p_h(t) [m], shape (F, m).
        delayed_reference: The delayed human p_h(t - T) that the controller used [m], (F, m).
        fault: ``summary.json``'s fault (kind, reason, time_s) or None.
        frame_rate: Playback frames per second.
        plant_engine: The true plant's simulator (``plant.engine``: ``pinocchio``, the
            default, or ``mujoco``).
    """

    name: str
    robot: ReplayRobot
    delay_s: float
    bounds: np.ndarray
    time_s: np.ndarray
    q: np.ndarray
    robot_position: np.ndarray
    human_position: np.ndarray
    delayed_reference: np.ndarray
    fault: dict | None
    frame_rate: float
    plant_engine: str = "pinocchio"

    @property
    def frames(self) -> int:
        """Number of frames F."""
        return int(self.time_s.size)

    @property
    def task_axes(self) -> str:
        """Task axes, e.g. ``"xy"``."""
        return self.robot.task_axes

    @property
    def axis_indices(self) -> tuple[int, ...]:
        """World indices (0 = x, 1 = y, 2 = z) of the task axes."""
        return self.robot.loaded.task_axes

    def bound_ratio(self) -> np.ndarray:
        """|e_pT,i| / k_m,i at every frame, shape (F, m): below 1 means inside the box."""
        return np.abs(self.delayed_reference - self.robot_position) / self.bounds

    def chain_points(self) -> np.ndarray:
        """The arm drawn as a chain of points, shape (F, njoints, 3) [m, world frame].

        Point 0 is the first joint's origin, then one per further joint, and the task point
        last (computed with Pinocchio's forward kinematics on the true model).
        """
        model = self.robot.model
        data = model.createData()
        frame_id = self.robot.loaded.task_frame_id
        points = np.empty((self.frames, model.njoints, 3))
        for k, q in enumerate(self.q):
            pin.forwardKinematics(model, data, q)
            for j in range(1, model.njoints):
                points[k, j - 1] = data.oMi[j].translation
            points[k, -1] = pin.updateFramePlacement(model, data, frame_id).translation
        return points

    def world_points(self, task_points: np.ndarray, chain: np.ndarray) -> np.ndarray:
        """Task-axis points lifted to 3-D world points: the task axes from ``task_points``
        (F, m), the other world axes from the robot's task point in ``chain`` (F, njoints, 3)."""
        world = chain[:, -1, :].copy()
        world[:, list(self.axis_indices)] = task_points
        return world


MAX_FRAMES = 100_000
"""The most frames an animation may have (an hour at about 28 frames per second)."""


def frame_indices(time_s: np.ndarray, frame_rate: float, speed: float) -> np.ndarray:
    """Indices of the recorded samples shown by an animation.

    Frame k shows simulated time ``t_0 + k speed / frame_rate`` (the nearest recorded sample at
    or before it), up to the last sample, which is always shown (it is where a fault happened).

    Args:
        time_s: Recorded times [s], increasing, shape (N,).
        frame_rate: Playback frames per second (> 0).
        speed: Simulated seconds per playback second (> 0).

    Returns:
        Increasing sample indices, shape (F,), F >= 1.

    Raises:
        InputError: More than :data:`MAX_FRAMES` frames (checked before they are allocated).
    """
    if time_s.size == 0:
        raise RunFolderError("the run recorded no samples; nothing to animate")
    step = speed / frame_rate
    frames = (float(time_s[-1]) - float(time_s[0])) / step + 1.0
    if frames > MAX_FRAMES:
        raise InputError(
            f"animate: {float(time_s[-1]) - float(time_s[0]):g} s of run at --fps {frame_rate:g} "
            f"and --speed {speed:g} is {frames:.3g} frames, more than {MAX_FRAMES}; lower --fps, "
            "raise --speed or show a shorter --start/--end window"
        )
    targets = np.arange(time_s[0], time_s[-1] + 1e-12, step)
    indices = np.searchsorted(time_s, targets + 1e-9, side="right") - 1
    indices = np.unique(np.clip(indices, 0, time_s.size - 1))
    if indices[-1] != time_s.size - 1:
        indices = np.append(indices, time_s.size - 1)
    return indices


FRAME_RATE_RANGE = (0.01, 1000.0)
"""The playback frame rates accepted, for every format [frames/s] (a GIF plays at most 50)."""
REPLAY_SERIES = ("t", "q", "p", "p_h", "p_hT")
"""The recorded series a replay draws (time, joints, task point, human, delayed human)."""


def check_playback(frame_rate: float, speed: float) -> None:
    """Refuses a frame rate outside :data:`FRAME_RATE_RANGE` or a speed that is not > 0.

    Raises:
        InputError: Naming ``--fps`` or ``--speed``, the value and the valid range.
    """
    low, high = FRAME_RATE_RANGE
    if not (np.isfinite(frame_rate) and low <= frame_rate <= high):
        raise InputError(
            f"animate: --fps must be a number of frames per second from {low:g} to {high:g}, "
            f"got {frame_rate:g}"
        )
    if not (np.isfinite(speed) and speed > 0):
        raise InputError(
            f"animate: --speed (simulated seconds per playback second) must be a finite number "
            f"> 0, got {speed:g}"
        )


def _read_summary(folder: Path) -> dict:
    """``summary.json`` of a run folder as a mapping.

    Raises:
        RunFolderError: It does not read as a JSON object.
    """
    import json

    path = folder / SUMMARY_FILE
    try:
        summary = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as error:
        raise RunFolderError(f"{path}: cannot be read as JSON (damaged?): {error}") from error
    if not isinstance(summary, dict):
        raise RunFolderError(f"{path}: expected a JSON object, got {type(summary).__name__}")
    return summary


def check_run_folder(folder: Path) -> None:
    """Refuses a path that is not a folder holding a resolved config and a summary.

    Raises:
        RunFolderError: Naming the folder and what it lacks.
    """
    if not folder.is_dir():
        what = "a file" if folder.exists() else "no such directory"
        raise RunFolderError(f"{folder}: not a run folder ({what})")
    for name in (RESOLVED_CONFIG, SUMMARY_FILE):
        if not (folder / name).is_file():
            raise RunFolderError(
                f"{folder}: no {name}; a run folder written by `safesync run` holds "
                f"{RESOLVED_CONFIG}, {SUMMARY_FILE} and its series (timeseries.parquet, .csv, "
                ".npz)"
            )


def _check_widths(series: dict[str, np.ndarray], robot: ReplayRobot, folder: Path) -> None:
    """The series fit the robot of the config: nq joint columns, one column per task axis."""
    expected = {"q": robot.model.nq, "p": len(robot.task_axes)}
    expected["p_h"] = expected["p_hT"] = expected["p"]
    for name, width in expected.items():
        if series[name].shape[1] != width:
            raise RunFolderError(
                f"{folder}: series {name} has {series[name].shape[1]} columns but the robot of "
                f"{RESOLVED_CONFIG} has {width}; was the config edited after the run?"
            )


def _time_window(t: np.ndarray, start_s: float | None, end_s: float | None, folder: Path):
    """Indices of the samples within [start_s, end_s] (1 ns of slack at both ends)."""
    keep = np.ones(t.size, dtype=bool)
    if start_s is not None:
        keep &= t >= start_s - 1e-9
    if end_s is not None:
        keep &= t <= end_s + 1e-9
    if not keep.any():
        raise RunFolderError(
            f"{folder}: no recorded sample between {start_s} s and {end_s} s "
            f"(the run covers {t[0] if t.size else 0.0:.3f} .. {t[-1] if t.size else 0.0:.3f} s)"
        )
    return np.flatnonzero(keep)


def load_replay(
    run_dir: Path | str,
    *,
    frame_rate: float = 20.0,
    speed: float = 1.0,
    start_s: float | None = None,
    end_s: float | None = None,
) -> RunReplay:
    """Reads a run folder and selects the frames of its animation.

    Only what a replay draws is read: the series of :data:`REPLAY_SERIES` (see
    :mod:`safesync.visualization.replay_series`), the summary's fault, and the config (for the
    robot, the delay and the bounds).

    Args:
        run_dir: A folder written by ``safesync run``.
        frame_rate: Playback frames per second, in :data:`FRAME_RATE_RANGE`.
        speed: Simulated seconds per playback second (> 0): 2 plays twice as fast.
        start_s: First simulated time shown [s] (default: the start).
        end_s: Last simulated time shown [s] (default: the end of the recording).

    Returns:
        The replay.

    Raises:
        RunFolderError: The folder or its files are missing or damaged, or the time window is
            empty.
        InputError: Bad frame rate or speed; a config that no longer loads (e.g. a moved URDF).
    """
    from safesync.settings import load_experiment
    from safesync.visualization.replay_series import read_series

    check_playback(frame_rate, speed)
    folder = Path(run_dir)
    check_run_folder(folder)
    summary = _read_summary(folder)
    series = read_series(folder, REPLAY_SERIES)
    t = series["t"]
    if t.size and not (np.all(np.isfinite(t)) and np.all(np.diff(t) > 0)):
        raise RunFolderError(f"{folder}: the recorded times t are not finite and increasing")
    window = _time_window(t, start_s, end_s, folder)
    chosen = window[frame_indices(t[window], frame_rate, speed)]
    config = load_experiment(folder / RESOLVED_CONFIG)
    robot = replay_robot(config.robot)
    _check_widths(series, robot, folder)
    # The delayed reference is NaN on ticks a supervised run did not control (stopped): keep it
    # drawn at its last known value so the box does not vanish.
    delayed = _hold_last_finite(series["p_hT"])
    fault = summary.get("fault")
    return RunReplay(
        name=config.name,
        robot=robot,
        delay_s=float(config.delay.T),
        bounds=np.array(config.bounds.k_m, dtype=float),
        time_s=t[chosen],
        q=series["q"][chosen],
        robot_position=series["p"][chosen],
        human_position=series["p_h"][chosen],
        delayed_reference=delayed[chosen],
        fault=fault if isinstance(fault, dict) else None,
        frame_rate=float(frame_rate),
        plant_engine=config.plant.engine,
    )


def _hold_last_finite(values: np.ndarray) -> np.ndarray:
    """Rows with a non-finite entry replaced by the last finite row before them."""
    out = values.copy()
    good = np.all(np.isfinite(values), axis=1)
    if not good.any():
        return out
    index = np.where(good, np.arange(values.shape[0]), 0)
    np.maximum.accumulate(index, out=index)
    first = int(np.argmax(good))
    index[:first] = first
    return out[index]
