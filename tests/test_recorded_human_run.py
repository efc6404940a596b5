"""A recorded hand trajectory (CSV of t and p only) drives a run like its analytic original."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from safesync.experiment.config import load_experiment
from safesync.experiment.runner import run_experiment

ROOT = Path(__file__).resolve().parents[1]


def test_recorded_positions_only_csv_runs_like_the_analytic_circle(tmp_path: Path):
    t = np.arange(0.0, 3.0 + 1e-9, 0.01)
    p = np.column_stack([0.55 + 0.2 * np.cos(0.5 * t), 0.25 + 0.2 * np.sin(0.5 * t)])
    csv = tmp_path / "hand.csv"
    rows = "".join(
        f"{float(a)!r},{float(b)!r},{float(c)!r}\n" for a, (b, c) in zip(t, p, strict=True)
    )
    csv.write_text("t,x,y\n" + rows)
    config = yaml.safe_load((ROOT / "configs/paper_planar2dof_tuned.yaml").read_text())
    config["robot"]["file"] = str(ROOT / "robots/planar_2dof.yaml")
    config["human"] = {"source": "recorded", "path": str(csv)}
    config["simulation"]["duration"] = 2.5
    path = tmp_path / "recorded.yaml"
    path.write_text(yaml.safe_dump(config))

    recorded = run_experiment(load_experiment(path), tmp_path / "rec", plots=False)
    analytic = run_experiment(
        load_experiment(ROOT / "configs/paper_planar2dof_tuned.yaml", ["simulation.duration=2.5"]),
        tmp_path / "ana",
        plots=False,
    )
    assert recorded.summary["completed"] and analytic.summary["completed"]
    # Positions at the stamps are exact; velocities/accelerations come from smoothing splines,
    # so the two closed loops differ only through the derivative estimates (< 1 mm here).
    rec, ana = recorded.result.series, analytic.result.series
    assert np.abs(rec["p_hT"] - ana["p_hT"]).max() < 1e-12
    assert np.abs(rec["p"] - ana["p"]).max() < 1e-3


def _faulty_recording(tmp_path: Path) -> tuple[Path, np.ndarray]:
    """The paper circle at 100 Hz for 3 s with faults: a NaN row, a non-number, a duplicated
    stamp, two swapped rows and a 0.5 s gap. Returns the file and the clean stamps kept."""
    t = np.round(np.arange(0.0, 3.0 + 1e-9, 0.01), 10)
    t = t[(t < 1.5) | (t >= 2.0)]  # the gap: 1.49 -> 2.00
    p = np.column_stack([0.55 + 0.2 * np.cos(0.5 * t), 0.25 + 0.2 * np.sin(0.5 * t)])
    rows = [f"{a!r},{b!r},{c!r}" for a, (b, c) in zip(t.tolist(), p.tolist(), strict=True)]
    rows[10] = "0.1,nan,0.25"  # line 12
    rows[20] = "0.2,abc,0.25"  # line 22
    rows.insert(31, rows[30])  # line 33 repeats line 32
    rows[40], rows[41] = rows[41], rows[40]  # lines 42/43 swapped
    path = tmp_path / "faulty.csv"
    path.write_text("t,x,y\n" + "\n".join(rows) + "\n")
    kept = np.delete(t, [10, 20])
    return path, kept


def _config(tmp_path: Path, csv: Path, repair: dict | None) -> Path:
    config = yaml.safe_load((ROOT / "configs/paper_planar2dof_tuned.yaml").read_text())
    config["robot"]["file"] = str(ROOT / "robots/planar_2dof.yaml")
    config["human"] = {"source": "recorded", "path": str(csv)}
    if repair is not None:
        config["human"]["repair"] = repair
    config["simulation"]["duration"] = 2.5
    config["channel"] = {"loss": "none"}  # the supervised loop: channel, gate, supervisor
    path = tmp_path / "faulty.yaml"
    path.write_text(yaml.safe_dump(config))
    return path


def test_a_faulty_recording_lists_every_problem_with_its_line(tmp_path: Path):
    import pytest

    from safesync.exceptions import InputError
    from safesync.experiment.assembly import assemble

    csv, _ = _faulty_recording(tmp_path)
    with pytest.raises(InputError) as info:
        assemble(load_experiment(_config(tmp_path, csv, {"max_gap_s": 0.1})))
    text = str(info.value)
    assert "5 problems in the recording" in text
    for fragment in ("line 12, column 'x': nan is not a finite number",
                     "line 22, column 'x': 'abc' is not a number",
                     "line 33, column 't': stamp 0.3 s repeats line 32",
                     "line 43, column 't': time 0.39 s does not exceed the previous time 0.4 s",
                     "a gap of 0.51 s after t = 1.49 s"):
        assert fragment in text, (fragment, text)
    assert "np.float64" not in text


def test_a_repaired_recording_runs_through_the_gate_and_the_summary_says_what_was_removed(
    tmp_path: Path,
):
    csv, kept = _faulty_recording(tmp_path)
    repair = {"drop_bad_rows": True, "sort": True, "drop_duplicate_stamps": True,
              "max_gap_s": 0.1, "gaps": "flag"}
    outcome = run_experiment(load_experiment(_config(tmp_path, csv, repair)), tmp_path / "run",
                             plots=False)
    recording = outcome.summary["recording"]
    assert recording == {"rows_read": len(kept) + 3, "rows_removed": {"bad_rows": 2,
                         "duplicate_stamps": 1}, "rows_out_of_order": 2,
                         "gaps": [[1.49, 2.0]]}
    assert "channel" in outcome.summary and np.isfinite(outcome.result.series["tau"]).all()
