"""The runner and the CLI: run folder content, refusals, exit codes, interruption, preflight."""

from __future__ import annotations

import dataclasses
import importlib
import json
import math
from pathlib import Path

import numpy as np
import pytest

from safesync.exceptions import InputError
from safesync.experiment.runner import run_experiment
from safesync.settings import load_experiment

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"
TUNED = CONFIGS / "paper_planar2dof_tuned.yaml"
PAPER = CONFIGS / "paper_planar2dof.yaml"
OUTSIDE = "initial.p=[1.2, 0.23]"  # e_p(0) = 0.75 - 1.2 = -0.45 m, |e| > k_m,1 = 0.4 m
# The series the run folder documents (experiment/runner.py module docstring).
SERIES_NAMES = {
    "t", "q", "qdot", "tau", "p", "p_h", "p_hT", "e_p", "e_pT", "eta", "zeta_j", "zeta_y",
    "lambda_min", "sigma_min", "damping_sq", "barrier_value", "barrier_margin", "stack_size",
}
SUMMARY_KEYS = {
    "completed", "fault", "max_abs_ep_over_km", "rms_ep_last10s", "rms_epT_last10s",
    "zeta_j_final", "zeta_j_true", "zeta_j_rel_err", "max_abs_tau", "wall_s", "realtime_factor",
}
FIGURES = {"fig1a_errors.png", "fig1b_estimate_norms.png", "task_path.png", "torques.png",
           "zeta_j.png", "excitation.png"}


def cli(argv: list[str]) -> int:
    return importlib.import_module("safesync.cli.app").main(argv)


def snapshot(folder: Path) -> dict[str, tuple[bytes, int]]:
    """Every file below ``folder`` with its bytes and mtime."""
    return {str(p.relative_to(folder)): (p.read_bytes(), p.stat().st_mtime_ns)
            for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def tuned_run(tmp_path_factory):
    cfg = load_experiment(TUNED, ["simulation.duration=12"])
    folder = tmp_path_factory.mktemp("runs") / "tuned"
    outcome = run_experiment(cfg, folder, overwrite=False, plots=True)
    return cfg, outcome


# --------------------------------------------------------------------------- run folder


def test_run_folder_holds_every_artifact(tuned_run):
    cfg, outcome = tuned_run
    folder = outcome.folder
    names = {p.name for p in folder.iterdir()}
    assert {"config.resolved.yaml", "timeseries.npz", "timeseries.csv", "timeseries.parquet",
            "summary.json", "figures"} <= names
    assert not any(name.endswith(".tmp") for name in names)  # atomic writes left no debris
    figures = {p.name for p in (folder / "figures").iterdir()}
    assert figures >= FIGURES
    for name in FIGURES:
        data = (folder / "figures" / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 1000, name


def test_timeseries_has_every_series_at_the_control_rate(tuned_run):
    cfg, outcome = tuned_run
    series = np.load(outcome.folder / "timeseries.npz")
    assert set(series.files) == SERIES_NAMES
    steps = round(cfg.simulation.duration * cfg.simulation.control_rate) + 1
    for name in series.files:
        assert series[name].shape[0] == steps, name
    np.testing.assert_allclose(series["t"], np.arange(steps) / cfg.simulation.control_rate,
                               rtol=0, atol=1e-12)
    header = (outcome.folder / "timeseries.csv").read_text().splitlines()[0].split(",")
    assert header[0] == "t" and "e_p.x" in header and "zeta_y.joint2.viscous" in header
    assert len((outcome.folder / "timeseries.csv").read_text().splitlines()) == steps + 1


def test_summary_keys_and_values_match_the_series(tuned_run):
    """Every summary number recomputed from timeseries.npz (the definitions of summary.py)."""
    cfg, outcome = tuned_run
    summary = json.loads((outcome.folder / "summary.json").read_text())
    assert summary.keys() >= SUMMARY_KEYS
    assert summary["completed"] is True and summary["fault"] is None
    s = np.load(outcome.folder / "timeseries.npz")
    k_m = np.array(cfg.bounds.k_m)
    np.testing.assert_allclose(summary["max_abs_ep_over_km"],
                               np.max(np.abs(s["e_p"]), axis=0) / k_m, rtol=1e-12)
    last = s["t"] >= s["t"][-1] - 10.0
    assert last.sum() == 1001  # 2..12 s inclusive at 100 Hz
    for key, name in (("rms_ep_last10s", "e_p"), ("rms_epT_last10s", "e_pT")):
        expected = np.sqrt(np.mean(np.sum(s[name][last] ** 2, axis=1)))
        assert summary[key] == pytest.approx(expected, rel=1e-12)
    np.testing.assert_array_equal(summary["zeta_j_final"], s["zeta_j"][-1])
    np.testing.assert_allclose(summary["zeta_j_true"], [0.85, 1.3], rtol=1e-15)
    np.testing.assert_allclose(summary["zeta_j_rel_err"],
                               np.abs(s["zeta_j"][-1] - [0.85, 1.3]) / [0.85, 1.3], rtol=1e-9)
    error = s["zeta_j"][-1] - [0.85, 1.3]  # the vector's relative error, by hand
    assert summary["zeta_j_norm_rel_err"] == pytest.approx(
        math.sqrt(error[0] ** 2 + error[1] ** 2) / math.sqrt(0.85**2 + 1.3**2), rel=1e-9)
    np.testing.assert_allclose(summary["max_abs_tau"], np.max(np.abs(s["tau"]), axis=0), rtol=0)
    assert summary["wall_s"] > 0
    assert summary["realtime_factor"] == pytest.approx(12.0 / summary["wall_s"], rel=1e-9)
    written = sorted(p.name for p in (outcome.folder / "figures").iterdir())
    assert sorted(summary["figures"]) == written


def test_resolved_config_loads_back_to_the_same_configuration(tuned_run):
    """config.resolved.yaml -> load_experiment gives the same configuration: the same resolved
    data, and equal once the robot file is compared by the path it resolves to."""
    cfg, outcome = tuned_run
    again = load_experiment(outcome.folder / "config.resolved.yaml")
    # it records the folder the run really wrote to; everything else is the config as run
    assert again.output.dir == str(outcome.folder.resolve())
    again = dataclasses.replace(again, output=cfg.output)
    assert again.to_dict() == cfg.to_dict()
    assert again.robot.file_path == cfg.robot.file_path
    same_text = dataclasses.replace(again.robot, file=cfg.robot.file)
    assert dataclasses.replace(again, robot=same_text) == cfg


def test_resolved_config_is_equal_to_the_original(tuned_run):
    cfg, outcome = tuned_run
    again = load_experiment(outcome.folder / "config.resolved.yaml")
    assert again.output.dir == str(outcome.folder.resolve())  # the folder it really wrote to
    assert dataclasses.replace(again, output=cfg.output) == cfg


# --------------------------------------------------------------------------- refusals


def test_existing_non_empty_out_folder_is_refused_and_untouched(tmp_path: Path):
    folder = tmp_path / "busy"
    (folder / "figures").mkdir(parents=True)
    (folder / "keep.txt").write_text("precious")
    (folder / "summary.json").write_text('{"old": true}')
    (folder / "figures" / "old.png").write_bytes(b"not a png")
    before = snapshot(folder)
    cfg = load_experiment(TUNED, ["simulation.duration=1"])
    with pytest.raises(InputError, match="--overwrite"):
        run_experiment(cfg, folder, overwrite=False, plots=False)
    assert snapshot(folder) == before
    code = cli(["run", str(TUNED), "--out", str(folder), "--set", "simulation.duration=1",
                "--no-plots", "--quiet"])
    assert code == 2
    assert snapshot(folder) == before
    # With --overwrite the run goes ahead into the same folder.
    outcome = run_experiment(cfg, folder, overwrite=True, plots=False)
    assert outcome.folder == folder
    assert json.loads((folder / "summary.json").read_text())["completed"] is True
    assert (folder / "keep.txt").read_text() == "precious"


def test_overwrite_lists_only_this_runs_figures(tmp_path: Path):
    folder = tmp_path / "reused"
    (folder / "figures").mkdir(parents=True)
    (folder / "figures" / "old.png").write_bytes(b"from an earlier run")
    cfg = load_experiment(TUNED, ["simulation.duration=1"])
    outcome = run_experiment(cfg, folder, overwrite=True, plots=True)
    assert set(outcome.summary["figures"]) == FIGURES


def test_start_outside_the_bounds_is_refused_before_any_folder_exists(tmp_path: Path):
    folder = tmp_path / "never" / "created"
    cfg = load_experiment(PAPER, [OUTSIDE, "simulation.duration=1"])
    with pytest.raises(InputError, match="bounds"):
        run_experiment(cfg, folder, overwrite=True, plots=False)
    assert not folder.exists() and not folder.parent.exists()


# --------------------------------------------------------------------------- CLI exit codes


def test_cli_run_exit_codes(tmp_path: Path, capsys):
    ok = tmp_path / "ok"
    assert cli(["run", str(TUNED), "--out", str(ok), "--set", "simulation.duration=2",
                "--no-plots", "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert f"run folder: {ok}" in printed
    assert json.loads((ok / "summary.json").read_text())["completed"] is True

    fault = tmp_path / "fault"
    assert cli(["run", str(PAPER), "--out", str(fault), "--set", "simulation.duration=9",
                "--no-plots", "--quiet"]) == 1
    assert json.loads((fault / "summary.json").read_text())["fault"]["kind"] == "BarrierViolation"

    bad_inputs = (["--set", "controller.k_r=-1"], ["--set", OUTSIDE], ["--set", "no.such_key=1"])
    for index, bad in enumerate(bad_inputs):
        out = tmp_path / f"bad{index}"
        assert cli(["run", str(PAPER), "--out", str(out), "--quiet", *bad]) == 2, bad
        assert not out.exists()
        assert "error" in capsys.readouterr().err
    assert cli(["run", str(tmp_path / "missing.yaml"), "--quiet"]) == 2


# --------------------------------------------------------------------------- interruption


def test_keyboard_interrupt_still_writes_series_and_summary(tmp_path: Path):
    stop_at = 150

    def progress(step: int, total: int) -> None:
        if step == stop_at:
            raise KeyboardInterrupt

    cfg = load_experiment(TUNED, ["simulation.duration=5"])
    outcome = run_experiment(cfg, tmp_path / "interrupted", overwrite=False, progress=progress,
                             plots=False)
    summary = json.loads((outcome.folder / "summary.json").read_text())
    assert summary["completed"] is False
    assert summary["fault"]["kind"] == "interrupted"
    assert summary["fault"]["time_s"] == pytest.approx(stop_at / 100.0)
    series = np.load(outcome.folder / "timeseries.npz")
    # The sample of the interrupted step was recorded before the callback ran.
    assert series["t"].shape == (stop_at + 1,)
    assert series["t"][-1] == pytest.approx(stop_at / 100.0)
    assert all(np.all(np.isfinite(series[name])) for name in series.files)


def test_cli_exit_code_130_when_interrupted(tmp_path: Path, monkeypatch):
    run_command = importlib.import_module("safesync.cli.run_command")

    class Interrupting:
        def __init__(self, label: str, control_dt: float) -> None:
            self.label = label

        def close(self) -> None:
            pass

        def __call__(self, step: int, total: int) -> None:
            if step == 20:
                raise KeyboardInterrupt

    monkeypatch.setattr(run_command, "ProgressBar", Interrupting)
    out = tmp_path / "ctrl-c"
    assert cli(["run", str(TUNED), "--out", str(out), "--set", "simulation.duration=2",
                "--no-plots"]) == 130
    assert json.loads((out / "summary.json").read_text())["fault"]["kind"] == "interrupted"


# --------------------------------------------------------------------------- preflight


def closed_form_distance(t: np.ndarray) -> np.ndarray:
    """Distance [m] of the paper circle p_h(t) to the workspace |p| >= |l2 - l1| = 0.45 m of the
    arm (0 where reachable): 0.45 - |p_h(t)|, p_h = (0.55 + 0.2 cos 0.5t, 0.25 + 0.2 sin 0.5t)."""
    radius = np.hypot(0.55 + 0.2 * np.cos(0.5 * t), 0.25 + 0.2 * np.sin(0.5 * t))
    return np.maximum(0.45 - radius, 0.0)


#: The circle comes within |c| - 0.2 = 0.40415 m of the base: 0.04585 m beyond the workspace.
WORST_DISTANCE = 0.45 - (np.hypot(0.55, 0.25) - 0.2)


@pytest.fixture(scope="module")
def paper_preflight():
    import contextlib
    import io

    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        code = cli(["check", str(PAPER), "--json", "--set", "simulation.duration=10"])
    return code, json.loads(buffer.getvalue())


def test_check_flags_the_unreachable_arc_of_the_paper_circle(paper_preflight):
    """|p_h(t)| < 0.45 m for 0.5 t in (2.991, 4.145) rad, i.e. t in (5.98, 8.29) s (closed form);
    on the 20 Hz preflight grid that is [6.00, 8.25] s; worst distance about 0.046 m."""
    code, report = paper_preflight
    assert code == 0 and report["refused"] is False
    assert report["start_inside_bounds"] is True
    intervals = report["unreachable_intervals"]
    assert len(intervals) == 1
    arc = intervals[0]
    assert arc["start_s"] == pytest.approx(6.0) and arc["end_s"] == pytest.approx(8.25)
    assert arc["worst"] == pytest.approx(WORST_DISTANCE, rel=0.02)
    assert any("unreachable" in w for w in report["warnings"])
    grid = np.linspace(0.0, 10.0, report["samples"])
    assert report["samples"] == 201
    assert report["unreachable_fraction"] == pytest.approx(np.mean(closed_form_distance(grid) > 0))


def test_check_worst_distance_is_accurate_to_the_reach_tolerance(paper_preflight):
    """The reported worst distance is the distance to the workspace at the worst grid sample,
    to within REACH_TOLERANCE_M = 1e-4 m (fixed in c51ce55: before it, the raw damped-Newton
    residual, 0.04716 m, was 1.3 mm too far)."""
    _, report = paper_preflight
    worst = report["unreachable_intervals"][0]["worst"]
    on_grid = np.max(closed_form_distance(np.linspace(0.0, 10.0, report["samples"])))
    assert worst >= on_grid - 1e-12  # an IK residual can only over-estimate the distance
    assert worst == pytest.approx(on_grid, abs=1e-4)


def test_check_exits_1_on_a_start_outside_the_bounds(capsys):
    code = cli(["check", str(PAPER), "--json", "--set", OUTSIDE, "--set", "simulation.duration=1"])
    report = json.loads(capsys.readouterr().out)
    assert code == 1
    assert report["refused"] is True and report["start_inside_bounds"] is False
    np.testing.assert_allclose(report["start_error"], [0.75 - 1.2, 0.25 - 0.23], atol=1e-9)
