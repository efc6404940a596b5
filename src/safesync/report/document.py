"""``docs/results.md``: run the studies, write the table, draw the figures, write the text.

:func:`generate_report` runs every study of ``configs/studies/``, writes the results table
(``results/results.csv`` beside the page), reads it back, and writes the page and its figures
from what it read. Nothing in the page is typed by hand: each number is formatted from a cell
of the table (:func:`safesync.report.results_table.one` names the row it needs).
"""

from __future__ import annotations

import datetime
import json
import logging
import shutil
import subprocess
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from safesync.report.joint_locking import joint_locking_figure, joint_locking_lines
from safesync.report.plant_robustness import plant_friction_figure, plant_robustness_lines
from safesync.report.results_table import one, read_table, select, write_table
from safesync.report.studies import RunStudy, Study, load_studies, run_study_with_sweep
from safesync.version import __version__

log = logging.getLogger(__name__)

VARIANT_ORDER = ("paper", "no_icl", "known_model", "predictive", "no_barrier")
ROBOT_STUDIES = (
    ("variants_planar", "planar 2-DoF (`configs/paper_planar2dof_tuned.yaml`)"),
    ("variants_spatial_3dof", "spatial 3-DoF (`configs/spatial_3dof_lissajous.yaml`)"),
    ("variants_ur5_3dof", "UR5 3-DoF, wrist locked (`configs/ur5_3dof.yaml`)"),
)
ROBUSTNESS_STUDIES = (
    ("robustness_planar", "planar 2-DoF"),
    ("robustness_ur5_3dof", "UR5 3-DoF"),
)


class ReportOutcome(NamedTuple):
    """What :func:`generate_report` wrote.

    Attributes:
        page: The Markdown page.
        table: The results table (CSV).
        figures: The figure files.
        rows: The table as read back.
    """

    page: Path
    table: Path
    figures: list[Path]
    rows: list[dict[str, Any]]


def _number(value: Any, digits: int = 3) -> str:
    if value is None:
        return "n/a"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if value != 0 and (abs(value) >= 1e4 or abs(value) < 1e-3):
            return f"{value:.{digits - 1}e}"
        return f"{value:.{digits}g}" if abs(value) >= 1 else f"{value:.{digits}f}"
    return str(value)


def _percent(value: Any) -> str:
    if value is None:
        return "n/a"
    return f"{100 * value:.0f} %" if 100 * abs(value) >= 10 else f"{100 * value:.2g} %"


def _outcome(row: Mapping[str, Any]) -> str:
    if row["completed"]:
        return "completed"
    return f"{row['fault_kind']} at t = {_number(row['fault_time_s'])} s"


def _commit(root: Path) -> str:
    try:
        out = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "--short", "HEAD"],
            capture_output=True, text=True, timeout=10, check=True,
        )
        return out.stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def _variant_table(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    lines = [
        "| variant | outcome | max_i max_t \\|e_p,i\\|/k_m,i | RMS e_p [m] | RMS e_pT [m] "
        "| ζ̂_j error | peak \\|τ\\| [N m] |",
        "|---|---|---|---|---|---|---|",
    ]
    ordered = sorted(rows, key=lambda r: VARIANT_ORDER.index(r["controller.variant"])
                     if r["controller.variant"] in VARIANT_ORDER else 99)
    for r in ordered:
        lines.append(
            f"| `{r['controller.variant']}` | {_outcome(r)} | {_number(r['max_bound_ratio'])} "
            f"| {_number(r['rms_ep'])} | {_number(r['rms_epT'])} | {_percent(r['zeta_j_error'])} "
            f"| {_number(r['peak_torque'])} |"
        )
    return lines


def _section_paper(rows, figures: Path, page_dir: Path) -> list[str]:
    tuned = one(rows, study="variants_planar", **{"controller.variant": "paper"})
    exact = one(rows, study="paper_exact")
    rel = figures.relative_to(page_dir)
    lines = [
        "## 1. The paper's scenario (Section IV, Fig. 1)",
        "",
        "The paper's Fig. 1(a) shows the synchronization errors to the current and to the delayed "
        "human position, Fig. 1(b) the norms of the parameter estimates; its text claims that "
        "e_p stays inside (−k_m, k_m), that e_pT converges to zero and that ζ̂_j converges to "
        "the true values (the figures themselves are not in the source we have). Measured on "
        "the tuned paper scenario (`configs/paper_planar2dof_tuned.yaml`, the paper's gains "
        "with a heavier damped inverse, `docs/paper_scenario.md`), "
        f"{_number(tuned['simulated_s'])} s:",
        "",
        "| the paper says | measured |",
        "|---|---|",
        "| the true error stays inside its bounds | max_i max_t \\|e_p,i\\|/k_m,i = "
        f"{_number(tuned['max_bound_ratio'])} (below 1: held) |",
        f"| e_pT converges to zero | RMS e_pT over the last 10 s = {_number(tuned['rms_epT'])} m |",
        "| e_p is ultimately bounded despite the delay | RMS e_p over the last 10 s = "
        f"{_number(tuned['rms_ep'])} m |",
        f"| ζ̂_j converges to the true values | largest relative error at the end = "
        f"{_percent(tuned['zeta_j_error'])} |",
        "",
        "| Fig. 1(a): errors | Fig. 1(b): estimate norms |",
        "|---|---|",
        f"| ![errors]({rel}/fig1a_errors.png) "
        f"| ![estimate norms]({rel}/fig1b_estimate_norms.png) |",
        "",
        "The paper's values exactly (`configs/paper_planar2dof.yaml`): "
        f"{_outcome(exact)}, with max_i max_t \\|e_p,i\\|/k_m,i = "
        f"{_number(exact['max_bound_ratio'])} until then and a peak torque of "
        f"{_number(exact['peak_torque'])} N m (the reference leaves the reachable workspace and "
        "Ĵ⁻¹ is undamped there; `docs/paper_scenario.md`).",
        "",
    ]
    return lines


def _section_variants(rows) -> list[str]:
    lines = [
        "## 2. Every variant, on three arms",
        "",
        "`controller.variant` (`docs/theory.md`): `paper` as published; `no_icl` without the "
        "concurrent-learning term (k = 0); `known_model` the true ζ_j, ζ_y and no adaptation (the "
        "ideal reference); `no_barrier` φ = I (section 3); `predictive` follows a second-order "
        "prediction of the current hand with the barrier on the predicted error and the bound "
        "k_m − δ (δ = `controller.prediction.max_shift` × k_m). "
        "RMS over the last 10 s, ζ̂_j error = max_i \\|ζ̂_j,i − ζ_j,i\\|/\\|ζ_j,i\\| at the end.",
        "",
    ]
    for study, label in ROBOT_STUDIES:
        mine = select(rows, study=study)
        if mine:
            lines += [f"**{label}**", "", *_variant_table(mine), ""]
    planar = {r["controller.variant"]: r for r in select(rows, study="variants_planar")}
    if {"paper", "predictive", "no_icl"} <= set(planar):
        lines += [
            "On the planar arm the prediction lowers RMS e_p from "
            f"{_number(planar['paper']['rms_ep'])} m "
            f"to {_number(planar['predictive']['rms_ep'])} m; without the ICL term ζ̂_j ends "
            f"{_percent(planar['no_icl']['zeta_j_error'])} off (paper: "
            f"{_percent(planar['paper']['zeta_j_error'])}) while RMS e_p is "
            f"{_number(planar['no_icl']['rms_ep'])} m.",
            "",
        ]
    return lines


def _section_barrier(rows) -> list[str]:
    mine = select(rows, study="barrier_stress")
    lines = [
        "## 3. What the barrier is for",
        "",
        "The tuned paper scenario with a tighter bound on x "
        "(`configs/studies/barrier_stress.yaml`), with the paper's BLF and with `no_barrier` "
        "(φ = I, a quadratic Lyapunov function, all else equal), at two control rates:",
        "",
        "| control rate [Hz] | variant | outcome | max_i max_t \\|e_p,i\\|/k_m,i | RMS e_p [m] "
        "| peak \\|τ\\| [N m] |",
        "|---|---|---|---|---|---|",
    ]
    for r in sorted(mine, key=lambda r: (r["simulation.control_rate"], r["controller.variant"])):
        lines.append(
            f"| {_number(r['simulation.control_rate'])} | `{r['controller.variant']}` "
            f"| {_outcome(r)} | {_number(r['max_bound_ratio'])} | {_number(r['rms_ep'])} "
            f"| {_number(r['peak_torque'])} |"
        )
    lines += [
        "",
        "A ratio above 1 means the true error left its bound. The barrier's stiffness grows as "
        "k_φ ‖Ĵ‖² / (k_m² − e²): with the tighter bound the sampled loop needs a faster control "
        "rate than the quadratic one (`docs/theory.md`).",
        "",
    ]
    return lines


def _section_delay(rows, figure: Path, page_dir: Path) -> list[str]:
    mine = select(rows, study="delay_planar")
    tight = select(rows, study="delay_planar_tight")
    delays = sorted({r["delay.T"] for r in mine})
    lines = [
        "## 4. The error to the current hand against the delay",
        "",
        f"![RMS e_p against T]({figure.relative_to(page_dir)})",
        "",
        "RMS e_p over the last 10 s [m]. The predictive variant's barrier acts on the predicted "
        "error with the tighter bound k_m − δ, which by itself stiffens the barrier; the third "
        "column is the paper's controller with that same bound "
        "(`configs/studies/delay_planar_tight.yaml`), so the gap between the last two columns is "
        "what the prediction buys.",
        "",
        "| T [s] | paper | paper, bound k_m − δ | predictive "
        "| outcomes (paper / tight / predictive) |",
        "|---|---|---|---|---|",
    ]
    for T in delays:
        p = one(mine, **{"delay.T": T, "controller.variant": "paper"})
        q = one(mine, **{"delay.T": T, "controller.variant": "predictive"})
        k = one(tight, **{"delay.T": T})
        lines.append(f"| {T:.2f} | {_number(p['rms_ep'])} | {_number(k['rms_ep'])} "
                     f"| {_number(q['rms_ep'])} | {_outcome(p)} / {_outcome(k)} / {_outcome(q)} |")
    zero = one(mine, **{"delay.T": 0.0, "controller.variant": "paper"})
    lines += ["", f"The T = 0 level of the paper's controller is {_number(zero['rms_ep'])} m.", ""]
    return lines


def _section_noisy_prediction(rows) -> list[str]:
    mine = select(rows, study="prediction_noise_planar")
    if not mine:
        return []
    recordings = list(dict.fromkeys(r["human.path"] for r in mine))
    delays = sorted({r["delay.T"] for r in mine})
    lines = [
        "## 5. Predicting from noisy positions: Taylor against the Kalman filter",
        "",
        "A tracker gives positions only, with noise. The same circle recorded at 100 Hz with "
        "0, 1 and 3 mm of white noise per axis (`configs/studies/data/noisy_circles.py`; "
        "`configs/studies/prediction_noise_planar.yaml`): the `predictive` variant with the "
        "Taylor extrapolation (its velocity and acceleration differentiated from the positions "
        "by the recording's smoothing spline) and with the constant-acceleration Kalman filter "
        "(positions only, measurement noise set to 3 mm), against the paper's controller. "
        "RMS e_p over the last 10 s [m]; a run that stopped gives its fault instead.",
        "",
        "| recording | T [s] | paper | predictive, Taylor | predictive, Kalman |",
        "|---|---|---|---|---|",
    ]

    def cell(row: Mapping[str, Any]) -> str:
        return _number(row["rms_ep"]) if row["completed"] else _outcome(row)

    for recording in recordings:
        for T in delays:
            where = {"human.path": recording, "delay.T": T}
            paper = one(mine, **where, **{"controller.variant": "paper",
                                          "controller.prediction.method": "taylor"})
            taylor, kalman = (
                one(mine, **where, **{"controller.variant": "predictive",
                                      "controller.prediction.method": method})
                for method in ("taylor", "kalman")
            )  # fmt: skip
            lines.append(f"| `{Path(recording).name}` | {T:.2f} | {cell(paper)} "
                         f"| {cell(taylor)} | {cell(kalman)} |")
    by_method = {
        method: select(mine, **{"controller.variant": "predictive",
                                "controller.prediction.method": method})
        for method in ("taylor", "kalman")
    }  # fmt: skip
    kalman_done = [r for r in by_method["kalman"] if r["completed"]]
    taylor_stopped = [r for r in by_method["taylor"] if not r["completed"]]
    lines += [""]
    if kalman_done:
        lines.append(
            f"The Kalman filter completed {len(kalman_done)} of {len(by_method['kalman'])} runs "
            f"with RMS e_p between {_number(min(r['rms_ep'] for r in kalman_done))} and "
            f"{_number(max(r['rms_ep'] for r in kalman_done))} m; the Taylor predictor stopped "
            f"in {len(taylor_stopped)} of {len(by_method['taylor'])}. "
            "Differentiating noisy positions twice gives an acceleration whose noise the "
            "predictor multiplies by T²/2 and the feed-forward M q̈_r by the robot's inertia; "
            "the predicted error then leaves its tightened bound k_m − δ and the run stops on "
            "that barrier fault. "
            "The Kalman filter weighs the positions against the noise through its model and "
            "needs no measured derivative."
        )
    return [*lines, ""]


def _section_learning(rows, figure: Path, page_dir: Path) -> list[str]:
    planar = {r["controller.variant"]: r for r in select(rows, study="variants_planar")}
    return [
        "## 6. Excitation and convergence of the kinematic estimates",
        "",
        f"![lambda_min and zeta_j error]({figure.relative_to(page_dir)})",
        "",
        "λ_min of the history stack at the end: paper "
        f"{_number(planar['paper']['lambda_min_final'])}, "
        f"no_icl {_number(planar['no_icl']['lambda_min_final'])} (the stack is filled either "
        "way; without the term it is not used). Final ζ̂_j error: paper "
        f"{_percent(planar['paper']['zeta_j_error'])}, no_icl "
        f"{_percent(planar['no_icl']['zeta_j_error'])}.",
        "",
    ]


def _section_robustness(rows) -> list[str]:
    lines = [
        "## 7. Robustness to the nominal model",
        "",
        "Each run draws a nominal model around the truth (masses, inertias, COMs, lengths "
        "scaled by seeded random factors; `robot.nominal: {spread: ...}` in "
        "`configs/studies/robustness_*.yaml`) and starts from its ζ_j, ζ_y "
        "(`initial.zeta_j: nominal`); gains as in the base config.",
        "",
        "| robot | models | completed | worst max_i max_t \\|e_p,i\\|/k_m,i | median ζ̂_j error |",
        "|---|---|---|---|---|",
    ]
    for study, label in ROBUSTNESS_STUDIES:
        mine = select(rows, study=study)
        if not mine:
            continue
        done = [r for r in mine if r["completed"]]
        ratios = [r["max_bound_ratio"] for r in mine if r["max_bound_ratio"] is not None]
        errors = [r["zeta_j_error"] for r in mine if r["zeta_j_error"] is not None]
        lines.append(
            f"| {label} | {len(mine)} | {len(done)} ({_percent(len(done) / len(mine))}) "
            f"| {_number(max(ratios) if ratios else None)} "
            f"| {_percent(float(np.median(errors)) if errors else None)} |"
        )
    return [*lines, ""]


FIGURE_STUDIES = ("variants_planar",)
"""Studies whose run figures the page copies (their files must set ``figures: true``)."""


def planned_rows(studies: Mapping[str, Study], quick: bool) -> list[dict[str, Any]]:
    """The rows the results table will hold, as the studies plan them, with placeholder
    metrics (a completed run, zeros): what the page's layout can be checked on before any run."""
    from safesync.report.results_table import METRIC_COLUMNS

    placeholder: dict[str, Any] = dict.fromkeys(METRIC_COLUMNS, 0.0)
    placeholder.update(completed=True, fault_kind=None, fault_time_s=None)
    rows = []
    for name, study in studies.items():
        for index, (values, seed) in enumerate(study.points(quick)):
            row = {"study": name, "index": index, "seed": seed, **values, **placeholder}
            rows.append({**row, "folder": f"{name}/{index}"})
    return rows


def check_page_plan(studies: Mapping[str, Study], quick: bool, studies_dir: Path) -> None:
    """Refuses, before any run, study files from which the page cannot be made.

    The page is laid out on :func:`planned_rows`: every cell it reads must be exactly one
    planned run (a study missing, a value not swept, several seeds where one run is read),
    every column it reads a swept key, and the studies whose figures it copies must keep them.

    Raises:
        ConfigError: Naming the studies folder, the study and what the page needs from it.
    """
    from safesync.exceptions import ConfigError
    from safesync.report.results_table import RowCountError

    rows = planned_rows(studies, quick)
    page_dir = Path("page")
    try:
        figures_dir = page_dir / "results" / "figures"
        page_lines(rows, figures_dir, page_dir, quick=quick, stamp="", commit="")
    except RowCountError as error:
        where = dict(error.where)
        study = where.pop("study", None)
        if study is None and len(error.studies) == 1:
            (study,) = error.studies  # the rows searched were one study's
        cell = ", ".join(f"{k} = {v!r}" for k, v in where.items()) or "its run"
        if study is None:
            needs = f"exactly one run with {cell}; no planned run has it"
        elif study not in studies:
            needs = f"exactly one run of study {study!r} with {cell}; no such study"
        else:
            needs = (
                f"exactly one run of study {study!r} with {cell}; "
                f"{error.count} planned runs have it"
            )
        raise ConfigError(
            f"--studies {studies_dir}: the page needs {needs} (studies: {', '.join(studies)}). "
            "Keep the shipped studies (configs/studies) in the folder and add your own beside "
            "them"
        ) from None
    except KeyError as error:
        raise ConfigError(
            f"--studies {studies_dir}: the page needs the swept key {error.args[0]!r} in the "
            f"studies it reads it from (studies: {', '.join(studies)})"
        ) from None
    except (TypeError, ValueError) as error:
        raise ConfigError(
            f"--studies {studies_dir}: the page cannot be laid out on the planned runs: {error}"
        ) from None
    for name in FIGURE_STUDIES:
        if not studies[name].figures:
            raise ConfigError(
                f"{studies[name].source}: figures: must be true (the page copies this study's "
                "figures)"
            )


def generate_report(
    page: Path,
    runs_dir: Path,
    studies_dir: Path,
    *,
    quick: bool = False,
    run_study: RunStudy = run_study_with_sweep,
) -> ReportOutcome:
    """Runs every study, writes the results table, then the page from the table.

    Every study file, the page's needs (:func:`check_page_plan`) and every run's config
    (:func:`~safesync.report.studies.study_spec`) are checked before the first run, so bad
    input is refused before anything is run or written.

    Args:
        page: The Markdown file to write (``docs/results.md``); the table and figures go to
            ``<page dir>/results/``.
        runs_dir: Where the runs' folders go (one sub-folder per study).
        studies_dir: The study files (``configs/studies``).
        quick: Short horizons (each study's ``quick`` overrides and ``quick_seeds``).
        run_study: Runs one study into a folder: the sweep engine by default
            (:func:`~safesync.report.studies.run_study_with_sweep`), or serially in-process
            (:func:`~safesync.report.studies.run_study_serially`).

    Returns:
        What was written.

    Raises:
        ConfigError: A study file, the studies folder or a run's config is invalid (nothing
            was run, nothing written).
        SweepInterrupted: A signal stopped a study's runs: the finished ones are kept in their
            folders and the same call again makes only the missing ones; the table and the page
            are not rewritten.
    """
    from safesync.report.studies import study_spec

    studies: dict[str, Study] = load_studies(studies_dir)
    check_page_plan(studies, quick, studies_dir)
    for study in studies.values():
        study_spec(study, quick)
    all_rows = []
    for name, study in studies.items():
        log.info("report: study %s (%d runs)", name, len(study.points(quick)))
        all_rows += run_study(study, runs_dir / name, quick)
    table = write_table(all_rows, page.parent / "results" / "results.csv", runs_dir)
    return render_report(page, table, runs_dir, quick=quick)


def page_lines(
    rows: Sequence[Mapping[str, Any]],
    figures_dir: Path,
    page_dir: Path,
    *,
    quick: bool,
    stamp: str,
    commit: str,
) -> list[str]:
    """The page's Markdown lines from the table's rows (no file is read or written)."""
    return [
        "# Results: what the controller buys",
        "",
        f"Generated by `safesync report{' --quick' if quick else ''}` on {stamp}, safesync "
        f"{__version__}, commit {commit}"
        + (" (quick: short horizons, numbers not comparable with the full report)" if quick else "")
        + ". Every number on this page is read by the generator from "
        "[`results/results.csv`](results/results.csv) (one row per run of every study in "
        "`configs/studies/`); regenerate with `safesync report` (full) or `safesync report "
        "--quick` (as CI runs it).",
        "",
        *_section_paper(rows, figures_dir, page_dir),
        *_section_variants(rows),
        *_section_barrier(rows),
        *_section_delay(rows, figures_dir / "delay_rms_ep.png", page_dir),
        *_section_noisy_prediction(rows),
        *_section_learning(rows, figures_dir / "icl_convergence.png", page_dir),
        *_section_robustness(rows),
        *plant_robustness_lines(rows, figures_dir / "plant_friction.png", page_dir),
        *joint_locking_lines(rows, figures_dir / "joint_locking.png", page_dir),
    ]


def render_report(page: Path, table: Path, runs_dir: Path, *, quick: bool) -> ReportOutcome:
    """Writes the page and its figures from the results table as read from ``table``.

    Args:
        page: The Markdown file to write.
        table: The results table (:func:`~safesync.report.results_table.write_table`).
        runs_dir: The folder the table's ``folder`` column is relative to.
        quick: Whether the table comes from a ``--quick`` run (said on the page).
    """
    from safesync.report.figures import delay_figure, learning_figure
    from safesync.results.run_folder import write_text

    rows = read_table(table)
    page_dir = page.parent
    figures_dir = page_dir / "results" / "figures"
    stamp = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")
    root = Path(__file__).resolve().parents[3]
    lines = page_lines(
        rows, figures_dir, page_dir, quick=quick, stamp=stamp, commit=_commit(root)
    )  # laid out first: a table the page cannot be made from writes no figure
    figures_dir.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    tuned = one(rows, study="variants_planar", **{"controller.variant": "paper"})
    tuned_folder = runs_dir / tuned["folder"]
    for name in ("fig1a_errors.png", "fig1b_estimate_norms.png"):
        written.append(Path(shutil.copyfile(tuned_folder / "figures" / name, figures_dir / name)))
    written.append(delay_figure(select(rows, study="delay_planar"),
                                select(rows, study="delay_planar_tight"),
                                figures_dir / "delay_rms_ep.png"))
    learning_runs = {
        v: runs_dir / one(rows, study="variants_planar", **{"controller.variant": v})["folder"]
        for v in ("paper", "no_icl")
    }
    summary = json.loads((learning_runs["paper"] / "summary.json").read_text())
    zeta_true = np.array(summary["zeta_j_true"], dtype=float)
    written.append(learning_figure(learning_runs, zeta_true, figures_dir / "icl_convergence.png"))
    written.append(plant_friction_figure(rows, figures_dir / "plant_friction.png"))
    written.append(joint_locking_figure(rows, runs_dir, figures_dir / "joint_locking.png"))
    write_text(page, "\n".join(lines))
    return ReportOutcome(page, table, written, rows)
