"""The block-by-block recording loader decides every row as the whole-file reader does.

The oracle is the whole-file reader and repair of safesync before issue 16 (one ``csv.reader``
over the file, ``float`` per field, one pass over the rows), copied here verbatim in spirit and
independent of :mod:`safesync.human.recorded_csv` and :mod:`safesync.human.recorded_window`:
the block reader (pyarrow for plain blocks, ``csv`` for the others, blocks cut anywhere) must
give the same rows, lines, repair report and problems, on random files with every kind of
fault, for every repair policy and block size.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from safesync.exceptions import InputError
from safesync.human.recorded import RecordedTrajectory, read_recording
from safesync.human.recorded_window import (
    WINDOW_MARGIN_ROWS,
    RecordedRepair,
    RecordingWindow,
    scan_recording,
    window_margin_s,
)
from safesync.settings.rules import shown

# --------------------------------------------------------------------------- the oracle


def _oracle_read(path: Path) -> tuple[list[str], np.ndarray, list[int], dict[int, str]]:
    """Header, table (NaN for malformed rows), file lines and problems, the whole file at once."""
    with open(path, newline="", encoding="utf-8") as stream:
        records = [
            (number, row)
            for number, row in enumerate(csv.reader(stream), start=1)
            if row and any(f.strip() for f in row) and not row[0].lstrip().startswith("#")
        ]
    header = [name.strip().lower() for name in records[0][1]]
    table = np.full((len(records) - 1, len(header)), np.nan)
    lines, malformed = [], {}
    for index, (number, row) in enumerate(records[1:]):
        lines.append(number)
        if len(row) != len(header):
            malformed[index] = (
                f"{path}, line {number}: {len(row)} fields, but the header has {len(header)}"
            )
            continue
        for column, field in enumerate(row):
            try:
                table[index, column] = float(field)
            except ValueError:
                malformed[index] = (
                    f"{path}, line {number}, column {header[column]!r}: {field!r} is not a number"
                )
                table[index, :] = np.nan
                break
    return header, table, lines, malformed


def _oracle(path: Path, repair: RecordedRepair):
    """(kept table, kept lines, report fields) or the sorted problems, row by row."""
    header, table, lines, malformed = _oracle_read(path)
    t = table[:, 0]
    problems = []
    bad = np.zeros(t.shape[0], dtype=bool)
    for row in range(t.shape[0]):
        if row in malformed or not np.isfinite(table[row]).all():
            bad[row] = True
            if not repair.drop_bad_rows:
                if row in malformed:
                    problems.append(malformed[row])
                else:
                    column = int(np.flatnonzero(~np.isfinite(table[row]))[0])
                    problems.append(
                        f"{path}, line {lines[row]}, column {header[column]!r}: "
                        f"{shown(table[row, column])} is not a finite number"
                    )
    rows = np.flatnonzero(~bad)
    order = rows[np.argsort(t[rows], kind="stable")] if repair.sort else rows
    out_of_order = int(np.count_nonzero(order != rows))
    duplicate = np.zeros(order.shape[0], dtype=bool)
    for i in range(1, order.shape[0]):
        row, previous = order[i], order[i - 1]
        if t[row] == t[previous]:
            duplicate[i] = True
            if not repair.drop_duplicate_stamps:
                problems.append(
                    f"{path}, line {lines[row]}, column 't': stamp {shown(t[row])} s repeats line "
                    f"{lines[previous]}; stamps must strictly increase "
                    "(human.repair.drop_duplicate_stamps keeps the first)"
                )
        elif t[row] < t[previous] and not repair.sort:
            problems.append(
                f"{path}, line {lines[row]}, column 't': time {shown(t[row])} s does not exceed "
                f"the previous time {shown(t[previous])} s (line {lines[previous]}); stamps must "
                "strictly increase (human.repair.sort sorts them)"
            )
    order = order[~duplicate]
    gaps = []
    if repair.max_gap_s is not None:
        for i in range(order.shape[0] - 1):
            start, end = t[order[i]], t[order[i + 1]]
            if end - start > repair.max_gap_s:
                gaps.append((float(start), float(end)))
                if repair.gaps == "error":
                    problems.append(
                        f"{path}, line {lines[order[i + 1]]}: a gap of {end - start:g} s after "
                        f"t = {start:g} s (line {lines[order[i]]}) exceeds max_gap_s = "
                        f"{repair.max_gap_s:g} s"
                    )
    if problems:
        return sorted(problems)
    removed = {}
    if bad.any():
        removed["bad_rows"] = int(bad.sum())
    if duplicate.any():
        removed["duplicate_stamps"] = int(duplicate.sum())
    report = (t.shape[0], removed, out_of_order, tuple(gaps))
    return table[order], np.array(lines, dtype=np.int64)[order], report


# --------------------------------------------------------------------------- random files

_NUMBER_TEXT = st.text(alphabet="0123456789.eE+-naifINFx_ ", min_size=1, max_size=6)
_ODD_NUMBER = st.sampled_from(
    ["1e-3", "+.5", " 2 ", "1_0", "0x10", "\u0661", "infinity", "-0", "NaN", "-inf", "1.", "."]
)


@st.composite
def _field(draw) -> str:
    kind = draw(st.integers(0, 9))
    if kind <= 6:
        return repr(draw(st.floats(-2.0, 2.0, allow_nan=False)))
    if kind == 7:
        return draw(_ODD_NUMBER)
    if kind == 8:
        return draw(_NUMBER_TEXT)
    return '"' + repr(draw(st.floats(-1.0, 1.0))) + '"'


@st.composite
def _recording(draw) -> tuple[str, str]:
    """A CSV text with good rows, bad rows, repeated and disordered stamps, comments, blank
    lines, quotes, CRLF ends; and the line end used."""
    names = draw(st.sampled_from(["t,x,y", " T , X , Y ", "t,p0", "t,x,y,vx,vy"]))
    columns = names.count(",") + 1
    end = draw(st.sampled_from(["\n", "\r\n"]))
    lines = [draw(st.sampled_from(["", "# a comment"]))] if draw(st.booleans()) else []
    lines.append(names)
    stamp = 0.0
    for _ in range(draw(st.integers(0, 40))):
        kind = draw(st.integers(0, 19))
        step = draw(st.sampled_from([0.01, 0.01, 0.01, 0.0, -0.02, 0.7]))
        stamp = round(stamp + step, 6)
        values = [repr(stamp)] + [
            repr(draw(st.floats(-1.0, 1.0, allow_nan=False))) for _ in range(columns - 1)
        ]
        if kind == 0:
            values[draw(st.integers(0, columns - 1))] = draw(_field())
        elif kind == 1:
            values = values[: draw(st.integers(1, columns - 1))]
        elif kind == 2:
            lines.append(draw(st.sampled_from(["", "  ", '# note, with "quote"', " , "])))
            continue
        elif kind == 3:
            values[draw(st.integers(1, columns - 1))] = draw(st.sampled_from(["nan", "inf"]))
        lines.append(",".join(values))
    text = end.join(lines) + (end if draw(st.booleans()) else "")
    return text, end


_REPAIR = st.builds(
    RecordedRepair,
    drop_bad_rows=st.booleans(),
    sort=st.booleans(),
    drop_duplicate_stamps=st.booleans(),
    max_gap_s=st.sampled_from([None, 0.5]),
    gaps=st.sampled_from(["error", "flag"]),
)


def _table(kept) -> np.ndarray:
    """The kept rows as one (k, c) table."""
    return np.column_stack(kept.columns) if kept.columns else np.empty((0, 0))


def _problems(error: InputError) -> list[str]:
    return sorted(str(error).split("\n  ")[1:])


@settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(recording=_recording(), repair=_REPAIR, block_bytes=st.integers(1, 300))
def test_block_by_block_equals_the_whole_file_reader_on_random_files(
    tmp_path: Path, recording, repair, block_bytes
):
    text, _ = recording
    path = tmp_path / "random.csv"
    path.write_bytes(text.encode("utf-8"))
    expected = _oracle(path, repair)
    if isinstance(expected, list):
        with pytest.raises(InputError, match="in the recording") as raised:
            scan_recording(path, repair, block_bytes=block_bytes)
        assert _problems(raised.value) == expected
        return
    kept = scan_recording(path, repair, block_bytes=block_bytes)
    table, lines, report = expected
    np.testing.assert_array_equal(_table(kept), table)
    np.testing.assert_array_equal(kept.lines, lines)
    got = kept.report
    assert (got.rows_read, got.removed, got.sorted_rows, got.gaps) == report
    assert got.rows_kept == table.shape[0] and got.rows_outside_window == 0
    assert got.rows_read == got.rows_kept + sum(got.removed.values())


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(recording=_recording(), block_bytes=st.integers(1, 300))
def test_read_recording_keeps_every_row_line_and_problem_of_the_file(
    tmp_path: Path, recording, block_bytes
):
    text, _ = recording
    path = tmp_path / "random.csv"
    path.write_bytes(text.encode("utf-8"))
    header, table, lines, malformed = _oracle_read(path)
    got = read_recording(path, block_bytes)
    assert got.header == header
    np.testing.assert_array_equal(got.table, table)
    assert list(got.line_numbers) == lines
    assert got.malformed == malformed


def test_a_block_that_pyarrow_parses_and_one_it_refuses_give_the_same_rows(tmp_path: Path):
    """Two files, one all plain numbers (pyarrow), one with a comment in each block (csv): the
    same rows and lines (the comment lines shift the lines by one in the second)."""
    t = np.arange(0.0, 20.0, 0.01)
    plain = tmp_path / "plain.csv"
    plain.write_text("t,x,y\n" + "".join(f"{a!r},{a / 3!r},{-a!r}\n" for a in t.tolist()))
    commented = tmp_path / "commented.csv"
    commented.write_text(
        "# recorded by hand\nt,x,y\n" + "".join(f"{a!r},{a / 3!r},{-a!r}\n" for a in t.tolist())
    )
    a = scan_recording(plain, block_bytes=4096)
    b = scan_recording(commented, block_bytes=4096)
    np.testing.assert_array_equal(_table(a), _table(b))
    np.testing.assert_array_equal(a.lines + 1, b.lines)
    np.testing.assert_array_equal(a.columns[0], t)


# --------------------------------------------------------------------------- the window


def _smooth_recording(path: Path, rate_hz: float, seconds: float, start_s: float = 0.0) -> None:
    t = start_s + np.arange(int(seconds * rate_hz)) / rate_hz
    x = 0.55 + 0.2 * np.cos(0.5 * t) + 0.01 * np.sin(7.0 * t)
    y = 0.25 + 0.2 * np.sin(0.5 * t)
    path.write_text(
        "t,x,y\n"
        + "".join(
            f"{a!r},{b!r},{c!r}\n"
            for a, b, c in zip(t.tolist(), x.tolist(), y.tolist(), strict=True)
        )
    )


@pytest.mark.parametrize(
    ("window", "lam"),
    [
        (RecordingWindow(-0.45, 2.5), 1e-4),  # a run's: -T to the duration, at the file's start
        (RecordingWindow(12.0, 14.5), 1e-4),  # in the middle of the file
        (RecordingWindow(26.0, 40.0), 1e-2),  # over the end, a heavier smoothing (wider margin)
    ],
)
def test_the_window_keeps_its_rows_and_margins_and_the_trajectory_equals_the_whole_files(
    tmp_path: Path, window, lam
):
    path = tmp_path / "hand.csv"
    _smooth_recording(path, 200.0, 30.0)
    whole = RecordedTrajectory.from_csv(path, lam=lam)
    kept = RecordedTrajectory.from_csv(path, lam=lam, window=window)
    report = kept.repair_report
    assert report.rows_read == 6000 and report.rows_kept < report.rows_read
    assert report.rows_kept + report.rows_outside_window == report.rows_read
    margin = window_margin_s(lam, 1 / 200.0)
    stamps = whole.times
    needed = stamps[(stamps >= window.start_s - margin) & (stamps <= window.end_s + margin)]
    assert np.isin(needed, kept.times).all()  # every row of the window and its margin
    extra = np.setdiff1d(kept.times, needed)  # and only the margin rows and the two ends
    assert extra.size <= 2 * WINDOW_MARGIN_ROWS + 2
    assert kept.times[0] == stamps[0] and kept.times[-1] == stamps[-1]
    # Inside the window (the run's -T .. duration) the trajectory is the whole file's, to the
    # rounding of the spline's solve: measured as the change when two rows are left out at the
    # far end of the file (an end effect of exp(-26 s / d), nothing in exact arithmetic).
    far = slice(2, None) if window.start_s > 15.0 else slice(None, -2)
    rounding = RecordedTrajectory(whole.times[far], whole.positions[far], lam=lam)
    times = np.linspace(max(window.start_s, -1.0), min(window.end_s, 31.0), 997)
    a, b, c = whole.samples(times), kept.samples(times), rounding.samples(times)
    np.testing.assert_array_equal(a.position[times <= 0], b.position[times <= 0])  # the hold
    for field in ("position", "velocity", "acceleration"):
        floor = np.abs(getattr(c, field) - getattr(a, field)).max()
        scale = np.abs(getattr(a, field)).max()
        difference = np.abs(getattr(b, field) - getattr(a, field)).max()
        assert difference <= 4.0 * floor + 1e-12 * scale, (field, difference, floor)
    # Outside the margins the kept trajectory is a bridge, not the recording.
    assert kept.start_time == whole.start_time and kept.end_time == whole.end_time


def test_a_window_with_a_repaired_file_keeps_the_repaired_rows(tmp_path: Path):
    """Sorting, dropped rows and repeated stamps chunk by chunk with a window: the rows kept
    are the whole file's repaired rows of the window (same values, same lines)."""
    path = tmp_path / "hand.csv"
    _smooth_recording(path, 100.0, 20.0)
    lines = path.read_text().splitlines()
    lines[500], lines[501] = lines[501], lines[500]  # out of order, t = 4.99 / 5.00
    lines[800] = lines[800].replace(",", ",nan", 1)  # a bad row
    lines.insert(900, lines[899])  # a repeated stamp
    path.write_text("\n".join(lines) + "\n")
    repair = RecordedRepair(drop_bad_rows=True, sort=True, drop_duplicate_stamps=True)
    whole = scan_recording(path, repair)
    window = RecordingWindow(4.0, 9.0)
    kept = scan_recording(path, repair, window, lam=1e-4, block_bytes=2048)
    margin = window_margin_s(1e-4, 0.01)
    whole_table, kept_table = _table(whole), _table(kept)
    inside = (whole_table[:, 0] >= window.start_s - margin) & (
        whole_table[:, 0] <= window.end_s + margin
    )
    chosen = np.isin(kept_table[:, 0], whole_table[inside, 0])
    np.testing.assert_array_equal(kept_table[chosen], whole_table[inside])
    np.testing.assert_array_equal(kept.lines[chosen], whole.lines[inside])
    assert kept.report.removed == whole.report.removed == {"bad_rows": 1, "duplicate_stamps": 1}
    assert kept.report.sorted_rows == whole.report.sorted_rows == 2
    assert kept.report.rows_read == whole.report.rows_read == 2001
    assert kept.report.rows_kept + kept.report.rows_outside_window == 2001 - 2


def test_a_fault_outside_the_window_is_still_an_error_with_its_line(tmp_path: Path):
    path = tmp_path / "hand.csv"
    _smooth_recording(path, 100.0, 20.0)
    lines = path.read_text().splitlines()
    lines[1800] = lines[1800].replace(",", ",abc", 1)  # t = 17.99, far after the window
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match=r"line 1801, column 'x': '[^']*abc[^']*' is not a number"):
        RecordedTrajectory.from_csv(path, window=RecordingWindow(-0.45, 2.5))


def test_the_margin_is_a_second_or_forty_decay_lengths_of_the_spline():
    assert window_margin_s(1e-6, 1e-3) == 1.0  # 40 sqrt(2) (1e-9)^(1/4) = 0.32 s: the floor
    assert window_margin_s(1e-2, 1e-2) == pytest.approx(40 * math.sqrt(2) * 1e-4**0.25)
    assert window_margin_s(None, 1e-3) == 1.0
