"""Nothing lost: signals, run-folder ownership (manifest, lock, atomic default names, umask),
unusable and full output paths. Real signals and real concurrent processes: the CLI is launched
with ``subprocess.Popen(..., start_new_session=True)`` (a shell background job would ignore
SIGINT)."""

from __future__ import annotations

import contextlib
import importlib
import json
import os
import re
import resource
import signal
import stat
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from safesync.exceptions import OutputPathError
from safesync.experiment import runner
from safesync.experiment.runner import run_experiment
from safesync.results import plots
from safesync.results.run_folder import (
    LOCK_NAME,
    MANIFEST_NAME,
    claim_run_folder,
    this_process,
)
from safesync.settings import load_experiment

ROOT = Path(__file__).resolve().parents[1]
TUNED = ROOT / "configs" / "paper_planar2dof_tuned.yaml"
CLI = [sys.executable, "-c", "import sys; from safesync.cli.app import main; sys.exit(main())"]
SHORT = ["--set", "simulation.duration=1"]


def cli(argv: list[str]) -> int:
    return importlib.import_module("safesync.cli.app").main(argv)


def launch(args: list[str], cwd: Path, **kwargs) -> subprocess.Popen:
    return subprocess.Popen(
        [*CLI, *args],
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        **kwargs,
    )


def wait_until_in_the_loop(process: subprocess.Popen, timeout: float = 120.0) -> None:
    """Reads stderr until the progress reports 10 % (the loop is running)."""
    deadline = time.monotonic() + timeout
    assert process.stderr is not None
    while time.monotonic() < deadline:
        line = process.stderr.readline()
        if re.search(r": simulating +10%", line):  # safesync.cli.progress.ProgressBar
            return
        if not line and process.poll() is not None:
            raise AssertionError(f"process ended with {process.returncode} before its loop")
    process.kill()
    raise AssertionError("the run did not reach its loop in time")


def leftovers(folder: Path) -> list[str]:
    return [p.name for p in folder.rglob("*") if p.name.endswith(".tmp") or p.name == LOCK_NAME]


# --------------------------------------------------------------------------- signals


def test_sigint_sigterm_sighup_in_the_loop_keep_series_and_summary(tmp_path: Path):
    """Three runs at once, each sent one signal in its loop: exit 130 / 143 / 129, a summary
    naming the signal, the series up to that moment, no figures, no lock left. While the
    SIGTERM run holds its folder, a second run with --overwrite on it is refused."""
    # 1000 s with a 4 kHz plant: over a minute of wall time for three runs on two cores, so none
    # finishes before its signal (at the config's 1 kHz plant a fast machine finished the 900 s
    # after the 10 % mark before the intruder's refusal and the signals: completed, exit 130
    # from the figures).
    long = ["--set", "simulation.duration=1000", "--set", "simulation.plant_rate=4000"]
    runs = {}
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        out = tmp_path / sig.name
        runs[sig] = (out, launch(["run", str(TUNED), "--out", str(out), *long], tmp_path))
    try:
        for _, process in runs.values():
            wait_until_in_the_loop(process)
        held, _ = runs[signal.SIGTERM]
        intruder = subprocess.run(
            [*CLI, "run", str(TUNED), "--out", str(held), "--overwrite", *SHORT, "--quiet"],
            capture_output=True, text=True, timeout=120, cwd=tmp_path,
        )
        for sig, (_, process) in runs.items():
            process.send_signal(sig)
        codes = {sig: process.wait(timeout=60) for sig, (_, process) in runs.items()}
    finally:
        for _, process in runs.values():
            if process.poll() is None:
                process.kill()
    assert intruder.returncode == 2
    assert "in use by a running experiment" in intruder.stderr
    assert f"pid {runs[signal.SIGTERM][1].pid}" in intruder.stderr
    assert "Traceback" not in intruder.stderr
    assert codes == {signal.SIGINT: 130, signal.SIGTERM: 143, signal.SIGHUP: 129}
    for sig, (out, process) in runs.items():
        assert "Traceback" not in process.stderr.read()
        summary = json.loads((out / "summary.json").read_text())
        assert summary["completed"] is False
        assert summary["fault"]["kind"] == "interrupted"
        assert sig.name in summary["fault"]["reason"]
        assert summary["interruption"] == {
            "signal": sig.name, "signal_number": int(sig), "during": "simulation",
            "exit_status": 128 + int(sig),
        }
        series = np.load(out / "timeseries.npz")
        steps = series["t"].shape[0]
        assert steps > 10_000  # past the 10 % mark of a 1000 s run at 100 Hz
        # The last tick recorded is the one before the tick the signal cut short (or it).
        assert 0 <= summary["fault"]["time_s"] - series["t"][-1] <= 0.01 + 1e-9
        assert all(series[name].shape[0] == steps for name in series.files)
        assert np.isfinite(series["tau"]).all()
        csv_rows = (out / "timeseries.csv").read_text().count("\n") - 1
        assert csv_rows == steps
        assert not (out / "figures").exists()
        assert leftovers(out) == []
        manifest = json.loads((out / MANIFEST_NAME).read_text())
        assert set(manifest["files"]) == {
            "config.resolved.yaml", "summary.json", "timeseries.npz", "timeseries.parquet",
            "timeseries.csv"}


def _send_during(
    monkeypatch, function_name: str, sig: signal.Signals, module: object = runner
) -> None:
    """Makes module.<function_name> (default the runner's) deliver a real signal to this
    process halfway through."""
    original = getattr(module, function_name)

    def interrupted(*args, **kwargs):
        os.kill(os.getpid(), sig)
        return original(*args, **kwargs)

    monkeypatch.setattr(module, function_name, interrupted)


def test_sigterm_while_plotting_keeps_summary_and_series(tmp_path: Path, monkeypatch):
    """A real SIGTERM delivered as the figures start: the summary (already written) is
    rewritten naming the interruption; the series are complete; exit status 143."""
    before = signal.getsignal(signal.SIGTERM)
    # The runner imports the figures' module when it draws them (matplotlib is not imported
    # at start-up): its write_figures is looked up there at that moment.
    _send_during(monkeypatch, "write_figures", signal.SIGTERM, module=plots)
    out = tmp_path / "plotting"
    assert cli(["run", str(TUNED), "--out", str(out), "--set", "simulation.duration=2",
                "--quiet"]) == 143
    summary = json.loads((out / "summary.json").read_text())
    assert summary["completed"] is True and summary["fault"] is None  # the simulation ended
    assert summary["interruption"]["signal"] == "SIGTERM"
    assert summary["interruption"]["during"] == "figures"
    assert "figures" not in summary
    assert np.load(out / "timeseries.npz")["t"].shape == (201,)
    assert leftovers(out) == []
    assert signal.getsignal(signal.SIGTERM) is before  # the handler is restored


def test_sighup_while_writing_the_series_is_held_until_they_are_written(tmp_path, monkeypatch):
    _send_during(monkeypatch, "_write_results", signal.SIGHUP)
    out = tmp_path / "writing"
    assert cli(["run", str(TUNED), "--out", str(out), "--set", "simulation.duration=2",
                "--quiet"]) == 129
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interruption"]["during"] == "writing"
    assert summary["completed"] is True
    series = np.load(out / "timeseries.npz")
    assert series["t"].shape == (201,)
    assert (out / "timeseries.csv").read_text().count("\n") == 202
    assert not (out / "figures").exists()


# --------------------------------------------------------------------------- ownership


def test_overwrite_removes_only_the_runs_own_files(tmp_path: Path):
    folder = tmp_path / "reused"
    cfg = load_experiment(TUNED, ["simulation.duration=1"])
    first = run_experiment(cfg, folder, overwrite=False, plots=True)
    manifest = json.loads((folder / MANIFEST_NAME).read_text())
    assert set(manifest["files"]) >= {"summary.json", "timeseries.npz", "config.resolved.yaml"}
    assert {f"figures/{name}" for name in first.summary["figures"]} <= set(manifest["files"])
    assert manifest["folders"] == ["figures"]
    (folder / "figures" / "mine.png").write_bytes(b"the user's own figure")
    (folder / "notes.txt").write_text("precious")
    run_experiment(cfg, folder, overwrite=True, plots=False)
    assert (folder / "figures" / "mine.png").read_bytes() == b"the user's own figure"
    assert (folder / "notes.txt").read_text() == "precious"
    assert sorted(p.name for p in (folder / "figures").iterdir()) == ["mine.png"]
    assert json.loads((folder / MANIFEST_NAME).read_text())["folders"] == []
    # A figures folder that a run created is removed with its figures (once empty).
    (folder / "figures" / "mine.png").unlink()
    (folder / "figures").rmdir()
    run_experiment(cfg, folder, overwrite=True, plots=True)
    run_experiment(cfg, folder, overwrite=True, plots=False)
    assert not (folder / "figures").exists()


def test_overwrite_never_follows_a_symbolic_link(tmp_path: Path):
    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / "fig1a_errors.png").write_bytes(b"someone else's")
    (outside / "secret.txt").write_text("keep")
    folder = tmp_path / "linked"
    folder.mkdir()
    (folder / "figures").symlink_to(outside, target_is_directory=True)
    (folder / "data").symlink_to(outside / "secret.txt")
    (folder / MANIFEST_NAME).write_text(json.dumps({
        "files": ["figures/fig1a_errors.png", "data", "../outside/secret.txt", "/etc/hostname"],
        "folders": ["figures"],
    }))
    cfg = load_experiment(TUNED, ["simulation.duration=1"])
    with pytest.raises(OutputPathError, match="symbolic link"):
        run_experiment(cfg, folder, overwrite=True, plots=True)
    (folder / "figures").unlink()
    run_experiment(cfg, folder, overwrite=True, plots=False)  # removes what it may: nothing
    assert (outside / "fig1a_errors.png").read_bytes() == b"someone else's"
    assert (outside / "secret.txt").read_text() == "keep"
    assert (folder / "data").is_symlink()


def test_a_live_lock_is_refused_and_a_stale_lock_taken_over(tmp_path: Path):
    folder = tmp_path / "locked"
    folder.mkdir()
    me = this_process()
    (folder / LOCK_NAME).write_text(json.dumps(me._asdict()))
    with pytest.raises(OutputPathError, match=f"pid {me.pid}"):
        claim_run_folder(folder, explicit=True, overwrite=True)
    assert json.loads((folder / LOCK_NAME).read_text())["pid"] == me.pid  # left alone
    # The same pid with another start time: the pid was reused, the lock is stale.
    (folder / LOCK_NAME).write_text(json.dumps({**me._asdict(), "started": -1}))
    claim_run_folder(folder, explicit=True, overwrite=True).release()
    # A process that has exited.
    gone = subprocess.Popen(["true"])
    gone.wait()
    (folder / LOCK_NAME).write_text(json.dumps({"pid": gone.pid, "host": me.host,
                                                "started": None}))
    claimed = claim_run_folder(folder, explicit=True, overwrite=True)
    assert json.loads((folder / LOCK_NAME).read_text())["pid"] == os.getpid()
    claimed.release()
    assert not (folder / LOCK_NAME).exists()


def test_concurrent_runs_with_the_default_folder_get_one_folder_each(tmp_path: Path):
    """Four runs started at once, the same name, no --out: four folders, each consistent
    (its config, series and summary are of the same run)."""
    durations = (1.0, 1.1, 1.2, 1.3)
    processes = [
        launch(["run", str(TUNED), "--set", f"simulation.duration={d}", "--no-plots", "--quiet"],
               tmp_path)
        for d in durations
    ]
    try:
        codes = [p.wait(timeout=180) for p in processes]
    finally:
        for p in processes:
            if p.poll() is None:
                p.kill()
    assert codes == [0, 0, 0, 0]
    folders = sorted((tmp_path / "runs").iterdir())
    assert [f.name for f in folders] == [
        "paper_planar2dof_tuned", "paper_planar2dof_tuned-2", "paper_planar2dof_tuned-3",
        "paper_planar2dof_tuned-4"]
    seen = set()
    for folder in folders:
        duration = yaml.safe_load((folder / "config.resolved.yaml").read_text())["simulation"][
            "duration"]
        series = np.load(folder / "timeseries.npz")
        assert series["t"].shape == (round(duration * 100) + 1,)
        assert json.loads((folder / "summary.json").read_text())["completed"] is True
        assert leftovers(folder) == []
        seen.add(duration)
    assert seen == set(durations)


@pytest.mark.parametrize("umask", [0o022, 0o027, 0o002])
def test_files_honour_the_umask(tmp_path: Path, umask: int):
    cfg = load_experiment(TUNED, ["simulation.duration=0.5"])
    previous = os.umask(umask)
    try:
        run_experiment(cfg, tmp_path / "modes", plots=False)
    finally:
        os.umask(previous)
    modes = {p.name: stat.S_IMODE(p.stat().st_mode) for p in (tmp_path / "modes").iterdir()}
    assert modes and set(modes.values()) == {0o666 & ~umask}, modes


# --------------------------------------------------------------------------- output paths


def test_unusable_out_paths_are_one_line_errors_before_anything_runs(tmp_path: Path, capsys):
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    for out, expected in ((a_file, "is a file"), (a_file / "below", "is a file")):
        start = time.perf_counter()
        assert cli(["run", str(TUNED), "--out", str(out), *SHORT, "--quiet"]) == 2
        err = capsys.readouterr().err
        assert expected in err and str(out) in err and len(err.strip().splitlines()) == 1
        assert time.perf_counter() - start < 5.0  # refused before the assembly compiles
    assert a_file.read_text() == "x"


@contextlib.contextmanager
def small_tmpfs(options: str):
    """A tmpfs mounted for the test (needs root with mount rights; else the test is skipped)."""
    point = Path(tempfile.mkdtemp(prefix="safesync-tmpfs-"))
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(point)],
                          capture_output=True, text=True)
    if done.returncode != 0:
        point.rmdir()
        pytest.skip(f"cannot mount a tmpfs here ({done.stderr.strip() or 'not root'})")
    try:
        yield point
    finally:
        subprocess.run(["umount", str(point)], check=True)
        point.rmdir()


def test_a_read_only_out_folder_is_a_one_line_error(capsys):
    """A read-only tmpfs (file modes would not stop root)."""
    with small_tmpfs("ro,size=64k") as read_only:
        out = read_only / "run"
        assert cli(["run", str(TUNED), "--out", str(out), *SHORT, "--quiet"]) == 2
        err = capsys.readouterr().err
        assert f"run folder {out} cannot be written: {read_only} is read-only" in err
        assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_a_disk_that_fills_after_the_simulation_still_leaves_the_summary(capsys):
    """A 64 kB tmpfs: config, manifest and summary fit, the 2 s series (about 60 kB of NPZ)
    do not: one line naming the file, exit 3, the summary saying why, no temporary files."""
    with small_tmpfs("size=64k") as disk:
        out = disk / "run"
        assert cli(["run", str(TUNED), "--out", str(out), "--set", "simulation.duration=2",
                    "--quiet"]) == 3
        err = capsys.readouterr().err.strip().splitlines()
        assert err == [f"safesync run: error: cannot write {out / 'timeseries.npz'}: "
                       "no space left on the device"]
        summary = json.loads((out / "summary.json").read_text())
        assert summary["completed"] is True
        assert "no space left" in summary["output_error"]
        assert leftovers(out) == []


def _limit_file_size(limit: int):
    def preexec() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # writes then fail with EFBIG
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return preexec


def test_a_file_size_limit_after_the_simulation_still_leaves_the_summary(tmp_path: Path):
    """RLIMIT_FSIZE of 20 kB: the summary (about 2 kB) fits, the 2 s series (about 60 kB of NPZ)
    do not. One line naming the file, exit 3, no temporary files left."""
    out = tmp_path / "full"
    done = subprocess.run(
        [*CLI, "run", str(TUNED), "--out", str(out), "--set", "simulation.duration=2",
         "--quiet"],
        capture_output=True, text=True, timeout=120, cwd=tmp_path,
        preexec_fn=_limit_file_size(20_000),
    )
    assert done.returncode == 3, done.stderr
    assert "Traceback" not in done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and str(out / "timeseries.npz") in lines[0]
    assert "file too large" in lines[0]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["completed"] is True
    assert str(out / "timeseries.npz") in summary["output_error"]
    assert leftovers(out) == []
    assert not (out / "timeseries.npz").exists()
