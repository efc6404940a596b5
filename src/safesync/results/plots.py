"""Figures of a run (matplotlib, headless Agg backend) that show what happened, one function each.

* ``fig1a_errors`` — the paper's Fig. 1(a): e_p and e_pT, one panel per axis, with +-k_m;
* ``fig1b_estimate_norms`` — the paper's Fig. 1(b): ||zeta_j-hat|| [m] and ||zeta_y-hat|| (mixed
  SI units) on panels of their own, the true norms dashed;
* ``task_path`` — robot, human and delayed-human paths in task space;
* ``torques`` — one panel per joint [N m];
* ``zeta_j`` — each kinematic estimate against its true value [m];
* ``excitation`` — lambda_min of the history stack (Assumption 4) and sigma_min of J-hat;
* ``supervisor`` — supervised runs only: mode, sample age, holds and stops.

What every time plot does, so that a figure never hides what the run did:

* a fault is a vertical line with its kind and time, and the axis limits include the last
  samples before it (a divergence is not cut off at the bound);
* limits are robust: a quantity that diverges in its last samples (a torque of -19 kN m after a
  fault) does not flatten the rest; the samples beyond the limits are clipped to the edge and
  marked with triangles, and the panel says how far they went;
* the intervals where the (delayed) reference lies outside the reachable workspace, as the
  preflight of ``safesync check`` finds them, are shaded grey; the gaps of a recorded human
  trajectory that its repair policy flagged (``human.repair.gaps: flag``), where the delayed
  reference has no data, are hatched;
* the title names the run, the robot and the delay T; legends sit below the panels, never on
  the curves.

Each ``plot_*`` function returns the figure (tests read its artists); :func:`write_figures` saves
them in every format of ``output.figure_format`` at ``output.dpi``.
"""

from __future__ import annotations

import gc
from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from safesync.results.run_folder import _atomic_write  # noqa: E402

FIGURE_STEMS = (
    "fig1a_errors",
    "fig1b_estimate_norms",
    "task_path",
    "torques",
    "zeta_j",
    "excitation",
)
"""The figures every run writes (``supervisor`` is added for supervised runs)."""

SUPERVISOR_STEM = "supervisor"
NULL_SPACE_STEM = "null_space"
"""The figure of a redundant arm's joints (n > m): limit margins and the null-space objective."""

FIGURES = tuple(f"{stem}.png" for stem in FIGURE_STEMS)
"""The figure files of a run with the default ``figure_format: [png]``."""

FAULT_COLOR = "crimson"
UNREACHABLE_COLOR = "0.85"
GAP_COLOR = "0.45"

#: A panel's limit is this many times the robust scale (a high percentile of the magnitude);
#: samples beyond it are clipped to the edge and marked.
ROBUST_MARGIN = 1.25
ROBUST_PERCENTILE = 99.0
#: Clipping starts only when the largest magnitude exceeds the robust limit by this factor.
CLIP_RATIO = 3.0

#: Figure sizes [inches]: a time figure is TIME_WIDTH wide and 1 + rows x its panel height
#: tall; the error figure with its zoom column is ZOOM_WIDTH wide; the task path is square.
TIME_WIDTH = 8.0
ZOOM_WIDTH = 9.5
PATH_SIZE = (6.5, 6.0)
PANEL_HEIGHTS = {
    "fig1a_errors": 2.2,
    "fig1b_estimate_norms": 2.0,
    "torques": 1.7,
    "zeta_j": 2.8,
    "excitation": 1.9,
    SUPERVISOR_STEM: 1.7,
    NULL_SPACE_STEM: 2.2,
}


def time_figure_inches(rows: int, stem: str, width: float = TIME_WIDTH) -> tuple[float, float]:
    """(width, height) [inches] of the time figure ``stem`` with ``rows`` panels."""
    return width, 1.0 + PANEL_HEIGHTS[stem] * rows


def largest_figure_inches(task_dimension: int, dof: int) -> tuple[float, float]:
    """The (width, height) [inches] of the largest figure of a run with m task axes and n
    joints (the raster of a PNG is this times the dpi squared)."""
    sizes = [
        time_figure_inches(task_dimension, "fig1a_errors", ZOOM_WIDTH),
        time_figure_inches(2, "fig1b_estimate_norms"),
        time_figure_inches(dof, "torques"),
        time_figure_inches(1, "zeta_j"),
        time_figure_inches(2, "excitation"),
        time_figure_inches(3, SUPERVISOR_STEM),
        time_figure_inches(2, NULL_SPACE_STEM),
        PATH_SIZE,
    ]
    return max(sizes, key=lambda size: size[0] * size[1])


class RunContext(NamedTuple):
    """What the figures say about the run besides its series.

    Attributes:
        name: Run name.
        robot: Robot name (file stem or example-robot-data name).
        delay_s: Delay T [s].
        fault_kind: Kind of the fault that ended or stopped the run, or None.
        fault_time_s: Its time [s], or None.
        unreachable: Intervals [s] of the *current-time* reference p_h(t) outside the reachable
            workspace (the delayed one is shifted by T).
        max_age_s: The supervisor's maximum sample age [s], or None.
        gaps: Flagged gaps [s] of a recorded human trajectory (stamps without data between
            them, on the human's time axis like ``unreachable``; the delayed reference is in
            the gap T later).
    """

    name: str
    robot: str
    delay_s: float
    fault_kind: str | None = None
    fault_time_s: float | None = None
    unreachable: tuple[tuple[float, float], ...] = ()
    max_age_s: float | None = None
    gaps: tuple[tuple[float, float], ...] = ()

    @property
    def title(self) -> str:
        """``name — robot — T = 0.45 s`` (the robot left out where it is the name: a config
        named after its robot file)."""
        names = (self.name,) if self.robot == self.name else (self.name, self.robot)
        return " \u2014 ".join((*names, f"T = {self.delay_s:g} s"))


# ---------------------------------------------------------------------------------------------
# Shared pieces: one definition of each convention
# ---------------------------------------------------------------------------------------------


def robust_limit(values: np.ndarray, floor: float = 0.0) -> tuple[float, bool]:
    """A symmetric limit L for |values|, robust to a divergence in a few samples.

    Args:
        values: Samples (any shape; non-finite ones ignored).
        floor: Smallest limit (e.g. a bound that must stay visible).

    Returns:
        (L, clipped): L = max(floor, max|v|) when the largest magnitude is within CLIP_RATIO
        of the robust scale ROBUST_MARGIN * percentile_99(|v|); otherwise L is that robust
        scale and ``clipped`` says samples lie beyond it.
    """
    magnitude = np.abs(np.asarray(values, dtype=float))
    magnitude = magnitude[np.isfinite(magnitude)]
    if magnitude.size == 0:
        return max(floor, 1.0), False
    peak = float(magnitude.max())
    robust = ROBUST_MARGIN * float(np.percentile(magnitude, ROBUST_PERCENTILE))
    if robust > 0 and peak > CLIP_RATIO * robust and peak > floor:
        return max(robust, floor), True
    limit = max(peak * 1.05, floor)
    return (limit if limit > 0 else 1.0), False


def _plot_clipped(ax, t, values, limit: float, clipped: bool, unit: str, **style) -> None:
    """Plots values clipped to +-limit; clipped samples get a triangle at the edge."""
    shown = np.clip(values, -limit, limit)
    (line,) = ax.plot(t, shown, **style)
    if clipped:
        over = np.abs(values) > limit
        if np.any(over):
            ax.plot(
                t[over],
                np.sign(values[over]) * limit,
                ls="none",
                marker="^",
                ms=4,
                color=line.get_color(),
            )
            peak = float(np.nanmax(np.abs(values)))
            ax.text(
                0.01,
                0.02,
                f"clipped: max |{style.get('label', 'value')}| = {peak:.3g} {unit}",
                transform=ax.transAxes,
                fontsize=7,
                color=line.get_color(),
            )
    ax.set_ylim(-1.05 * limit, 1.05 * limit)


def _mark_run(ax, context: RunContext, *, delayed: bool = True, annotate: bool = True) -> None:
    """The fault line, the unreachable shading and the recording's gaps on one time axis."""
    shift = context.delay_s if delayed else 0.0
    for k, (start, end) in enumerate(context.unreachable):
        ax.axvspan(
            start + shift,
            end + shift,
            color=UNREACHABLE_COLOR,
            zorder=0,
            label="reference outside the workspace" if k == 0 else None,
        )
    for k, (start, end) in enumerate(context.gaps):
        ax.axvspan(
            start + shift,
            end + shift,
            facecolor="none",
            edgecolor=GAP_COLOR,
            hatch="//",
            lw=0.0,
            alpha=0.6,
            zorder=0,
            label="flagged recording gap (at t - T)" if k == 0 else None,
        )
    if context.fault_time_s is not None:
        ax.axvline(context.fault_time_s, color=FAULT_COLOR, lw=1.2, ls="-", zorder=5)
        if not annotate:
            return
        ax.annotate(
            f"{context.fault_kind} at {context.fault_time_s:.2f} s",
            xy=(context.fault_time_s, 1.0),
            xycoords=("data", "axes fraction"),
            xytext=(-3, -3),
            textcoords="offset points",
            ha="right",
            va="top",
            fontsize=7,
            color=FAULT_COLOR,
        )


def _time_axes(rows: int, context: RunContext, stem: str):
    fig, axes = plt.subplots(
        rows,
        1,
        figsize=time_figure_inches(rows, stem),
        sharex=True,
        squeeze=False,
        layout="constrained",
    )
    fig.suptitle(context.title, fontsize=10)
    return fig, [row[0] for row in axes]


def _time_span(t: np.ndarray, context: RunContext) -> tuple[float, float]:
    """The x range: the whole run, a little past a fault so its line is not on the frame."""
    if not t.size:
        return 0.0, 1.0
    start, end = float(t[0]), float(t[-1])
    if context.fault_time_s is not None:
        end = max(end, context.fault_time_s) + 0.02 * max(end - start, 1e-3)
    return start, end if end > start else start + 1.0


def _finish_time_figure(fig, axes, t: np.ndarray, title: str, context: RunContext) -> None:
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.set_xlim(*_time_span(t, context))
    axes[-1].set_xlabel("t [s]")
    axes[0].set_title(title, fontsize=9)
    _figure_legend(fig, axes)


def _figure_legend(fig, axes) -> None:
    """One legend for the figure, below the panels (never on a curve)."""
    handles, labels = [], []
    for ax in axes:
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            if label not in labels and not label.startswith("_"):
                handles.append(handle)
                labels.append(label)
    if handles:
        fig.legend(
            handles, labels, loc="outside lower center", ncol=min(len(labels), 4), fontsize=7
        )


# ---------------------------------------------------------------------------------------------
# The figures
# ---------------------------------------------------------------------------------------------


def plot_errors(series, bounds, axes_names: str, context: RunContext):
    """Fig. 1(a): e_p and e_pT per axis with +-k_m; limits show the curves and the bounds."""
    t = series["t"]
    zoom = context.fault_time_s is not None and t.size > 2
    grid = None
    if zoom:  # a narrow column shows the last samples before the fault at their own scale
        fig, grid = plt.subplots(
            len(bounds),
            2,
            figsize=time_figure_inches(len(bounds), "fig1a_errors", ZOOM_WIDTH),
            squeeze=False,
            layout="constrained",
            gridspec_kw={"width_ratios": (4, 1)},
        )
        fig.suptitle(context.title, fontsize=10)
        axes = [row[0] for row in grid]
        for ax in axes[1:]:
            ax.sharex(axes[0])
    else:
        fig, axes = _time_axes(len(bounds), context, "fig1a_errors")
    for i, ax in enumerate(axes):
        e_p, e_pT = series["e_p"][:, i], series["e_pT"][:, i]
        both = np.concatenate([e_p, e_pT])
        data_limit, clipped = robust_limit(both)
        # the bound is drawn; the view keeps it when the curve is within a factor 4 of it,
        # otherwise the view follows the curve and a note gives the bound
        show_bound = data_limit * 4 >= bounds[i] or clipped
        limit, clipped = robust_limit(both, floor=1.1 * bounds[i] if show_bound else 0.0)
        _plot_clipped(ax, t, e_p, limit, clipped, "m", label=r"$e_p$ (current time)", lw=1.0)
        _plot_clipped(ax, t, e_pT, limit, clipped, "m", label=r"$e_{pT}$ (delayed)", ls="--")
        if show_bound:
            for sign in (1, -1):
                ax.axhline(sign * bounds[i], color="k", lw=0.8, ls=":", label=r"$\pm k_m$")
        else:
            ax.text(
                0.01,
                0.95,
                f"bound $\\pm k_m$ = {bounds[i]:g} m (off this scale)",
                transform=ax.transAxes,
                ha="left",
                va="top",
                fontsize=7,
            )
        _mark_run(ax, context)
        ax.set_ylabel(f"{axes_names[i]} error [m]")
        if grid is not None:
            _plot_last_samples(grid[i][1], t, (e_p, e_pT), bounds[i], context)
    _finish_time_figure(fig, axes, t, r"Synchronization errors and bounds $\pm k_m$", context)
    if grid is not None:
        grid[0][1].set_title("last samples before the fault", fontsize=8)
        grid[-1][1].set_xlabel("t [s]")
    return fig


def _plot_last_samples(ax, t, curves, bound: float, context: RunContext) -> None:
    """The final stretch before the fault (3 % of the run, at least 0.2 s), unclipped; a
    supervisor's stop does not end the run, so the stretch ends at the fault, not the run."""
    fault_time_s = context.fault_time_s
    if fault_time_s is None:  # plot_errors zooms only on a fault
        return
    window = max(0.2, 0.03 * float(t[-1] - t[0]))
    end = min(float(t[-1]), fault_time_s)
    keep = (t >= end - window) & (t <= end + 1e-9)
    if not keep.any():  # a fault before the first sample
        keep = t <= float(t[0])
    for curve, style in zip(curves, ({"lw": 1.0}, {"ls": "--"}), strict=True):
        ax.plot(t[keep], curve[keep], marker=".", ms=3, **style)
    finite = [np.abs(c[keep][np.isfinite(c[keep])]) for c in curves]
    peak = max((float(f.max()) for f in finite if f.size), default=0.0)
    if peak > 0.25 * bound:  # the bound is near enough to be seen at this scale
        for sign in (1, -1):
            ax.axhline(sign * bound, color="k", lw=0.8, ls=":")
    _mark_run(ax, context, annotate=False)
    ax.set_xlim(float(t[keep][0]), fault_time_s + 0.1 * window)

    ax.grid(alpha=0.3)
    ax.tick_params(labelsize=7)


def plot_estimate_norms(series, zeta_j_true, zeta_y_true, context: RunContext):
    """Fig. 1(b): ||zeta_j-hat|| [m] and ||zeta_y-hat|| on separate panels, true norms dashed."""
    t = series["t"]
    fig, (a, b) = _time_axes(2, context, "fig1b_estimate_norms")
    a.plot(t, np.linalg.norm(series["zeta_j"], axis=1), label="estimate")
    a.axhline(np.linalg.norm(zeta_j_true), color="k", ls="--", lw=0.8, label="true value")
    a.set_ylabel(r"$\|\hat\zeta_j\|$ [m]")
    b.plot(t, np.linalg.norm(series["zeta_y"], axis=1))
    b.axhline(np.linalg.norm(zeta_y_true), color="k", ls="--", lw=0.8)
    b.set_ylabel(r"$\|\hat\zeta_y\|$" + "\n(mixed SI units)")
    for ax in (a, b):
        _mark_run(ax, context)
    _finish_time_figure(fig, [a, b], t, "Parameter estimate norms", context)
    return fig


def plot_task_path(series, axes_names: str, context: RunContext):
    """Robot, human and delayed-human paths (2-D, or 3-D with three axes); the fault marked."""
    p, ph, pht = series["p"], series["p_h"], series["p_hT"]
    if p.shape[1] >= 3:
        fig = plt.figure(figsize=PATH_SIZE, layout="constrained")
        ax = fig.add_subplot(projection="3d")
        ax.plot(*p.T, color="C2", lw=3, alpha=0.5, label="robot $p(t)$")
        ax.plot(*ph.T, color="C0", lw=1, label="human $p_h(t)$")
        ax.plot(*pht.T, "--", color="C1", lw=1, label="delayed $p_h(t-T)$")
        if context.fault_time_s is not None and len(p):
            ax.scatter(*p[-1], color=FAULT_COLOR, marker="x", s=60, label=context.fault_kind)
        ax.set_zlabel(f"{axes_names[2]} [m]")
    else:
        fig, ax = plt.subplots(figsize=(PATH_SIZE[1], PATH_SIZE[1]), layout="constrained")
        ax.plot(p[:, 0], p[:, 1], color="C2", lw=3, alpha=0.5, label="robot $p(t)$")
        ax.plot(ph[:, 0], ph[:, 1], color="C0", lw=1, label="human $p_h(t)$")
        ax.plot(pht[:, 0], pht[:, 1], "--", color="C1", lw=1, label="delayed $p_h(t-T)$")
        ax.plot(0, 0, "k+", label="base")
        if context.fault_time_s is not None and len(p):
            ax.plot(
                p[-1, 0],
                p[-1, 1],
                "x",
                color=FAULT_COLOR,
                ms=9,
                label=f"{context.fault_kind} at {context.fault_time_s:.2f} s",
            )
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    ax.set_xlabel(f"{axes_names[0]} [m]")
    ax.set_ylabel(f"{axes_names[1]} [m]")
    fig.suptitle(context.title, fontsize=10)
    ax.set_title("Task-space paths", fontsize=9)
    _figure_legend(fig, [ax])
    return fig


def plot_torques(series, joint_names: Sequence[str], context: RunContext):
    """One panel per joint, robust limits (a divergence is clipped and marked)."""
    t = series["t"]
    fig, axes = _time_axes(len(joint_names), context, "torques")
    for i, (ax, name) in enumerate(zip(axes, joint_names, strict=True)):
        values = series["tau"][:, i]
        limit, clipped = robust_limit(values)
        _plot_clipped(ax, t, values, limit, clipped, "N m", label=f"tau {name}", color=f"C{i}")
        _mark_run(ax, context)
        ax.set_ylabel(f"$\\tau$ {name}\n[N m]", fontsize=8)
    _finish_time_figure(fig, axes, t, "Joint torques", context)
    return fig


def plot_kinematic_estimates(series, zeta_j_true, names, context: RunContext):
    """Each kinematic base parameter estimate against its true value (dashed)."""
    t = series["t"]
    fig, axes = _time_axes(1, context, "zeta_j")
    ax = axes[0]
    for i, name in enumerate(names):
        (line,) = ax.plot(t, series["zeta_j"][:, i], label=name)
        ax.axhline(zeta_j_true[i], color=line.get_color(), ls="--", lw=0.8)
    _mark_run(ax, context)
    ax.set_ylabel(r"$\hat\zeta_j$ [m]")
    _finish_time_figure(fig, axes, t, r"Kinematic estimates (true values dashed)", context)
    return fig


def plot_excitation(series, context: RunContext):
    """lambda_min of the ICL history stack and sigma_min of J-hat."""
    t = series["t"]
    fig, (a, b) = _time_axes(2, context, "excitation")
    a.plot(t, series["lambda_min"])
    a.set_ylabel(r"$\lambda_{min}(\sum Y^T Y)$ [1]")
    b.plot(t, series["sigma_min"])
    b.set_ylabel(r"$\sigma_{min}(\hat J)$ [m/rad]")
    for ax in (a, b):
        _mark_run(ax, context)
    _finish_time_figure(fig, [a, b], t, "Excitation (Assumption 4) and conditioning", context)
    return fig


def plot_supervisor(series, context: RunContext):
    """Supervised runs: mode over time, age of the sample used, cumulative holds and stops."""
    from safesync.safety.supervisor import Mode

    t = series["t"]
    fig, (a, b, c) = _time_axes(3, context, SUPERVISOR_STEM)
    a.step(t, series["mode"], where="post", color="C3")
    a.set_yticks([m.value for m in Mode], [m.name.lower() for m in Mode], fontsize=7)
    a.set_ylim(-0.3, max(m.value for m in Mode) + 0.3)
    a.set_ylabel("mode")
    age = series["sample_age"]
    b.plot(t, age, color="C4", label="sample age")
    if context.max_age_s is not None:
        b.axhline(context.max_age_s, color="k", ls=":", lw=0.8, label="max age")
    b.axhline(context.delay_s, color="0.4", ls="--", lw=0.8, label="delay T")
    b.set_ylabel("age of the sample\nused [s]", fontsize=8)
    for name, color in (("holding_steps", "C1"), ("stops", FAULT_COLOR), ("rearms", "C2")):
        key = f"count_{name}"
        if key in series:
            c.step(t, series[key], where="post", color=color, label=name.replace("_", " "))
    c.set_ylabel("count [1]")
    for ax in (a, b, c):
        _mark_run(ax, context)
    _finish_time_figure(fig, [a, b, c], t, "Safety supervisor", context)
    return fig


class NullSpaceView(NamedTuple):
    """What the null-space figure shows of a redundant arm (n joints > m task axes).

    Attributes:
        objective: ``controller.null_space.objective`` (``none``, ``posture``, ``joint_limits``,
            ``manipulability``).
        columns: Column in q (Pinocchio layout) of each joint with position limits, int.
        joint_names: Their names.
        lower, upper: Their URDF position limits [rad].
        posture: The ``posture`` objective's q_home of those joints [rad] (None for the others).
    """

    objective: str
    columns: np.ndarray
    joint_names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    posture: np.ndarray | None = None


def plot_null_space(series, view: NullSpaceView, context: RunContext):
    """Each limited joint's distance to its nearer limit, and what the secondary objective drives.

    The lower panel is the objective's own coordinate: q_i - q_home,i [rad] for ``posture``, the
    position in the range (q_i - c_i) / r_i [1] (c_i the middle, r_i the half range; +-1 are the
    limits) for ``joint_limits``, and the self-motion q_i - q_i(0) [rad] otherwise.
    """
    t = series["t"]
    angles = series["q"][:, view.columns]
    fig, (a, b) = _time_axes(2, context, NULL_SPACE_STEM)
    margin = np.minimum(angles - view.lower, view.upper - angles)
    middle, half = 0.5 * (view.upper + view.lower), 0.5 * (view.upper - view.lower)
    if view.objective == "posture" and view.posture is not None:
        driven, label = angles - view.posture, "$q_i - q_{home,i}$\n[rad]"
    elif view.objective == "joint_limits":
        driven, label = (angles - middle) / half, "$(q_i - c_i) / r_i$\n[1]"
    else:
        driven, label = angles - angles[0], "self-motion\n$q_i - q_i(0)$ [rad]"
    for i, name in enumerate(view.joint_names):
        a.plot(t, margin[:, i], color=f"C{i % 10}", label=name)
        b.plot(t, driven[:, i], color=f"C{i % 10}")
    a.axhline(0.0, color=FAULT_COLOR, ls=":", lw=0.8, label="limit")
    a.set_ylabel("distance to the\nnearer limit [rad]", fontsize=8)
    if view.objective == "joint_limits":
        for edge in (-1.0, 1.0):
            b.axhline(edge, color=FAULT_COLOR, ls=":", lw=0.8)
    b.set_ylabel(label, fontsize=8)
    for ax in (a, b):
        _mark_run(ax, context)
    title = f"Joints of a redundant arm (null-space objective: {view.objective})"
    _finish_time_figure(fig, [a, b], t, title, context)
    return fig


# ---------------------------------------------------------------------------------------------
# Writing
# ---------------------------------------------------------------------------------------------


def figure_files(formats: Sequence[str], supervised: bool, redundant: bool = False) -> list[str]:
    """The file names :func:`write_figures` writes for these formats (``redundant``: with a
    :class:`NullSpaceView`)."""
    stems = (
        *FIGURE_STEMS,
        *((SUPERVISOR_STEM,) if supervised else ()),
        *((NULL_SPACE_STEM,) if redundant else ()),
    )
    return [f"{stem}.{fmt}" for stem in stems for fmt in formats]


def _save(fig, folder: Path, stem: str, formats: Sequence[str], dpi: float) -> list[str]:
    names = []
    for fmt in formats:
        name = f"{stem}.{fmt}"
        _atomic_write(folder / name, lambda handle, f=fmt: fig.savefig(handle, format=f, dpi=dpi))
        names.append(name)
    plt.close(fig)
    # A figure is a reference cycle: without a collection its raster (width x height x dpi^2
    # x 4 B) would stay alive until the garbage collector happens to run, one per figure.
    gc.collect()
    return names


def write_figures(
    folder: Path,
    series,
    bounds,
    axes_names,
    joint_names,
    zeta_j_true,
    zeta_y_true,
    zeta_j_names,
    context: RunContext | None = None,
    formats: Sequence[str] = ("png",),
    dpi: float = 150.0,
    null_space: NullSpaceView | None = None,
) -> list[str]:
    """Writes every figure into ``folder``; returns the file names.

    Args:
        folder: The figures folder (created).
        series: The recorded series.
        bounds: k_m [m].
        axes_names: Task axes, e.g. ``"xy"``.
        joint_names: Unlocked joint names.
        zeta_j_true: True kinematic parameters (dashed reference lines).
        zeta_y_true: True dynamic parameters.
        zeta_j_names: Kinematic parameter names.
        context: Run name, robot, T, fault and unreachable intervals (default: none known).
        formats: File formats (``png``, ``svg``, ``pdf``).
        dpi: Resolution of raster formats [dots per inch].
        null_space: A redundant arm's limited joints and objective (the ``null_space``
            figure), or None (m = n, or no joint with limits).
    """
    folder.mkdir(parents=True, exist_ok=True)
    if series["t"].size < 2:
        return []
    context = context or RunContext("run", "robot", 0.0)
    # One figure at a time: drawn, saved, closed and dropped before the next is drawn, so that
    # only one raster (width x height x dpi^2 pixels) is alive at once.
    figures = [
        ("fig1a_errors", lambda: plot_errors(series, bounds, axes_names, context)),
        (
            "fig1b_estimate_norms",
            lambda: plot_estimate_norms(series, zeta_j_true, zeta_y_true, context),
        ),
        ("task_path", lambda: plot_task_path(series, axes_names, context)),
        ("torques", lambda: plot_torques(series, joint_names, context)),
        ("zeta_j", lambda: plot_kinematic_estimates(series, zeta_j_true, zeta_j_names, context)),
        ("excitation", lambda: plot_excitation(series, context)),
    ]
    if "mode" in series:
        figures.append((SUPERVISOR_STEM, lambda: plot_supervisor(series, context)))
    if null_space is not None:
        figures.append((NULL_SPACE_STEM, lambda: plot_null_space(series, null_space, context)))
    written: list[str] = []
    for stem, draw in figures:
        written += _save(draw(), folder, stem, formats, dpi)
    return written
