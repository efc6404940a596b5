"""The report's robustness study on the MuJoCo plant (issue 19): section and figure.

The studies ``configs/studies/plant_*_{planar,ur5_3dof}.yaml`` run the planar arm and the UR5 on
MuJoCo's model of their URDF (``plant.engine: mujoco``), estimates started from a nominal model
(+-10 %), under increasing dry friction (``plant.coulomb_friction``: no regressor column;
``robot.friction.coulomb``: the same friction with the regressor's smooth Coulomb columns),
armature, a payload and a link mass error. Every number is read from the results table.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from safesync.report.cell_format import cell, outcome
from safesync.report.results_table import one, select

PLANT_ROBOTS = (("planar", "planar 2-DoF"), ("ur5_3dof", "UR5 3-DoF"))
"""(study suffix, label) of the robots of the study."""

EFFECT_STUDIES = (
    ("plant_armature", "plant.armature", "armature", "kg m²"),
    ("plant_payload", "plant.payload.mass", "payload", "kg"),
    ("plant_mass", "plant.mass_scale", "link mass and inertia ×", ""),
)
"""(study prefix, swept key, effect, unit) of the effects other than friction."""

CURVES = ((False, "#c0392b", "o", "no Coulomb column"), (True, "#1f5fbf", "s", "Coulomb columns"))
"""(columns on, colour, marker, legend) of the figure's two curves."""

GROWTH_LIMIT = 2.0
"""A run "tracks as the friction-free one" while its RMS e_pT is within this factor of the
friction-free run's (the issue's done-when criterion)."""


def level(value: Any) -> float:
    """A swept value as a number: a list (``robot.friction.coulomb``, written ``[0.5, 0.5]`` in
    the table) by its first element."""
    if isinstance(value, str):
        value = json.loads(value)
    if isinstance(value, list | tuple):
        value = value[0]
    return float(value)


def friction_rows(rows: Sequence[Mapping[str, Any]], robot: str):
    """(level [N m], columns on, row) of the friction studies of ``robot``, by level; the
    friction-free run (level 0) counts for both."""
    off = [(level(r["plant.coulomb_friction"]), False, r)
           for r in select(rows, study=f"plant_friction_{robot}")]  # fmt: skip
    on = [(level(r["robot.friction.coulomb"]), True, r)
          for r in select(rows, study=f"plant_friction_columns_{robot}")]  # fmt: skip
    return sorted(off + on, key=lambda item: (item[0], item[1]))


def crossed(row: Mapping[str, Any]) -> bool:
    """Whether the run's error crossed its bound while the controller ran (before any stop)."""
    return (row["max_bound_ratio"] or 0.0) >= 1.0


def stopped(row: Mapping[str, Any]) -> bool:
    """Whether the supervisor stopped the run before its error crossed a bound."""
    return not row["completed"] and not crossed(row)


def _mm(value: Any) -> str:
    return "n/a" if value is None else f"{1e3 * value:.3g}"


def _row(effect: str, value: str, row: Mapping[str, Any]) -> str:
    return (
        f"| {effect} | {value} | {outcome(row)} | {cell(row['max_bound_ratio'])} "
        f"| {cell(row.get('bound_ratio_after_stop'))} | {_mm(row['rms_epT'])} "
        f"| {cell(row['zeta_j_error'])} | {cell(row['peak_torque'])} |"
    )


def _stop_words(row: Mapping[str, Any]) -> str:
    """How a stopped run ended, for the verdict."""
    after = row.get("bound_ratio_after_stop")
    held = "" if after is None else f", then held at up to {cell(after)} k_m"
    return f"{row['fault_kind']} at {cell(row['fault_time_s'])} s{held}"


def _verdict(robot: str, label: str, rows: Sequence[Mapping[str, Any]]) -> str:
    """Where the guarantee stops holding on ``robot``, in one sentence from the table."""
    items = friction_rows(rows, robot)
    free = one(rows, study=f"plant_friction_{robot}", **{"plant.coulomb_friction": 0.0})
    reference = free["rms_epT"]
    words = []
    for columns in (False, True):
        mine = [(c, r) for c, on, r in items if on == columns and c > 0.0]
        lost = [c for c, r in mine if crossed(r)]
        halted = [(c, r) for c, r in mine if stopped(r)]
        grown = [c for c, r in mine if r["completed"] and (r["rms_epT"] is None or reference is None
                 or r["rms_epT"] > GROWTH_LIMIT * reference)]  # fmt: skip
        what = "with the Coulomb columns" if columns else "without a Coulomb column"
        parts = []
        if lost:
            parts.append(f"the bound is crossed from {min(lost):g} N m")
        if halted:
            first, row = min(halted, key=lambda item: item[0])
            parts.append(f"from {first:g} N m the supervisor stops the run before the bound "
                         f"({_stop_words(row)})")  # fmt: skip
        if grown:
            parts.append(f"from {min(grown):g} N m RMS e_pT is more than {GROWTH_LIMIT:g}x "
                         "the friction-free run's")  # fmt: skip
        if not parts:
            top = max((c for c, _ in mine), default=0.0)
            parts.append(f"every run up to {top:g} N m completes inside its bound and tracks "
                         f"within {GROWTH_LIMIT:g}x the friction-free run")  # fmt: skip
        words.append(f"{what} " + ", ".join(parts))
    others = [
        (f"{effect} {cell(r[key])} {unit}".strip(), r)
        for prefix, key, effect, unit in EFFECT_STUDIES
        for r in sorted(select(rows, study=f"{prefix}_{robot}"), key=lambda r: r[key])
        if not r["completed"] or crossed(r)
    ]
    crossing = [f"{name} (peak |τ| {cell(r['peak_torque'])} N m)" for name, r in others
                if crossed(r)]  # fmt: skip
    halting = [f"{name} ({_stop_words(r)}, peak |τ| {cell(r['peak_torque'])} N m)"
               for name, r in others if stopped(r)]  # fmt: skip
    if crossing:
        words.append("of the other effects " + ", ".join(crossing) + " crossed the bound")
    if halting:
        words.append("the supervisor stopped " + ", ".join(halting) + " before the bound")
    if not others:
        words.append("armature, payload and mass scale completed inside every bound")
    return f"**{label}**: " + "; ".join(words) + "."


def plant_robustness_lines(
    rows: Sequence[Mapping[str, Any]], figure: Path, page_dir: Path
) -> list[str]:
    """The page's section 8 from the table's rows."""
    lines = [
        "## 8. A second plant: MuJoCo, with what real arms add",
        "",
        "The true plant is MuJoCo's model of the same URDF (`plant.engine: mujoco`: MuJoCo's own "
        "parser, RK4 at the plant step); the controller still knows only its regressors. With "
        "every effect off it reproduces the Pinocchio plant's summaries to rounding (tested in "
        "`tests/test_mujoco_plant.py`). Each run starts its estimates from a nominal model "
        "(`robot.nominal: {spread: 0.1}`); `configs/studies/plant_*.yaml`. Dry friction is "
        "MuJoCo's `frictionloss`, a constraint, not the smooth f_c tanh(q̇/ε) the regressor can "
        "represent: *without a Coulomb column* it is `plant.coulomb_friction` (the plant alone "
        "has it), *with the Coulomb columns* the same friction is `robot.friction.coulomb` (the "
        "plant renders it as `frictionloss`, the dynamic regressor gets its columns). Armature, "
        "payload and mass scale are plant-only (no regressor column changes). Every run goes "
        "through the safety supervisor (`safety:` with its defaults: the torque guard at the "
        "URDF effort limits, or `plant.torque_limits` where lower, 1000 N m/s rate limit, "
        "anti-windup; the stop on the barrier margin predicted two periods ahead, below 0.02; "
        "the velocity brake at 0.9 of the URDF speed limits), so a run either completes or is "
        "stopped; *after the stop* is max_i max_t |e_p,i| / k_m,i while the arm is held where "
        "it stopped (it no longer follows the human, and the barrier no longer acts).",
        "",
        f"![RMS e_pT against dry friction]({figure.relative_to(page_dir)})",
        "",
    ]
    for robot, label in PLANT_ROBOTS:
        lines += [
            f"### {label}",
            "",
            "| effect | value | outcome | max_i max_t \\|e_p,i\\|/k_m,i | after the stop "
            "| RMS e_pT [mm] | ζ̂_j error | peak \\|τ\\| [N m] |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for coefficient, columns, row in friction_rows(rows, robot):
            effect = "dry friction, Coulomb columns" if columns else "dry friction, no column"
            if coefficient == 0.0:
                effect = "none (friction-free)"
            lines.append(_row(effect, f"{coefficient:g} N m" if coefficient else "", row))
        for prefix, key, effect, unit in EFFECT_STUDIES:
            for row in sorted(select(rows, study=f"{prefix}_{robot}"), key=lambda r: r[key]):
                lines.append(_row(effect, f"{cell(row[key])} {unit}".strip(), row))
        lines.append("")
    lines += [
        "Where the guarantees stop holding. The barrier's proof covers the plant its regressors "
        "describe; against the effects above it holds only as far as the controller's "
        "robustness absorbs the model error, which the tables measure. Beyond that the "
        "supervisor's promise is weaker: it stops the controller *before* the bound (the "
        "predicted margin is model-free: it needs no friction or torque model), but the stop "
        "only holds the arm where it is, so the error to the moving human grows after it, and "
        "an arm whose hold torque saturates (the payload beyond the actuators' rating) sags "
        "past the bound under gravity:",
        "",
        *(f"- {_verdict(robot, label, rows)}" for robot, label in PLANT_ROBOTS),
        "",
    ]
    return lines


def plant_friction_figure(rows: Sequence[Mapping[str, Any]], path: Path) -> Path:
    """RMS e_pT (last 10 s) [mm] against the dry friction level, without and with the
    regressor's Coulomb columns, one panel per robot; faulted runs as crosses."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FormatStrFormatter, LogLocator, NullFormatter

    fig, axes = plt.subplots(1, len(PLANT_ROBOTS), figsize=(10.0, 4.8), dpi=120)
    for ax, (robot, label) in zip(axes, PLANT_ROBOTS, strict=True):
        items = friction_rows(rows, robot)
        for columns, color, marker, name in CURVES:
            mine = [(c, r) for c, on, r in items if on == columns or c == 0.0]
            x = [c for c, r in mine if r["rms_epT"] is not None]
            y = [1e3 * r["rms_epT"] for _, r in mine if r["rms_epT"] is not None]
            ax.plot(x, y, marker=marker, color=color, label=name)
            ended = [c for c, r in mine if not r["completed"]]
            if ended:  # drawn at the top edge: a stopped run has no RMS over its last 10 s
                ax.plot(ended, [0.96] * len(ended), "x", color=color, ms=11, mew=2.5,
                        transform=ax.get_xaxis_transform(), clip_on=False,
                        label=f"{name}: stopped by the supervisor")  # fmt: skip
        free = [r for c, _, r in items if c == 0.0]
        if free and free[0]["rms_epT"] is not None:
            ax.axhline(GROWTH_LIMIT * 1e3 * free[0]["rms_epT"], color="0.4", ls="--", lw=1,
                       label=f"{GROWTH_LIMIT:g}x friction-free")  # fmt: skip
        ax.set_yscale("log")
        ax.yaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
        ax.yaxis.set_major_formatter(FormatStrFormatter("%g"))
        ax.yaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel("dry joint friction (frictionloss) [N m]")
        ax.set_ylabel("RMS $e_{pT}$, last 10 s [mm]")
        ax.set_title(f"{label}, MuJoCo plant", fontsize=10)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=2)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
