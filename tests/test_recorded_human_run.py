
"""A recorded hand trajectory (CSV of t and p only) drives a run like its analytic original."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import yaml

from safesync.experiment.runner import run_experiment
from safesync.settings import load_experiment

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

    from safesync.assembly.assembly import assemble
    from safesync.exceptions import InputError

    csv, _ = _faulty_recording(tmp_path)
    with pytest.raises(InputError, match="5 problems in the recording") as info:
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
    assert recording == {"rows_read": len(kept) + 3, "rows_kept": len(kept),
                         "rows_outside_window": 0, "rows_removed": {"bad_rows": 2,
                         "duplicate_stamps": 1}, "rows_out_of_order": 2,
                         "gaps": [[1.49, 2.0]]}
    assert "channel" in outcome.summary and np.isfinite(outcome.result.series["tau"]).all()


FULL_REPAIR = {"drop_bad_rows": True, "sort": True, "drop_duplicate_stamps": True,
               "max_gap_s": 0.1, "gaps": "flag"}


def _raw_config(tmp_path: Path, csv: Path, channel: dict, name: str = "raw.yaml") -> Path:
    config = yaml.safe_load(_config(tmp_path, csv, FULL_REPAIR).read_text())
    config["simulation"]["duration"] = 3.0
    config["channel"] = channel
    path = tmp_path / name
    path.write_text(yaml.safe_dump(config))
    return path


def test_the_raw_recording_feeds_the_gate_its_own_faults_and_the_supervisor_stops_in_the_gap(
    tmp_path: Path,
):
    """channel.source: recorded: each CSV row is a message. Counted by hand from the file of
    _faulty_recording (T = 0.45 s, 100 Hz, max_hold 20, run 3 s): rows whose send time + T
    <= 3 s are the stamps <= 2.55 s: 150 before the gap (1 NaN, 1 non-number), 1 repeated,
    56 after it (2.00 ... 2.55). The gap 1.49 -> 2.00 s reaches the controller at 1.94 s; 21
    control periods later (max_hold = 20) the supervisor stops with a SampleTimeout."""
    csv, _ = _faulty_recording(tmp_path)
    outcome = run_experiment(
        load_experiment(_raw_config(tmp_path, csv, {"source": "recorded"})),
        tmp_path / "run",
        plots=False,
    )
    summary = outcome.summary
    assert summary["channel"]["source"] == "recorded"
    assert summary["channel"]["sent"] == summary["channel"]["delivered"] == 150 + 1 + 56
    counters = summary["counters"]
    assert counters["rejected_non_finite"] == 1  # line 12: nan
    assert counters["rejected_shape"] == 1  # line 22: 'abc'
    assert counters["rejected_stale"] == 2  # line 33 repeats line 32; line 43 is older than 42
    assert counters["accepted"] == 150 - 2 - 1 + 56  # the late one of the swapped pair is lost
    (fault,) = summary["faults"]
    assert fault["kind"] == "SampleTimeout"
    assert abs(fault["time_s"] - (1.49 + 0.45 + 21 * 0.01)) < 1e-9
    assert summary["recording"]["gaps"] == [[1.49, 2.0]]  # the truth's repair, as before
    assert np.isfinite(outcome.result.series["tau"]).all()


def test_the_raw_gap_stops_the_supervisor_as_a_live_outage_of_the_same_messages_does(
    tmp_path: Path,
):
    """The sampled channel over the repaired recording, with an outage that drops the
    arrivals of the stamps 1.50 ... 1.99 s (at 1.95 ... 2.44 s), is the live-channel twin of
    the recording's gap: the same fault at the same time."""
    csv, _ = _faulty_recording(tmp_path)
    raw = run_experiment(
        load_experiment(_raw_config(tmp_path, csv, {"source": "recorded"})),
        tmp_path / "raw",
        plots=False,
    )
    live = run_experiment(
        load_experiment(
            _raw_config(
                tmp_path, csv, {"outage_start_s": 1.945, "outage_end_s": 2.445}, "live.yaml"
            )
        ),
        tmp_path / "live",
        plots=False,
    )
    assert live.summary["channel"]["source"] == "sampled"
    assert live.summary["channel"]["outage_dropped"] == 50
    assert [f["kind"] for f in raw.summary["faults"]] == [f["kind"] for f in live.summary["faults"]]
    assert raw.summary["faults"][0]["time_s"] == live.summary["faults"][0]["time_s"]


def test_channel_source_recorded_needs_a_recording_and_no_sensor_rate(tmp_path: Path):
    import pytest

    from safesync.exceptions import ConfigError

    named = "--set channel.source=recorded: recorded sends the rows"
    with pytest.raises(ConfigError, match=re.escape(named)) as info:

        load_experiment(ROOT / "configs/paper_planar2dof_tuned.yaml", ["channel.source=recorded"])
    assert "--set channel.source=recorded: recorded sends the rows" in str(
        info.value
    ) and "human.source: recorded" in str(info.value)
    csv, _ = _faulty_recording(tmp_path)
    path = _raw_config(tmp_path, csv, {"source": "recorded", "sensor_rate_hz": 50})
    with pytest.raises(ConfigError, match=r"raw.yaml:\d+: channel.sensor_rate_hz: is not used"):
        load_experiment(path)


def test_a_recording_on_another_clock_is_refused_instead_of_a_hand_at_rest(tmp_path: Path):
    """Unix-time stamps (1.7e9 s) never overlap a run that starts at 0: before, the recorded
    hand held its first position for the whole run, without a word."""
    import pytest

    from safesync.assembly.assembly import assemble
    from safesync.exceptions import InputError

    t = 1.7e9 + np.arange(0.0, 3.0, 0.01)
    csv = tmp_path / "epoch.csv"
    csv.write_text("t,x,y\n" + "".join(f"{a!r},0.6,0.2\n" for a in t.tolist()))
    config = yaml.safe_load(_config(tmp_path, csv, None).read_text())
    path = tmp_path / "epoch.yaml"
    path.write_text(yaml.safe_dump(config))
    with pytest.raises(InputError, match=r"epoch.yaml:\d+: human.path: the recording's stamps "
                       r"span \[1700000000, 1700000002\.99\] s, outside the \[-0\.45, 2\.5\] s"):
        assemble(load_experiment(path))


def test_a_long_recording_keeps_the_runs_window_and_the_summary_counts_every_row(tmp_path: Path):
    """A 60 s recording at 100 Hz with faults after the run's window, repaired, for a 2.5 s
    run: the summary counts the rows read, kept, removed and left outside the window, and the
    delayed reference is the recording's own positions."""
    from safesync.human.recorded_window import WINDOW_MARGIN_ROWS, window_margin_s

    t = np.round(np.arange(0.0, 60.0, 0.01), 10)
    p = np.column_stack([0.55 + 0.2 * np.cos(0.5 * t), 0.25 + 0.2 * np.sin(0.5 * t)])
    rows = [f"{a!r},{b!r},{c!r}" for a, (b, c) in zip(t.tolist(), p.tolist(), strict=True)]
    rows[3000] = "30.0,nan,0.25"  # a bad row, line 3002
    rows.insert(4001, rows[4000])  # a repeated stamp, line 4003
    csv = tmp_path / "long.csv"
    csv.write_text("t,x,y\n" + "\n".join(rows) + "\n")
    repair = {"drop_bad_rows": True, "drop_duplicate_stamps": True}
    outcome = run_experiment(load_experiment(_config(tmp_path, csv, repair)), tmp_path / "run",
                             plots=False)
    assert outcome.summary["completed"]
    recording = outcome.summary["recording"]
    good = np.delete(t, 3000)
    margin = window_margin_s(1e-4, 0.01)  # the default smoothing at 100 Hz: 1.79 s
    inside = np.count_nonzero(good <= 2.5 + margin)  # the window starts before the file: -T
    assert recording["rows_read"] == 6001
    assert recording["rows_removed"] == {"bad_rows": 1, "duplicate_stamps": 1}
    assert recording["rows_kept"] == inside + WINDOW_MARGIN_ROWS + 1  # and the last stamp
    assert recording["rows_outside_window"] == 6001 - 2 - recording["rows_kept"]
    # The delayed reference at the stamps is the recorded position (T = 0.45 s, 100 Hz).
    series = outcome.result.series
    delayed = series["t"] - 0.45
    at_stamps = (delayed >= 0) & (np.abs(delayed * 100 - np.round(delayed * 100)) < 1e-9)
    assert np.count_nonzero(at_stamps) > 100
    index = np.round(delayed[at_stamps] * 100).astype(int)
    np.testing.assert_allclose(series["p_hT"][at_stamps], p[index], rtol=0, atol=1e-12)
