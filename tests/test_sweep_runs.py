"""Sweeps that run: rows equal the runs made one by one, faults and errors are rows, engines
agree, and a sweep killed or stopped by a signal resumes with no duplicate and no missing row."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from safesync.exceptions import InputError, OutputPathError
from safesync.experiment.runner import run_experiment
from safesync.results.run_folder import lock_folder
from safesync.sweep import SweepSpec, load_table, run_sweep
from safesync.sweep.runner import run_folder

ROOT = Path(__file__).resolve().parents[1]
PLANAR = ROOT / "configs" / "paper_planar2dof_tuned.yaml"

#: Columns that measure the machine, not the run.
TIMING = {"wall_s", "realtime_factor", "run_wall_s"}

#: k_r = 1e5 drives the arm out of its bounds in one tick (a fault in the loop; with the
#: paper's unlimited torque, ``simulation.torque_limits=none``: the URDF's 50 N m would hold the
#: arm); a robot bound of [0.76, 0.46] puts the start outside k_m (refused at assembly: an error).
UNLIMITED = "simulation.torque_limits=none"
MIXED = {
    "grid": {"controller.k_r": [0.1, 1e5], "bounds.robot": [[1.15, 1.85], [0.76, 0.46]]},
}


def _same(cell, value) -> bool:
    """A table cell equals a summary value (null in JSON is a missing cell)."""
    return pd.isna(cell) if value is None else cell == value


def short_spec(sweep, duration=0.3):
    return SweepSpec.from_file(PLANAR, [f"simulation.duration={duration}", UNLIMITED], sweep)


def cli(*args: str) -> list[str]:
    return [sys.executable, "-c", "import sys; from safesync.cli import main; sys.exit(main())",
            *args]  # fmt: skip


def test_rows_equal_the_runs_made_one_by_one_and_bad_runs_are_rows(tmp_path):
    spec = short_spec(MIXED)
    result = run_sweep(spec, tmp_path / "sweep", engine="serial", figures=False)
    table = result.table
    assert list(table["status"]) == ["completed", "error", "fault", "error"]
    assert (result.made, result.skipped, result.failed) == (4, 0, 3)
    for (_, row), point in zip(table.iterrows(), spec.points, strict=True):
        assert row["config_hash"] == point.key
        assert row["controller.k_r"] == point.values["controller.k_r"]
        assert json.loads(row["bounds.robot"]) == point.values["bounds.robot"]
        try:
            summary = run_experiment(point.config, tmp_path / f"alone-{point.index}", plots=False)
        except InputError as exc:
            assert row["fault_kind"] == type(exc).__name__
            assert row["fault_reason"] == str(exc)
            assert "start error" in row["fault_reason"]
            continue
        s = summary.summary
        assert row["completed"] == s["completed"]
        assert pd.isna(row["fault_kind"]) == (s["fault"] is None)
        if s["fault"] is not None:
            assert row["fault_kind"] == s["fault"]["kind"] == "BarrierViolation"
            assert row["fault_time_s"] == s["fault"]["time_s"]
        for axis, value in zip("xy", s["max_abs_ep_over_km"], strict=True):
            assert row[f"max_abs_ep_over_km.{axis}"] == value
        assert row["max_abs_ep_over_km.max"] == max(s["max_abs_ep_over_km"])
        assert _same(row["rms_epT_last10s"], s["rms_epT_last10s"])
        assert _same(row["max_abs_tau.max"], max(s["max_abs_tau"]))
        for name, value in zip(s["zeta_j_names"], s["zeta_j_final"], strict=True):
            assert row[f"zeta_j_final.{name}"] == value
        for name, value in zip(s["zeta_y_names"], s["zeta_y_final"], strict=True):
            assert row[f"zeta_y_final.{name}"] == value
    # The run folders: series kept, row.json last, the same key as the row.
    folder = run_folder(result.folder, spec.points[0].key)
    assert {"summary.json", "timeseries.npz", "row.json", "config.resolved.yaml"} <= {
        p.name for p in folder.iterdir()
    }
    provenance = json.loads((folder / "summary.json").read_text())["provenance"]
    assert provenance["config_sha256"][:16] == spec.points[0].key  # one hash rule
    assert (
        "start error" in (run_folder(result.folder, spec.points[1].key) / "error.txt").read_text()
    )
    # The table on disk, as Parquet and CSV, is the table returned.
    on_disk = load_table(result.folder)
    pd.testing.assert_frame_equal(on_disk, table, check_dtype=False)
    csv = pd.read_csv(result.folder / "results.csv")
    assert list(csv["config_hash"]) == list(table["config_hash"])


def test_the_process_pool_gives_the_serial_rows_and_summaries_only_keeps_no_series(tmp_path):
    spec = short_spec({"grid": {"delay.T": [0.0, 0.45, 0.9]}, "seeds": 2})
    serial = run_sweep(spec, tmp_path / "serial", engine="serial", figures=False)
    pooled = run_sweep(
        spec, tmp_path / "pool", engine="process", workers=2, figures=False,
        series=False,
    )  # fmt: skip
    columns = [c for c in serial.table.columns if c not in TIMING]
    pd.testing.assert_frame_equal(pooled.table[columns], serial.table[columns])
    assert len(pooled.table) == 6 and pooled.failed == 0
    names = {p.name for p in run_folder(pooled.folder, spec.points[0].key).iterdir()}
    assert "summary.json" in names
    assert not names & {"timeseries.npz", "timeseries.csv", "timeseries.parquet"}


def test_equal_points_are_one_run_and_a_finished_sweep_is_not_run_again(tmp_path):
    spec = short_spec({"grid": {"delay.T": [0.45, 0.45, 0.0]}})
    assert len({p.key for p in spec.points}) == 2
    first = run_sweep(spec, tmp_path / "s", engine="serial", figures=False)
    assert len(first.table) == 2 and first.made == 2
    again = run_sweep(spec, tmp_path / "s", engine="serial", figures=False)
    assert (again.made, again.skipped) == (0, 2)
    pd.testing.assert_frame_equal(again.table, first.table)


def test_a_folder_held_by_a_live_sweep_is_refused(tmp_path):
    folder = tmp_path / "held"
    folder.mkdir()
    spec = short_spec({"grid": {"delay.T": [0.0]}})
    with lock_folder(folder), pytest.raises(OutputPathError, match="in use"):
        run_sweep(spec, folder, engine="serial", figures=False)
    assert run_sweep(spec, folder, engine="serial", figures=False).made == 1


def _rows(folder: Path) -> list[Path]:
    return list(folder.glob("runs/*/row.json"))


def _wait_for_rows(folder: Path, count: int, process: subprocess.Popen, timeout: float = 600):
    deadline = time.monotonic() + timeout
    while len(_rows(folder)) < count:
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < deadline, "the sweep made no progress"
        time.sleep(0.01)


def _start(args: list[str]) -> subprocess.Popen:
    return subprocess.Popen(
        cli(*args), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True, env=dict(os.environ, MPLBACKEND="Agg"),
    )  # fmt: skip


GRID = ["--grid", "delay.T=0,0.1,0.2,0.3,0.4,0.5", "--seeds", "2", "--set",
        "simulation.duration=1.5", "--no-figures"]  # fmt: skip


@pytest.mark.parametrize("how", [signal.SIGKILL, signal.SIGTERM])
def test_a_killed_or_terminated_sweep_resumes_with_no_duplicate_and_no_missing_row(tmp_path, how):
    out = tmp_path / "sweep"
    process = _start(["sweep", str(PLANAR), *GRID, "--engine", "serial", "--out", str(out)])
    _wait_for_rows(out, 2, process)
    process.send_signal(how)
    _, stderr = process.communicate(timeout=60)
    finished = len(_rows(out))
    assert 2 <= finished < 12, "the sweep ended before the signal: make the runs longer"
    if how == signal.SIGTERM:
        assert process.returncode == 143, stderr
        assert "sweep interrupted by SIGTERM" in stderr
        assert len(load_table(out)) == finished  # the table of what finished was written
    else:
        assert process.returncode == -signal.SIGKILL  # nothing could be written: the lock stays
    for row in _rows(out):
        json.loads(row.read_text())  # every row whole
    spec = SweepSpec.from_file(
        PLANAR, ["simulation.duration=1.5"],
        {"grid": {"delay.T": [0, 0.1, 0.2, 0.3, 0.4, 0.5]}, "seeds": 2},
    )  # fmt: skip
    resumed = run_sweep(spec, out, engine="serial", figures=False)
    assert resumed.skipped == finished and resumed.made == 12 - finished
    table = resumed.table
    assert len(table) == 12 and table["config_hash"].is_unique
    assert set(table["config_hash"]) == {p.key for p in spec.points}
    assert (table["status"] == "completed").all()


def _process_table() -> dict[int, tuple[int, str]]:
    """Every process on the machine: pid -> (parent pid, full command line), read from /proc."""
    table = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            command = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:  # it ended while we looked
            continue
        parent = int(stat.rsplit(")", 1)[1].split()[1])  # the name in parentheses may hold spaces
        table[int(entry.name)] = (parent, command)
    return table


def _pool_workers(pid: int, process: subprocess.Popen, timeout: float = 60) -> list[int]:
    """The process pool's workers: children of the fork server, itself a child of the sweep.

    Polled: a worker that has just been forked, or replaced, may not be listed on the first look.
    """
    deadline = time.monotonic() + timeout
    while True:
        table = _process_table()
        servers = {p for p, (parent, command) in table.items()
                   if parent == pid and "forkserver" in command}  # fmt: skip
        workers = [p for p, (parent, _) in table.items() if parent in servers]
        if workers:
            return workers
        assert process.poll() is None, process.communicate()
        children = {p: c for p, (parent, c) in table.items() if parent == pid}
        assert time.monotonic() < deadline, f"no worker process found; children: {children}"
        time.sleep(0.05)


@pytest.mark.parametrize("engine", ["process", "batched"])  # batched: a worker dies with a batch
def test_a_killed_worker_does_not_lose_its_run(tmp_path, engine):
    out = tmp_path / "sweep"
    process = _start(["sweep", str(PLANAR), *GRID, "--workers", "2", "--engine", engine,
                      "--out", str(out)])  # fmt: skip
    _wait_for_rows(out, 1, process)
    workers = _pool_workers(process.pid, process)
    os.kill(workers[0], signal.SIGKILL)
    stdout, stderr = process.communicate(timeout=180)
    assert process.returncode == 0, stdout + stderr
    table = load_table(out)
    assert len(table) == 12 and table["config_hash"].is_unique
    assert (table["status"] == "completed").all()


def test_concurrent_sweeps_into_distinct_folders_never_collide(tmp_path):
    grid = ["--grid", "delay.T=0,0.3,0.6", "--set", "simulation.duration=0.5", "--no-figures",
            "--engine", "serial"]  # fmt: skip
    first = _start(["sweep", str(PLANAR), *grid, "--out", str(tmp_path / "a")])
    second = _start(["sweep", str(PLANAR), *grid, "--seeds", "2", "--out", str(tmp_path / "b")])
    _wait_for_rows(tmp_path / "a", 1, first)
    same = subprocess.run(
        cli("sweep", str(PLANAR), *grid, "--out", str(tmp_path / "a")),
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    for process in (first, second):
        stdout, stderr = process.communicate(timeout=120)
        assert process.returncode == 0, stdout + stderr
    if same.returncode != 0:  # it ran while the first held the folder
        assert same.returncode == 2 and "in use" in same.stderr, same.stderr
    a, b = load_table(tmp_path / "a"), load_table(tmp_path / "b")
    assert len(a) == 3 and len(b) == 6
    assert set(a["config_hash"]) < set(b["config_hash"])  # seed 0 of b is a's run
    for table, folder in ((a, tmp_path / "a"), (b, tmp_path / "b")):
        for _, row in table.iterrows():
            summary = json.loads((folder / row["run_dir"] / "summary.json").read_text())
            assert _same(row["rms_epT_last10s"], summary["rms_epT_last10s"])
            assert math.isclose(summary["simulated_s"], 0.5)


def test_the_command_writes_table_and_figures_and_says_when_runs_failed(tmp_path, capsys):
    from safesync.cli import main

    out = tmp_path / "cli"
    status = main([
        "sweep", str(PLANAR), "--grid", "controller.k_r=0.1,1e5", "--grid",
        "delay.T=linspace(0, 0.9, 3)", "--set", "simulation.duration=0.3", "--set", UNLIMITED,
        "--engine", "serial",
        "--out", str(out), "--quiet",
    ])  # fmt: skip
    printed = capsys.readouterr().out
    assert status == 1 and "3 did not complete" in printed, printed
    table = load_table(out)
    assert list(table["delay.T"].unique()) == [0.0, 0.45, 0.9]
    figures = {p.name for p in (out / "figures").iterdir()}
    assert "rms_epT_last10s__vs__delay.T.png" in figures
    assert "max_abs_ep_over_km.max__heatmap.png" in figures
    assert (out / "sweep.json").is_file() and (out / "results.csv").is_file()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--grid", "delay.T"], "--grid delay.T: expected KEY.PATH=VALUES"),
        (["--grid", "delay.T=linspace(0,1,x)"], "linspace(start, stop, num) needs"),
        (["--grid", "delay.T=0,-1"], "sweep point 1 (delay.T=-1, seed 0): delay.T=-1: must be"),
        (["--random", "controller.k1=0:1"], "sweep.random: needs sweep.samples"),
        (["--random", "controller.k1=2:1", "--samples", "3"], "high must be > low"),
        (["--grid", "simulaton.duration=1"], "did you mean 'simulation'"),
    ],
)
def test_bad_sweep_flags_exit_2_with_the_flag_named(args, message, tmp_path, capsys):
    from safesync.cli import main

    assert main(["sweep", str(PLANAR), *args, "--out", str(tmp_path / "x"), "--quiet"]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "x").exists()  # nothing is run, nothing is written


def _outlive_sigterm(seconds: float) -> int:
    """A pool task that survives SIGTERM, as a worker whose run turns it into an interruption."""
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    time.sleep(seconds)
    return os.getpid()


def test_a_stopped_pool_leaves_no_worker_alive_even_one_that_survives_sigterm():
    import concurrent.futures as cf
    import multiprocessing

    from safesync.sweep.engines import running_processes, terminate_pool

    pool = cf.ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("fork"))
    future = pool.submit(_outlive_sigterm, 60.0)
    deadline = time.monotonic() + 30
    while not future.running():
        assert time.monotonic() < deadline
        time.sleep(0.01)
    time.sleep(0.2)  # the task has ignored SIGTERM; the other worker waits for work
    processes = list(pool._processes.values())
    assert len(processes) == 2
    started = time.monotonic()
    terminate_pool(pool, grace_seconds=0.5)
    assert running_processes(processes) == []  # every worker's sentinel says it ended
    assert time.monotonic() - started < 5.0


def test_the_fork_servers_warm_up_runs_each_loop_and_starts_no_thread(tmp_path, monkeypatch):
    """The warm-up the fork server imports makes its runs and leaves the process with the
    threads its imports made (a thread pool started before a fork would be unsafe in the
    workers: numba's, or jemalloc's background thread, which pyarrow starts)."""
    script = (
        "import os, tempfile\n"
        "import safesync.sweep.tasks, safesync.experiment.runner\n"
        "threads = len(os.listdir('/proc/self/task'))\n"
        "from safesync.sweep import worker_warm_up\n"
        "print(threads, len(os.listdir('/proc/self/task')), worker_warm_up.warm_up(),"
        " sorted(os.listdir(tempfile.gettempdir())))\n"
    )
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=300, check=True)  # fmt: skip
    before, after, completed, left = done.stdout.split(maxsplit=3)
    assert after == before and completed == "True"
    assert left.strip() == "[]"  # the temporary folders are gone
    from safesync.sweep import engines, worker_warm_up

    assert "safesync.sweep.worker_warm_up" in engines.WORKER_PRELOAD
    monkeypatch.setattr(worker_warm_up, "WARM_UP_EXPERIMENTS", ("no_such_experiment",))
    assert worker_warm_up.warm_up() is False  # skipped, not raised


_FROM_STDIN = """
from safesync.exceptions import InputError
from safesync.sweep import SweepSpec, run_sweep
grid = {{"grid": {{"delay.T": [0.1, 0.2]}}}}
spec = SweepSpec.from_file({config!r}, ["simulation.duration=0.05"], grid)
for engine in ("process", "batched"):
    try:
        run_sweep(spec, {out!r} + engine, engine=engine, workers=2, figures=False)
    except InputError as exc:
        print(engine, "refused:", exc)
"""


def test_a_pool_sweep_from_a_script_on_stdin_is_refused_with_what_to_do(tmp_path):
    script = _FROM_STDIN.format(config=str(PLANAR), out=str(tmp_path / "sweep-"))
    done = subprocess.run(
        [sys.executable, "-"], input=script, capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert [line.split(" refused: ")[0] for line in lines] == ["process", "batched"], lines
    assert all("'<stdin>' is not a file" in line and "'serial'" in line for line in lines)
