"""Figures of a run (matplotlib, headless Agg backend), one function per figure.

* ``fig1a_errors.png`` — the paper's Fig. 1(a): e_p and e_pT per axis with the bounds +-k_m;
* ``fig1b_estimate_norms.png`` — the paper's Fig. 1(b): ||zeta_j-hat|| and ||zeta_y-hat||;
* ``task_path.png`` — robot, human and delayed human paths in task space;
* ``torques.png`` — joint torques;
* ``zeta_j.png`` — each kinematic estimate against its true value;
* ``excitation.png`` — lambda_min of the history stack (Assumption 4) and sigma_min of J-hat.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from safesync.experiment.run_folder import _atomic_write  # noqa: E402

FIGURES = (
    "fig1a_errors.png",
    "fig1b_estimate_norms.png",
    "task_path.png",
    "torques.png",
    "zeta_j.png",
    "excitation.png",
)
"""The figures a run writes, in ``figures/``."""


def _save(fig, path: Path) -> None:
    fig.tight_layout()
    _atomic_write(path, lambda handle: fig.savefig(handle, format="png", dpi=110))
    plt.close(fig)


def plot_errors(series, bounds, axes_names: str, path: Path) -> None:
    """Fig. 1(a): synchronization errors at current and delayed time, with the bounds."""
    m = len(bounds)
    fig, axes = plt.subplots(m, 1, figsize=(7, 2.4 * m), sharex=True, squeeze=False)
    t = series["t"]
    for i in range(m):
        ax = axes[i, 0]
        ax.plot(t, series["e_p"][:, i], label=r"$e_{p}$ (current time)")
        ax.plot(t, series["e_pT"][:, i], "--", label=r"$e_{pT}$ (delayed)")
        for sign in (1, -1):
            ax.axhline(sign * bounds[i], color="k", lw=0.8, ls=":")
        ax.set_ylabel(f"{axes_names[i]} error [m]")
        ax.set_ylim(-1.1 * bounds[i], 1.1 * bounds[i])
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel("t [s]")
    axes[0, 0].set_title(r"Synchronization errors and bounds $\pm k_m$")
    _save(fig, path)


def plot_estimate_norms(series, zeta_j_true, zeta_y_true, path: Path) -> None:
    """Fig. 1(b): norms of the parameter estimates (true norms dashed)."""
    fig, ax = plt.subplots(figsize=(7, 3))
    t = series["t"]
    ax.plot(t, np.linalg.norm(series["zeta_j"], axis=1), label=r"$\|\hat\zeta_j\|$")
    ax.plot(t, np.linalg.norm(series["zeta_y"], axis=1), label=r"$\|\hat\zeta_y\|$")
    ax.axhline(np.linalg.norm(zeta_j_true), color="C0", ls="--", lw=0.8, label=r"$\|\zeta_j\|$")
    ax.axhline(np.linalg.norm(zeta_y_true), color="C1", ls="--", lw=0.8, label=r"$\|\zeta_y\|$")
    ax.set_xlabel("t [s]")
    ax.set_title("Parameter estimate norms")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    _save(fig, path)


def plot_task_path(series, axes_names: str, path: Path) -> None:
    """Robot, human and delayed-human paths (first two task axes; 3-D when there are three)."""
    p, ph, pht = series["p"], series["p_h"], series["p_hT"]
    if p.shape[1] >= 3:
        fig = plt.figure(figsize=(6, 5))
        ax = fig.add_subplot(projection="3d")
        ax.plot(*p.T, color="C2", lw=3, alpha=0.5, label="robot $p(t)$")
        ax.plot(*ph.T, color="C0", lw=1, label="human $p_h(t)$")
        ax.plot(*pht.T, "--", color="C1", lw=1, label="delayed $p_h(t-T)$")
        ax.set_zlabel(f"{axes_names[2]} [m]")
    else:
        fig, ax = plt.subplots(figsize=(5.5, 5))
        ax.plot(p[:, 0], p[:, 1], color="C2", lw=3, alpha=0.5, label="robot $p(t)$")
        ax.plot(ph[:, 0], ph[:, 1], color="C0", lw=1, label="human $p_h(t)$")
        ax.plot(pht[:, 0], pht[:, 1], "--", color="C1", lw=1, label="delayed $p_h(t-T)$")
        ax.plot(0, 0, "k+", label="base")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    ax.set_xlabel(f"{axes_names[0]} [m]")
    ax.set_ylabel(f"{axes_names[1]} [m]")
    ax.legend(fontsize=8)
    ax.set_title("Task-space paths")
    _save(fig, path)


def plot_torques(series, joint_names, path: Path) -> None:
    """Joint torques."""
    fig, ax = plt.subplots(figsize=(7, 3))
    for i, name in enumerate(joint_names):
        ax.plot(series["t"], series["tau"][:, i], label=name)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(r"$\tau$ [N m]")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    _save(fig, path)


def plot_kinematic_estimates(series, zeta_j_true, names, path: Path) -> None:
    """Each kinematic base parameter estimate against its true value."""
    fig, ax = plt.subplots(figsize=(7, 3))
    for i, name in enumerate(names):
        (line,) = ax.plot(series["t"], series["zeta_j"][:, i], label=name)
        ax.axhline(zeta_j_true[i], color=line.get_color(), ls="--", lw=0.8)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(r"$\hat\zeta_j$ [m]")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    _save(fig, path)


def plot_excitation(series, path: Path) -> None:
    """lambda_min of the ICL history stack and sigma_min of J-hat."""
    fig, (a, b) = plt.subplots(2, 1, figsize=(7, 4), sharex=True)
    a.plot(series["t"], series["lambda_min"])
    a.set_ylabel(r"$\lambda_{min}(\sum Y^T Y)$")
    a.grid(alpha=0.3)
    b.plot(series["t"], series["sigma_min"])
    b.set_ylabel(r"$\sigma_{min}(\hat J)$ [m/rad]")
    b.set_xlabel("t [s]")
    b.grid(alpha=0.3)
    _save(fig, path)


def write_figures(
    folder: Path, series, bounds, axes_names, joint_names, zeta_j_true, zeta_y_true, zeta_j_names
) -> list[str]:
    """Writes every figure into ``folder``; returns the file names."""
    folder.mkdir(parents=True, exist_ok=True)
    if series["t"].size < 2:
        return []
    plot_errors(series, bounds, axes_names, folder / "fig1a_errors.png")
    plot_estimate_norms(series, zeta_j_true, zeta_y_true, folder / "fig1b_estimate_norms.png")
    plot_task_path(series, axes_names, folder / "task_path.png")
    plot_torques(series, joint_names, folder / "torques.png")
    plot_kinematic_estimates(series, zeta_j_true, zeta_j_names, folder / "zeta_j.png")
    plot_excitation(series, folder / "excitation.png")
    return list(FIGURES)
