"""The results table of a sweep: one row per run, written as Parquet and CSV.

A row is the point's identity (``point``, the swept keys, ``seed``, ``config_hash``) joined with
the run's *facts*, which the run writes to ``row.json`` in its own folder as its last file (so a
folder without ``row.json`` is an unfinished run and a resumed sweep runs it again):

* ``status``: ``completed``, ``fault`` (the run stopped on a fault or a controlled stop) or
  ``error`` (the run raised: an input the experiment refused, e.g. a start outside the bounds
  at this delay, or a bug, whose traceback is in the run folder's ``error.txt``);
* ``fault_kind``, ``fault_time_s``, ``fault_reason`` (null when none), ``error``;
* every metric of ``summary.json``: numbers as they are, vectors as one column per component
  named by its axis or parameter (``max_abs_ep_over_km.x``, ``zeta_j_rel_err.joint2.x``;
  joint index for torques), plus ``<name>.max`` (the largest component) for the worst-case
  metrics (``max_*``, ``*_err``), nested mappings as
  ``counters.holds``; lists of records (``faults``) as JSON text;
* ``run_wall_s``: wall time of the whole run on its worker (assembly, simulation, writing) [s],
  and ``safesync_version``.
"""

from __future__ import annotations

import json
import math
import traceback
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from safesync.results.parquet_files import RESULTS_FORMAT, TABLE_PARQUET, marked_parquet_bytes
from safesync.results.run_folder import write_bytes, write_json, write_text

ROW_FILE = "row.json"
TABLE_CSV = "results.csv"

STATUS_COMPLETED = "completed"
STATUS_FAULT = "fault"
STATUS_ERROR = "error"

#: Summary entries that describe the run rather than measure it (not table columns).
_NOT_METRICS = frozenset(
    {
        "name",
        "robot",
        "task_axes",
        "figures",
        "fault",
        "interruption",
        "zeta_j_names",
        "zeta_y_names",
        "provenance",  # versions, command line, start time: the run's record, not a measure
        "plant_engine_version",  # a version, as in the provenance (plant_engine is a column)
        "series",  # the series files and their units
    }
)


def _component_labels(summary: Mapping[str, Any], name: str, size: int) -> list[str]:
    """Column suffixes of a vector metric: axis letters, parameter names or indices."""
    if name.startswith("max_abs_ep_over_km"):
        labels = list(str(summary.get("task_axes") or ""))
    elif name.startswith("zeta_j_"):
        labels = list(summary.get("zeta_j_names") or [])
    elif name.startswith("zeta_y_"):
        labels = list(summary.get("zeta_y_names") or [])
    else:
        labels = []
    return labels if len(labels) == size else [str(i) for i in range(size)]


def _number(value: Any) -> float | None:
    return None if value is None or not math.isfinite(float(value)) else float(value)


def _flatten(summary: Mapping[str, Any], prefix: str, value: Any, out: dict[str, Any]) -> None:
    if isinstance(value, Mapping):
        for key, item in value.items():
            _flatten(summary, f"{prefix}.{key}", item, out)
    elif (
        isinstance(value, list | tuple)  # a tuple: a dataclass field in memory (designed k_r)
        and value
        and all(isinstance(v, int | float) and not isinstance(v, bool) or v is None for v in value)
    ):
        labels = _component_labels(summary, prefix, len(value))
        for label, item in zip(labels, value, strict=True):
            out[f"{prefix}.{label}"] = _number(item)
        if prefix.startswith("max_") or prefix.endswith("_err"):  # a worst case of components
            finite = [float(v) for v in value if v is not None and math.isfinite(float(v))]
            out[f"{prefix}.max"] = max(finite) if finite else None
    elif isinstance(value, list | tuple):
        if not all(isinstance(v, str) for v in value):  # names lists are not measurements
            out[prefix] = json.dumps(value)
    elif isinstance(value, bool | str) or value is None:
        out[prefix] = value
    else:
        out[prefix] = _number(value)


def run_facts(summary: Mapping[str, Any], run_wall_s: float, version: str) -> dict[str, Any]:
    """The facts of a run that produced a summary (see the module docstring)."""
    fault = summary.get("fault")
    facts: dict[str, Any] = {
        "status": STATUS_COMPLETED if summary.get("completed") else STATUS_FAULT,
        "fault_kind": fault["kind"] if fault else None,
        "fault_time_s": fault["time_s"] if fault else None,
        "fault_reason": fault["reason"] if fault else None,
        "error": None,
    }
    for name, value in summary.items():
        if name not in _NOT_METRICS:
            _flatten(summary, name, value, facts)
    facts["run_wall_s"] = run_wall_s
    facts["safesync_version"] = version
    return facts


def error_facts(exc: BaseException, run_wall_s: float, version: str) -> dict[str, Any]:
    """The facts of a run that raised before or instead of producing a summary."""
    return {
        "status": STATUS_ERROR,
        "fault_kind": type(exc).__name__,
        "fault_time_s": None,
        "fault_reason": str(exc),
        "error": "".join(traceback.format_exception_only(type(exc), exc)).strip(),
        "run_wall_s": run_wall_s,
        "safesync_version": version,
    }


def write_row(folder: Path, key: str, facts: Mapping[str, Any]) -> None:
    """Writes ``row.json`` (atomically: a reader sees the whole row or none)."""
    write_json(folder / ROW_FILE, {"config_hash": key, **facts})


def read_row(folder: Path, key: str) -> dict[str, Any] | None:
    """The facts in ``folder/row.json``, or None when the run has not finished there."""
    path = folder / ROW_FILE
    try:
        data = json.loads(path.read_text())
    except (FileNotFoundError, NotADirectoryError, json.JSONDecodeError):
        return None
    if not isinstance(data, dict) or data.get("config_hash") != key:
        return None
    data.pop("config_hash")
    return data


def identity_columns(index: int, values: Mapping[str, Any], seed: int, key: str) -> dict:
    """The columns that say which run a row is (list-valued swept values as JSON text)."""
    row: dict[str, Any] = {"point": index}
    for name, value in values.items():
        if name != "seed":
            row[name] = json.dumps(value) if isinstance(value, list | tuple | dict) else value
    row["seed"] = seed
    row["config_hash"] = key
    return row


def build_table(rows: Sequence[Mapping[str, Any]]):
    """A pandas DataFrame of the rows, columns in first-seen order, typed by Arrow (so the
    table in memory is the table read back from Parquet)."""
    import pyarrow as pa

    columns: dict[str, None] = {}
    for row in rows:
        columns.update(dict.fromkeys(row))
    names = list(columns)
    return pa.Table.from_pylist([{n: row.get(n) for n in names} for row in rows]).to_pandas()


def write_table(table, folder: Path) -> tuple[Path, Path]:
    """Writes ``results.parquet`` (marked as safesync's,
    :mod:`~safesync.results.parquet_files`) and ``results.csv`` atomically; returns their
    paths."""
    parquet = folder / TABLE_PARQUET
    csv = folder / TABLE_CSV
    write_bytes(parquet, marked_parquet_bytes(table, RESULTS_FORMAT))
    write_text(csv, table.to_csv(index=False))
    return parquet, csv
