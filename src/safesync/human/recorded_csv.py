"""A recording's CSV file read in blocks of lines: the header, then numeric blocks of rows.

The file format is :mod:`safesync.human.recorded`'s. The reader holds one block (about
:data:`BLOCK_BYTES` of text) at a time, so a recording of any length is read in bounded memory;
what is kept of the rows is the caller's choice (:mod:`safesync.human.recorded_window`).

Two parsers, one result. A block of plain lines (no ``#``, no quote, no blank line, no lone
carriage return) is parsed by pyarrow's CSV reader into float64 columns, one vectorised call;
pyarrow reads every number Python's ``float`` reads and refuses the others (tested on the
syntax of both, and by the hypothesis fuzzer of ``tests/test_recorded_chunks.py``). A block
that is not plain, or that pyarrow refuses (a wrong field count, a field that is not a number,
an empty field), is parsed row by row with :mod:`csv` and ``float`` exactly as the whole-file
reader always did: comment and blank lines skipped, a malformed row kept as NaN with what is
wrong with it. So the rows, their file lines and their problems do not depend on the parser
or on where the blocks are cut.

A file line is a CSV record (1-based), as :func:`csv.reader` counts them: a quoted field with a
line break in it is one record. Such a block is joined to the next until its quotes balance.
"""

from __future__ import annotations

import csv
import io
import os
import re
from collections.abc import Iterator
from typing import NamedTuple

import numpy as np

from safesync.exceptions import InputError

BLOCK_BYTES = 1 << 22
"""Bytes of the file read per block (4 MiB: about 140 000 lines of ``t,x,y``)."""

_NAMED_AXES = ("x", "y", "z")
_QUANTITY_PREFIXES = {"position": "p", "velocity": "v", "acceleration": "a"}


class ColumnLayout(NamedTuple):
    """Column indices of the quantities in a CSV header (None: quantity absent)."""

    time: int
    position: tuple[int, ...]
    velocity: tuple[int, ...] | None
    acceleration: tuple[int, ...] | None


class RecordingHeader(NamedTuple):
    """A recording's header and where its data starts.

    Attributes:
        source: The file name (in messages).
        names: Column names (stripped, lower-cased).
        layout: Where t, the position and the optional derivatives are.
        data_offset: Byte offset of the first line after the header.
        header_line: The header's file line (records before it are comments or blank).
        row_word: What a row's number counts in messages: ``line`` (a CSV file's record),
            ``message`` (a bag topic's message, :mod:`safesync.human.recorded_bag`).
    """

    source: str
    names: list[str]
    layout: ColumnLayout
    data_offset: int
    header_line: int
    row_word: str = "line"


class CsvBlock(NamedTuple):
    """Consecutive data rows of a recording.

    Attributes:
        table: One row per data line, one float64 column per header name, shape (r, c); a
            malformed row is NaN.
        lines: The file line of every row, shape (r,) int64.
        malformed: Row index in this block -> what is wrong with it.
    """

    table: np.ndarray
    lines: np.ndarray
    malformed: dict[int, str]


def _quantity_columns(
    names: list[str], prefix: str, quantity: str, source: str
) -> tuple[int, ...] | None:
    """Finds the columns of one quantity: numbered (``p0..``) or named (``x, y[, z]``)."""
    numbered: dict[int, int] = {}
    named: dict[int, int] = {}
    named_prefix = "" if prefix == "p" else prefix
    for column, name in enumerate(names):
        match = re.fullmatch(rf"{prefix}(\d+)", name)
        if match:
            numbered[int(match.group(1))] = column
        elif name.startswith(named_prefix) and name[len(named_prefix) :] in _NAMED_AXES:
            named[_NAMED_AXES.index(name[len(named_prefix) :])] = column
    if numbered and named:
        raise InputError(
            f"{source}: {quantity} columns mix numbered ({prefix}0, {prefix}1, ...) and named "
            f"({named_prefix}x, {named_prefix}y, ...) names; use one scheme"
        )
    found = numbered or named
    if not found:
        return None
    expected = sorted(found)
    if expected != list(range(len(expected))) or (named and len(expected) < 2):
        labels = (
            [f"{prefix}{i}" for i in expected]
            if numbered
            else [f"{named_prefix}{_NAMED_AXES[i]}" for i in expected]
        )
        raise InputError(
            f"{source}: {quantity} columns {labels} are incomplete; expected "
            f"{prefix}0..{prefix}{{n-1}} without gaps, or {named_prefix}x, {named_prefix}y"
            f"[, {named_prefix}z]"
        )
    return tuple(found[i] for i in expected)


def column_layout(header: list[str], source: str) -> ColumnLayout:
    """Interprets a CSV header (names already stripped and lower-cased).

    Raises:
        InputError: No ``t`` or position columns, an unknown, duplicated or incomplete column.
    """
    seen: dict[str, int] = {}
    for column, name in enumerate(header):
        if name in seen:
            raise InputError(f"{source}: column {name!r} appears twice in the header")
        seen[name] = column
    if "t" not in seen:
        raise InputError(f"{source}: no 't' column (time [s]) in the header {header}")
    columns = {
        quantity: _quantity_columns(header, prefix, quantity, source)
        for quantity, prefix in _QUANTITY_PREFIXES.items()
    }
    position = columns["position"]
    if position is None:
        raise InputError(
            f"{source}: no position columns in the header {header}; expected p0..p{{n-1}} or "
            "x, y[, z]"
        )
    dimension = len(position)
    for quantity in ("velocity", "acceleration"):
        found = columns[quantity]
        if found is not None and len(found) != dimension:
            raise InputError(
                f"{source}: {len(found)} {quantity} columns for a {dimension}-D position; give "
                f"all {dimension} or none"
            )
    used = {seen["t"], *position, *(columns["velocity"] or ()), *(columns["acceleration"] or ())}
    unknown = [name for column, name in enumerate(header) if column not in used]
    if unknown:
        raise InputError(
            f"{source}: unknown column(s) {unknown}; valid columns are t, p0..p{{n-1}} or "
            "x, y[, z], v0..v{n-1} or vx, vy[, vz], a0..a{n-1} or ax, ay[, az]"
        )
    return ColumnLayout(seen["t"], position, columns["velocity"], columns["acceleration"])


def _skipped(row: list[str]) -> bool:
    """A record that is not data: empty, blank fields only, or a ``#`` comment."""
    return not row or not any(field.strip() for field in row) or row[0].lstrip().startswith("#")


def _unreadable(path: str, error: Exception) -> InputError:
    return InputError(f"cannot read recorded trajectory file {path!r}: {error}")


def read_header(path: str | os.PathLike[str]) -> RecordingHeader:
    """Reads a recording's header (its first record that is not a comment or blank).

    Raises:
        InputError: A missing or unreadable file, an empty one, or a header that does not
            name ``t`` and the position columns (unknown or duplicated columns).
    """
    name = os.fspath(path)
    if not os.path.isfile(name):
        raise InputError(f"recorded trajectory file {name!r} does not exist (or is not a file)")
    try:
        with open(name, "rb") as raw:
            text = io.TextIOWrapper(raw, encoding="utf-8", newline="")
            lines = iter(text.readline, "")  # readline (not next) keeps tell() usable
            for number, row in enumerate(csv.reader(lines), start=1):
                if not _skipped(row):
                    offset, header_line = text.tell(), number
                    header = [field.strip().lower() for field in row]
                    break
            else:
                raise InputError(
                    f"{name}: the file is empty; expected a header line such as 't,x,y'"
                )
    except (OSError, UnicodeDecodeError, csv.Error) as error:
        raise _unreadable(name, error) from error
    return RecordingHeader(name, header, column_layout(header, name), offset, header_line)


def _raw_blocks(stream: io.BufferedReader, block_bytes: int) -> Iterator[bytes]:
    """The rest of the file in pieces that end at a line break (the last one may not)."""
    carry = b""
    while chunk := stream.read(block_bytes):
        data = carry + chunk
        cut = data.rfind(b"\n") + 1
        carry = data[cut:]
        if cut:
            yield data[:cut]
    if carry:
        yield carry


def _plain(data: bytes) -> bool:
    """Whether every line of ``data`` is one data record that pyarrow may parse: no comment,
    no quote, no blank line, no carriage return but in a CRLF line end."""
    if b"#" in data or b'"' in data or b"\n\n" in data or data.startswith((b"\n", b"\r\n")):
        return False
    # Carriage returns are rare: count them only when there is one.
    return b"\r" not in data or (b"\n\r\n" not in data and data.count(b"\r") == data.count(b"\r\n"))


def _arrow_table(data: bytes, columns: int) -> np.ndarray | None:
    """The float64 table of plain lines by pyarrow, or None when it refuses one of them."""
    import pyarrow as pa
    import pyarrow.csv as pa_csv

    names = [f"c{i}" for i in range(columns)]
    try:
        table = pa_csv.read_csv(
            pa.py_buffer(data),
            read_options=pa_csv.ReadOptions(
                column_names=names, use_threads=False, block_size=len(data) + 1
            ),
            convert_options=pa_csv.ConvertOptions(
                column_types=dict.fromkeys(names, pa.float64()),
                null_values=[],
                strings_can_be_null=False,
                quoted_strings_can_be_null=False,
            ),
        )
    except (pa.ArrowInvalid, pa.ArrowTypeError, ValueError):
        return None
    result = np.empty((table.num_rows, columns))
    for i in range(columns):
        result[:, i] = table.column(i).to_numpy()
    return result


def _python_rows(path: str, header: list[str], text: str, first_line: int) -> tuple[CsvBlock, int]:
    """Rows of ``text`` by :mod:`csv` and ``float``, one by one (the whole-file reader's rule),
    and the number of records (data, comments and blanks) in it."""
    table: list[list[float]] = []
    lines: list[int] = []
    malformed: dict[int, str] = {}
    nan_row = [float("nan")] * len(header)
    number = first_line - 1
    try:
        for number, row in enumerate(csv.reader(io.StringIO(text, newline="")), start=first_line):
            if _skipped(row):
                continue
            index = len(lines)
            lines.append(number)
            if len(row) != len(header):
                malformed[index] = (
                    f"{path}, line {number}: {len(row)} fields, but the header has {len(header)}"
                )
                table.append(nan_row)
                continue
            values = []
            for column, field in enumerate(row):
                try:
                    values.append(float(field))
                except ValueError:
                    malformed[index] = (
                        f"{path}, line {number}, column {header[column]!r}: {field!r} is not a "
                        "number"
                    )
                    values = nan_row
                    break
            table.append(values)
    except csv.Error as error:
        raise _unreadable(path, error) from error
    array = np.array(table, dtype=np.float64).reshape(len(lines), len(header))
    return CsvBlock(array, np.array(lines, dtype=np.int64), malformed), number - first_line + 1


def read_blocks(header: RecordingHeader, block_bytes: int = BLOCK_BYTES) -> Iterator[CsvBlock]:
    """The data rows after ``header``, a block at a time, in file order.

    Raises:
        InputError: The file cannot be read, is not UTF-8 or is not CSV (``csv.Error``).
    """
    path, columns = header.source, len(header.names)
    next_line = header.header_line + 1
    try:
        with open(path, "rb") as stream:
            stream.seek(header.data_offset)
            pieces = _raw_blocks(stream, block_bytes)
            for piece in pieces:
                data = piece
                table = _arrow_table(data, columns) if _plain(data) else None
                if table is not None:
                    rows = table.shape[0]
                    lines = np.arange(next_line, next_line + rows, dtype=np.int64)
                    next_line += rows
                    yield CsvBlock(table, lines, {})
                    continue
                while data.count(b'"') % 2 and (more := next(pieces, None)) is not None:
                    data += more  # a quoted field goes on in the next piece
                block, records = _python_rows(path, header.names, data.decode("utf-8"), next_line)
                next_line += records
                yield block
    except (OSError, UnicodeDecodeError) as error:
        raise _unreadable(path, error) from error
