"""Two run folders compared: the series column by column, the summaries key by key.

The question a change raises ("did my new URDF, my upgrade of safesync, my refactoring change
the results?") answered from the folders alone, as ``safesync compare RUN_A RUN_B`` and
:func:`compare_runs`:

* **Series**: every column of both runs (:func:`~safesync.results.series_format.load_run`'s
  names, ``q.joint2``, ``e_pT.x``, ...). By default a column is the same when its values are
  the same bits (``-0.0`` and ``0.0`` differ, NaN equals a NaN of the same bits): the test for
  "bit-identical results". With a tolerance (``rtol``, ``atol``) two values are the same when
  ``|a - b| <= atol + rtol |b|`` (:func:`numpy.isclose`, NaN equal to NaN). A difference names
  the column, the first row and time [s] where it differs, how many rows differ and the largest
  ``|a - b|``; a column only one run has, or of another length, is a difference of its own.
* **Summaries**: every key of ``summary.json`` (nested keys joined by dots, list entries by
  their index: ``max_abs_ep_over_km.1``), numbers compared by the same rule, except
  :data:`MACHINE_KEYS`, which measure the machine or the installation, not the run.

Whether the two resolved configs are the same (``provenance.config_sha256``) is reported beside
(``same_config``): two runs of different configs can still have the same results.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal, NamedTuple

import numpy as np

from safesync.exceptions import InputError
from safesync.results.series_format import load_run

MACHINE_KEYS = frozenset({"wall_s", "realtime_factor", "provenance", "robot"})
"""Summary keys left out of the comparison: the wall time [s] and real-time factor (the
machine), ``provenance`` (versions, host, command line, start time; its ``config_sha256`` gives
``same_config``) and ``robot`` (the URDF's path on this installation)."""

ColumnDifferenceKind = Literal["only_in_a", "only_in_b", "rows", "values"]


class ColumnDifference(NamedTuple):
    """One series column that differs.

    Attributes:
        column: The column's name (``e_p.x``).
        kind: ``values`` (same length, some values differ), ``rows`` (another number of rows),
            ``only_in_a`` / ``only_in_b`` (the other run has no such column).
        rows_a: Rows of the column in run a (0 when it has none).
        rows_b: Rows of the column in run b.
        first_row: The first row whose values differ (``values`` only, else None).
        first_time_s: Run a's ``t`` at that row [s] (None without a ``t`` column).
        differing_rows: How many rows differ (``values`` only, else None).
        max_abs_difference: The largest finite |a - b| over the rows (in the column's unit;
            inf where one value is finite and the other not, NaN for non-numeric columns).
    """

    column: str
    kind: ColumnDifferenceKind
    rows_a: int
    rows_b: int
    first_row: int | None = None
    first_time_s: float | None = None
    differing_rows: int | None = None
    max_abs_difference: float | None = None


class SummaryDifference(NamedTuple):
    """One summary key whose values differ (``None`` where a run has no such key).

    Attributes:
        key: The dotted key (``counters.holds``, ``max_abs_ep_over_km.1``).
        a: Run a's value.
        b: Run b's value.
    """

    key: str
    a: Any
    b: Any


class RunComparison(NamedTuple):
    """What :func:`compare_runs` found.

    Attributes:
        folder_a: Run a's folder.
        folder_b: Run b's folder.
        columns_compared: Columns both runs have.
        rows_a: Rows of run a's series.
        rows_b: Rows of run b's series.
        columns: The columns that differ, in run a's column order, then b's extra ones.
        summary: The summary keys that differ, sorted.
        same_config: Whether both resolved configs have the same ``config_sha256`` (None when a
            summary does not say).
        rtol: The relative tolerance used (0: exact).
        atol: The absolute tolerance used, in each column's unit (0: exact).
    """

    folder_a: Path
    folder_b: Path
    columns_compared: int
    rows_a: int
    rows_b: int
    columns: tuple[ColumnDifference, ...]
    summary: tuple[SummaryDifference, ...]
    same_config: bool | None
    rtol: float
    atol: float

    @property
    def identical(self) -> bool:
        """No column and no summary key differs."""
        return not self.columns and not self.summary


def compare_runs(
    folder_a: str | Path, folder_b: str | Path, *, rtol: float = 0.0, atol: float = 0.0
) -> RunComparison:
    """Compares two run folders (module docstring).

    Args:
        folder_a: A run folder written by ``safesync run`` (or ``live``, a sweep's run).
        folder_b: The other one.
        rtol: Relative tolerance (>= 0, 0 with ``atol`` 0: the same bits).
        atol: Absolute tolerance, in each column's (and number's) unit (>= 0).

    Returns:
        The differences, column by column and key by key.

    Raises:
        InputError: A folder is not a run folder or cannot be read, or a tolerance is not a
            finite number >= 0.
    """
    rtol = _tolerance(rtol, "rtol")
    atol = _tolerance(atol, "atol")
    a = load_run(folder_a, frame=False)
    b = load_run(folder_b, frame=False)
    series_a: Mapping[str, np.ndarray] = a.series
    series_b: Mapping[str, np.ndarray] = b.series
    time = series_a.get("t")
    columns = [
        difference
        for name in series_a
        if (difference := _column_difference(name, series_a, series_b, time, rtol, atol))
    ]
    columns += [ColumnDifference(name, "only_in_b", 0, len(series_b[name]))
                for name in series_b if name not in series_a]  # fmt: skip
    return RunComparison(
        folder_a=a.folder,
        folder_b=b.folder,
        columns_compared=sum(name in series_b for name in series_a),
        rows_a=_rows(series_a),
        rows_b=_rows(series_b),
        columns=tuple(columns),
        summary=tuple(_summary_differences(a.summary, b.summary, rtol, atol)),
        same_config=_same_config(a.summary, b.summary),
        rtol=rtol,
        atol=atol,
    )


def _tolerance(value: object, name: str) -> float:
    if (
        isinstance(value, bool) or not isinstance(value, (int, float))
        or not math.isfinite(value) or value < 0
    ):  # fmt: skip
        raise InputError(f"{name} must be a finite number >= 0, got {value!r}")
    return float(value)


def _rows(series: Mapping[str, np.ndarray]) -> int:
    return max((len(column) for column in series.values()), default=0)


def _numeric(a: np.ndarray, b: np.ndarray) -> bool:
    """Both columns of numbers (float, int, unsigned, bool)."""
    return a.dtype.kind in "fiub" and b.dtype.kind in "fiub"


def _same_values(a: np.ndarray, b: np.ndarray, rtol: float, atol: float) -> np.ndarray:
    """Row by row, whether a and b (same length) are the same: the module docstring's rule, for
    the series' columns and the summaries' numbers alike."""
    if not _numeric(a, b):
        return np.array([x == y for x, y in zip(a.tolist(), b.tolist(), strict=True)], dtype=bool)
    if rtol == 0.0 and atol == 0.0:
        x, y = a.astype(np.float64), b.astype(np.float64)
        return x.view(np.uint64) == y.view(np.uint64)
    return np.isclose(a, b, rtol=rtol, atol=atol, equal_nan=True)


def _column_difference(
    name: str,
    series_a: Mapping[str, np.ndarray],
    series_b: Mapping[str, np.ndarray],
    time: np.ndarray | None,
    rtol: float,
    atol: float,
) -> ColumnDifference | None:
    """Column ``name`` of run a against run b's, or None when they are the same."""
    a = np.asarray(series_a[name])
    if name not in series_b:
        return ColumnDifference(name, "only_in_a", len(a), 0)
    b = np.asarray(series_b[name])
    if len(a) != len(b):
        return ColumnDifference(name, "rows", len(a), len(b))
    same = _same_values(a, b, rtol, atol)
    if same.all():
        return None
    first = int(np.argmin(same))
    first_time = None if time is None or len(time) <= first else float(time[first])
    return ColumnDifference(
        name, "values", len(a), len(b), first_row=first, first_time_s=first_time,
        differing_rows=int((~same).sum()), max_abs_difference=_max_abs_difference(a, b, same),
    )  # fmt: skip


def _max_abs_difference(a: np.ndarray, b: np.ndarray, same: np.ndarray) -> float:
    """The largest |a - b| over the differing rows (inf where only one value is finite)."""
    if not _numeric(a, b):
        return math.nan
    x, y = a[~same].astype(np.float64), b[~same].astype(np.float64)
    with np.errstate(invalid="ignore", over="ignore"):
        gap = np.abs(x - y)
    both_nan = np.isnan(x) & np.isnan(y)  # (NaNs of other bits: no distance)
    gap = np.where(np.isfinite(x) & np.isfinite(y), gap, np.where(both_nan, 0.0, math.inf))
    return float(gap.max())


_MISSING = object()


def _same_leaf(a: Any, b: Any, rtol: float, atol: float) -> bool:
    """Two JSON values the same: numbers by the series' rule (:func:`_same_values`), anything
    else (strings, booleans, null) by type and ``==``."""
    numbers = (int, float)
    if isinstance(a, numbers) and isinstance(b, numbers) and not isinstance(a, bool) \
            and not isinstance(b, bool):  # fmt: skip
        return bool(_same_values(np.array([a], dtype=np.float64),
                                 np.array([b], dtype=np.float64), rtol, atol)[0])  # fmt: skip
    return type(a) is type(b) and a == b


def _walk(
    a: Any, b: Any, key: str, rtol: float, atol: float, out: list[SummaryDifference]
) -> None:
    """Appends the differences of two JSON values at ``key``: objects key by key, lists of one
    length entry by entry (``key.index``), anything else (a missing key, lists of two lengths,
    a leaf) as one difference."""
    if isinstance(a, Mapping) and isinstance(b, Mapping):
        for name in sorted(a.keys() | b.keys()):
            _walk(a.get(name, _MISSING), b.get(name, _MISSING),
                  f"{key}.{name}" if key else str(name), rtol, atol, out)  # fmt: skip
    elif isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        for index, (x, y) in enumerate(zip(a, b, strict=True)):
            _walk(x, y, f"{key}.{index}", rtol, atol, out)
    elif a is _MISSING or b is _MISSING or not _same_leaf(a, b, rtol, atol):
        out.append(SummaryDifference(key, None if a is _MISSING else a,
                                     None if b is _MISSING else b))  # fmt: skip


def _summary_differences(
    a: Mapping[str, Any], b: Mapping[str, Any], rtol: float, atol: float
) -> list[SummaryDifference]:
    """The summaries' differences, :data:`MACHINE_KEYS` left out, sorted by key."""
    differences: list[SummaryDifference] = []
    _walk({key: value for key, value in a.items() if key not in MACHINE_KEYS},
          {key: value for key, value in b.items() if key not in MACHINE_KEYS},
          "", rtol, atol, differences)  # fmt: skip
    return differences


def _same_config(a: Mapping[str, Any], b: Mapping[str, Any]) -> bool | None:
    digests = [
        summary.get("provenance", {}).get("config_sha256")
        if isinstance(summary.get("provenance"), Mapping) else None
        for summary in (a, b)
    ]  # fmt: skip
    if None in digests:
        return None
    return digests[0] == digests[1]
