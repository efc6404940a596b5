"""Parquet files that safesync writes, and reading them back only when safesync wrote them.

Two kinds of Parquet file come out of safesync: a run's ``timeseries.parquet``
(:mod:`~safesync.results.series_format`) and a sweep's ``results.parquet``
(:mod:`safesync.sweep.table`). Each carries a marker in its schema metadata,
``safesync.format`` (:data:`TIMESERIES_FORMAT` or :data:`RESULTS_FORMAT`) and
``safesync.version``, so a Parquet file of some other program (or of the other kind) is refused
by name instead of being read as results.

Files written before the marker existed are recognised by what they always held: a run's series
by its ``safesync.units`` metadata, a sweep's table by its identity columns
(:data:`RESULTS_COLUMNS`).

:func:`read_safesync_parquet` turns every way reading can fail (no file, a folder, a file cut
short, not Parquet at all, foreign) into an :class:`~safesync.exceptions.InputError` that names
the file and what is wrong; :func:`load_results_table` reads a sweep folder's table with it.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any, NamedTuple

from safesync.exceptions import InputError

__all__ = [
    "FORMAT_KEY",
    "RESULTS_COLUMNS",
    "RESULTS_FORMAT",
    "TABLE_PARQUET",
    "TIMESERIES_FORMAT",
    "ParquetKind",
    "format_metadata",
    "load_results_table",
    "marked_parquet_bytes",
    "read_safesync_parquet",
]

FORMAT_KEY = b"safesync.format"
"""The schema metadata key of the marker."""
VERSION_KEY = b"safesync.version"
"""The schema metadata key of the safesync version that wrote the file."""

TIMESERIES_FORMAT = "safesync.timeseries/1"
"""The marker of a run's ``timeseries.parquet``."""
RESULTS_FORMAT = "safesync.sweep-results/1"
"""The marker of a sweep's ``results.parquet``."""

RESULTS_COLUMNS = ("point", "config_hash", "status", "safesync_version")
"""The columns every sweep results table has held (how a table without the marker is known)."""

TABLE_PARQUET = "results.parquet"
"""The table's name in a sweep folder."""


class ParquetKind(NamedTuple):
    """What a reader expects.

    Attributes:
        marker: The ``safesync.format`` value.
        description: What the file is, for messages (``a run's time series``).
        legacy_metadata: A schema metadata key that files written before the marker carry.
        legacy_columns: Columns that files written before the marker always hold.
    """

    marker: str
    description: str
    legacy_metadata: bytes | None = None
    legacy_columns: tuple[str, ...] = ()


TIMESERIES = ParquetKind(
    TIMESERIES_FORMAT, "a run's time series", legacy_metadata=b"safesync.units"
)
"""``timeseries.parquet`` of a run folder."""
RESULTS = ParquetKind(RESULTS_FORMAT, "a sweep's results table", legacy_columns=RESULTS_COLUMNS)
"""``results.parquet`` of a sweep folder."""


def format_metadata(marker: str) -> dict[bytes, bytes]:
    """The schema metadata entries that mark a file as safesync's (format and version)."""
    from safesync.version import __version__

    return {FORMAT_KEY: marker.encode(), VERSION_KEY: __version__.encode()}


def marked_parquet_bytes(frame: Any, marker: str) -> bytes:
    """A pandas DataFrame as Parquet bytes (no index) with the safesync marker in its schema.

    Args:
        frame: The table (a pandas DataFrame).
        marker: :data:`RESULTS_FORMAT` for a sweep's table.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_pandas(frame, preserve_index=False)
    metadata = {**(table.schema.metadata or {}), **format_metadata(marker)}
    sink = pa.BufferOutputStream()
    pq.write_table(table.replace_schema_metadata(metadata), sink)
    return sink.getvalue().to_pybytes()


def _why_not_ours(schema: Any, kind: ParquetKind) -> str | None:
    """None when the schema is safesync's of this kind; otherwise what is missing."""
    metadata = schema.metadata or {}
    marker = metadata.get(FORMAT_KEY)
    if marker is not None:
        if marker.decode(errors="replace") == kind.marker:
            return None
        return f"it is marked {marker.decode(errors='replace')!r}, not {kind.marker!r}"
    if kind.legacy_metadata is not None and kind.legacy_metadata in metadata:
        return None
    missing = [c for c in kind.legacy_columns if c not in schema.names]
    if kind.legacy_columns and not missing:
        return None
    what = [f"no {FORMAT_KEY.decode()!r} marker in its schema metadata"]
    if kind.legacy_metadata is not None:
        what.append(f"no {kind.legacy_metadata.decode()!r}")
    if missing:
        what.append("no column " + ", ".join(repr(c) for c in missing))
    return "; ".join(what)


def read_safesync_parquet(path: str | Path, kind: ParquetKind) -> Any:
    """Reads a Parquet file that safesync wrote, as a ``pyarrow.Table``.

    Args:
        path: The file.
        kind: What it should be (:data:`TIMESERIES`, :data:`RESULTS`).

    Raises:
        InputError: The file is missing or a folder, does not read as Parquet (cut short,
            damaged, not Parquet), or was not written by safesync as this kind (the message
            says what is missing).
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: no such file (expected {kind.description})")
    if not path.is_file():
        raise InputError(f"{path}: not a file (expected {kind.description})")
    try:
        schema = pq.read_schema(path)
        problem = _why_not_ours(schema, kind)
        if problem is not None:
            raise InputError(
                f"{path}: not {kind.description} written by safesync: {problem}"
            )
        return pq.read_table(path)
    except (pa.ArrowException, OSError) as error:
        raise InputError(
            f"{path}: cannot be read as Parquet (cut short or damaged?): "
            f"{type(error).__name__}: {error}"
        ) from error


def load_results_table(folder: str | Path, columns: Sequence[str] | None = None) -> Any:
    """The results table of a sweep folder (``results.parquet``) as a pandas DataFrame.

    Args:
        folder: The sweep folder (or its ``results.parquet``).
        columns: Read only these columns (default: all).

    Raises:
        InputError: No such folder, no table in it (the sweep has not finished or been
            interrupted yet), a table cut short or damaged, or a Parquet file safesync did not
            write; the message names the file. Running the same sweep again on the folder
            rewrites the table from its runs' ``row.json`` files without running them again.
    """
    folder = Path(folder)
    if folder.is_file():
        path = folder
    elif not folder.exists():
        raise InputError(f"{folder}: no such sweep folder")
    else:
        path = folder / TABLE_PARQUET
        if not path.exists():
            raise InputError(
                f"{folder}: no {TABLE_PARQUET}: not a sweep folder, or its sweep has not yet "
                "finished a run (the table is written when the sweep ends or is interrupted)"
            )
    try:
        table = read_safesync_parquet(path, RESULTS)
    except InputError as error:
        if not (path.parent / "sweep.json").is_file():
            raise
        raise InputError(
            f"{error}; the same sweep run again on its folder rewrites the table from the "
            "runs' row.json files (finished runs are not made again)"
        ) from error
    if columns is not None:
        missing = [c for c in columns if c not in table.column_names]
        if missing:
            raise InputError(f"{path}: no column {', '.join(map(repr, missing))}")
        table = table.select(list(columns))
    return table.to_pandas()
