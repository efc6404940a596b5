"""The report's study of a redundant arm against the same arm with joints locked (issue 17).

The studies ``configs/studies/joints_ur5_all6.yaml`` and ``joints_ur5_locked3.yaml`` run the
shipped ``configs/ur5_6dof.yaml`` as it is (six active joints, a 3-D position task, the
self-motion returning to the start posture) and with the three wrist joints locked (three active
joints, the paper's square law): the same hand path, delay, bounds, start position and rates;
``gains: auto`` designs each arm's gains from its own nominal model. The section's table and text
are read from the results table; the figure from the two runs' series.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from safesync.report.cell_format import cell, outcome
from safesync.report.results_table import one

ARMS = (
    ("joints_ur5_all6", "all six joints", 6, "#1f5fbf"),
    ("joints_ur5_locked3", "wrist locked (three joints)", 3, "#c0392b"),
)
"""(study, label, active joints, colour) of the two arms, the redundant one first."""



def _micro(value: Any) -> str:
    return "n/a" if value is None else f"{1e6 * value:.3g}"


def _micrometres(value: Any) -> str:
    return "n/a" if value is None else f"{1e6 * value:.3g} µm"


def _percent(value: Any) -> str:
    return "n/a" if value is None else f"{100 * value:.2g} %"



def _table(arms: Sequence[tuple[str, int, Mapping[str, Any]]]) -> list[str]:
    lines = [
        "| arm | active joints | outcome | max_i max_t \\|e_p,i\\|/k_m,i | RMS e_p [m] "
        "| RMS e_pT [µm] "
        "| peak \\|τ\\| [N m] | max_i max_t \\|τ_i\\|/τ_max,i | rows at a torque limit "
        "| min joint-limit margin [rad] | max_i max_t \\|q̇_i\\|/q̇_max,i | ζ̂_j error |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for label, joints, row in arms:
        lines.append(
            f"| {label} | {joints} | {outcome(row)} | {cell(row['max_bound_ratio'])} "
            f"| {cell(row['rms_ep'])} "
            f"| {_micro(row['rms_epT'])} | {cell(row['peak_torque'])} "
            f"| {cell(row['max_torque_over_limit'])} | {cell(row['torque_saturated_rows'])} "
            f"| {cell(row['min_joint_limit_margin_rad'])} "
            f"| {cell(row['max_joint_speed_over_limit'])} | {_percent(row['zeta_j_error'])} |"
        )
    return lines


def _compare(mine: Any, theirs: Any, what: str, show: Callable[[Any], str] = cell) -> str:
    """``what`` of the six-joint arm against the locked one (each shown by ``show``), with the
    factor between them."""
    if mine is None or theirs is None:
        return f"{what}: {show(mine)} against {show(theirs)}"
    if mine == theirs:
        return f"{what} the same, {show(mine)}"
    word = "higher" if mine > theirs else "lower"
    factor = max(mine, theirs) / min(mine, theirs) if min(mine, theirs) > 0 else None
    times = f", {factor:.2g}x {word}" if factor is not None else f", {word}"
    return f"{what} {show(mine)} against {show(theirs)}{times}"


def _paragraph(six: Mapping[str, Any], three: Mapping[str, Any]) -> str:
    """What the two rows show, in words made from their cells."""
    both = six["completed"] and three["completed"]
    held = all(r["max_bound_ratio"] is not None and r["max_bound_ratio"] < 1 for r in (six, three))
    start = (
        "Both arms complete the run inside every task bound"
        if both and held
        else f"All six joints: {outcome(six)}; wrist locked: {outcome(three)}"
    )
    ratios = (six["max_bound_ratio"], three["max_bound_ratio"])
    alike = None not in ratios and abs(ratios[0] - ratios[1]) <= 0.05 * max(ratios)
    bound = (
        f"{start}. The worst bound ratio is {cell(ratios[0])} with six joints and "
        f"{cell(ratios[1])} locked"
        + (
            f", RMS e_p {cell(six['rms_ep'])} m and {cell(three['rms_ep'])} m: the true error "
            "is the delay's (the hand moves on for T s before the arm knows), whichever joints "
            "move. "
            if alike
            else ". "
        )
    )
    return (
        bound + "With all six joints, "
        f"{_compare(six['rms_epT'], three['rms_epT'], 'RMS e_pT is', _micrometres)}; "
        f"{_compare(six['zeta_j_error'], three['zeta_j_error'], 'the ζ̂_j error is', _percent)}; "
        "the "
        "gains differ, each designed from its own arm's nominal model (`gains: auto`). The "
        f"torque reaches a limit on {cell(six['torque_saturated_rows'])} rows with six joints "
        f"and {cell(three['torque_saturated_rows'])} locked (peak \\|τ_i\\|/τ_max,i "
        f"{cell(six['max_torque_over_limit'])} and {cell(three['max_torque_over_limit'])}). "
        "The six joints keep a smallest distance to a URDF position limit of "
        f"{cell(six['min_joint_limit_margin_rad'])} rad against "
        f"{cell(three['min_joint_limit_margin_rad'])} rad locked, and a largest joint speed of "
        f"{cell(six['max_joint_speed_over_limit'])} against "
        f"{cell(three['max_joint_speed_over_limit'])} of its limit."
    )


def joint_locking_lines(
    rows: Sequence[Mapping[str, Any]], figure: Path, page_dir: Path
) -> list[str]:
    """The page's section 9 from the table's rows."""
    arms = [(label, joints, one(rows, study=study)) for study, label, joints, _ in ARMS]
    return [
        "## 9. All six joints of the UR5, or three",
        "",
        "The shipped `configs/ur5_6dof.yaml` (six active joints for a 3-D position task, the "
        "right inverse of Ĵ plus the null-space term returning the self-motion to the start "
        "posture) against the same file with the three wrist joints locked "
        "at the angles the six-joint run starts from (`robot.lock`, three active joints: the "
        "paper's square law); `configs/studies/joints_ur5_*.yaml`. Both run the same hand path, "
        "delay, bounds, start configuration, 1 kHz control and 10 kHz plant; `gains: auto` "
        "designs each arm's gains "
        "from its own nominal model (±10 %). τ_max are the URDF effort limits the loop clips "
        "to; the joint-limit margin is min_t min_i of the distance to the nearer URDF position "
        "limit; RMS over the last 10 s; ζ̂_j error at the end.",
        "",
        *_table(arms),
        "",
        f"![task errors and torques, six joints and three]({figure.relative_to(page_dir)})",
        "",
        _paragraph(arms[0][2], arms[1][2]),
        "",
    ]


def joint_locking_figure(rows: Sequence[Mapping[str, Any]], runs_dir: Path, path: Path) -> Path:
    """||e_pT(t)|| [m] and max_i |tau_i(t)| / tau_max,i of both arms against time (log axes:
    the start's saturated transient and the tracking after it on one figure)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from safesync.settings.yaml_source import load_yaml

    fig, (errors, torques) = plt.subplots(2, 1, figsize=(8.0, 6.4), dpi=120, sharex=True)
    delays = set()
    for study, label, _, color in ARMS:
        folder = runs_dir / one(rows, study=study)["folder"]
        delays.add(float(load_yaml(folder / "config.resolved.yaml").data["delay"]["T"]))
        series = np.load(folder / "timeseries.npz")
        limits = json.loads((folder / "summary.json").read_text())["torque_limits"]
        t = series["t"]
        shown = t > 0  # a log time axis
        errors.plot(t[shown], np.linalg.norm(series["e_pT"], axis=1)[shown], color=color,
                    lw=1.0, label=label)  # fmt: skip
        ratio = np.max(np.abs(series["tau"]) / np.asarray(limits, dtype=float), axis=1)
        torques.plot(t[shown], ratio[shown], color=color, lw=1.0, label=label)
    for ax in (errors, torques):
        for delay in sorted(delays):
            ax.axvline(delay, color="0.5", ls=":", lw=1, label=f"t = T = {delay:g} s")
    errors.set_yscale("log")
    errors.set_ylabel(r"$\|e_{pT}\|$ [m]")
    errors.set_title("UR5 on the same hand path: all six joints against the wrist locked",
                     fontsize=10)  # fmt: skip
    torques.axhline(1.0, color="0.4", ls="--", lw=1, label="torque limit")
    torques.set_yscale("log")
    torques.set_ylabel(r"$\max_i |\tau_i| / \tau_{\max,i}$")
    torques.set_xscale("log")
    torques.set_xlabel("t [s] (log scale)")
    for ax in (errors, torques):
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8, loc="lower left")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
