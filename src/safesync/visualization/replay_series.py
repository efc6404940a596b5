"""The few series a replay draws, read from a run folder without reading the rest.

A run folder holds every recorded series three times (``timeseries.parquet``, ``.csv``,
``.npz``; see :mod:`safesync.results.series_format`). An animation needs five of them (``t``,
``q``, ``p``, ``p_h``, ``p_hT``: about 10 of a planar run's 35 columns), so this reader asks
each format for those columns only (Parquet's column projection, the CSV reader's
``include_columns``, the NPZ archive's members one by one) and takes the first format that
reads, as :func:`safesync.results.series_format.load_run` does: a damaged file (a copy cut
short, a run killed while writing) falls back to the next one.

A series comes back as it was recorded: ``t`` of shape (N,), the others (N, width), whether the
file stores one column per component (``q.joint1``, ``q.joint2``: Parquet, CSV) or one array per
series (NPZ).
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from safesync.exceptions import InputError

SERIES_FORMATS = ("parquet", "csv", "npz")
"""Series files tried, in this order: ``timeseries.<format>``."""


class SeriesReadError(InputError):
    """No series file of a run folder holds the series asked for in a form that reads."""


def _column_groups(names: Sequence[str], series: Sequence[str]) -> dict[str, list[str]]:
    """The file's columns of each series: ``name`` itself or ``name.<component>``, in file
    order (``p`` does not take ``p_h.x``: the separator is the dot)."""
    groups = {s: [c for c in names if c == s or c.startswith(f"{s}.")] for s in series}
    missing = [s for s, columns in groups.items() if not columns]
    if missing:
        raise KeyError(f"no column of series {', '.join(missing)}")
    return groups


def _stack(groups: dict[str, list[str]], column) -> dict[str, np.ndarray]:
    return {
        s: np.column_stack([np.asarray(column(c), dtype=float) for c in columns])
        for s, columns in groups.items()
    }


def _read_parquet(path: Path, series: Sequence[str]) -> dict[str, np.ndarray]:
    import pyarrow.parquet as pq

    parquet = pq.ParquetFile(path)  # not pq.read_table: that imports pyarrow.dataset and pandas
    groups = _column_groups(parquet.schema_arrow.names, series)
    table = parquet.read(columns=[c for columns in groups.values() for c in columns])
    return _stack(groups, lambda name: table.column(name).to_numpy())


def _read_csv(path: Path, series: Sequence[str]) -> dict[str, np.ndarray]:
    import pyarrow.csv as pc

    with path.open(newline="", encoding="utf-8") as handle:
        header = next(csv.reader(handle), [])
    groups = _column_groups(header, series)
    wanted = [c for columns in groups.values() for c in columns]
    table = pc.read_csv(path, convert_options=pc.ConvertOptions(include_columns=wanted))
    return _stack(groups, lambda name: table.column(name).to_numpy())


def _read_npz(path: Path, series: Sequence[str]) -> dict[str, np.ndarray]:
    with np.load(path) as archive:
        missing = [s for s in series if s not in archive.files]
        if missing:
            raise KeyError(f"no array of series {', '.join(missing)}")
        arrays = {s: np.asarray(archive[s], dtype=float) for s in series}
    return {s: a.reshape(a.shape[0], -1) if a.ndim != 2 else a for s, a in arrays.items()}


READERS = {"parquet": _read_parquet, "csv": _read_csv, "npz": _read_npz}


def _checked(arrays: dict[str, np.ndarray], path: Path) -> dict[str, np.ndarray]:
    """One row per sample in every series, ``t`` flattened to (N,)."""
    rows = {s: a.shape[0] for s, a in arrays.items()}
    if len(set(rows.values())) > 1:
        raise ValueError(f"series of different lengths: {rows}")
    out = dict(arrays)
    if "t" in out:
        if out["t"].ndim == 2 and out["t"].shape[1] != 1:
            raise ValueError(f"t has {out['t'].shape[1]} columns, expected 1")
        out["t"] = out["t"].reshape(-1)
    return out


def read_series(folder: Path, series: Sequence[str]) -> dict[str, np.ndarray]:
    """The named series of a run folder, from the first series file that holds them.

    Args:
        folder: A run folder.
        series: Series names (``t``, ``q``, ``p``, ...).

    Returns:
        Name -> array: ``t`` (N,), every other series (N, width).

    Raises:
        SeriesReadError: No series file, or none that reads and holds every series asked for
            (each file's problem named).
    """
    problems = []
    for ext in SERIES_FORMATS:
        path = folder / f"timeseries.{ext}"
        if not path.is_file():
            continue
        try:
            return _checked(READERS[ext](path, series), path)
        except KeyError as error:
            problems.append(f"{path.name}: {error.args[0]}")
        except Exception as error:  # pyarrow, zipfile and numpy raise their own types
            problems.append(f"{path.name}: {type(error).__name__}: {error}")
    if problems:
        raise SeriesReadError(
            f"{folder}: no series file holds the series a replay needs "
            f"({', '.join(series)}) in a form that reads: " + "; ".join(problems)
        )
    raise SeriesReadError(
        f"{folder}: no timeseries.parquet, timeseries.csv or timeseries.npz; is it a run folder "
        "written by `safesync run`?"
    )
