"""The command-line shell: lazy imports, --version, -v/-q everywhere, exit statuses, shipped names,
progress and logging."""

from __future__ import annotations

import ast
import io
import json
import logging
import subprocess
import sys
from pathlib import Path

import pytest

from safesync.cli import app
from safesync.cli.progress import ProgressBar
from safesync.shipped import shipped_experiments, shipped_robots
from safesync.version import __version__

ROOT = Path(__file__).resolve().parents[1]
HEAVY = ("pinocchio", "numba", "matplotlib", "numpy", "scipy")


def modules_loaded_by(argv: list[str]) -> set[str]:
    """Top-level modules a fresh interpreter has imported after ``safesync ARGV``."""
    code = (
        "import sys\n"
        "from safesync.cli.app import main\n"
        "try:\n"
        f"    main({argv!r})\n"
        "except SystemExit:\n"
        "    pass\n"
        "print(' '.join(sorted({m.split('.')[0] for m in sys.modules})))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout
    return set(out.split()[-1000:])


@pytest.mark.parametrize("argv", [["--help"], ["run", "--help"], ["inspect", "--help"],
                                  ["check", "--help"], ["bench", "--help"], ["--version"]])
def test_help_imports_nothing_heavy(argv):
    loaded = modules_loaded_by(argv)
    assert not loaded & set(HEAVY), f"safesync {' '.join(argv)} imported {loaded & set(HEAVY)}"


def test_version(capsys):
    with pytest.raises(SystemExit, match="^0$") as info:
        app.main(["--version"])
    assert info.value.code == 0
    assert capsys.readouterr().out.strip() == f"safesync {__version__}"


@pytest.mark.parametrize("command", [None, *app.COMMANDS])
def test_help_lists_exit_statuses_and_quiet_verbose(command, capsys):
    argv = ["--help"] if command is None else [command, "--help"]
    with pytest.raises(SystemExit, match="^0$"):
        app.main(argv)
    out = capsys.readouterr().out
    assert "exit status:" in out
    for status in ("0 ", "1 ", "2 ", "130"):
        assert status in out.split("exit status:")[1]
    assert "--quiet" in out and "--verbose" in out


@pytest.mark.parametrize("flag, level", [("-q", logging.WARNING), ("-v", logging.DEBUG),
                                         (None, logging.INFO)])
def test_quiet_and_verbose_set_the_log_level_on_every_command(flag, level, capsys):
    for command in app.COMMANDS:
        argv = [command] + ([flag] if flag else []) + ["--help"]
        with pytest.raises(SystemExit, match="^0$"):
            app.main(argv)
    # the flag also works before the command
    assert app.main(([flag] if flag else []) + ["list"]) == 0
    assert logging.getLogger("safesync").level == level


def test_quiet_and_verbose_are_exclusive(capsys):
    with pytest.raises(SystemExit, match="^2$") as info:
        app.main(["list", "-q", "-v"])
    assert info.value.code == 2


def test_list_shows_every_shipped_file(capsys):
    assert app.main(["list", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    configs = sorted(p.stem for p in (ROOT / "configs").glob("*.yaml"))
    robots = sorted(p.stem for p in (ROOT / "robots").glob("*.yaml"))
    assert [e["name"] for e in data["experiments"]] == configs
    assert [r["name"] for r in data["robots"]] == robots
    assert all(item["summary"] for group in data.values() for item in group)
    assert app.main(["list"]) == 0
    names = [line.split()[0] for line in capsys.readouterr().out.splitlines()
             if line.startswith("  ")]
    assert names == [item.name for item in (*shipped_experiments(), *shipped_robots())]


def test_shipped_names_work_from_any_folder(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)  # no configs/ or robots/ here
    out = tmp_path / "run"
    status = app.main(["-q", "run", "paper_planar2dof_tuned", "--out", str(out),
                       "--set", "simulation.duration=0.3", "--no-plots"])
    assert status == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["completed"] is True
    assert app.main(["inspect", "planar_2dof", "--samples", "5", "--json"]) == 0
    report = json.loads(capsys.readouterr().out.splitlines()[-1])
    assert report["dof"] == 2 and report["robot"]["source_kind"] == "urdf"


def test_a_path_still_wins_over_a_shipped_name(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "paper_planar2dof_tuned").write_text("name: [not, valid\n")
    assert app.main(["check", "paper_planar2dof_tuned"]) == 2
    assert "paper_planar2dof_tuned" in capsys.readouterr().err


def test_unknown_name_lists_the_shipped_experiments(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert app.main(["run", "paper_planar"]) == 2
    err = capsys.readouterr().err
    assert "paper_planar" in err
    assert all(item.name in err for item in shipped_experiments())


def test_progress_lines_carry_elapsed_time_and_eta():
    stream = io.StringIO()
    bar = ProgressBar("demo", control_dt=0.01, stream=stream)
    for step in range(0, 101):
        bar(step, 100)
    lines = stream.getvalue().splitlines()
    assert len(lines) == 11  # 0 %, 10 %, ..., 100 %
    assert "ETA" in lines[5] and "0.5 of 1.0 s simulated" in lines[5]
    assert "ETA" not in lines[-1] and "100%" in lines[-1]


class FakeTerminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_bar_on_a_terminal_shows_simulated_seconds():
    stream = FakeTerminal()
    bar = ProgressBar("demo", control_dt=0.01, stream=stream)
    for step in range(0, 201):
        bar(step, 200)
    text = stream.getvalue()
    assert "demo: simulating" in text and "2.0/2.0 s sim" in text and "100%" in text


def test_the_library_never_prints():
    offenders = []
    for path in (ROOT / "src" / "safesync").rglob("*.py"):
        if "cli" in path.relative_to(ROOT / "src" / "safesync").parts:
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
                    and node.func.id == "print"):
                offenders.append(f"{path.name}:{node.lineno}")
    assert offenders == []


def test_a_run_announces_its_stages(tmp_path, caplog):
    from safesync.experiment.runner import run_experiment
    from safesync.settings import load_experiment

    config = load_experiment("paper_planar2dof_tuned", ["simulation.duration=0.3"])
    with caplog.at_level(logging.INFO, logger="safesync"):
        logging.getLogger("safesync").propagate = True
        run_experiment(config, tmp_path / "r", plots=True)
    text = caplog.text
    for stage in ("assembling", "simulating", "writing the summary and the series", "plotting",
                  "done"):
        assert stage in text


def test_a_reader_that_closes_the_output_ends_the_command_without_a_traceback():
    """`safesync schema | head -1`, made certain: the pipe's read end is closed before the
    command writes (its ~40 kB schema fills no pipe buffer otherwise): exit 141, no traceback,
    nothing printed about the flush at exit."""
    process = subprocess.Popen(
        [sys.executable, "-m", "safesync.cli.app", "schema"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE,
    )  # fmt: skip
    assert process.stdout is not None
    process.stdout.close()
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 141, stderr
    assert b"Traceback" not in stderr and b"BrokenPipeError" not in stderr, stderr
