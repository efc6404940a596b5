"""The rows of a recording a run needs, checked and repaired block by block in bounded memory.

:func:`scan_recording` reads a recording's CSV file a block at a time
(:mod:`safesync.human.recorded_csv`), applies the repair policy (:class:`RecordedRepair`) to
every row of the file, and keeps only the rows the run's window needs. The decisions are the
whole-file ones, row for row:

* a malformed or non-finite row is bad (an error, or dropped with ``drop_bad_rows``);
* without ``sort``, each good row is compared with the good row before it in the file (carried
  from block to block): an equal stamp is a duplicate, a smaller one an error;
* with ``sort``, the good rows are ordered by stamp (stable); this needs every good stamp and
  its line (16 B per good row of the file, the one cost proportional to the file);
* a duplicate (an equal stamp after the first) is an error or dropped
  (``drop_duplicate_stamps``); a gap longer than ``max_gap_s`` between consecutive kept stamps
  is an error or flagged;
* every problem of the file is reported at once (the first :data:`MAX_LISTED_PROBLEMS` of them
  listed), each with its file line.

The window. A run evaluates the recording between ``start_s`` and ``end_s`` of a
:class:`RecordingWindow` (for a run: -T and its duration). Kept are the rows with stamps in the
window widened by a margin of :func:`window_margin_s` on each side, the
:data:`WINDOW_MARGIN_ROWS` rows next to it on each side, and the file's first and last
stamps. The margin makes the derivative-estimating smoothing spline of
:mod:`safesync.human.recorded` on the kept rows equal, inside the window, to the spline on the
whole file to rounding: its end effect decays like exp(-x / d) with d = sqrt(2) (lam h)^(1/4)
(h the sample spacing), and the margin is at least 40 d (exp(-40) = 4e-18) and 1 s. The first and
last stamps keep the trajectory's span (``start_time``, ``end_time``) and its hold before and
after the record the whole file's. Between them and the margin rows the kept trajectory
interpolates over rows it did not keep: no time the run asks for. With ``lam=None`` (GCV) the
smoothing parameter is chosen on the kept rows.

Memory: the kept rows (the file's columns and the line, 8 B each: 32 B per row of ``t,x,y``),
one block, and with ``sort`` 16 B per good row of the file.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable
from typing import NamedTuple

import numpy as np

from safesync.exceptions import InputError
from safesync.human.recorded_bag import BagTopic
from safesync.human.recorded_csv import BLOCK_BYTES, CsvBlock, RecordingHeader
from safesync.human.recorded_source import open_recording
from safesync.settings.human_sections import NO_REPAIR, RecordedRepair
from safesync.settings.rules import shown

MAX_LISTED_PROBLEMS = 1000
"""Problems of a recording listed in the error (all are counted)."""

WINDOW_MARGIN_S = 1.0
"""Smallest margin [s] kept on each side of a run's window."""

WINDOW_MARGIN_ROWS = 32
"""Rows kept beyond the margin on each side of a run's window (the smoothing spline's end effect
decays by a factor of at least 3.7 per row: 3.7^-32 < 1e-18)."""

SPLINE_DECAY_LENGTHS = 40.0
"""The margin in decay lengths sqrt(2) (lam h)^(1/4) of the smoothing spline's end effect."""


class RecordingWindow(NamedTuple):
    """The times [s] at which a run evaluates a recording (the loader adds margins).

    Attributes:
        start_s: The earliest time (a run: -T, the delayed reference at its start).
        end_s: The latest time (a run: its duration).
    """

    start_s: float = -math.inf
    end_s: float = math.inf

    @property
    def whole(self) -> bool:
        """Whether the window is the whole recording (nothing is left out)."""
        return self.start_s == -math.inf and self.end_s == math.inf


WHOLE_RECORDING = RecordingWindow()
"""Every row of a recording (the loaders' default)."""


class RepairReport(NamedTuple):
    """What was read, repaired and kept: rows removed by reason, gaps longer than ``max_gap_s``.

    Attributes:
        rows_read: Data rows in the file.
        removed: Reason -> number of rows removed (``bad_rows``, ``duplicate_stamps``).
        sorted_rows: Rows that were out of stamp order before sorting.
        gaps: (start, end) stamps [s] of every gap longer than ``max_gap_s``.
        rows_kept: Rows of the trajectory (the run's window and margins; all without one).
        rows_outside_window: Good, distinct rows not kept (outside the window and margins).
    """

    rows_read: int
    removed: dict[str, int]
    sorted_rows: int
    gaps: tuple[tuple[float, float], ...]
    rows_kept: int = 0
    rows_outside_window: int = 0

    def as_dict(self) -> dict[str, object]:
        """Plain data for ``summary.json`` (``recording``): ``rows_read`` = ``rows_kept`` +
        the dropped rows (``rows_removed``, by reason) + ``rows_outside_window``;
        ``rows_out_of_order``: the rows the repair put back in stamp order."""
        return {
            "rows_read": self.rows_read,
            "rows_kept": self.rows_kept,
            "rows_outside_window": self.rows_outside_window,
            "rows_removed": dict(self.removed),
            "rows_out_of_order": self.sorted_rows,
            "gaps": [list(gap) for gap in self.gaps],
        }


class KeptRows(NamedTuple):
    """The rows of a recording a trajectory is built from, in stamp order.

    Attributes:
        header: The file's header.
        columns: The kept rows, one array of shape (k,) per column of the file (column-major:
            assembled one column at a time, see :func:`scan_recording`'s memory).
        lines: Their file lines, shape (k,).
        report: What was read, repaired and kept.
    """

    header: RecordingHeader
    columns: tuple[np.ndarray, ...]
    lines: np.ndarray
    report: RepairReport

    @property
    def rows(self) -> int:
        """The number of kept rows."""
        return int(self.lines.shape[0])

    def stacked(self, indices: tuple[int, ...] | None) -> np.ndarray | None:
        """The columns ``indices`` as one (k, len(indices)) table (a copy), or None."""
        if indices is None:
            return None
        return np.column_stack([self.columns[i] for i in indices])


def window_margin_s(lam: float | None, sample_period_s: float | None) -> float:
    """The margin [s] kept on each side of a window: max(1 s, 40 sqrt(2) (lam h)^(1/4)).

    Args:
        lam: The smoothing parameter [s^3] (None: GCV, the 1 s floor).
        sample_period_s: The sample spacing h [s] (None: unknown, the 1 s floor).
    """
    if lam is None or sample_period_s is None or not sample_period_s > 0.0:
        return WINDOW_MARGIN_S
    decay = math.sqrt(2.0) * (lam * sample_period_s) ** 0.25
    return max(WINDOW_MARGIN_S, SPLINE_DECAY_LENGTHS * decay)


class _Problems:
    """Problems of one kind, in file order: the first MAX_LISTED_PROBLEMS and the count."""

    def __init__(self) -> None:
        self.listed: list[str] = []
        self.count = 0

    def add(self, count: int, messages: Iterable[str]) -> None:
        """Counts ``count`` problems; lists the first of ``messages`` (an iterable) that fit."""
        room = MAX_LISTED_PROBLEMS - len(self.listed)
        if room > 0:
            for message in messages:
                self.listed.append(message)
                room -= 1
                if room == 0:
                    break
        self.count += count


class _Rows(NamedTuple):
    """Candidate rows: stamps, lines and the table (file columns)."""

    t: np.ndarray
    lines: np.ndarray
    table: np.ndarray


def _distinct(rows: _Rows) -> _Rows:
    """One row per stamp (the first in the file: the smallest line), in stamp order."""
    order = np.lexsort((rows.lines, rows.t))
    t = rows.t[order]
    first = np.ones(t.shape[0], dtype=bool)
    first[1:] = t[1:] != t[:-1]
    chosen = order[first]
    return _Rows(rows.t[chosen], rows.lines[chosen], rows.table[chosen])


def _nearest(t: np.ndarray, mask: np.ndarray, count: int, largest: bool) -> np.ndarray:
    """A mask of the stamps of ``t[mask]`` among its ``count`` largest (or smallest) values,
    ties included: a superset of the ``count`` largest (smallest) distinct stamps, so the
    margin rows are chosen from a few candidates, not from the whole block."""
    candidates = t[mask]
    if candidates.size <= count:
        return mask
    if largest:
        bound = np.partition(candidates, candidates.size - count)[candidates.size - count]
        return np.asarray(t >= bound)
    bound = np.partition(candidates, count - 1)[count - 1]
    return np.asarray(t <= bound)


def _joined(parts: list[_Rows], columns: int) -> _Rows:
    if not parts:
        return _Rows(np.empty(0), np.empty(0, dtype=np.int64), np.empty((0, columns)))
    return _Rows(*(np.concatenate(field) for field in zip(*parts, strict=True)))


class _Scan:
    """The state of a scan carried from block to block (local to :func:`scan_recording`)."""

    def __init__(self, header: RecordingHeader, repair: RecordedRepair) -> None:
        self.header, self.repair = header, repair
        self.columns = len(header.names)
        self.rows_read = self.bad = self.duplicates = 0
        self.bad_problems, self.order_problems, self.gap_problems = (
            _Problems(),
            _Problems(),
            _Problems(),
        )
        self.gaps: list[tuple[float, float]] = []
        self.previous: tuple[float, int] | None = None  # last good row (stamp, line)
        self.previous_kept: tuple[float, int] | None = None  # last distinct good row
        self.stamps: list[np.ndarray] = []  # sort: every good stamp and line
        self.stamp_lines: list[np.ndarray] = []
        # The window's rows, column-major: per file column (and the lines) a list of pieces.
        self.inside: list[list[np.ndarray]] = [[] for _ in range(self.columns + 1)]
        self.below = self.above = self.ends = _joined([], self.columns)
        self.low = self.high = math.nan

    # ------------------------------------------------------------------ per block

    def bad_rows(self, block: CsvBlock) -> np.ndarray:
        """Marks and reports the malformed and non-finite rows; returns the good ones' mask."""
        table, name, word = block.table, self.header.source, self.header.row_word
        finite = np.isfinite(table)
        good = finite.all(axis=1)
        bad = np.flatnonzero(~good)
        self.bad += bad.size
        if bad.size and not self.repair.drop_bad_rows:

            def messages():
                for row in bad:
                    if int(row) in block.malformed:
                        yield block.malformed[int(row)]
                        continue
                    column = int(np.flatnonzero(~finite[row])[0])
                    yield (
                        f"{name}, {word} {block.lines[row]}, column "
                        f"{self.header.names[column]!r}: {shown(table[row, column])} is not a "
                        "finite number"
                    )

            self.bad_problems.add(int(bad.size), messages())
        return np.asarray(good)

    def in_file_order(self, t: np.ndarray, lines: np.ndarray) -> np.ndarray:
        """Without sorting: duplicates and stamps out of order against the previous good row;
        the gaps between distinct rows. Returns the duplicate mask."""
        name, repair, word = self.header.source, self.repair, self.header.row_word
        if t.size == 0:
            return np.zeros(0, dtype=bool)
        before_t = np.concatenate(([self.previous[0]], t[:-1])) if self.previous else t[:-1]
        before_line = (
            np.concatenate(([self.previous[1]], lines[:-1])) if self.previous else lines[:-1]
        )
        offset = 0 if self.previous else 1
        current_t, current_line = t[offset:], lines[offset:]
        equal = current_t == before_t
        smaller = current_t < before_t
        duplicate = np.zeros(t.shape[0], dtype=bool)
        duplicate[offset:] = equal
        self.duplicates += int(equal.sum())
        flagged = smaller | (equal & (not repair.drop_duplicate_stamps))

        def messages():
            for i in np.flatnonzero(flagged):
                if equal[i]:
                    yield (
                        f"{name}, {word} {current_line[i]}, column 't': stamp "
                        f"{shown(current_t[i])} s repeats {word} {before_line[i]}; stamps must "
                        "strictly increase (human.repair.drop_duplicate_stamps keeps the first)"
                    )
                else:
                    yield (
                        f"{name}, {word} {current_line[i]}, column 't': time "
                        f"{shown(current_t[i])} s does not exceed the previous time "
                        f"{shown(before_t[i])} s ({word} {before_line[i]}); stamps must strictly "
                        "increase (human.repair.sort sorts them)"
                    )

        self.order_problems.add(int(flagged.sum()), messages())
        if t.size:
            self.previous = (float(t[-1]), int(lines[-1]))
        distinct_t, distinct_lines = t[~duplicate], lines[~duplicate]
        self.find_gaps(distinct_t, distinct_lines)
        return duplicate

    def find_gaps(self, t: np.ndarray, lines: np.ndarray) -> None:
        """Gaps longer than ``max_gap_s`` between consecutive distinct rows (carried on)."""
        if t.size == 0:
            return
        if self.repair.max_gap_s is not None:
            if self.previous_kept is not None:
                t = np.concatenate(([self.previous_kept[0]], t))
                lines = np.concatenate(([self.previous_kept[1]], lines))
            found = np.flatnonzero(np.diff(t) > self.repair.max_gap_s)
            self.gaps.extend((float(t[i]), float(t[i + 1])) for i in found)
            if self.repair.gaps == "error" and found.size:
                limit, name = self.repair.max_gap_s, self.header.source
                word = self.header.row_word
                self.gap_problems.add(
                    int(found.size),
                    (
                        f"{name}, {word} {lines[i + 1]}: a gap of {t[i + 1] - t[i]:g} s after "
                        f"t = {t[i]:g} s ({word} {lines[i]}) exceeds max_gap_s = {limit:g} s"
                        for i in found
                    ),
                )
        self.previous_kept = (float(t[-1]), int(lines[-1]))

    def keep(self, rows: _Rows) -> None:
        """Sorts good rows into the window, the margin rows below and above, and the ends."""
        inside = (rows.t >= self.low) & (rows.t <= self.high)
        if inside.any():
            for column in range(self.columns):
                self.inside[column].append(rows.table[inside, column])
            self.inside[-1].append(rows.lines[inside])
        for side in ("below", "above"):
            mask = rows.t < self.low if side == "below" else rows.t > self.high
            mask &= _nearest(rows.t, mask, WINDOW_MARGIN_ROWS, largest=side == "below")
            if mask.any():
                merged = _distinct(
                    _joined([getattr(self, side), _Rows(*(f[mask] for f in rows))], self.columns)
                )
                chosen = (
                    slice(-WINDOW_MARGIN_ROWS, None)
                    if side == "below"
                    else slice(0, WINDOW_MARGIN_ROWS)
                )
                setattr(self, side, _Rows(*(f[chosen] for f in merged)))
        if rows.t.size:
            lowest, highest = int(np.argmin(rows.t)), int(np.argmax(rows.t))
            candidates = _Rows(*(f[[lowest, highest]] for f in rows))
            merged = _distinct(_joined([self.ends, candidates], self.columns))
            self.ends = _Rows(*(f[[0, -1]] for f in merged))

    # ------------------------------------------------------------------ at the end

    def sorted_order(self) -> int:
        """With ``sort``: duplicates and gaps in stamp order; returns the rows out of order."""
        name, repair, word = self.header.source, self.repair, self.header.row_word
        t = np.concatenate(self.stamps) if self.stamps else np.empty(0)
        lines = np.concatenate(self.stamp_lines) if self.stamp_lines else np.empty(0, np.int64)
        self.stamps = self.stamp_lines = []
        order = np.argsort(t, kind="stable")
        out_of_order = int(np.count_nonzero(order != np.arange(order.shape[0])))
        t, lines = t[order], lines[order]
        del order
        duplicate = np.zeros(t.shape[0], dtype=bool)
        duplicate[1:] = t[1:] == t[:-1]
        self.duplicates = int(duplicate.sum())
        if self.duplicates and not repair.drop_duplicate_stamps:
            self.order_problems.add(
                self.duplicates,
                (
                    f"{name}, {word} {lines[i]}, column 't': stamp {shown(t[i])} s repeats "
                    f"{word} {lines[i - 1]}; stamps must strictly increase "
                    "(human.repair.drop_duplicate_stamps keeps the first)"
                    for i in np.flatnonzero(duplicate)
                ),
            )
        self.find_gaps(t[~duplicate], lines[~duplicate])
        return out_of_order

    def raise_problems(self) -> None:
        kinds = (self.bad_problems, self.order_problems, self.gap_problems)
        total = sum(kind.count for kind in kinds)
        if not total:
            return
        listed = [message for kind in kinds for message in kind.listed][:MAX_LISTED_PROBLEMS]
        if total > len(listed):
            listed.append(f"... and {total - len(listed)} more")
        count = f"{total} problems" if total > 1 else "1 problem"
        name = self.header.source
        raise InputError(f"{name}: {count} in the recording:\n  " + "\n  ".join(listed))


def _distinct_inside(scan: _Scan) -> None:
    """With ``sort``: the window's rows in stamp order, one per stamp (the first in the file),
    a column at a time (the peak: the rows, one column and the order)."""
    time = scan.header.layout.time
    pieces = scan.inside
    t = np.concatenate(pieces[time]) if pieces[time] else np.empty(0)
    lines = np.concatenate(pieces[-1]) if pieces[-1] else np.empty(0, dtype=np.int64)
    order = np.lexsort((lines, t))
    first = np.ones(order.shape[0], dtype=bool)
    first[1:] = t[order][1:] != t[order][:-1]
    order = order[first]
    del t, lines, first
    for column_pieces in pieces:
        if not column_pieces:
            continue
        joined = np.concatenate(column_pieces)
        column_pieces.clear()
        column_pieces.append(joined[order])
        del joined


def _kept_rows(scan: _Scan) -> tuple[tuple[np.ndarray, ...], np.ndarray]:
    """The first stamp and margin rows below the window, its rows, those above and the last
    stamp, in stamp order: (columns, lines). Assembled a column at a time, each column's pieces
    let go once it is joined (the peak: the rows and one column, not twice the rows)."""
    head = _distinct(_joined([scan.ends, scan.below], scan.columns))
    tail = _distinct(_joined([scan.ends, scan.above], scan.columns))
    head = _Rows(*(f[head.t < scan.low] for f in head))
    tail = _Rows(*(f[tail.t > scan.high] for f in tail))
    joined = []
    for column, pieces in enumerate(scan.inside):
        first, last = (
            (head.lines, tail.lines)
            if column == scan.columns
            else (head.table[:, column], tail.table[:, column])
        )
        joined.append(np.concatenate([first, *pieces, last]))
        pieces.clear()
    return tuple(joined[:-1]), joined[-1]


def _sample_period(t: np.ndarray) -> float | None:
    """The median spacing of the distinct stamps ``t`` [s], or None (fewer than 2)."""
    steps = np.diff(np.unique(t))
    return float(np.median(steps)) if steps.size else None


def scan_recording(
    path: str | os.PathLike[str],
    repair: RecordedRepair = NO_REPAIR,
    window: RecordingWindow = WHOLE_RECORDING,
    lam: float | None = None,
    block_bytes: int = BLOCK_BYTES,
    bag: BagTopic | None = None,
) -> KeptRows:
    """Reads, checks and repairs a recording block by block; keeps the rows ``window`` needs.

    Args:
        path: The CSV file (format: :mod:`safesync.human.recorded`).
        repair: What to repair (default nothing: every fault is an error).
        window: The times the run evaluates (default: the whole recording).
        lam: The smoothing parameter of the derivative estimate [s^3] (sets the margin).
        block_bytes: Bytes read per block (the result does not depend on it).
        bag: What of a ROS 2 bag is the hand, when ``path`` is a bag
            (:mod:`safesync.human.recorded_bag`; its messages are the rows).

    Returns:
        The kept rows in stamp order, one per stamp, and the report.

    Raises:
        InputError: A missing or unreadable file, a bad header, or every problem of the rows
            that the repair does not repair, each with its file line.
    """
    header, blocks = open_recording(path, bag, block_bytes)
    scan = _Scan(header, repair)
    time = header.layout.time
    for block in blocks:
        scan.rows_read += block.table.shape[0]
        good = scan.bad_rows(block)
        if good.all():  # the common case: views, no copy of the block
            rows = _Rows(block.table[:, time], block.lines, block.table)
        else:
            rows = _Rows(block.table[good, time], block.lines[good], block.table[good])
        if math.isnan(scan.low) and rows.t.size:
            margin = 0.0 if window.whole else window_margin_s(lam, _sample_period(rows.t))
            scan.low, scan.high = window.start_s - margin, window.end_s + margin
        if repair.sort:
            scan.stamps.append(rows.t)
            scan.stamp_lines.append(rows.lines)
        else:
            duplicate = scan.in_file_order(rows.t, rows.lines)
            rows = _Rows(*(field[~duplicate] for field in rows))
        scan.keep(rows)
    out_of_order = scan.sorted_order() if repair.sort else 0
    scan.raise_problems()
    if repair.sort:  # the window's rows in file order, duplicates included
        _distinct_inside(scan)
    columns, lines = _kept_rows(scan)
    distinct = scan.rows_read - scan.bad - scan.duplicates
    removed = {}
    if scan.bad:
        removed["bad_rows"] = scan.bad
    if scan.duplicates:
        removed["duplicate_stamps"] = scan.duplicates
    report = RepairReport(
        scan.rows_read,
        removed,
        out_of_order,
        tuple(scan.gaps),
        int(lines.shape[0]),
        distinct - int(lines.shape[0]),
    )
    return KeptRows(header, columns, lines, report)
