"""The results table: one row per run of every study, written as CSV and read back.

The report's text and figures are made from this table as read back from the file (never from
the in-memory results), so every number in ``docs/results.md`` is one a reader can find in
``docs/results/results.csv``.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from safesync.report.studies import SUMMARY_METRICS, StudyRow

FIXED_COLUMNS = ("study", "index", "seed")
METRIC_COLUMNS = (
    "completed",
    "fault_kind",
    "fault_time_s",
    "simulated_s",
    "max_bound_ratio",
    "rms_ep",
    "rms_epT",
    "zeta_j_error",
    "peak_torque",
    "lambda_min_final",
    "bound_ratio_after_stop",
    *SUMMARY_METRICS,
)


def write_table(rows: Sequence[StudyRow], path: Path, root: Path) -> Path:
    """Writes the rows as CSV (swept keys as columns; run folders relative to ``root``)."""
    from safesync.results.run_folder import write_text

    swept: list[str] = []
    for row in rows:
        swept += [k for k in row.values if k not in swept]
    header = [*FIXED_COLUMNS, *swept, *METRIC_COLUMNS, "folder"]
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(header)
    indices: dict[str, int] = {}
    for row in rows:
        index = indices.get(row.study, 0)
        indices[row.study] = index + 1
        values = [row.study, index, "" if row.seed is None else row.seed]
        values += [_cell(row.values.get(k)) for k in swept]
        values += [_cell(row.metrics.get(k)) for k in METRIC_COLUMNS]
        try:
            folder = row.folder.resolve().relative_to(root.resolve())
        except ValueError:
            folder = row.folder
        values.append(str(folder))
        writer.writerow(values)
    write_text(path, buffer.getvalue())
    return path


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "" if not math.isfinite(value) else repr(value)
    return str(value)


def _parse(text: str) -> Any:
    if text == "":
        return None
    if text in ("true", "false"):
        return text == "true"
    try:
        number = float(text)
    except ValueError:
        return text
    return int(number) if number.is_integer() and "." not in text and "e" not in text else number


def read_table(path: Path) -> list[dict[str, Any]]:
    """The table as a list of rows (numbers parsed, empty cells None)."""
    with open(path, newline="") as handle:
        return [{k: _parse(v) for k, v in row.items()} for row in csv.DictReader(handle)]


def select(rows: Iterable[Mapping[str, Any]], **where: Any) -> list[Mapping[str, Any]]:
    """The rows whose columns equal every given value."""
    return [r for r in rows if all(r.get(k) == v for k, v in where.items())]


class RowCountError(LookupError):
    """Not exactly one row of the results table matches a selection.

    Attributes:
        where: The selection (column -> value).
        count: How many rows match.
        studies: The studies of the rows searched (one, when they were a study's rows).
    """

    def __init__(
        self, where: Mapping[str, Any], count: int, studies: Sequence[str] = ()
    ) -> None:
        self.where = dict(where)
        self.count = count
        self.studies = tuple(studies)
        super().__init__(f"results table: {count} rows match {self.where}, expected 1")


def one(rows: Iterable[Mapping[str, Any]], **where: Any) -> Mapping[str, Any]:
    """The single row matching ``where``.

    Raises:
        RowCountError: None or several match (naming the selection).
    """
    rows = list(rows)
    found = select(rows, **where)
    if len(found) != 1:
        studies = sorted({str(r["study"]) for r in rows if r.get("study") is not None})
        raise RowCountError(where, len(found), studies)
    return found[0]
