"""`safesync sweep` as a new user tries it (issue 16, item 2): every bad input is a one-line
typed error with exit 2 naming the option or key, nothing already written is lost, a sweep
stopped by a signal resumes to the full table, and no worker outlives the main process."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import pytest

from safesync.exceptions import ConfigError, InputError, OutputPathError
from safesync.settings.sweep_rules import MAX_SWEEP_RUNS
from safesync.sweep import SweepSpec, load_table, run_sweep
from safesync.sweep.engines import Engine
from safesync.sweep.sweep_folder import MARKER_NAME

ROOT = Path(__file__).resolve().parents[1]
PLANAR = ROOT / "configs" / "paper_planar2dof_tuned.yaml"
SHORT = ["--set", "simulation.duration=0.2", "--no-figures", "--quiet"]


def sweep_cli(*args: str) -> tuple[int, str, str]:
    """``safesync sweep PLANAR ARGS`` in this process: (status, stdout, stderr)."""
    from safesync.cli import main

    with contextlib.redirect_stdout(out := _Text()), contextlib.redirect_stderr(err := _Text()):
        status = main(["sweep", str(PLANAR), *args])
    return status, out.getvalue(), err.getvalue()


class _Text(list):
    def write(self, text: str) -> int:
        self.append(text)
        return len(text)

    def flush(self) -> None:
        pass

    def getvalue(self) -> str:
        return "".join(self)


def one_line_error(err: str, *expected: str) -> None:
    lines = [line for line in err.strip().splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("safesync sweep: error: "), err
    assert "Traceback" not in err
    for text in expected:
        assert text in lines[0], err


def snapshot(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` (relative path -> bytes)."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def cli_command(*args: str) -> list[str]:
    return [sys.executable, "-c", "import sys; from safesync.cli import main; sys.exit(main())",
            *args]  # fmt: skip


def start(args: list[str]) -> subprocess.Popen:
    return subprocess.Popen(
        cli_command(*args), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True, env=dict(os.environ, MPLBACKEND="Agg"),
    )  # fmt: skip


def rows(folder: Path) -> set[str]:
    return {p.parent.name for p in folder.glob("runs/*/row.json")}


def wait_for_rows(folder: Path, count: int, process: subprocess.Popen, timeout: float = 900):
    """Waits for ``count`` rows (a liveness bound, not a speed test: a loaded 2-core machine
    makes the first rows of these sweeps in minutes); on failure the sweep's process group is
    killed, so no sweep outlives its test."""
    deadline = time.monotonic() + timeout
    while len(rows(folder)) < count:
        if process.poll() is not None or time.monotonic() > deadline:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(process.pid, signal.SIGKILL)
            stdout, stderr = process.communicate()
            pytest.fail(f"the sweep made no row (exit {process.returncode}): {stdout}{stderr}")
        time.sleep(0.02)


# ------------------------------------------------------------------------------ --out


def test_an_out_that_is_a_file_or_under_a_file_is_one_line_and_the_file_is_kept(tmp_path):
    a_file = tmp_path / "notes.txt"
    a_file.write_text("mine")
    for out, expected in ((a_file, "is a file, not a folder"), (a_file / "below", "is a file")):
        status, _, err = sweep_cli("--grid", "delay.T=0", "--out", str(out), *SHORT)
        assert status == 2
        one_line_error(err, f"sweep folder {out}", expected)
    assert a_file.read_text() == "mine"


@contextlib.contextmanager
def read_only_tmpfs():
    """A read-only tmpfs (file modes would not stop root; needs mount rights, else skipped)."""
    point = Path(tempfile.mkdtemp(prefix="safesync-ro-"))
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=64k", "tmpfs", str(point)],
                          capture_output=True, text=True)  # fmt: skip
    if done.returncode != 0:
        point.rmdir()
        pytest.skip(f"cannot mount a tmpfs here ({done.stderr.strip() or 'not root'})")
    try:
        yield point
    finally:
        subprocess.run(["umount", str(point)], check=True)
        point.rmdir()


def test_a_read_only_out_is_one_line():
    with read_only_tmpfs() as read_only:
        out = read_only / "sweep"
        status, _, err = sweep_cli("--grid", "delay.T=0", "--out", str(out), *SHORT)
        assert status == 2
        one_line_error(err, f"sweep folder {out} cannot be written: {read_only} is read-only")


def test_a_folder_with_the_users_own_results_is_never_written_into(tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "results.csv").write_text("a,b\n1,2\n")
    (out / "sweep.json").write_text('{"my": "notes"}')
    before = snapshot(out)
    status, _, err = sweep_cli("--grid", "delay.T=0", "--out", str(out), *SHORT)
    assert status == 2
    one_line_error(err, f"sweep folder {out}", "results.csv, sweep.json", MARKER_NAME)
    assert snapshot(out) == before and sorted(p.name for p in out.iterdir()) == [
        "results.csv", "sweep.json"
    ]  # fmt: skip
    spec = SweepSpec.from_file(PLANAR, ["simulation.duration=0.2"], {"grid": {"delay.T": [0.0]}})
    with pytest.raises(OutputPathError, match="did not write"):  # the API's door: the same
        run_sweep(spec, out, engine="serial", figures=False)
    assert snapshot(out) == before


def test_a_run_folder_does_not_become_a_sweep_folder(tmp_path):
    from safesync.cli import main

    run = tmp_path / "run"
    assert main(["run", str(PLANAR), "--out", str(run), "--set", "simulation.duration=0.2",
                 "--no-plots", "--quiet"]) == 0  # fmt: skip
    before = snapshot(run)
    status, _, err = sweep_cli("--grid", "delay.T=0", "--out", str(run), *SHORT)
    assert status == 2
    one_line_error(err, f"sweep folder {run} is the run folder of a safesync run", "summary.json")
    assert snapshot(run) == before


def test_an_empty_folder_is_adopted_and_marked(tmp_path):
    out = tmp_path / "empty"
    out.mkdir()
    spec = SweepSpec.from_file(PLANAR, ["simulation.duration=0.2"], {"grid": {"delay.T": [0.0]}})
    assert run_sweep(spec, out, engine="serial", figures=False).made == 1
    assert json.loads((out / MARKER_NAME).read_text())["made_by"] == "safesync sweep"


# ------------------------------------------------------------------------------ values


@pytest.mark.parametrize(
    ("door", "expected"),
    [
        (["--grid", "delay.T=0,.nan"], "sweep.grid.delay.T: [1]: must be a finite number, got nan"),
        (["--grid", "delay.T=0,.inf"], "sweep.grid.delay.T: [1]: must be a finite number, got inf"),
        (["--grid", "bounds.robot=[[1.1, -.inf]]"], "[0][1]: must be a finite number, got -inf"),
        (["--grid", "delay.T=linspace(0,inf,3)"], "sweep.grid.delay.T.stop: must be a finite"),
        (["--grid", "delay.T=linspace(nan,1,3)"], "sweep.grid.delay.T.start: must be a finite"),
        (["--random", "delay.T=0:nan", "--samples", "2"], "high: must be a finite number, got nan"),
        (["--grid", "delay.T=linspace(0,1e308,3)"], "are too far apart: the values overflow"),
        (["--set", "sweep.grid.delay.T=[0, .nan]"], "sweep.grid.delay.T=[0, .nan]: [1]: must"),
        (["--set", "sweep={grid: {delay.T: [.inf]}}"], "sweep.grid.delay.T: [0]: must be a finite"),
    ],
)
def test_nan_and_inf_in_a_grid_are_refused_at_every_door(door, expected, tmp_path):
    out = tmp_path / "x"
    status, _, err = sweep_cli(*door, "--out", str(out), *SHORT)
    assert status == 2 and expected in err and "Traceback" not in err, err
    assert not out.exists()


def test_nan_in_the_yaml_sweep_section_names_file_and_line(tmp_path):
    config = tmp_path / "nan.yaml"
    config.write_text(PLANAR.read_text() + "\nsweep:\n  grid:\n    delay.T: [0.0, .nan]\n")
    lines = config.read_text().splitlines()
    line = next(i for i, text in enumerate(lines, 1) if "delay.T: [0.0, .nan]" in text)
    with pytest.raises(ConfigError, match=rf"nan.yaml:{line}: sweep.grid.delay.T: \[1\]: must"):
        SweepSpec.from_file(config)
    with pytest.raises(ConfigError, match=r"sweep.grid.delay.T: \[0\]: must be a finite number"):
        SweepSpec.from_file(PLANAR, (), {"grid": {"delay.T": [float("nan")]}})  # the API


@pytest.mark.parametrize("workers", ["-1", "0"])
def test_workers_below_one_are_refused(workers, tmp_path):
    out = tmp_path / "x"
    status, _, err = sweep_cli("--grid", "delay.T=0", "--workers", workers, "--out", str(out),
                               *SHORT)  # fmt: skip
    assert status == 2
    one_line_error(err, "--workers: must be a whole number >= 1", f"got {workers}")
    assert not out.exists()
    spec = SweepSpec.from_file(PLANAR, ["simulation.duration=0.2"], {"grid": {"delay.T": [0.0]}})
    with pytest.raises(InputError, match="--workers: must be a whole number >= 1"):
        run_sweep(spec, out, workers=int(workers))
    assert not out.exists()


@pytest.mark.parametrize(
    ("address", "expected"),
    [
        ("localhost", "'localhost' has no port"),
        ("tcp://127.0.0.1", "'tcp://127.0.0.1' has no port"),
        ("tcp://127.0.0.1:", "has no port"),
        ("tcp://127.0.0.1:99999", "the port must be a number in 1..65535, got '99999'"),
        ("tcp://127.0.0.1:http", "the port must be a number in 1..65535, got 'http'"),
        ("ftp://127.0.0.1:21", "unknown scheme 'ftp'"),
        ("", "expected local or a scheduler address"),
    ],
)
def test_a_scheduler_address_without_a_port_is_refused(address, expected, tmp_path):
    out = tmp_path / "x"
    status, _, err = sweep_cli("--grid", "delay.T=0", "--scheduler", address, "--out", str(out),
                               *SHORT)  # fmt: skip
    assert status == 2
    one_line_error(err, "--scheduler: ", expected, "tcp://127.0.0.1:8786")
    assert not out.exists()


@pytest.mark.parametrize(
    ("door", "expected"),
    [
        (["--grid", "delay.T=linspace(0,1,1000000000)"],
         "num: 1,000,000,000 values is more than the 1,000,000 runs one sweep may hold"),
        (["--grid", "delay.T=0,0.1", "--seeds", "1000000000"],
         "2,000,000,000 runs (grid delay.T 2 x seeds 1,000,000,000) is more than"),
        (["--random", "delay.T=0:1", "--samples", "1000000000"],
         "1,000,000,000 runs (samples 1,000,000,000 x seeds 1)"),
        (["--grid", "delay.T=linspace(0,1,40000)", "--grid", "controller.k_r=linspace(1,2,25000)"],
         "1,000,000,000 runs (grid delay.T 40,000 x grid controller.k_r 25,000 x seeds 1)"),
        (["--set", "sweep.seeds=1000000000"], "1,000,000,000 runs (seeds 1,000,000,000)"),
    ],
)  # fmt: skip
def test_a_billion_runs_are_refused_before_anything_is_allocated(door, expected, tmp_path):
    out = tmp_path / "x"
    tracemalloc.start()
    try:
        status, _, err = sweep_cli(*door, "--out", str(out), *SHORT)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert status == 2 and expected in err and "Traceback" not in err, err
    assert peak < 200e6, f"{peak / 1e6:.0f} MB allocated before the refusal"
    assert not out.exists()
    assert MAX_SWEEP_RUNS == 1_000_000


class _FirstTaskOnly(Engine):
    """An engine that takes the first task it is given and stops (records what was made)."""

    def __init__(self, made: list[int]) -> None:
        self.made = made
        self.seen = 0

    def run(self, tasks):
        for _ in tasks:
            self.seen += 1
            self.made.append(self.made[0])
            return
        yield  # pragma: no cover - a generator


def test_a_million_points_stream_their_first_run_after_a_thousand_configs(tmp_path, monkeypatch):
    from safesync.sweep import points

    made = [0]
    original = points.point_config

    def counted(*args, **kwargs):
        made[0] += 1
        return original(*args, **kwargs)

    monkeypatch.setattr(points, "point_config", counted)
    spec = SweepSpec.from_file(
        PLANAR, ["simulation.duration=0.2"],
        {"grid": {"delay.T": {"start": 0.0, "stop": 0.5, "num": 1_000_000}}},
    )  # fmt: skip
    assert spec.count == 1_000_000 and len(spec.checked) == points.CHECKED_POINTS
    engine = _FirstTaskOnly(made)
    run_sweep(spec, tmp_path / "big", engine=engine, figures=False)
    assert engine.seen == 1
    assert made[1] == points.CHECKED_POINTS  # the first task came with no config made after
    listed = json.loads((tmp_path / "big" / "sweep.json").read_text())
    assert listed["point_count"] == 1_000_000 and len(listed["points"]) == points.CHECKED_POINTS


def test_a_later_invalid_point_is_an_error_row_and_the_others_run(tmp_path, monkeypatch):
    from safesync.sweep import runner

    monkeypatch.setattr(runner, "CHECKED_POINTS", 1)
    spec = SweepSpec.from_file(PLANAR, ["simulation.duration=0.2"],
                               {"grid": {"delay.T": [0.0, -1.0, 0.1]}})  # fmt: skip
    result = run_sweep(spec, tmp_path / "s", engine="serial", figures=False)
    assert list(result.table["status"]) == ["completed", "error", "completed"]
    bad = result.table.iloc[1]
    assert bad["fault_kind"] == "ConfigError" and "sweep point 1 (delay.T=-1.0" in bad["error"]
    assert (tmp_path / "s" / bad["run_dir"] / "error.txt").is_file()


# ------------------------------------------------------------------------------ again, resumed


def test_a_finished_sweep_run_again_has_nothing_to_run(tmp_path, monkeypatch):
    out = tmp_path / "s"
    args = ["--grid", "delay.T=0,0.1", "--engine", "process", "--workers", "2", "--out",
            str(out), *SHORT]  # fmt: skip
    assert sweep_cli(*args)[0] == 0
    table = load_table(out)
    from safesync.sweep import runner

    def no_engine(*_args, **_kwargs):
        raise AssertionError("an engine was started for a finished sweep")

    monkeypatch.setattr(runner, "make_engine", no_engine)
    status, out_text, err = sweep_cli(*args)
    assert status == 0, err
    assert "2 of 2 rows done, nothing to run" in out_text
    assert load_table(out).equals(table)


def test_a_damaged_run_folder_is_redone_and_the_damage_kept(tmp_path):
    out = tmp_path / "s"
    spec = SweepSpec.from_file(PLANAR, ["simulation.duration=0.2"],
                               {"grid": {"delay.T": [0.0, 0.1, 0.2]}})  # fmt: skip
    run_sweep(spec, out, engine="serial", figures=False)
    first, second = (out / "runs" / p.key for p in spec.points[:2])
    for child in first.iterdir():
        child.unlink()
    first.rmdir()
    first.write_text("a file where the run folder was")
    (second / "summary.json").unlink()
    again = run_sweep(spec, out, engine="serial", figures=False)
    assert (again.made, again.skipped) == (2, 1)
    assert len(again.table) == 3 and (again.table["status"] == "completed").all()
    kept = out / "runs" / f"{first.name}.damaged-1"
    assert kept.read_text() == "a file where the run folder was"
    assert (second / "row.json.damaged-1").is_file() and (second / "summary.json").is_file()


GRID = ["--grid", "delay.T=0,0.1,0.2,0.3,0.4,0.5", "--seeds", "2", "--set",
        "simulation.duration=1.5", "--no-figures"]  # fmt: skip


@pytest.mark.parametrize("engine", ["process"])  # batched: test_sweep_batched's interrupted test
def test_after_sigterm_the_resume_gives_the_full_table(tmp_path, engine):
    out = tmp_path / "sweep"
    process = start(["sweep", str(PLANAR), *GRID, "--engine", engine, "--workers", "2",
                     "--out", str(out)])  # fmt: skip
    wait_for_rows(out, 1, process)
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 143, stderr
    assert "Traceback" not in stderr and "sweep interrupted by SIGTERM" in stderr
    finished = rows(out)
    assert set(load_table(out)["config_hash"]) == finished  # the table of what finished
    resumed = subprocess.run(cli_command("sweep", str(PLANAR), *GRID, "--engine", engine,
                                         "--workers", "2", "--out", str(out), "--quiet"),
                             capture_output=True, text=True, timeout=600)  # fmt: skip
    assert resumed.returncode == 0, resumed.stderr
    table = load_table(out)
    assert len(table) == 12 and table["config_hash"].is_unique
    assert finished <= set(table["config_hash"])  # no finished run is missing
    assert (table["status"] == "completed").all()


def _children(pid: int) -> set[int]:
    """Every process descended from ``pid`` (read from /proc)."""
    parents = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            with contextlib.suppress(OSError):
                stat = (entry / "stat").read_text()
                parents[int(entry.name)] = int(stat.rsplit(")", 1)[1].split()[1])
    found, frontier = set(), {pid}
    while frontier:
        frontier = {p for p, parent in parents.items() if parent in frontier} - found
        found |= frontier
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def test_workers_end_when_the_main_process_is_killed(tmp_path):
    out = tmp_path / "sweep"
    process = start(["sweep", str(PLANAR), *GRID, "--engine", "process", "--workers", "2",
                     "--out", str(out)])  # fmt: skip
    wait_for_rows(out, 1, process)
    descendants = _children(process.pid)
    assert len(descendants) >= 3, descendants  # the fork server, its two workers, the tracker
    process.kill()
    process.wait()
    deadline = time.monotonic() + 60
    while (alive := {p for p in descendants if _alive(p)}) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not alive, f"processes of the killed sweep still running: {alive}"
    resumed = subprocess.run(cli_command("sweep", str(PLANAR), *GRID, "--engine", "serial",
                                         "--out", str(out), "--quiet"),
                             capture_output=True, text=True, timeout=600)  # fmt: skip
    assert resumed.returncode == 0, resumed.stderr
    assert len(load_table(out)) == 12
