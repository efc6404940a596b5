"""The recorded series of a run as named, unit-carrying columns: Parquet, CSV and NPZ.

The closed loops record arrays by series name (``q`` of shape (steps, n), ``t`` of shape
(steps,), ...). This module gives every column a name a reader understands and its unit, and
writes them:

* ``timeseries.parquet``: one column per scalar, named ``<series>.<component>``: joints for the
  joint-space series (``q.shoulder_lift_joint``), axes for the task-space ones (``e_pT.x``),
  parameter names for the estimates (``zeta_j.joint2.x``); the unit of each column is in its
  field metadata (``unit``) and in the schema metadata (``safesync.units``, JSON);
* ``timeseries.csv``: the same columns and names (a plain header line); the units are in
  ``summary.json`` under ``series.units``;
* ``timeseries.npz``: the arrays as recorded (one array per series, lossless, what numpy users
  load).

Units come from :data:`SERIES_UNITS`; a series not listed there (a new recorder value) is still
written, with index components (``name.0``) and an empty unit. The units of the dynamic base
parameters follow from their names (``link2.m*joint2.x^2`` is kg m^2), see :func:`parameter_unit`.

:func:`load_run` reads a run folder back: series (a pandas DataFrame, or a dict of numpy arrays
without pandas), the summary, the resolved config and the units.
"""

from __future__ import annotations

import csv
import io
import json
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Literal, NamedTuple

import numpy as np

from safesync.exceptions import InputError
from safesync.results.parquet_files import (
    TIMESERIES,
    TIMESERIES_FORMAT,
    format_metadata,
    read_safesync_parquet,
)

__all__ = [
    "SERIES_FILES",
    "SERIES_UNITS",
    "ColumnNames",
    "RunData",
    "SeriesTable",
    "load_run",
    "parameter_unit",
    "series_table",
]

Components = Literal["joint", "task", "zeta_j", "zeta_y", "index"]

SERIES_UNITS: dict[str, tuple[str, Components]] = {
    "t": ("s", "index"),
    "q": ("rad", "joint"),
    "qdot": ("rad/s", "joint"),
    "tau": ("N m", "joint"),
    "tau_unguarded": ("N m", "joint"),
    "eta": ("rad/s", "joint"),
    "p": ("m", "task"),
    "p_h": ("m", "task"),
    "p_hT": ("m", "task"),
    "e_p": ("m", "task"),
    "e_pT": ("m", "task"),
    "zeta_j": ("m", "zeta_j"),
    "zeta_y": ("", "zeta_y"),  # per parameter, from its name
    "lambda_min": ("1", "index"),  # Y = integral of W_j over the window is dimensionless
    "sigma_min": ("m/rad", "index"),
    "damping_sq": ("m^2/rad^2", "index"),
    "barrier_value": ("1", "index"),
    "barrier_margin": ("m", "index"),
    "stack_size": ("1", "index"),
    "mode": ("1", "index"),
    "saturated": ("1", "index"),
    "adapted": ("1", "index"),
    "sample_age": ("s", "index"),
    "used_stamp": ("s", "index"),
    "messages": ("1", "index"),
    "tick_latency": ("s", "index"),  # safesync live: release to torque written
}
"""Series name -> (unit, what its components are named after). ``count_*`` counters are "1"."""

_FACTOR_UNITS = {
    "m": (1, 0),  # mass: (kg exponent, m exponent)
    "mc_x": (1, 1),
    "mc_y": (1, 1),
    "mc_z": (1, 1),
    "x": (0, 1),
    "y": (0, 1),
    "z": (0, 1),
}


def parameter_unit(name: str) -> str:
    """The SI unit of a base parameter from its name, or "" when the name says nothing.

    A name is a sum of products of symbols ``<body>.<quantity>`` (optionally ``^k``): ``m`` is a
    mass [kg], ``mc_x`` a first moment [kg m], ``Ixx``..``Izz`` an inertia [kg m^2], ``x``/``y``/
    ``z`` a joint offset [m], ``viscous`` [N m s/rad], ``coulomb`` [N m]. The first term decides
    (every term of a base parameter has the same unit).

    Args:
        name: E.g. ``"link1.Izz + link2.m*joint2.x^2"``.
    """
    term = re.split(r"\s[+-]\s", name.strip())[0].lstrip("-").strip()
    if term.endswith(".viscous"):
        return "N m s/rad"
    if term.endswith(".coulomb"):
        return "N m"
    kg = metre = 0
    for factor in term.split("*"):
        symbol, _, power = factor.strip().partition("^")
        if re.fullmatch(r"[0-9.]+", symbol):  # a numeric coefficient: no unit
            continue
        quantity = symbol.rsplit(".", 1)[-1]
        exponent = int(power) if power.isdigit() else 1
        if re.fullmatch(r"I[xyz]{2}", quantity):
            unit = (1, 2)
        elif quantity in _FACTOR_UNITS:
            unit = _FACTOR_UNITS[quantity]
        else:
            return ""
        kg += exponent * unit[0]
        metre += exponent * unit[1]
    parts = [("kg", kg), ("m", metre)]
    text = " ".join(base if power == 1 else f"{base}^{power}" for base, power in parts if power)
    return text or "1"


class ColumnNames(NamedTuple):
    """What the components of the series are called.

    Attributes:
        joints: Joint names (unlocked joints, in the order of q's velocity components).
        task_axes: Controlled axes, e.g. ``"xy"``.
        zeta_j: Kinematic base parameter names.
        zeta_y: Dynamic base parameter names.
    """

    joints: Sequence[str]
    task_axes: str
    zeta_j: Sequence[str]
    zeta_y: Sequence[str]


class SeriesTable(NamedTuple):
    """The series flattened into named columns.

    Attributes:
        names: Column names, in order (``t`` first when recorded).
        columns: One 1-D array per column.
        units: Column name -> unit ("" when unknown).
    """

    names: list[str]
    columns: list[np.ndarray]
    units: dict[str, str]


def _labels(series: str, width: int, kind: Components, names: ColumnNames) -> list[str]:
    by_kind = {
        "joint": list(names.joints),
        "task": list(names.task_axes),
        "zeta_j": list(names.zeta_j),
        "zeta_y": list(names.zeta_y),
    }
    labels = by_kind.get(kind, [])
    if len(labels) != width:  # e.g. nq != nv for a continuous joint: plain indices
        labels = [str(i) for i in range(width)]
    return labels


def _as_columns(array: np.ndarray) -> np.ndarray:
    """A (steps, ...) array as (steps, width): also for 0 steps, where ``reshape(0, -1)`` fails
    (a run interrupted before its first sample)."""
    return array.reshape(array.shape[0], int(np.prod(array.shape[1:], dtype=np.int64)))


def series_table(series: Mapping[str, np.ndarray], names: ColumnNames) -> SeriesTable:
    """Flattens recorded series into named columns with units.

    Args:
        series: Series name -> array of shape (steps,) or (steps, width).
        names: Joint, axis and parameter names.

    Returns:
        The columns; a (steps,) series keeps its name, a (steps, width) one becomes
        ``<series>.<label>`` for each component.
    """
    column_names: list[str] = []
    columns: list[np.ndarray] = []
    units: dict[str, str] = {}
    for key, array in series.items():
        array = np.asarray(array)
        unit, kind = SERIES_UNITS.get(key, ("1" if key.startswith("count_") else "", "index"))
        if array.ndim == 1:
            column_names.append(key)
            columns.append(array)
            units[key] = unit
            continue
        flat = _as_columns(array)
        for i, label in enumerate(_labels(key, flat.shape[1], kind, names)):
            column = f"{key}.{label}"
            column_names.append(column)
            columns.append(flat[:, i])
            units[column] = parameter_unit(label) if kind == "zeta_y" else unit
    return SeriesTable(column_names, columns, units)


def _arrow_column(column: np.ndarray):
    """A numeric column as an Arrow array on its (contiguous) buffer, NaN kept as NaN, as
    ``pyarrow.array`` makes it, but without the import of pandas (0.3 s in a fresh process)
    that ``pyarrow.array`` of a numpy array triggers to check for pandas objects."""
    import pyarrow as pa

    if column.dtype.kind not in "fiu":
        return pa.array(column)
    data = np.ascontiguousarray(column)
    return pa.Array.from_buffers(
        pa.from_numpy_dtype(data.dtype), len(data), [None, pa.py_buffer(data)]
    )


def _arrow_table(table: SeriesTable):
    import pyarrow as pa

    fields = [
        pa.field(name, pa.from_numpy_dtype(column.dtype), metadata={"unit": table.units[name]})
        for name, column in zip(table.names, table.columns, strict=True)
    ]
    metadata = {b"safesync.units": json.dumps(table.units).encode()}
    schema = pa.schema(fields, metadata={**metadata, **format_metadata(TIMESERIES_FORMAT)})
    return pa.Table.from_arrays([_arrow_column(column) for column in table.columns], schema=schema)


def write_parquet(table: SeriesTable, handle) -> None:
    """Writes the columns as a Parquet file (zstd) into ``handle``, units in the field and
    schema metadata (streamed: no second copy of the file in memory)."""
    import pyarrow.parquet as pq

    pq.write_table(_arrow_table(table), handle, compression="zstd")


def write_csv_table(table: SeriesTable, handle) -> None:
    """Writes the columns as CSV into ``handle``: a header of the column names (quoted only
    where the CSV rules need it), shortest round-trip floats (streamed in batches: the text,
    about 2.5 times the binary size, is never held whole in memory)."""
    import pyarrow.csv as pc

    header = io.StringIO()
    csv.writer(header, lineterminator="\n").writerow(table.names)
    handle.write(header.getvalue().encode())
    pc.write_csv(_arrow_table(table), handle, pc.WriteOptions(include_header=False))


SERIES_FILES = ("timeseries.npz", "timeseries.parquet", "timeseries.csv")
"""The files :func:`write_series` writes into a run folder."""


def write_series(folder, series: Mapping[str, np.ndarray], table: SeriesTable) -> None:
    """Writes ``timeseries.npz``, ``timeseries.parquet`` and ``timeseries.csv`` into a run folder.

    Args:
        folder: A :class:`~safesync.results.run_folder.RunFolder` (atomic, manifest-listed
            writes).
        series: The recorded series (for the NPZ, as recorded).
        table: The same series as named columns, from :func:`series_table`.
    """
    folder.write_npz("timeseries.npz", dict(series))
    folder.write("timeseries.parquet", lambda handle: write_parquet(table, handle))
    folder.write("timeseries.csv", lambda handle: write_csv_table(table, handle))


# ---------------------------------------------------------------------------------------------
# Reading a run back
# ---------------------------------------------------------------------------------------------


class RunData(NamedTuple):
    """A run folder, loaded.

    Attributes:
        folder: The run folder.
        series: The columns: a pandas DataFrame (when pandas is installed and asked for), or a
            dict column name -> 1-D numpy array.
        summary: ``summary.json``.
        config: ``config.resolved.yaml`` as plain data (None when absent).
        units: Column name -> unit.
    """

    folder: Path
    series: Any
    summary: dict[str, Any]
    config: dict[str, Any] | None
    units: dict[str, str]

    def vector(self, name: str) -> np.ndarray:
        """The columns of one recorded series stacked again: ``run.vector("q")`` is (steps, n)."""
        columns = [c for c in self.series if c == name or c.startswith(f"{name}.")]
        if not columns:
            raise KeyError(f"no series {name!r} in {self.folder}")
        stacked = np.column_stack([np.asarray(self.series[c]) for c in columns])
        return stacked[:, 0] if columns == [name] else stacked


Columns = dict[str, np.ndarray]


def _columns_of(table) -> tuple[Columns, dict[str, str]]:
    units = {
        field.name: (field.metadata or {}).get(b"unit", b"").decode() for field in table.schema
    }
    return {name: table.column(name).to_numpy() for name in table.column_names}, units


def _read_parquet(path: Path, recorded: Sequence[str]) -> tuple[Columns, dict[str, str]]:
    return _columns_of(read_safesync_parquet(path, TIMESERIES))


def _read_csv(path: Path, recorded: Sequence[str]) -> tuple[Columns, dict[str, str]]:
    import pyarrow.csv as pc

    return _columns_of(pc.read_csv(path))


def _read_npz(path: Path, recorded: Sequence[str]) -> tuple[Columns, dict[str, str]]:
    """The NPZ's arrays (one per series, as recorded) as the same named columns as the Parquet
    and CSV files: a (steps, n) series becomes n columns, named as ``summary.json`` lists them
    (``series.units``), or ``<series>.<index>`` where the summary does not say."""
    columns: Columns = {}
    with np.load(path) as archive:
        for key in archive.files:
            array = archive[key]
            if array.ndim == 1:
                columns[key] = array
                continue
            flat = _as_columns(array)
            labels = [name for name in recorded if name.startswith(f"{key}.")]
            if len(labels) != flat.shape[1]:
                labels = [f"{key}.{i}" for i in range(flat.shape[1])]
            columns.update({label: flat[:, i] for i, label in enumerate(labels)})
    return columns, {}


def _read_columns(folder: Path, recorded: Sequence[str]) -> tuple[Columns, dict[str, str]]:
    """The series of the first format that reads (Parquet, CSV, NPZ): a damaged file (a copy cut
    short, a run killed while writing) or a Parquet file safesync did not write falls back to
    the next.

    Args:
        folder: The run folder.
        recorded: The column names ``summary.json`` lists (``series.units``), in order.

    Raises:
        InputError: No series file, or none that reads (each one's problem named).
    """
    readers = (("parquet", _read_parquet), ("csv", _read_csv), ("npz", _read_npz))
    problems = []
    for ext, read in readers:
        path = folder / f"timeseries.{ext}"
        if not path.is_file():
            continue
        try:
            return read(path, recorded)
        except InputError as error:  # names the file and what is wrong with it
            problems.append(str(error))
        except Exception as error:  # pyarrow, zipfile and numpy raise their own types
            problems.append(f"{path.name}: {type(error).__name__}: {error}")
    if problems:
        raise InputError(
            f"{folder}: no series file could be read (damaged?): " + "; ".join(problems)
        )
    raise InputError(
        f"{folder}: no timeseries.parquet, timeseries.csv or timeseries.npz; is it a run folder?"
    )



def _json_object(value: object) -> dict:
    """``value`` if it is a JSON object (a dict), else an empty one."""
    return value if isinstance(value, dict) else {}

def load_run(path: str | Path, *, frame: bool | None = None) -> RunData:
    """Loads a run folder written by ``safesync run``.

    Args:
        path: The run folder (or any file in it).
        frame: Return the series as a pandas DataFrame (True), as a dict of numpy arrays
            (False), or a DataFrame when pandas is installed (None, the default).

    Returns:
        The series, summary, resolved config and units. Units missing from the series file
        (a CSV, an NPZ) are taken from ``summary.json`` (``series.units``). A run interrupted
        at its first tick has 0 or 1 rows; one whose summary says no series were written
        (``series.files: []``: stopped in its set-up, or ``safesync sweep --summaries-only``)
        has no columns.

    Raises:
        InputError: ``path`` is not a run folder, or its summary, config or every series file
            is damaged (a damaged series file, or a ``timeseries.parquet`` safesync did not
            write, falls back to the next format).
    """
    folder = Path(path)
    if not folder.exists():
        raise InputError(f"{folder}: no such run folder")
    if folder.is_file():
        folder = folder.parent
    summary_path = folder / "summary.json"
    if not summary_path.is_file():
        raise InputError(f"{folder}: no summary.json; is it a run folder written by safesync run?")
    try:
        summary = json.loads(summary_path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as error:
        raise InputError(f"{summary_path}: cannot be read as JSON (damaged?): {error}") from error
    if not isinstance(summary, dict):
        raise InputError(f"{summary_path}: expected a JSON object, got {type(summary).__name__}")
    recorded = _json_object(summary.get("series"))
    recorded_units = _json_object(recorded.get("units"))
    if recorded.get("files") == [] and not any((folder / f).is_file() for f in SERIES_FILES):
        columns, units = {}, {}  # written without series (stopped in its set-up, summaries only)
    else:
        columns, units = _read_columns(folder, list(recorded_units))
    units = {name: units.get(name) or recorded_units.get(name, "") for name in columns}
    config = None
    config_path = folder / "config.resolved.yaml"
    if config_path.is_file():
        import yaml

        try:
            config = yaml.safe_load(config_path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, yaml.YAMLError) as error:
            raise InputError(f"{config_path}: cannot be read (damaged?): {error}") from error
    series: Any = columns
    if frame or frame is None:
        try:
            import pandas as pd
        except ImportError:
            if frame:
                raise
        else:
            series = pd.DataFrame(columns)
            series.attrs["units"] = units
    return RunData(folder, series, summary, config, units)
