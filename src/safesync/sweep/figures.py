"""Figures of a sweep: each headline metric against each swept key, and a heat map per metric
for a two-key grid; runs that did not complete are marked on every figure.

* ``<metric>__vs__<key>.png``: one marker per run (completed: dots; faulted: red crosses at
  their value; errors, which have no value: red triangles on the bottom edge), and the median
  over the runs that share a key value (seeds, random keys) as a line: one coloured series per
  combination of the other grid keys (up to :data:`MAX_SERIES`; beyond that one median over
  them all), so a delay grid times a variant grid shows one curve per variant;
* ``<metric>__heatmap.png`` (exactly two grid keys, no random keys): the median over seeds per
  cell, with the number of runs that did not complete written in red in its cell.
"""

from __future__ import annotations

import io
import re
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from safesync.results.run_folder import write_bytes  # noqa: E402  # noqa: E402
from safesync.settings import SweepConfig  # noqa: E402
from safesync.sweep.table import STATUS_COMPLETED, STATUS_ERROR  # noqa: E402

#: Metrics drawn (those present in the table with at least one finite value), with units.
HEADLINE_METRICS = {
    "max_abs_ep_over_km.max": "max_t,i |e_p,i| / k_m,i (1 = bound)",
    "rms_ep_last10s": "RMS e_p, last 10 s [m]",
    "rms_epT_last10s": "RMS e_pT, last 10 s [m]",
    "zeta_j_norm_rel_err": "||zeta_j error|| / ||zeta_j|| (the vector, at the end)",
    "max_abs_tau.max": "max |tau| [N m]",
    "min_barrier_margin": "min barrier margin [m]",
    "max_joint_speed_over_limit": "max |qdot_i| / limit_i",
    "run_wall_s": "wall time per run [s]",
}


#: Most series (combinations of the other grid keys) one figure draws apart.
MAX_SERIES = 8


def _file_part(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text)


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=120)
    plt.close(fig)
    write_bytes(path, buffer.getvalue())
    return path


def _positions(values) -> tuple[np.ndarray, list[str] | None]:
    """Numeric x positions of swept values, or category indices and their labels."""
    try:
        numbers = np.array([float(v) for v in values])
        return numbers, None
    except (TypeError, ValueError):
        labels = sorted({str(v) for v in values})
        return np.array([labels.index(str(v)) for v in values], dtype=float), labels


def _use_log(x: np.ndarray) -> bool:
    finite = x[np.isfinite(x)]
    return finite.size > 1 and finite.min() > 0 and finite.max() / finite.min() > 100


def _series(table, keys: Sequence[str]) -> list[tuple[str, np.ndarray]]:
    """(label, row mask) per combination of ``keys``' values, in sorted order; one unlabelled
    series of every row when there are no keys or more than :data:`MAX_SERIES` combinations."""
    everything = [("", np.ones(len(table), dtype=bool))]
    if not keys:
        return everything
    combos = sorted({tuple(row) for row in table[list(keys)].itertuples(index=False)},
                    key=lambda combo: [_sort_key(v) for v in combo])  # fmt: skip
    if len(combos) > MAX_SERIES:
        return everything
    series = []
    for combo in combos:
        mask = np.ones(len(table), dtype=bool)
        for key, value in zip(keys, combo, strict=True):
            mask &= (table[key] == value).to_numpy()
        series.append((", ".join(f"{k}={_fmt(v)}" for k, v in zip(keys, combo, strict=True)),
                       mask))  # fmt: skip
    return series


def plot_metric_against_key(
    table, metric: str, label: str, key: str, title: str, path: Path,
    group_by: Sequence[str] = (),
):  # fmt: skip
    """One metric against one swept key, one series per combination of the ``group_by`` keys'
    values, faults marked."""
    x, categories = _positions(table[key].tolist())
    y = table[metric].to_numpy(dtype=float)
    status = table["status"].to_numpy()
    ok = status == STATUS_COMPLETED
    error = status == STATUS_ERROR
    fault = ~ok & ~error
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for index, (name, member) in enumerate(_series(table, group_by)):
        colour = colours[index % len(colours)]
        done = ok & member
        ax.plot(x[done], y[done], "o", color=colour, alpha=0.6,
                label=name or "completed")  # fmt: skip
        distinct_x = np.unique(x[done & np.isfinite(y)])
        if distinct_x.size > 1:
            medians = [np.median(y[done & (x == v) & np.isfinite(y)]) for v in distinct_x]
            ax.plot(distinct_x, medians, "-", color=colour, lw=1.5,
                    label=None if name else "median")  # fmt: skip
    if fault.any():
        ax.plot(x[fault], y[fault], "x", color="tab:red", markersize=8, mew=2, label="fault")
    if error.any():
        ax.plot(
            x[error], np.zeros(error.sum()), "v", color="tab:red", markersize=8,
            transform=ax.get_xaxis_transform(), clip_on=False, label="error (no value)",
        )  # fmt: skip
    if metric == "max_abs_ep_over_km.max":
        ax.axhline(1.0, color="k", ls="--", lw=1, label="bound")
    if categories is not None:
        ax.set_xticks(range(len(categories)), categories)
    elif _use_log(x):
        ax.set_xscale("log")
    ax.set_xlabel(key)
    ax.set_ylabel(label)
    ax.set_title(title + ("" if not group_by else "\nlines: median over seeds per series"),
                 fontsize=10)  # fmt: skip
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    return _save(fig, path)


def plot_heatmap(table, metric: str, label: str, keys: Sequence[str], title: str, path: Path):
    """Median of a metric over each cell of a two-key grid; failed runs counted in red."""
    row_key, col_key = keys
    rows = sorted(set(table[row_key].tolist()), key=_sort_key)
    cols = sorted(set(table[col_key].tolist()), key=_sort_key)
    values = np.full((len(rows), len(cols)), np.nan)
    failures = np.zeros((len(rows), len(cols)), dtype=int)
    for i, r in enumerate(rows):
        for j, c in enumerate(cols):
            cell = table[(table[row_key] == r) & (table[col_key] == c)]
            completed = cell[cell["status"] == STATUS_COMPLETED][metric].to_numpy(dtype=float)
            completed = completed[np.isfinite(completed)]
            if completed.size:
                values[i, j] = np.median(completed)
            failures[i, j] = int((cell["status"] != STATUS_COMPLETED).sum())
    fig, ax = plt.subplots(figsize=(1.0 + 0.9 * len(cols) + 2.0, 1.0 + 0.6 * len(rows) + 1.2))
    image = ax.imshow(np.ma.masked_invalid(values), origin="lower", aspect="auto", cmap="viridis")
    fig.colorbar(image, ax=ax, label=label)
    for i in range(len(rows)):
        for j in range(len(cols)):
            if np.isfinite(values[i, j]):
                ax.text(j, i, f"{values[i, j]:.3g}", ha="center", va="center", fontsize=7,
                        color="white")  # fmt: skip
            if failures[i, j]:
                ax.text(j, i, f"\n\n{failures[i, j]} failed", ha="center", va="center",
                        fontsize=7, color="tab:red", fontweight="bold")  # fmt: skip
                if not np.isfinite(values[i, j]):
                    ax.plot(j, i, "x", color="tab:red", markersize=14, mew=2)
    ax.set_xticks(range(len(cols)), [_fmt(c) for c in cols])
    ax.set_yticks(range(len(rows)), [_fmt(r) for r in rows])
    ax.set_xlabel(col_key)
    ax.set_ylabel(row_key)
    ax.set_title(f"{title}\nmedian over seeds; red: runs that did not complete", fontsize=9)
    return _save(fig, path)


def _sort_key(value):
    return (0, float(value), "") if isinstance(value, int | float) else (1, 0.0, str(value))


def _fmt(value) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def _metrics(table) -> list[str]:
    return [
        m
        for m in HEADLINE_METRICS
        if m in table.columns and np.isfinite(table[m].to_numpy(dtype=float)).any()
    ]


def write_sweep_figures(table, sweep: SweepConfig, folder: Path, name: str = "") -> list[Path]:
    """Every figure of a sweep (see the module docstring); returns the files written."""
    written = []
    prefix = f"{name}: " if name else ""
    heatmap = len(sweep.grid) == 2 and not sweep.random
    for metric in _metrics(table):
        label = HEADLINE_METRICS[metric]
        for key in sweep.keys:
            path = folder / f"{_file_part(metric)}__vs__{_file_part(key)}.png"
            others = [k for k in sweep.grid if k != key]
            written.append(
                plot_metric_against_key(
                    table, metric, label, key, f"{prefix}{metric}", path, group_by=others
                )
            )
        if heatmap:
            path = folder / f"{_file_part(metric)}__heatmap.png"
            written.append(
                plot_heatmap(table, metric, label, tuple(sweep.grid), f"{prefix}{metric}", path)
            )
    return written
