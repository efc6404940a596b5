"""The report's own figures, drawn from the results table and the run folders it names."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from safesync.results.series_format import load_run  # noqa: E402

VARIANT_STYLE = {
    "paper": ("#1f5fbf", "o", "paper"),
    "predictive": ("#e07b00", "s", "predictive"),
    "no_icl": ("#7b3fbf", "^", "no_icl"),
    "known_model": ("#2a9d3c", "D", "known_model"),
    "no_barrier": ("#c0392b", "v", "no_barrier"),
}


def delay_figure(
    rows: Sequence[Mapping[str, Any]], tight: Sequence[Mapping[str, Any]], path: Path
) -> Path:
    """RMS e_p (last 10 s) against the delay T for each variant of ``rows`` and for the paper's
    controller with the tightened bound (``tight``), with the T = 0 level of the paper's
    controller as a line; faulted runs are drawn as crosses."""
    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=120)
    curves = [
        (v, [r for r in rows if r["controller.variant"] == v], VARIANT_STYLE[v])

        for v in dict.fromkeys(r["controller.variant"] for r in rows)
    ]
    curves.append(("tight", list(tight), ("0.45", "v", r"paper, bound $k_m-\delta$")))
    for _, mine, style in curves:
        mine = sorted(mine, key=lambda r: r["delay.T"])
        color, marker, label = style
        T = [r["delay.T"] for r in mine]
        rms = [np.nan if r["rms_ep"] is None else r["rms_ep"] for r in mine]
        ax.plot(T, rms, marker=marker, color=color, label=label)
        for r in mine:
            if not r["completed"] and r["rms_ep"] is not None:
                ax.plot(r["delay.T"], r["rms_ep"], "x", color="black", ms=10)
    zero = [r for r in rows if r["controller.variant"] == "paper" and r["delay.T"] == 0.0]
    if zero and zero[0]["rms_ep"] is not None:
        ax.axhline(zero[0]["rms_ep"], color="0.4", ls="--", lw=1, label="paper at T = 0")
    ax.set_xlabel("delay T [s]")
    ax.set_ylabel("RMS $e_p$, last 10 s [m]")
    ax.set_title("Error to the current hand against the delay (planar arm)", fontsize=10)
    return _finish(fig, (ax,), path)


def learning_figure(runs: Mapping[str, Path], zeta_j_true: np.ndarray, path: Path) -> Path:
    """Top: lambda_min of the ICL history stack over time; bottom: the relative error
    max_i |zeta_j-hat_i - zeta_j,i| / |zeta_j,i| over time, one curve per variant."""
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(6.4, 5.6), dpi=120, sharex=True)
    for variant, folder in runs.items():
        run = load_run(folder, frame=False)
        t, lam, zeta = run.vector("t"), run.vector("lambda_min"), run.vector("zeta_j")
        color, _, label = VARIANT_STYLE.get(variant, ("0.3", "o", variant))
        top.plot(t, lam, color=color, label=label)
        error = np.max(np.abs(zeta - zeta_j_true) / np.abs(zeta_j_true), axis=1)
        bottom.semilogy(t, np.maximum(error, 1e-6), color=color, label=label)
    top.set_ylabel(r"$\lambda_{min}(\sum Y_i^T Y_i)$")
    top.set_title("ICL excitation and kinematic estimate convergence (planar arm)", fontsize=10)
    bottom.set_ylabel(r"max$_i\,|\hat\zeta_{j,i}-\zeta_{j,i}|/|\zeta_{j,i}|$")
    bottom.set_xlabel("t [s]")
    return _finish(fig, (top, bottom), path)


def _finish(fig, axes, path: Path) -> Path:
    """Grid and legend on every panel, then the file is written and the figure closed."""
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
