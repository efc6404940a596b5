"""``safesync report [--quick] [--runs DIR] [--studies DIR] [--engine E] [--workers W]``.

Runs every study of ``configs/studies/`` and regenerates ``docs/results.md``, its results table
(``docs/results/results.csv``) and figures; every number of the page is read from the table.
``--quick`` shortens every run (each study's ``quick`` overrides) for CI. The runs go through
``safesync sweep``'s engine (``--engine``, ``--workers``); a report run again resumes, making
only the runs that are missing.

Every study file, the page's needs from them and every run's config are checked before the
first run. Exit status: 0 when the page was written, 2 on invalid input (a bad study file or
folder, a study the page cannot be made from, a bad flag; nothing was run or written), 128 +
the signal number when interrupted (130 SIGINT, 143 SIGTERM, 129 SIGHUP: the finished runs are
kept, the table and the page are not rewritten, the same command again makes only the missing
runs).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def worker_count(text: str | None) -> int | None:
    """``--workers``: a whole number >= 1 (None: the default, all cores), by the rule ``safesync
    sweep`` applies (:func:`safesync.settings.sweep_rules.worker_count_problem`).

    Raises:
        ConfigError: Anything else (one line naming the flag, exit status 2).
    """
    from safesync.exceptions import ConfigError
    from safesync.settings.sweep_rules import worker_count_problem

    if text is None:
        return None
    try:
        value = int(text)
    except ValueError:
        raise ConfigError(f"--workers: {worker_count_problem(text)}") from None
    problem = worker_count_problem(value)
    if problem is not None:
        raise ConfigError(f"--workers: {problem}")
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Registers the flags of ``safesync report``."""
    parser.add_argument("--quick", action="store_true", help="short horizons (as CI runs it)")
    parser.add_argument(
        "--out", type=Path, default=Path("docs/results.md"),
        help="the page to write (default docs/results.md); table and figures go beside it",
    )
    parser.add_argument(
        "--runs", type=Path, default=None,
        help="folder of the runs (default runs/report, or runs/report-quick with --quick)",
    )
    parser.add_argument(
        "--studies", type=Path, default=None, help="study files (default: the shipped ones)"
    )
    parser.add_argument(
        "--engine", choices=("auto", "batched", "process", "serial", "dask"), default="auto",
        help="how the runs are made (safesync sweep's engines; default: batched where runs "
        "share a robot and a time base, the others on a process pool)",
    )
    parser.add_argument(
        "--workers", default=None, metavar="W",
        help="local worker processes, >= 1 (default: all cores)",
    )


def execute(args: argparse.Namespace) -> int:
    """Generates the report and prints where it went."""
    import functools

    from safesync.exceptions import SweepInterrupted
    from safesync.experiment.interruption import InterruptionGuard
    from safesync.report.document import generate_report
    from safesync.report.studies import run_study_with_sweep
    from safesync.shipped import shipped_dir

    studies = args.studies if args.studies is not None else shipped_dir("configs") / "studies"
    runs = args.runs or Path("runs") / ("report-quick" if args.quick else "report")
    run_study = functools.partial(
        run_study_with_sweep, engine=args.engine, workers=worker_count(args.workers)
    )
    try:
        with InterruptionGuard():  # between the studies' sweeps too: one line, 128 + signal
            outcome = generate_report(
                args.out, runs, studies, quick=args.quick, run_study=run_study
            )
    except SweepInterrupted as exc:
        print(f"safesync report: {exc}; the table and the page were not rewritten", file=sys.stderr)
        return exc.exit_status
    print(f"report: {outcome.page} ({len(outcome.rows)} runs; table {outcome.table})")
    return 0
