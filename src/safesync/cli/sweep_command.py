"""``safesync sweep CONFIG [--grid K=V1,V2 ...] [--random K=LO:HI ...] [--samples N]
[--seeds K] [--set K=V ...] [--workers W] [--out DIR] [--engine E] [--threads N]
[--scheduler ADDRESS]``.

Many runs of one experiment: the Cartesian product of the ``--grid`` values, times
``--samples`` draws of the ``--random`` keys, times ``--seeds``; laid over the config's own
``sweep:`` section (a flag's key replaces the same key there). One results table
(``results.parquet``, ``results.csv``), one folder per run under ``runs/<config hash>/``, and
figures per metric. The same command on the same ``--out`` resumes: only the runs without a
row are made.

Exit status: 0 when every run completed (or every row was there already: "N of N rows done,
nothing to run"), 1 when some run made now faulted or raised (each is a row with its fault), 2 on
invalid input (nothing is run: a bad flag, a NaN in a grid, more than 10^6 runs, an ``--out`` that
is a file, under a file, read-only, or a folder safesync sweep did not make that is not empty, a
folder held by another live sweep, an unreachable scheduler), 3 when a file could not be
written, 128 + the signal number when interrupted (130 SIGINT, 143 SIGTERM, 129 SIGHUP;
finished rows are kept).
"""

from __future__ import annotations

import argparse
import logging
import re
import sys
from pathlib import Path
from typing import Any

from safesync.cli.shared_arguments import add_overrides
from safesync.exceptions import ConfigError, InputError, SweepError, SweepInterrupted

log = logging.getLogger("safesync.sweep")

_LINSPACE = re.compile(r"linspace\(\s*([^,]+),([^,]+),([^,)]+)\)")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Registers the flags of ``safesync sweep``."""
    parser.add_argument("config", help="experiment YAML file (its sweep: section, if any, is used)")
    parser.add_argument(
        "--grid", action="append", default=[], metavar="KEY.PATH=V1,V2,...",
        help="values of a key (YAML values, comma-separated, or linspace(start,stop,num)); "
        "repeat for a Cartesian product",
    )  # fmt: skip
    parser.add_argument(
        "--random", action="append", default=[], metavar="KEY.PATH=LO:HI",
        help="a uniform random key (log:LO:HI for log-uniform); needs --samples",
    )  # fmt: skip
    parser.add_argument("--samples", type=int, default=None, help="random draws")
    parser.add_argument(
        "--seeds", type=int, default=None, help="run each point with seeds seed .. seed+K-1"
    )
    parser.add_argument(
        "--random-seed", type=int, default=None, help="seed of the random draws (default 0)"
    )
    add_overrides(parser, "a fixed override for every run (YAML syntax), as in safesync run")
    parser.add_argument(
        "--workers", type=int, default=None, help="local processes (default: all cores)"
    )
    parser.add_argument(
        "--out", type=Path, default=None, help="sweep folder (default sweeps/<name>); resumed"
    )
    parser.add_argument(
        "--engine", default="auto", choices=("auto", "batched", "process", "dask", "serial"),
        help="where runs are made (auto: dask with --scheduler, else batched: runs that share "
        "a robot and a time base in lockstep in this process, the others on --workers "
        "processes)",
    )  # fmt: skip
    parser.add_argument(
        "--threads", type=int, default=1,
        help="threads of pinocchio's abaInParallel in the batched engine (default 1)",
    )  # fmt: skip
    parser.add_argument(
        "--scheduler", default=None, metavar="local|tcp://HOST:PORT",
        help="send the runs to a Dask cluster (local: start a LocalCluster)",
    )  # fmt: skip
    parser.add_argument(
        "--summaries-only", action="store_true", help="keep no time series in the run folders"
    )
    parser.add_argument("--run-plots", action="store_true", help="write each run's own figures")
    parser.add_argument("--no-figures", action="store_true", help="skip the sweep's figures")


def _flag_value(flag: str, text: str) -> tuple[str, str]:
    key, sep, value = text.partition("=")
    if not sep or not key.strip() or not value.strip():
        raise InputError(f"{flag} {text}: expected KEY.PATH=VALUES (e.g. {flag} delay.T=0,0.5)")
    return key.strip(), value.strip()


def grid_values(text: str) -> tuple[str, Any]:
    """``--grid`` text -> (key, a list of values or {start, stop, num})."""
    key, value = _flag_value("--grid", text)
    spaced = _LINSPACE.fullmatch(value)
    if spaced is not None:
        try:
            start, stop = (float(spaced.group(i)) for i in (1, 2))
            num = int(spaced.group(3))
        except ValueError:
            raise InputError(
                f"--grid {text}: linspace(start, stop, num) needs two numbers and an integer"
            ) from None
        return key, {"start": start, "stop": stop, "num": num}
    from safesync.settings.yaml_source import load_yaml_string

    try:
        values = load_yaml_string(f"[{value}]", name=f"--grid {text}").data
    except ConfigError as exc:
        raise InputError(
            f"--grid {text}: not a comma-separated list of YAML values ({exc})"
        ) from None
    return key, values


def sweep_section(args: argparse.Namespace) -> dict[str, Any]:
    """The sweep entries the flags give, in the ``sweep:`` schema."""
    section: dict[str, Any] = {
        "grid": dict(grid_values(t) for t in args.grid),
        "random": dict(_flag_value("--random", t) for t in args.random),
    }
    for name in ("samples", "seeds", "random_seed"):
        if getattr(args, name) is not None:
            section[name] = getattr(args, name)
    return section


def execute(args: argparse.Namespace) -> int:
    """Runs the sweep; prints the folder, the counts and the table's path."""
    from safesync.cli.sweep_progress import SweepProgress
    from safesync.sweep.runner import SweepSpec, check_run_options, run_sweep
    from safesync.sweep.sweep_folder import check_sweep_folder

    # The cheap checks first: a bad flag or --out is refused before the config is expanded.
    check_run_options(args.engine, args.workers, args.scheduler, args.threads)
    if args.out is not None:
        check_sweep_folder(args.out)
    spec = SweepSpec.from_file(args.config, args.overrides, sweep_section(args))
    out = args.out if args.out is not None else Path("sweeps") / spec.base.name
    log.info("sweep of %d runs over %s into %s", spec.count, ", ".join(spec.keys) or "no key", out)
    progress = None if args.quiet else SweepProgress()
    try:
        result = run_sweep(
            spec, out, engine=args.engine, workers=args.workers, scheduler=args.scheduler,
            threads=args.threads, series=not args.summaries_only, run_plots=args.run_plots,
            figures=not args.no_figures, progress=progress,
        )  # fmt: skip
    except SweepInterrupted as exc:
        print(f"safesync sweep: {exc}", file=sys.stderr)
        return exc.exit_status
    except SweepError as exc:
        print(f"safesync sweep: error: {exc}", file=sys.stderr)
        return 2
    finally:
        if progress is not None:
            progress.close()
    print(f"sweep folder: {result.folder}")
    if result.made == 0:
        rows = len(result.table)
        failed = f" ({result.failed} did not complete)" if result.failed else ""
        print(f"{rows} of {rows} rows done, nothing to run{failed}")
        print(f"table: {result.folder / 'results.parquet'} (and results.csv)")
        return 0
    print(
        f"runs: {len(result.table)} ({result.made} made now, {result.skipped} found finished), "
        f"{result.failed} did not complete"
    )
    print(f"table: {result.folder / 'results.parquet'} (and results.csv)")
    return 0 if result.failed == 0 else 1
