"""``safesync compare RUN_A RUN_B [--rtol R] [--atol A] [--json]``.

Compares two run folders, the series column by column and the summaries key by key
(:mod:`safesync.results.run_comparison`): by default the same bits, or within a tolerance.

Exit status: 0 when nothing differs; 1 when something does (each difference listed: the column,
its first differing row and time, how many rows, the largest |a - b|; the summary keys with both
values); 2 on invalid input (a folder that is not a run, a damaged summary or series, a
negative tolerance).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from safesync.results.run_comparison import ColumnDifference, RunComparison

SHOWN = 20
"""Differences of each kind printed (``--json`` gives all)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Registers the flags of ``safesync compare``."""
    parser.add_argument("run_a", type=Path, help="a run folder (written by run, live or a sweep)")
    parser.add_argument("run_b", type=Path, help="the run folder to compare it with")
    parser.add_argument(
        "--rtol", type=float, default=0.0,
        help="relative tolerance (default 0: values must be the same bits)",
    )  # fmt: skip
    parser.add_argument(
        "--atol", type=float, default=0.0,
        help="absolute tolerance, in each column's unit (default 0)",
    )  # fmt: skip
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def _report(comparison: RunComparison) -> dict[str, object]:
    return {
        "identical": comparison.identical,
        "folder_a": str(comparison.folder_a),
        "folder_b": str(comparison.folder_b),
        "same_config": comparison.same_config,
        "rtol": comparison.rtol,
        "atol": comparison.atol,
        "columns_compared": comparison.columns_compared,
        "rows_a": comparison.rows_a,
        "rows_b": comparison.rows_b,
        "columns": [difference._asdict() for difference in comparison.columns],
        "summary": [difference._asdict() for difference in comparison.summary],
    }


def _column_line(difference: ColumnDifference) -> str:
    if difference.kind == "values":
        at = "" if difference.first_time_s is None else f" (t = {difference.first_time_s:.6g} s)"
        return (f"  {difference.column}: {difference.differing_rows} of {difference.rows_a} rows "
                f"differ, first row {difference.first_row}{at}, "
                f"max |a - b| = {difference.max_abs_difference:.3g}")  # fmt: skip
    if difference.kind == "rows":
        return f"  {difference.column}: {difference.rows_a} rows in a, {difference.rows_b} in b"
    side = "a" if difference.kind == "only_in_a" else "b"
    return f"  {difference.column}: only in {side}"


def execute(args: argparse.Namespace) -> int:
    """Prints what differs and returns 0 (nothing) or 1."""
    import json

    from safesync.results.run_comparison import MACHINE_KEYS, compare_runs

    comparison = compare_runs(args.run_a, args.run_b, rtol=args.rtol, atol=args.atol)
    if args.json:
        print(json.dumps(_report(comparison), indent=2, allow_nan=True, default=str))
        return 0 if comparison.identical else 1
    rule = ("the same bits" if comparison.rtol == 0 and comparison.atol == 0
            else f"rtol {comparison.rtol:g}, atol {comparison.atol:g}")  # fmt: skip
    config = {True: "the same config", False: "different configs", None: "configs unknown"}
    print(f"{comparison.folder_a} against {comparison.folder_b} ({config[comparison.same_config]};"
          f" values compared as {rule}; summaries without {', '.join(sorted(MACHINE_KEYS))})")
    if comparison.identical:
        print(f"identical: {comparison.columns_compared} columns x {comparison.rows_a} rows, "
              "and the summaries")  # fmt: skip
        return 0
    if comparison.columns:
        print(f"{len(comparison.columns)} of the series' columns differ:")
        for difference in comparison.columns[:SHOWN]:
            print(_column_line(difference))
        if len(comparison.columns) > SHOWN:
            print(f"  ... and {len(comparison.columns) - SHOWN} more (--json lists all)")
    else:
        print(f"the series are identical ({comparison.columns_compared} columns x "
              f"{comparison.rows_a} rows)")  # fmt: skip
    if comparison.summary:
        print(f"{len(comparison.summary)} summary keys differ:")
        for difference in comparison.summary[:SHOWN]:
            print(f"  {difference.key}: {difference.a!r} in a, {difference.b!r} in b")
        if len(comparison.summary) > SHOWN:
            print(f"  ... and {len(comparison.summary) - SHOWN} more (--json lists all)")
    else:
        print("the summaries are identical")
    return 1
