"""``safesync compare`` and :func:`safesync.results.run_comparison.compare_runs`: two runs of one
config are identical; a changed gain, a planted bit and a changed summary value are found where
they are, checked against the NPZ read directly (not through ``load_run``'s Parquet)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from safesync.cli.app import main as cli
from safesync.exceptions import InputError
from safesync.experiment.runner import run_experiment
from safesync.results.run_comparison import MACHINE_KEYS, compare_runs
from safesync.settings import load_experiment

ROOT = Path(__file__).resolve().parents[1]
TUNED = ROOT / "configs" / "paper_planar2dof_tuned.yaml"


def _run(folder: Path, *overrides: str) -> Path:
    config = load_experiment(TUNED, ["simulation.duration=0.5", *overrides])
    run_experiment(config, folder, plots=False)
    return folder


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("runs")
    return {
        "a": _run(root / "a"),
        "b": _run(root / "b"),  # the same config again
        "gain": _run(root / "gain", "controller.k_r=12"),
    }


def _npz_only_copy(source: Path, target: Path) -> Path:
    """A copy of a run folder whose only series file is its NPZ (load_run falls back to it)."""
    shutil.copytree(source, target)
    for name in ("timeseries.parquet", "timeseries.csv"):
        (target / name).unlink()
    return target


def test_two_runs_of_one_config_are_identical_and_the_exit_status_says_so(runs, capsys):
    import safesync

    assert safesync.compare_runs is compare_runs  # the package's lazy name, the same function
    comparison = compare_runs(runs["a"], runs["b"])
    assert comparison.identical and comparison.same_config is True
    assert comparison.rows_a == comparison.rows_b == 51
    assert comparison.columns_compared == 34  # planar: t, q, qdot, tau, ... as Parquet columns
    assert cli(["compare", str(runs["a"]), str(runs["b"])]) == 0
    assert "identical: 34 columns x 51 rows" in capsys.readouterr().out


def test_a_changed_gain_is_found_where_the_series_differ(runs, capsys):
    comparison = compare_runs(runs["a"], runs["gain"])
    assert not comparison.identical and comparison.same_config is False
    a, b = np.load(runs["a"] / "timeseries.npz"), np.load(runs["gain"] / "timeseries.npz")
    by_name = {difference.column: difference for difference in comparison.columns}
    for joint in (0, 1):  # the torque differs from the first tick, q from the second
        differing = a["tau"][:, joint] != b["tau"][:, joint]
        tau = by_name[f"tau.joint{joint + 1}"]
        assert tau.kind == "values" and tau.first_row == int(np.argmax(differing)) == 0
        assert tau.differing_rows == int(differing.sum())
        assert tau.max_abs_difference == np.max(np.abs(a["tau"][:, joint] - b["tau"][:, joint]))
        q = by_name[f"q.joint{joint + 1}"]
        assert q.first_row == int(np.argmax(a["q"][:, joint] != b["q"][:, joint])) == 1
        assert q.first_time_s == a["t"][1]
    assert "t" not in by_name  # the clock is the same
    keys = {difference.key for difference in comparison.summary}
    assert "rms_ep_last10s" in keys and "designed_gains" not in keys
    assert not keys & MACHINE_KEYS and not any(k.startswith("provenance.") for k in keys)
    assert cli(["compare", str(runs["a"]), str(runs["gain"]), "--json"]) == 1
    report = json.loads(capsys.readouterr().out)
    assert report["identical"] is False
    assert {c["column"] for c in report["columns"]} == set(by_name)


def test_one_planted_bit_is_found_and_a_tolerance_accepts_it(runs, tmp_path):
    copy = _npz_only_copy(runs["a"], tmp_path / "copy")
    assert compare_runs(runs["a"], copy).identical  # the NPZ reads as the Parquet, bit for bit
    with np.load(copy / "timeseries.npz") as archive:
        arrays = {name: archive[name].copy() for name in archive.files}
    arrays["e_p"][17, 1] += 1e-12
    zero_rows = np.flatnonzero(arrays["qdot"][:, 0] == 0.0)  # the start at rest
    assert zero_rows.size > 0
    arrays["qdot"][zero_rows, 0] = -0.0
    np.savez(copy / "timeseries.npz", **arrays)
    exact = compare_runs(runs["a"], copy)
    by_name = {difference.column: difference for difference in exact.columns}
    assert by_name["e_p.y"].first_row == 17 and by_name["e_p.y"].differing_rows == 1
    assert by_name["e_p.y"].max_abs_difference == pytest.approx(1e-12, rel=1e-3)
    assert by_name["e_p.y"].first_time_s == pytest.approx(0.17)
    assert set(by_name) == {"e_p.y", "qdot.joint1"}  # -0.0 is not the bits of 0.0
    assert by_name["qdot.joint1"].first_row == zero_rows[0]
    assert by_name["qdot.joint1"].differing_rows == zero_rows.size
    assert by_name["qdot.joint1"].max_abs_difference == 0.0
    assert compare_runs(runs["a"], copy, atol=1e-9).identical


def test_a_summary_value_is_compared_but_the_machine_keys_are_not(runs, tmp_path):
    copy = shutil.copytree(runs["a"], tmp_path / "copy")
    summary = json.loads((copy / "summary.json").read_text())
    summary["wall_s"] *= 3
    summary["provenance"]["started_utc"] = "another day"
    summary["max_abs_ep_over_km"][1] += 1e-15
    summary["new_key"] = {"nested": [1, 2]}
    (copy / "summary.json").write_text(json.dumps(summary))
    differences = compare_runs(runs["a"], copy).summary
    assert [d.key for d in differences] == ["max_abs_ep_over_km.1", "new_key"]
    assert differences[0].b - differences[0].a == pytest.approx(1e-15, rel=0.2)
    assert differences[1] == ("new_key", None, {"nested": [1, 2]})
    assert [d.key for d in compare_runs(runs["a"], copy, rtol=1e-9).summary] == ["new_key"]


def test_bad_input_is_refused_with_the_folder_or_value_named(runs, tmp_path, capsys):
    with pytest.raises(InputError, match="no summary.json; is it a run folder"):
        compare_runs(runs["a"], tmp_path)
    with pytest.raises(InputError, match=r"rtol must be a finite number >= 0, got -1"):
        compare_runs(runs["a"], runs["b"], rtol=-1)
    assert cli(["compare", str(runs["a"]), str(tmp_path / "missing")]) == 2
    assert "missing: no such run folder" in capsys.readouterr().err
    assert cli(["compare", str(runs["a"]), str(runs["b"]), "--atol", "nan"]) == 2
    assert "atol must be a finite number >= 0, got nan" in capsys.readouterr().err
