"""GIF and MP4 of a run, drawn with matplotlib (no display needed: the Agg canvas).

A planar task (two task axes) is drawn in 2-D in the plane of those axes; a spatial task (three)
in a 3-D view. Each frame shows the arm as a chain of links, the human p_h(t) and the delayed
reference p_h(t - T) the controller follows, the barrier's box p_hT +- k_m around the delayed
reference (red when the task point is outside it), the paths so far, and the time with the
largest bound ratio max_i |e_pT,i| / k_m,i. A faulted run's last frame names the fault.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib import animation  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402

from safesync.exceptions import InputError  # noqa: E402
from safesync.visualization.replay import RunReplay  # noqa: E402

if TYPE_CHECKING:
    from mpl_toolkits.mplot3d.art3d import Line3D

ARM_COLOR = "#e07b00"
HUMAN_COLOR = "#2a9d3c"
DELAYED_COLOR = "#1f5fbf"
BOUND_COLOR = "#c0392b"
AXIS_NAMES = "xyz"


class AnimationWriterError(InputError):
    """The requested video format cannot be written here (e.g. no ffmpeg for MP4)."""


FRAME_INCHES = (6.4, 6.0)
"""Size of an animation frame [inches]."""
FRAME_DPI = 100
"""Resolution of an animation frame [dots per inch]."""
GIF_PIXEL_BYTES = 4
"""Memory per pixel of a frame Pillow's GIF writer keeps until the end (RGB or RGBA) [B]."""


def gif_memory_bytes(frames: int) -> int:
    """What the GIF writer holds at the end: every frame's raster (matplotlib's PillowWriter
    keeps them all until it writes the file) [B]."""
    width, height = FRAME_INCHES
    return int(frames * width * height * FRAME_DPI**2 * GIF_PIXEL_BYTES)


def _frame_title(replay: RunReplay, k: int, ratio: np.ndarray) -> str:
    text = (
        f"{replay.name}   T = {replay.delay_s:g} s   t = {replay.time_s[k]:6.2f} s   "
        f"max |e_pT,i|/k_m,i = {ratio[k].max():.2f}"
    )
    if replay.fault is not None and k == replay.frames - 1:
        text += f"\nfault: {replay.fault.get('kind')} at t = {replay.fault.get('time_s', 0):.2f} s"
    return text


def _limits(points: np.ndarray, margin: float = 0.08) -> list[tuple[float, float]]:
    """Axis limits holding every point (finite ones), with a margin [m]."""
    flat = points.reshape(-1, points.shape[-1])
    flat = flat[np.all(np.isfinite(flat), axis=1)]
    low, high = flat.min(axis=0), flat.max(axis=0)
    pad = margin + 0.05 * (high - low)
    return [(float(a - p), float(b + p)) for a, b, p in zip(low, high, pad, strict=True)]


def _planar_figure(replay: RunReplay, chain: np.ndarray):
    i, j = replay.axis_indices
    arm = chain[:, :, [i, j]]
    human, delayed, robot = replay.human_position, replay.delayed_reference, replay.robot_position
    ratio = replay.bound_ratio()
    fig, ax = plt.subplots(figsize=FRAME_INCHES, dpi=FRAME_DPI)
    base = arm[0, 0]
    ax.plot(*human.T, color=HUMAN_COLOR, lw=0.8, alpha=0.35, label="human path $p_h$")
    ax.plot(*base, marker="s", color="0.25", ms=10)
    (robot_path,) = ax.plot([], [], color=ARM_COLOR, lw=1.0, alpha=0.6, label="task point path $p$")
    (links,) = ax.plot([], [], "-o", color=ARM_COLOR, lw=5, ms=7, mfc="white", label="arm")
    (human_dot,) = ax.plot([], [], "o", color=HUMAN_COLOR, ms=10, label="human $p_h(t)$")
    (delayed_dot,) = ax.plot(
        [], [], "o", color=DELAYED_COLOR, ms=9, label="delayed $p_h(t-T)$"
    )
    box = Rectangle(
        (0.0, 0.0), 2 * replay.bounds[0], 2 * replay.bounds[1],
        fill=False, ec=BOUND_COLOR, lw=1.5, ls="--", label=r"bounds $p_{hT}\pm k_m$",
    )
    ax.add_patch(box)
    corners = np.concatenate(
        [delayed - replay.bounds, delayed + replay.bounds, arm.reshape(-1, 2), human], axis=0
    )
    (xlo, xhi), (ylo, yhi) = _limits(corners[:, None, :])
    ax.set_xlim(xlo, xhi)
    ax.set_ylim(ylo, yhi)
    ax.set_aspect("equal")
    ax.set_xlabel(f"{AXIS_NAMES[i]} [m]")
    ax.set_ylabel(f"{AXIS_NAMES[j]} [m]")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize=7, framealpha=0.8)
    title = ax.set_title("", fontsize=8)

    def draw(k: int):
        links.set_data(arm[k, :, 0], arm[k, :, 1])
        robot_path.set_data(robot[: k + 1, 0], robot[: k + 1, 1])
        human_dot.set_data([human[k, 0]], [human[k, 1]])
        delayed_dot.set_data([delayed[k, 0]], [delayed[k, 1]])
        box.set_xy(tuple(delayed[k] - replay.bounds))
        box.set_edgecolor(BOUND_COLOR if ratio[k].max() < 1.0 else "black")
        box.set_linestyle("--" if ratio[k].max() < 1.0 else "-")
        title.set_text(_frame_title(replay, k, ratio))
        return links, robot_path, human_dot, delayed_dot, box, title

    return fig, draw


def _box_edges(center: np.ndarray, half: np.ndarray) -> np.ndarray:
    """The 12 edges of the box center +- half, as (12, 2, 3) segments."""
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    corners = center + signs * half
    edges = [
        (a, b)
        for a in range(8)
        for b in range(a + 1, 8)
        if np.count_nonzero(signs[a] != signs[b]) == 1
    ]
    return np.array([[corners[a], corners[b]] for a, b in edges])


def _line_3d(lines: list) -> Line3D:
    """The one line of a 3-D ``plot`` (matplotlib types it a 2-D Line2D; it is a Line3D)."""
    from mpl_toolkits.mplot3d.art3d import Line3D

    (line,) = lines
    if not isinstance(line, Line3D):
        raise TypeError(f"expected the Line3D of a 3-D plot, got {type(line).__name__}")
    return line


def _spatial_figure(replay: RunReplay, chain: np.ndarray):
    from mpl_toolkits.mplot3d.art3d import Line3DCollection

    human = replay.world_points(replay.human_position, chain)
    delayed = replay.world_points(replay.delayed_reference, chain)
    robot = chain[:, -1, :]
    half = np.zeros(3)
    half[list(replay.axis_indices)] = replay.bounds
    ratio = replay.bound_ratio()
    fig = plt.figure(figsize=FRAME_INCHES, dpi=FRAME_DPI)
    ax = fig.add_subplot(projection="3d")
    ax.plot(*human.T, color=HUMAN_COLOR, lw=0.8, alpha=0.35, label="human path $p_h$")
    robot_path = _line_3d(
        ax.plot([], [], [], color=ARM_COLOR, lw=1.0, alpha=0.6, label="task point path")
    )
    links = _line_3d(
        ax.plot([], [], [], "-o", color=ARM_COLOR, lw=5, ms=6, mfc="white", label="arm")
    )
    human_dot = _line_3d(ax.plot([], [], [], "o", color=HUMAN_COLOR, ms=9, label="human $p_h(t)$"))
    delayed_dot = _line_3d(
        ax.plot([], [], [], "o", color=DELAYED_COLOR, ms=8, label="delayed $p_h(t-T)$")
    )
    box = Line3DCollection(
        _box_edges(delayed[0], half), colors=BOUND_COLOR, linewidths=1.0, linestyles="--",
        label=r"bounds $p_{hT}\pm k_m$",
    )
    ax.add_collection3d(box)
    everything = np.concatenate(
        [chain.reshape(-1, 3), human, delayed - half, delayed + half, np.zeros((1, 3))], axis=0
    )
    limits = _limits(everything[:, None, :])
    centre = np.array([(a + b) / 2 for a, b in limits])
    radius = max((b - a) / 2 for a, b in limits)
    ax.set_xlim(centre[0] - radius, centre[0] + radius)
    ax.set_ylim(centre[1] - radius, centre[1] + radius)
    ax.set_zlim(centre[2] - radius, centre[2] + radius)
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.view_init(elev=25, azim=-60)
    ax.legend(loc="upper left", fontsize=7, framealpha=0.8)
    title = ax.set_title("", fontsize=8)

    def draw(k: int):
        links.set_data_3d(chain[k, :, 0], chain[k, :, 1], chain[k, :, 2])
        robot_path.set_data_3d(robot[: k + 1, 0], robot[: k + 1, 1], robot[: k + 1, 2])
        human_dot.set_data_3d([human[k, 0]], [human[k, 1]], [human[k, 2]])
        delayed_dot.set_data_3d([delayed[k, 0]], [delayed[k, 1]], [delayed[k, 2]])
        box.set_segments(list(_box_edges(delayed[k], half)))  # a list of (2, 3) segments
        box.set_color(BOUND_COLOR if ratio[k].max() < 1.0 else "black")
        title.set_text(_frame_title(replay, k, ratio))
        return links, robot_path, human_dot, delayed_dot, box, title

    return fig, draw


def build_figure(replay: RunReplay):
    """The figure of a replay and its ``draw(k)`` function (2-D for two task axes, else 3-D)."""
    chain = replay.chain_points()
    if len(replay.task_axes) == 2:
        return _planar_figure(replay, chain)
    return _spatial_figure(replay, chain)


def _writer(path: Path, frame_rate: float) -> tuple[animation.AbstractMovieWriter, dict]:
    """The movie writer for a file's suffix and the rc settings it needs while saving."""
    suffix = path.suffix.lower()
    fps: Any = frame_rate  # matplotlib annotates fps as int; the writers take a float rate
    if suffix == ".gif":
        return animation.PillowWriter(fps=fps), {}
    if suffix == ".mp4":
        writer = animation.FFMpegWriter(
            fps=fps, codec="libx264", extra_args=["-pix_fmt", "yuv420p"]
        )

        return writer, {"animation.ffmpeg_path": _ffmpeg_executable()}
    raise AnimationWriterError(
        f"{path}: unknown video format {suffix!r}; valid: .gif, .mp4 (or use --format html)"
    )


def _ffmpeg_executable() -> str:
    """An ffmpeg binary: the one imageio-ffmpeg ships, else ``ffmpeg`` on PATH."""
    import shutil

    try:
        import imageio_ffmpeg

        return imageio_ffmpeg.get_ffmpeg_exe()
    except (ImportError, RuntimeError):
        found = shutil.which("ffmpeg")
        if found:
            return found
    raise AnimationWriterError(
        "MP4 needs ffmpeg: install safesync[animate] (imageio-ffmpeg ships one) or put ffmpeg on "
        "PATH; --format gif needs nothing more"
    )


def write_video(replay: RunReplay, path: Path | str) -> Path:
    """Writes the replay as a GIF (``.gif``, Pillow) or MP4 (``.mp4``, ffmpeg).

    Args:
        replay: The frames.
        path: Output file; its suffix selects the format.

    Returns:
        The file written (written to a temporary name, then moved into place).

    Raises:
        InputError: A GIF whose frames would not fit in the memory available.
    """
    import os
    import tempfile

    from safesync.preflight.resources import available_memory_bytes, format_bytes

    path = Path(path)
    available = available_memory_bytes()
    need = gif_memory_bytes(replay.frames)
    if path.suffix.lower() == ".gif" and available is not None and need > available:
        raise InputError(
            f"animate: a GIF keeps every frame in memory until it is written: {replay.frames} "
            f"frames need about {format_bytes(need)}, but {format_bytes(available)} is "
            "available; use --format mp4 (streamed), lower --fps, raise --speed or animate a "
            "shorter --start/--end window"
        )
    writer, rc = _writer(path, replay.frame_rate)
    fig, draw = build_figure(replay)
    movie = animation.FuncAnimation(fig, draw, frames=replay.frames, blit=False)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    try:
        with matplotlib.rc_context(rc):
            movie.save(tmp, writer=writer)
        os.replace(tmp, path)
    finally:
        plt.close(fig)
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


def render_frame(replay: RunReplay, k: int, path: Path | str) -> Path:
    """Draws frame k alone as a PNG (for documents and for looking at one moment)."""
    fig, draw = build_figure(replay)
    try:
        draw(k)
        fig.savefig(path)
    finally:
        plt.close(fig)
    return Path(path)
