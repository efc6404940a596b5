"""``safesync animate`` as hardened as ``run`` (issue 16): every bad input a one-line error with
exit 2, an unwritable file exit 3, an interruption 128 + the signal, and nothing half-written.

Each case was a traceback before (``AxisError`` for an NPZ-only run folder, ``OverflowError``
for ``--fps 1e-9``, ``IsADirectoryError`` / ``NotADirectoryError`` for the output, a traceback
and a stray temporary file for SIGINT while writing a GIF).
"""

from __future__ import annotations

import importlib
import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from safesync.experiment.runner import run_experiment
from safesync.settings import load_experiment
from safesync.visualization.replay import load_replay

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"


def cli(argv: list[str]) -> int:
    return importlib.import_module("safesync.cli.app").main(argv)


@pytest.fixture(scope="module")
def planar_run(tmp_path_factory) -> Path:
    config = load_experiment(ROOT / "configs" / "paper_planar2dof_tuned.yaml",
                             ["simulation.duration=1.0"])  # fmt: skip
    folder = tmp_path_factory.mktemp("refusals") / "planar"
    run_experiment(config, folder, plots=False)
    return folder


def copy_run(run: Path, tmp_path: Path, keep: tuple[str, ...]) -> Path:
    """A copy of a run folder with only the series files named in ``keep``."""
    folder = tmp_path / "copy"
    shutil.copytree(run, folder)
    for ext in ("parquet", "csv", "npz"):
        if ext not in keep:
            (folder / f"timeseries.{ext}").unlink()
    return folder


def one_line_error(capsys) -> str:
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    return err


def leftovers(folder: Path) -> list[str]:
    """Temporary files of an interrupted write (``.<name>.<random><suffix>``)."""
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


# --------------------------------------------------------------------------- the run folder


@pytest.mark.parametrize("keep", [("npz",), ("csv",), ("parquet",)])
def test_a_run_folder_with_one_series_format_animates(planar_run, tmp_path, keep):
    """Before: an NPZ-only folder gave numpy's AxisError (its arrays are (N, n), not columns)."""
    folder = copy_run(planar_run, tmp_path, keep)
    reference = load_replay(planar_run, frame_rate=10.0)
    replay = load_replay(folder, frame_rate=10.0)
    np.testing.assert_allclose(replay.q, reference.q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(replay.delayed_reference, reference.delayed_reference, atol=1e-12)
    out = tmp_path / "a.gif"
    assert cli(["animate", str(folder), "--fps", "10", "--out", str(out), "-q"]) == 0
    with Image.open(out) as gif:
        assert gif.n_frames == reference.frames


def test_missing_or_damaged_series_and_summary_are_named(planar_run, tmp_path, capsys):
    folder = copy_run(planar_run, tmp_path, ())
    assert cli(["animate", str(folder), "-q"]) == 2
    assert "no timeseries.parquet, timeseries.csv or timeseries.npz" in one_line_error(capsys)
    with np.load(planar_run / "timeseries.npz") as archive:
        arrays = {k: archive[k] for k in archive.files if k != "p_hT"}
    np.savez(folder / "timeseries.npz", **arrays)
    assert cli(["animate", str(folder), "-q"]) == 2
    assert "timeseries.npz: no array of series p_hT" in one_line_error(capsys)
    (folder / "summary.json").write_text("{ cut short")
    assert cli(["animate", str(folder), "-q"]) == 2
    assert "summary.json: cannot be read as JSON" in one_line_error(capsys)
    assert cli(["animate", str(folder / "summary.json"), "-q"]) == 2
    assert "not a run folder (a file)" in one_line_error(capsys)


def test_series_that_do_not_fit_the_config_or_go_back_in_time_are_refused(
    planar_run, tmp_path, capsys
):
    folder = copy_run(planar_run, tmp_path, ("npz",))
    config = (folder / "config.resolved.yaml").read_text()
    ur5 = ROOT / "robots" / "ur5_3dof.yaml"
    edited = config.replace(config.split("file: ", 1)[1].split("\n", 1)[0], str(ur5), 1)
    (folder / "config.resolved.yaml").write_text(edited)
    assert cli(["animate", str(folder), "-q"]) == 2
    assert "series q has 2 columns but the robot of config.resolved.yaml has 3" in (
        one_line_error(capsys)
    )
    (folder / "config.resolved.yaml").write_text(config)
    with np.load(folder / "timeseries.npz") as archive:
        arrays = {k: archive[k] for k in archive.files}
    arrays["t"] = arrays["t"][::-1].copy()
    np.savez(folder / "timeseries.npz", **arrays)
    assert cli(["animate", str(folder), "-q"]) == 2
    assert "the recorded times t are not finite and increasing" in one_line_error(capsys)


def test_a_diverged_run_and_a_fault_without_a_time_still_animate(planar_run, tmp_path):
    """Every position NaN (a run that blew up) draws empty axes around the origin; a fault whose
    time is null is named without one (before: a TypeError in the title)."""
    folder = copy_run(planar_run, tmp_path, ("npz",))
    with np.load(folder / "timeseries.npz") as archive:
        arrays = {k: archive[k] for k in archive.files}
    for name in ("q", "p", "p_h", "p_hT", "e_pT"):
        arrays[name] = np.full_like(arrays[name], np.nan)
    np.savez(folder / "timeseries.npz", **arrays)
    summary = json.loads((folder / "summary.json").read_text())
    summary["fault"] = {"kind": "barrier", "reason": "test", "time_s": None}
    (folder / "summary.json").write_text(json.dumps(summary))
    out = tmp_path / "nan.gif"
    assert cli(["animate", str(folder), "--fps", "5", "--out", str(out), "-q"]) == 0
    from safesync.visualization.figure_animation import build_figure

    replay = load_replay(folder, frame_rate=5.0)
    assert build_figure(replay).caption.text_of(replay.frames - 1).endswith("fault: barrier")


# --------------------------------------------------------------------------- options


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--fps", "1e-9"], "--fps must be a number of frames per second from 0.01 to 1000, got"),
        (["--fps", "nan"], "--fps must be a number of frames per second from 0.01 to 10"),
        (["--fps", "-20"], "got -20"),
        (["--fps", "60"], "--fps 60: a GIF shows each frame a whole number of centiseconds"),
        (["--speed", "0"], "--speed (simulated seconds per playback second) must be a finite"),
        (["--speed", "inf"], "--speed (simulated seconds per playback second) must be a finite"),
        (["--start", "0.8", "--end", "0.2"], "no recorded sample between 0.8 s and 0.2 s"),
        (["--out", "x.webm", "--format", "html", "--fps", "2000"], "from 0.01 to 1000"),
    ],
)  # fmt: skip
def test_bad_options_are_one_line_errors(planar_run, tmp_path, capsys, monkeypatch, flags, message):
    """Before: --fps 1e-9 ended in OverflowError (a GIF delay of 10^11 cs)."""
    monkeypatch.chdir(tmp_path)
    assert cli(["animate", str(planar_run), "--out", str(tmp_path / "a.gif"), *flags]) == 2
    assert message in one_line_error(capsys)
    assert list(tmp_path.iterdir()) == []


def test_an_output_that_is_a_folder_or_lies_under_a_file_is_refused_first(
    planar_run, tmp_path, capsys
):
    """Before: IsADirectoryError / NotADirectoryError tracebacks, after the frames were drawn."""
    folder = tmp_path / "out.gif"
    folder.mkdir()
    assert cli(["animate", str(planar_run), "--out", str(folder)]) == 2
    assert f"--out {folder} is a folder; give a file name" in one_line_error(capsys)
    assert list(folder.iterdir()) == []
    blocker = tmp_path / "notes.txt"
    blocker.write_text("mine\n")
    for fmt in ("gif", "html", "mp4"):
        out = blocker / "sub" / f"a.{fmt}"
        assert cli(["animate", str(planar_run), "--format", fmt, "--out", str(out)]) == 2
        assert f"{blocker} is a file, not a folder" in one_line_error(capsys)
    assert blocker.read_text() == "mine\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt", "out.gif"]


# --------------------------------------------------------------------------- faults while writing


def animate_process(run: Path, out: Path, *extra: str, preexec=None) -> subprocess.Popen:
    code = "import sys; from safesync.cli import main; sys.exit(main(sys.argv[1:]))"
    env = dict(os.environ, PYTHONPATH=f"{SRC}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")
    return subprocess.Popen(
        [sys.executable, "-c", code, "animate", str(run), "--out", str(out), *extra],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, preexec_fn=preexec,
    )  # fmt: skip


@pytest.mark.parametrize("signal_number", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_while_writing_a_gif_leaves_nothing_half_written(
    planar_run, tmp_path, signal_number
):
    """Before (SIGINT): a KeyboardInterrupt traceback. Now one line, 128 + the signal, no file
    under the output's name, no temporary file, and an older animation of that name kept."""
    out = tmp_path / "film.gif"
    out.write_bytes(b"an older animation")
    process = animate_process(planar_run, out, "--fps", "50", "--speed", "0.2")
    assert process.stderr is not None
    for line in process.stderr:  # progress lines: one per 10 % of the frames
        if "% (" in line and " 0% (" not in line:
            break
    else:
        pytest.fail(f"no progress before the end: exit {process.wait()}")
    process.send_signal(signal_number)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 128 + signal_number, err
    name = signal.Signals(signal_number).name
    assert err.strip().splitlines()[-1] == f"safesync animate: interrupted by {name}", err
    assert "Traceback" not in err
    assert out.read_bytes() == b"an older animation"
    assert leftovers(tmp_path) == []


def test_a_file_size_limit_while_writing_is_exit_3_with_nothing_left(planar_run, tmp_path):
    """A full disk, made small: RLIMIT_FSIZE of 20 kB (the GIF needs more). Exit 3, the file
    named, no temporary file left."""
    import resource

    def limit() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # EFBIG instead of a kill
        resource.setrlimit(resource.RLIMIT_FSIZE, (20_000, 20_000))

    out = tmp_path / "film.gif"
    process = animate_process(planar_run, out, "--fps", "50", "--speed", "0.2", "-q",
                              preexec=limit)  # fmt: skip
    _, err = process.communicate(timeout=300)
    assert process.returncode == 3, err
    assert f"cannot write {out}: file too large" in err and "Traceback" not in err
    assert not out.exists() and leftovers(tmp_path) == []
