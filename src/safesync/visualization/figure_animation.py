"""The matplotlib drawing of a replay, rendered frame by frame with blitting.

A planar task (two task axes) is drawn in 2-D in the plane of those axes; a spatial task (three)
in a 3-D view. Each frame shows the arm as a chain of links, the human p_h(t) and the delayed
reference p_h(t - T) the controller follows, the barrier's box p_hT +- k_m around the delayed
reference (black and solid when the task point is outside it), the task point's path so far,
and the time with the largest bound ratio max_i |e_pT,i| / k_m,i. A faulted run's last frame
names the fault.

Speed: the figure is split into a static part (axes, grid, ticks, legend, the human's whole
path, the caption's words) and the moving artists (arm, dots, box, path so far, the
caption's numbers: :mod:`safesync.visualization.frame_caption`), which are marked
``animated``. :class:`FrameRenderer` draws the static part once on an Agg canvas and keeps its
pixels; each frame restores them, moves the artists and draws only those (matplotlib's
blitting), once. The figure is built without pyplot (no global figure manager, no backend
selection): a :class:`~matplotlib.figure.Figure` on a
:class:`~matplotlib.backends.backend_agg.FigureCanvasAgg`.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING, Any, NamedTuple, cast

import numpy as np

from safesync.visualization.frame_caption import FrameCaption
from safesync.visualization.replay import RunReplay

if TYPE_CHECKING:
    pass

ARM_COLOR = "#e07b00"
HUMAN_COLOR = "#2a9d3c"
DELAYED_COLOR = "#1f5fbf"
BOUND_COLOR = "#c0392b"
OUTSIDE_COLOR = "#000000"
"""The box's colour on frames where the task point is outside it."""
AXIS_NAMES = "xyz"
FRAME_INCHES = (6.4, 6.0)
"""Size of an animation frame [inches]."""
FRAME_DPI = 100
"""Resolution of an animation frame [dots per inch]: frames are 640 x 600 pixels."""


def drawing_colors() -> list[tuple[int, int, int]]:
    """The exact colours of the drawing (for a GIF's palette), as 8-bit RGB."""
    from matplotlib.colors import to_rgb

    def eight_bit(name: str) -> tuple[int, int, int]:
        red, green, blue = to_rgb(name)
        return round(255 * red), round(255 * green), round(255 * blue)

    names = [ARM_COLOR, HUMAN_COLOR, DELAYED_COLOR, BOUND_COLOR, OUTSIDE_COLOR, "white", "0.25"]
    return [eight_bit(name) for name in names]


class MovingFigure(NamedTuple):
    """A figure split into what stays and what moves.

    Attributes:
        figure: The matplotlib figure (on an Agg canvas).
        moving: The artists that change from frame to frame (marked ``animated``).
        update: ``update(k)`` sets the moving artists to frame k.
        caption: The caption line (time, largest bound ratio, fault).
    """

    figure: Any
    moving: tuple[Any, ...]
    update: Callable[[int], None]
    caption: FrameCaption


def _limits(points: np.ndarray, margin: float = 0.08) -> list[tuple[float, float]]:
    """Axis limits holding every finite point (rows of ``points``), with a margin [m]; +-1 m
    around the origin on an axis without a finite value (a run that diverged from the start)."""
    flat = points.reshape(-1, points.shape[-1])
    flat = flat[np.all(np.isfinite(flat), axis=1)]
    if flat.shape[0] == 0:
        return [(-1.0, 1.0)] * points.shape[-1]
    low, high = flat.min(axis=0), flat.max(axis=0)
    pad = margin + 0.05 * (high - low)
    return [(float(a - p), float(b + p)) for a, b, p in zip(low, high, pad, strict=True)]


def _new_figure():
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=FRAME_INCHES, dpi=FRAME_DPI)
    FigureCanvasAgg(figure)
    return figure


def _outside(ratio: np.ndarray) -> np.ndarray:
    """Frames where the task point is outside the box on some axis (NaN counts as inside)."""
    return np.any(ratio >= 1.0, axis=1)


def _planar_figure(replay: RunReplay, chain: np.ndarray) -> MovingFigure:
    i, j = replay.axis_indices
    arm = chain[:, :, [i, j]]
    human, delayed, robot = replay.human_position, replay.delayed_reference, replay.robot_position
    ratio = replay.bound_ratio()
    outside = _outside(ratio)
    figure = _new_figure()
    ax = figure.add_subplot()
    ax.plot(*human.T, color=HUMAN_COLOR, lw=0.8, alpha=0.35, label="human path $p_h$")
    ax.plot(*arm[0, 0], marker="s", color="0.25", ms=10)
    (robot_path,) = ax.plot([], [], color=ARM_COLOR, lw=1.0, alpha=0.6, label="task point path $p$")
    (links,) = ax.plot([], [], "-o", color=ARM_COLOR, lw=5, ms=7, mfc="white", label="arm")
    (human_dot,) = ax.plot([], [], "o", color=HUMAN_COLOR, ms=10, label="human $p_h(t)$")
    (delayed_dot,) = ax.plot([], [], "o", color=DELAYED_COLOR, ms=9, label="delayed $p_h(t-T)$")
    from matplotlib.patches import Rectangle

    box = Rectangle(
        (0.0, 0.0), 2 * replay.bounds[0], 2 * replay.bounds[1],
        fill=False, ec=BOUND_COLOR, lw=1.5, ls="--", label=r"bounds $p_{hT}\pm k_m$",
    )  # fmt: skip
    ax.add_patch(box)
    corners = np.concatenate(
        [delayed - replay.bounds, delayed + replay.bounds, arm.reshape(-1, 2), human], axis=0
    )
    (xlo, xhi), (ylo, yhi) = _limits(corners)
    ax.set_xlim(xlo, xhi)
    ax.set_ylim(ylo, yhi)
    ax.set_aspect("equal")
    ax.set_xlabel(f"{AXIS_NAMES[i]} [m]")
    ax.set_ylabel(f"{AXIS_NAMES[j]} [m]")
    ax.grid(alpha=0.3)
    # below the axes: drawn once with the static part, the moving artists would cover it inside
    ax.legend(
        loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=3, fontsize=7, framealpha=0.8,
        markerscale=0.6,
    )
    caption = FrameCaption(figure, replay)

    def update(k: int) -> None:
        links.set_data(arm[k, :, 0], arm[k, :, 1])
        robot_path.set_data(robot[: k + 1, 0], robot[: k + 1, 1])
        human_dot.set_data([human[k, 0]], [human[k, 1]])
        delayed_dot.set_data([delayed[k, 0]], [delayed[k, 1]])
        box.set_xy(tuple(delayed[k] - replay.bounds))
        box.set_edgecolor(OUTSIDE_COLOR if outside[k] else BOUND_COLOR)
        box.set_linestyle("-" if outside[k] else "--")
        caption.update(k)

    moving = (robot_path, box, links, human_dot, delayed_dot, *caption.moving)
    return MovingFigure(figure, moving, update, caption)


BOX_SIGNS = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
"""The 8 corners of a box as signs of its half-widths."""
BOX_EDGES = [
    (a, b)
    for a in range(8)
    for b in range(a + 1, 8)
    if np.count_nonzero(BOX_SIGNS[a] != BOX_SIGNS[b]) == 1
]
"""The 12 edges of a box, as pairs of corner indices."""


def box_outline(center: np.ndarray, half: np.ndarray) -> np.ndarray:
    """The 12 edges of the box ``center +- half`` as one polyline, shape (36, 3): each edge's
    two corners and a NaN row (a break in the line)."""
    corners = center + BOX_SIGNS * half
    rows = [np.vstack([corners[a], corners[b], np.full(3, np.nan)]) for a, b in BOX_EDGES]
    return np.vstack(rows)


def _spatial_figure(replay: RunReplay, chain: np.ndarray) -> MovingFigure:
    from mpl_toolkits.mplot3d import Axes3D  # (importing it registers the "3d" projection)
    from mpl_toolkits.mplot3d.art3d import Line3D

    human = replay.world_points(replay.human_position, chain)
    delayed = replay.world_points(replay.delayed_reference, chain)
    robot = chain[:, -1, :]
    half = np.zeros(3)
    half[list(replay.axis_indices)] = replay.bounds
    ratio = replay.bound_ratio()
    outside = _outside(ratio)
    figure = _new_figure()
    ax = cast(Axes3D, figure.add_subplot(projection="3d"))
    ax.plot(*human.T, color=HUMAN_COLOR, lw=0.8, alpha=0.35, label="human path $p_h$")

    def line(*style: str, **properties: Any) -> Line3D:
        """An empty 3-D line (Axes3D.plot makes a Line3D; matplotlib types it Line2D)."""
        (made,) = ax.plot([], [], [], *style, **properties)
        if not isinstance(made, Line3D):
            raise TypeError(f"Axes3D.plot made a {type(made).__name__}, not a Line3D")
        return made

    robot_path = line(color=ARM_COLOR, lw=1.0, alpha=0.6, label="task point path")
    links = line("-o", color=ARM_COLOR, lw=5, ms=6, mfc="white", label="arm")
    human_dot = line("o", color=HUMAN_COLOR, ms=9, label="human $p_h(t)$")
    delayed_dot = line("o", color=DELAYED_COLOR, ms=8, label="delayed $p_h(t-T)$")
    box = line(color=BOUND_COLOR, lw=1.0, ls="--", label=r"bounds $p_{hT}\pm k_m$")
    everything = np.concatenate(
        [chain.reshape(-1, 3), human, delayed - half, delayed + half, np.zeros((1, 3))], axis=0
    )
    limits = _limits(everything)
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
    ax.legend(loc="upper left", fontsize=7, framealpha=0.8, markerscale=0.6)
    caption = FrameCaption(figure, replay)

    def update(k: int) -> None:
        links.set_data_3d(chain[k, :, 0], chain[k, :, 1], chain[k, :, 2])
        robot_path.set_data_3d(robot[: k + 1, 0], robot[: k + 1, 1], robot[: k + 1, 2])
        human_dot.set_data_3d([human[k, 0]], [human[k, 1]], [human[k, 2]])
        delayed_dot.set_data_3d([delayed[k, 0]], [delayed[k, 1]], [delayed[k, 2]])
        outline = box_outline(delayed[k], half)
        box.set_data_3d(outline[:, 0], outline[:, 1], outline[:, 2])
        box.set_color(OUTSIDE_COLOR if outside[k] else BOUND_COLOR)
        box.set_linestyle("-" if outside[k] else "--")
        caption.update(k)

    moving = (robot_path, box, links, human_dot, delayed_dot, *caption.moving)
    return MovingFigure(figure, moving, update, caption)


def build_figure(replay: RunReplay) -> MovingFigure:
    """The figure of a replay (2-D for two task axes, else 3-D), split into static and moving."""
    chain = replay.chain_points()
    if len(replay.task_axes) == 2:
        return _planar_figure(replay, chain)
    return _spatial_figure(replay, chain)


class FrameRenderer:
    """Renders the frames of a replay: the static part drawn once, the moving artists per frame.

    Args:
        replay: The frames.

    Attributes:
        size: (width, height) of a frame [px].
    """

    def __init__(self, replay: RunReplay) -> None:
        self.replay = replay
        self._figure = build_figure(replay)
        figure = self._figure.figure
        for artist in self._figure.moving:
            artist.set_animated(True)  # left out of the full draw below
        self._canvas = figure.canvas
        self._canvas.draw()
        self._background = self._canvas.copy_from_bbox(figure.bbox)
        width, height = self._canvas.get_width_height()
        self.size = (int(width), int(height))

    def render(self, k: int) -> np.ndarray:
        """Frame k as RGBA pixels, shape (height, width, 4) uint8.

        The array is a view of the canvas: valid until the next :meth:`render` (copy it to keep).
        """
        self._canvas.restore_region(self._background)
        self._figure.update(k)
        figure = self._figure.figure
        for artist in self._figure.moving:
            figure.draw_artist(artist)
        return np.asarray(self._canvas.buffer_rgba())

    def frames(self) -> Iterator[np.ndarray]:
        """Every frame in order (each a view, valid until the next)."""
        for k in range(self.replay.frames):
            yield self.render(k)

    def close(self) -> None:
        """Lets the figure go (nothing global holds it: no pyplot)."""
        self._figure.figure.clear()
