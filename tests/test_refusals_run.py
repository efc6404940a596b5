"""``safesync run`` stopped at its very start (issue 16): a signal before the first tick or in the
run's set-up leaves a summary, the (empty) series and a folder that loads back; one line, exit
143, no traceback. Real signals; the subprocess is launched with
``subprocess.Popen(..., start_new_session=True)`` (a shell background job would ignore SIGINT).
The signals later in the run (the loop, writing, figures) are in tests/test_run_folder.py."""

from __future__ import annotations

import importlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from safesync.experiment import interruption, runner
from safesync.experiment.interruption import InterruptionGuard, RunInterrupted
from safesync.results.series_format import load_run
from safesync.simulation import closed_loop

ROOT = Path(__file__).resolve().parents[1]
TUNED = ROOT / "configs" / "paper_planar2dof_tuned.yaml"
CLI = [sys.executable, "-c", "import sys; from safesync.cli.app import main; sys.exit(main())"]


def cli(argv: list[str]) -> int:
    return importlib.import_module("safesync.cli.app").main(argv)


def test_sigterm_before_the_first_tick_writes_the_empty_series(tmp_path, monkeypatch, capsys):
    """The signal lands inside the loop before its first sample is recorded: the three series
    files hold 0 rows with every column named (was ``ValueError: cannot reshape array of size
    0`` and no summary)."""
    original = closed_loop.entry_point

    def first_tick(*args, **kwargs):  # called at k = 0, before the first row is counted
        os.kill(os.getpid(), signal.SIGTERM)
        return original(*args, **kwargs)

    monkeypatch.setattr(closed_loop, "entry_point", first_tick)
    out = tmp_path / "first_tick"
    assert cli(["run", str(TUNED), "--out", str(out), "--quiet"]) == 143
    err = capsys.readouterr().err
    assert "Traceback" not in err and "reshape" not in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["completed"] is False
    assert summary["interruption"]["signal"] == "SIGTERM"
    assert summary["interruption"]["during"] == "simulation"
    assert summary["series"]["rows"] == 0
    assert set(summary["series"]["files"]) == {
        "timeseries.npz", "timeseries.parquet", "timeseries.csv"}
    columns = list(summary["series"]["units"])
    assert "q.joint1" in columns and "t" in columns
    parquet = pq.read_table(out / "timeseries.parquet")
    assert parquet.num_rows == 0 and parquet.column_names == columns
    assert np.load(out / "timeseries.npz")["q"].shape == (0, 2)
    assert (out / "timeseries.csv").read_text().splitlines() == [",".join(columns)]
    run = load_run(out, frame=False)
    assert list(run.series) == columns
    assert all(column.shape == (0,) for column in run.series.values())
    assert run.vector("q").shape == (0, 2)
    assert run.units["t"] == "s"


def test_sigterm_in_the_set_up_leaves_a_summary_that_loads(tmp_path, monkeypatch, capsys):
    """The signal lands after the folder holds its config, before the loop: the summary names
    it (``during: setup``) and says no series were written; the folder loads with no column."""
    original = runner.begin_run

    def set_up(*args, **kwargs):
        original(*args, **kwargs)
        os.kill(os.getpid(), signal.SIGTERM)

    monkeypatch.setattr(runner, "begin_run", set_up)
    out = tmp_path / "set_up"
    assert cli(["run", str(TUNED), "--out", str(out), "--quiet"]) == 143
    err = capsys.readouterr().err
    assert err.strip().splitlines() == ["safesync run: interrupted by SIGTERM"]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interruption"]["during"] == "setup"
    assert summary["series"] == {"files": [], "rows": 0, "units": {}}
    run = load_run(out)
    assert isinstance(run.series, pd.DataFrame) and run.series.shape == (0, 0)
    assert run.config is not None and run.config["name"] == "paper_planar2dof_tuned"


def test_a_real_sigterm_30_ms_after_the_run_starts(tmp_path):
    """The case of the issue with a real process: SIGTERM 30 ms after the run folder gets its
    config (the set-up or the first ticks, whichever the machine is at): exit 143, one line,
    a summary, and a folder whose series (empty or partial) load with the rows it states."""
    out = tmp_path / "early"
    process = subprocess.Popen(
        [*CLI, "run", str(TUNED), "--out", str(out), "--quiet"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
        cwd=tmp_path,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 300  # the first run of a worktree compiles the kernels
        while not (out / "config.resolved.yaml").exists():
            assert process.poll() is None, process.stderr.read() if process.stderr else ""
            assert time.monotonic() < deadline, "the run never wrote its config"
            time.sleep(0.002)
        time.sleep(0.030)
        process.send_signal(signal.SIGTERM)
        _, err = process.communicate(timeout=120)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 143, err
    assert "Traceback" not in err
    (line,) = err.strip().splitlines()  # the set-up's "safesync run: ..." or the loop's warning
    assert "interrupted by SIGTERM" in line
    summary = json.loads((out / "summary.json").read_text())
    assert summary["completed"] is False
    assert summary["interruption"]["signal"] == "SIGTERM"
    run = load_run(out, frame=False)
    rows = summary["series"]["rows"]
    assert all(column.shape == (rows,) for column in run.series.values())
    if summary["series"]["files"]:  # the loop had started: the series it recorded are kept
        assert np.load(out / "timeseries.npz")["t"].shape == (rows,)


@pytest.mark.parametrize("resend_delay_s", [interruption.RESEND_DELAY_S, 0.0])
def test_a_signal_that_lands_in_a_finalizer_is_not_lost(capsys, monkeypatch, resend_delay_s):
    """Python cannot raise out of a ``__del__`` (numba's llvmlite objects are finalized while it
    compiles): the signal used to be printed as "Exception ignored in ..." with a traceback and
    then forgotten. The guard sends it again once the finalizer is over.

    With no delay the signal sent again lands while the guard's hook still runs, as it did with
    the 10 ms delay on a loaded CI machine (the hook waited in ``threading.Timer.start``, the
    handler raised there, and the signal was lost: 0 of 20 raised)."""
    monkeypatch.setattr(interruption, "RESEND_DELAY_S", resend_delay_s)

    class Finalized:
        def __del__(self):
            os.kill(os.getpid(), signal.SIGTERM)
            for _ in range(10_000):  # the handler runs here, inside the finalizer
                pass

    with pytest.raises(RunInterrupted) as info, InterruptionGuard():
        Finalized()  # collected at once
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:  # the signal comes again within RESEND_DELAY_S
            time.sleep(0.001)
    assert info.value.signal_number == signal.SIGTERM
    assert "Exception ignored" not in capsys.readouterr().err
