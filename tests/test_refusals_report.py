"""``safesync report`` refuses bad input before its first run (issue 16): a missing, empty or
custom study folder, a duplicate key, booleans as seeds, a file that is not UTF-8, a run's bad
config and a bad ``--workers`` are each one line, exit 2, with nothing run or written (was
``LookupError: results table: 0 rows match ...``, some only after every run of the study). A
SIGTERM during its runs ends it with exit 143 and one line, the finished runs kept. Real signals:
the CLI is launched with ``subprocess.Popen(..., start_new_session=True)``."""

from __future__ import annotations

import importlib
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from safesync.exceptions import ConfigError
from safesync.report.document import check_page_plan
from safesync.report.studies import Study, load_studies

ROOT = Path(__file__).resolve().parents[1]
STUDIES = ROOT / "configs" / "studies"
CLI = [sys.executable, "-c", "import sys; from safesync.cli.app import main; sys.exit(main())"]


def cli(argv: list[str]) -> int:
    return importlib.import_module("safesync.cli.app").main(argv)


def shipped_copy(folder: Path) -> Path:
    """The shipped studies in a folder of their own (their experiment paths made absolute)."""
    folder.mkdir()
    for path in STUDIES.glob("*.yaml"):
        text = path.read_text(encoding="utf-8")
        text = text.replace("experiment: ../", f"experiment: {STUDIES.parent}/")
        (folder / path.name).write_text(text, encoding="utf-8")
    return folder


def refused(tmp_path: Path, capsys, *flags: str) -> str:
    """Runs ``safesync report --quick`` expecting exit 2 with nothing run or written; returns
    the one line of stderr."""
    runs, page = tmp_path / "runs", tmp_path / "docs" / "results.md"
    assert cli(["report", "--quick", "--runs", str(runs), "--out", str(page), *flags]) == 2
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err and "LookupError" not in captured.err
    assert not runs.exists() and not page.parent.exists()  # nothing run, nothing written
    assert captured.err.startswith("safesync report: error: ")
    return captured.err.strip()


def test_a_study_folder_that_does_not_exist(tmp_path, capsys):
    line = refused(tmp_path, capsys, "--studies", str(tmp_path / "nowhere"))
    assert line.endswith("nowhere: does not exist; give a folder of study files")


def test_a_study_folder_that_is_a_file(tmp_path, capsys):
    (tmp_path / "studies.yaml").write_text("title: x\n")
    line = refused(tmp_path, capsys, "--studies", str(tmp_path / "studies.yaml"))
    assert "studies.yaml: is not a folder" in line


def test_an_empty_study_folder(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    (tmp_path / "empty" / "notes.txt").write_text("not a study")
    line = refused(tmp_path, capsys, "--studies", str(tmp_path / "empty"))
    assert line.endswith("empty: no study file (*.yaml) in it")


def test_a_custom_folder_without_the_studies_the_page_reads(tmp_path, capsys):
    """The user's own study alone: the page needs the shipped ones; named, with the way out."""
    folder = tmp_path / "mine"
    folder.mkdir()
    (folder / "my_delays.yaml").write_text(
        f"title: mine\nexperiment: {STUDIES.parent / 'paper_planar2dof_tuned.yaml'}\n"
        "sweep:\n  grid:\n    delay.T: [0.1, 0.2]\n"
    )
    line = refused(tmp_path, capsys, "--studies", str(folder))
    assert "the page needs exactly one run of study 'variants_planar'" in line
    assert "no such study (studies: my_delays)" in line
    assert "Keep the shipped studies (configs/studies) in the folder" in line


def test_a_shipped_study_whose_grid_lost_a_value_the_page_reads(tmp_path, capsys):
    folder = shipped_copy(tmp_path / "studies")
    delay = folder / "delay_planar.yaml"
    delay.write_text(delay.read_text().replace("controller.variant: [paper, predictive]",
                                               "controller.variant: [paper]"))
    line = refused(tmp_path, capsys, "--studies", str(folder))
    assert ("the page needs exactly one run of study 'delay_planar' with delay.T = 0.0, "
            "controller.variant = 'predictive'; 0 planned runs have it") in line


def test_a_duplicate_key_names_both_lines(tmp_path, capsys):
    folder = shipped_copy(tmp_path / "studies")
    (folder / "delay_planar.yaml").write_text(
        (folder / "delay_planar.yaml").read_text() + "title: again\n"
    )
    assert cli(["report", "--quick", "--studies", str(folder), "--runs",
                str(tmp_path / "runs"), "--out", str(tmp_path / "docs" / "results.md")]) == 2
    err = capsys.readouterr().err
    assert "delay_planar.yaml" in err and "duplicate key 'title' (first defined on line 2" in err
    assert not (tmp_path / "runs").exists()


@pytest.mark.parametrize(
    ("old", "new", "key"),
    [
        ("  seeds: 100", "  seeds: true", "sweep.seeds"),
        ("quick_seeds: 3", "quick_seeds: true", "quick_seeds"),
        ("quick_seeds: 3", "quick_seeds: 0", "quick_seeds"),
        ("quick_seeds: 3", "quick_seeds: 2.5", "quick_seeds"),
    ],
)
def test_seeds_that_are_not_whole_numbers(tmp_path, capsys, old, new, key):
    folder = shipped_copy(tmp_path / "studies")
    robustness = folder / "robustness_planar.yaml"
    assert old in robustness.read_text()
    robustness.write_text(robustness.read_text().replace(old, new))
    line = refused(tmp_path, capsys, "--studies", str(folder))
    assert line.endswith(f"robustness_planar.yaml: {key}: a whole number >= 1, got "
                         f"{new.split(': ')[1].replace('true', 'True')}")


def test_figures_that_is_not_a_boolean(tmp_path, capsys):
    folder = shipped_copy(tmp_path / "studies")
    (folder / "delay_planar.yaml").write_text(
        (folder / "delay_planar.yaml").read_text() + "figures: sometimes\n"
    )
    line = refused(tmp_path, capsys, "--studies", str(folder))
    assert line.endswith("delay_planar.yaml: figures: true or false, got 'sometimes'")


def test_the_study_whose_figures_the_page_copies_must_keep_them(tmp_path):
    folder = shipped_copy(tmp_path / "studies")
    variants = folder / "variants_planar.yaml"
    variants.write_text(variants.read_text().replace("figures: true", "figures: false"))
    with pytest.raises(ConfigError, match=r"variants_planar.yaml: figures: must be true"):
        check_page_plan(load_studies(folder), True, folder)


def test_a_study_file_that_is_not_utf8(tmp_path, capsys):
    """Was ``UnicodeDecodeError``."""
    folder = shipped_copy(tmp_path / "studies")
    (folder / "delay_planar.yaml").write_bytes(
        (folder / "delay_planar.yaml").read_bytes() + b"# caf\xe9\n"
    )
    line = refused(tmp_path, capsys, "--studies", str(folder))
    assert line.endswith("delay_planar.yaml: not a UTF-8 text file (invalid continuation byte)")


def test_a_bad_run_config_in_the_last_study_is_refused_before_the_first_run(tmp_path, capsys):
    """The config of every point of every study is built before anything runs (before, the
    studies before it were run first)."""
    folder = shipped_copy(tmp_path / "studies")
    last = folder / sorted(p.name for p in folder.glob("*.yaml"))[-1]
    last.write_text(last.read_text() + "set: [controller.k_r=-1]\n")
    line = refused(tmp_path, capsys, "--studies", str(folder))
    assert f"study {last}" in line and "controller.k_r" in line


@pytest.mark.parametrize("workers", ["-1", "0", "two", "1.5"])
def test_workers_that_are_not_a_positive_whole_number(tmp_path, capsys, workers):
    line = refused(tmp_path, capsys, "--workers", workers)
    shown = repr(int(workers)) if workers.lstrip("-").isdigit() else repr(workers)
    assert line == ("safesync report: error: --workers: must be a whole number >= 1 (or left "
                    f"out: all cores), got {shown}")  # the rule of safesync sweep's --workers


def test_a_study_file_read_directly_refuses_a_boolean_seed_count(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(f"title: x\nexperiment: {STUDIES.parent / 'paper_planar2dof_tuned.yaml'}\n"
                   "sweep:\n  seeds: false\n")
    with pytest.raises(ConfigError, match=r"sweep\.seeds: a whole number >= 1, got False"):
        Study.load(bad)


def test_sigterm_during_the_runs_keeps_the_finished_ones(tmp_path):
    """SIGTERM once the first run has its row: exit 143, one line, no traceback; the finished
    runs keep their folders (the same command again makes only the missing ones); no table,
    no page, no half-written file."""
    studies = shipped_copy(tmp_path / "studies")
    first = studies / "barrier_stress.yaml"  # the first study run: made short, so rows come soon
    assert "quick: [simulation.duration=4]" in first.read_text()
    first.write_text(first.read_text().replace("quick: [simulation.duration=4]",
                                               "quick: [simulation.duration=0.3]"))
    runs, page = tmp_path / "runs", tmp_path / "docs" / "results.md"
    process = subprocess.Popen(
        [*CLI, "report", "--quick", "--studies", str(studies), "--runs", str(runs), "--out",
         str(page), "--quiet", "--engine", "serial"],  # the kernels of `run`, compiled once
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
        cwd=tmp_path,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 900  # a loaded 2-core machine: minutes
        while not list(runs.glob("*/runs/*/row.json")):
            assert process.poll() is None, process.communicate()[1]
            assert time.monotonic() < deadline, "no run finished in time"
            time.sleep(0.05)
        process.send_signal(signal.SIGTERM)
        _, err = process.communicate(timeout=300)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 143, err
    assert "Traceback" not in err
    (line,) = [text for text in err.strip().splitlines() if text.startswith("safesync report")]
    assert "interrupted by SIGTERM" in line
    rows = list(runs.glob("*/runs/*/row.json"))
    assert rows
    assert all((row.parent / "summary.json").is_file() for row in rows)
    assert not page.exists() and not (page.parent / "results" / "results.csv").exists()
    assert [p for p in tmp_path.rglob("*") if p.name.endswith(".tmp")] == []
