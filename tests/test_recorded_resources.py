"""The memory estimate of a recorded human: the rows of the run's window, known before the
file is parsed, and a window that would not fit refused with the numbers."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from safesync.exceptions import InputError
from safesync.human.recorded_window import WINDOW_MARGIN_ROWS, window_margin_s
from safesync.preflight import resources
from safesync.preflight.resources import kept_recording_rows, recording_extent
from safesync.settings import load_experiment

ROOT = Path(__file__).resolve().parents[1]


def _recording(path: Path, seconds: float, rate_hz: float = 100.0, bad_line: bool = False):
    t = np.round(np.arange(0.0, seconds, 1.0 / rate_hz), 10)
    rows = [f"{a!r},{0.55 + 0.2 * np.cos(0.5 * a)!r},0.25" for a in t.tolist()]
    if bad_line:
        rows[len(rows) // 2] = "oops,not,numbers"
    path.write_text("# a comment\nt,x,y\n" + "\n".join(rows) + "\n")
    return t


def _config(tmp_path: Path, csv: Path, duration: float) -> Path:
    config = yaml.safe_load((ROOT / "configs/paper_planar2dof_tuned.yaml").read_text())
    config["robot"]["file"] = str(ROOT / "robots/planar_2dof.yaml")
    config["human"] = {"source": "recorded", "path": str(csv)}
    config["simulation"]["duration"] = duration
    path = tmp_path / "recorded.yaml"
    path.write_text(yaml.safe_dump(config))
    return path


def test_the_extent_is_read_from_the_first_and_last_lines(tmp_path: Path):
    csv = tmp_path / "hand.csv"
    t = _recording(csv, 60.0)
    extent = recording_extent(csv)
    assert extent.rows == t.size + 2  # the comment and header lines count (an upper bound)
    assert extent.fields == 3 and extent.first_s == 0.0 and extent.last_s == t[-1]


def test_kept_rows_are_the_window_its_margins_and_the_ends_or_the_whole_file(tmp_path: Path):
    csv = tmp_path / "hand.csv"
    t = _recording(csv, 60.0)
    extent = recording_extent(csv)
    margin = window_margin_s(1e-4, extent.sample_period_s)
    kept = kept_recording_rows(extent, -0.45, 2.5, 1e-4)
    actual = np.count_nonzero(t <= 2.5 + margin)  # the window starts before the file
    assert abs(kept - (actual + 2 * WINDOW_MARGIN_ROWS + 2)) <= 2
    assert kept_recording_rows(extent, -0.45, 100.0, 1e-4) == extent.rows  # needs it all


def test_a_window_that_does_not_fit_is_refused_before_the_file_is_parsed(
    tmp_path: Path, monkeypatch
):
    """The file has a malformed row: parsed, it would be refused for that; the memory check
    comes first, with the rows kept and the file's rows."""
    from safesync.assembly.assembly import build_robot
    from safesync.experiment.runner import run_experiment

    csv = tmp_path / "hand.csv"
    _recording(csv, 600.0, bad_line=True)
    config = load_experiment(_config(tmp_path, csv, 2.5))
    estimate = resources.estimate_experiment_memory(config, build_robot(config.robot))
    assert estimate.recording_rows == 60000 + 2 and estimate.kept_recording_rows < 600
    import safesync.experiment.runner as runner

    monkeypatch.setattr(runner, "available_memory_bytes", lambda: estimate.peak_bytes // 2)
    with pytest.raises(InputError, match=r"the run needs about .* is available") as raised:
        run_experiment(config, tmp_path / "run", plots=False)
    message = str(raised.value)
    assert f"keeps about {estimate.kept_recording_rows} of the file's 60002 rows" in message
    assert "not a number" not in message and not (tmp_path / "run").exists()


def test_a_run_that_needs_the_whole_recording_is_estimated_with_every_row(tmp_path: Path):
    csv = tmp_path / "hand.csv"
    _recording(csv, 20.0)
    config = load_experiment(_config(tmp_path, csv, 30.0))
    from safesync.assembly.assembly import build_robot

    whole = resources.estimate_experiment_memory(config, build_robot(config.robot))
    assert whole.kept_recording_rows == whole.recording_rows == 2002
    short = resources.estimate_experiment_memory(
        load_experiment(_config(tmp_path, csv, 2.5)), build_robot(config.robot)
    )
    assert short.recording_bytes < whole.recording_bytes
