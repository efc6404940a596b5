"""A recorded human trajectory read from a CSV file (or arrays) and evaluated between samples.

CSV format: one header line, then one line per sample, comma separated. Lines that are empty or
start with ``#`` are skipped. Header names are compared after stripping spaces, ignoring case:

* ``t``: the time stamp [s], strictly increasing (required);
* position [m] (required): ``p0, p1, ..., p{n-1}`` or ``x, y`` / ``x, y, z``;
* velocity [m/s] (optional): ``v0..v{n-1}`` or ``vx, vy[, vz]``;
* acceleration [m/s^2] (optional): ``a0..a{n-1}`` or ``ax, ay[, az]``.

Recorded positions are ground truth: :meth:`RecordedTrajectory.sample` returns them bit for bit
at the stamps. A derivative that is not recorded is estimated at the stamps by differentiating a
cubic smoothing spline (``scipy.interpolate.make_smoothing_spline``) fitted per axis to the next
lower recorded quantity: the velocity from the positions; the acceleration from the recorded
velocities if there are any, else from the positions (second derivative). Between stamps the
shared rule of :func:`safesync.human.sample_rule.samples_at` applies (cubic
Hermite position using the velocities, linear velocity and acceleration), the same rule as
:class:`safesync.human.delay_line.DelayLine`.

Smoothing. The spline minimizes sum_k (y_k - f(t_k))^2 + lam * integral f''(t)^2 dt, so lam has
units [s^3]. For samples spaced h apart it acts on a sinusoid of angular frequency w like the
low-pass filter 1 / (1 + lam h w^4) (checked numerically to < 1 % below the cutoff), with
cutoff (gain 1/2) w_c = (lam h)^(-1/4); :func:`smoothing_lam_for_cutoff` inverts this. The
default ``DEFAULT_SMOOTHING_LAM = 1e-4 s^3`` puts the cutoff at 5 Hz for 100 Hz sampling
(9 Hz at 1 kHz): voluntary hand motion (mostly below 2 Hz) passes with a derivative bias of at
most lam h w^4 (0.16 % at 1 Hz, 2.4 % at 2 Hz, for 100 Hz sampling), while physiological
tremor (8-12 Hz: gain 0.14 to 0.03 at 100 Hz) and tracker noise, which differentiation
amplifies, are attenuated. ``lam=None`` selects lam by generalized cross-validation instead
(adapts to the noise level, less predictable). The spline has natural end conditions
(f'' = 0 at the first and last stamp), so estimated accelerations are biased towards zero near
the ends of the record; the bias decays like exp(-x / (sqrt(2) (lam h)^(1/4))) with the
distance x from an end (decay length 0.045 s at 100 Hz: negligible after about 1 s). With
exactly 4 rows (too few for the smoothing spline, which needs 5) the derivatives come from the
interpolating cubic.

Outside the recorded span the trajectory holds the first (before) or last (after) recorded
position with zero velocity and acceleration: a hand at rest where it was first / last seen.
"""

from __future__ import annotations

import csv
import math
import os
import re
from typing import NamedTuple, overload

import numpy as np

from safesync.exceptions import InputError
from safesync.human.sample_rule import empty_samples, samples_at
from safesync.human.trajectory import (
    HumanSample,
    HumanSamples,
    HumanTrajectory,
    checked_time,
    checked_times,
)
from safesync.settings.rules import shown

DEFAULT_SMOOTHING_LAM = 1e-4
"""Default smoothing parameter lam [s^3] of the derivative-estimating spline (module docstring)."""

MINIMUM_ROWS = 4
"""Fewest samples a recorded trajectory may have."""

_SMOOTHING_SPLINE_MINIMUM_ROWS = 5
_NAMED_AXES = ("x", "y", "z")
_QUANTITY_PREFIXES = {"position": "p", "velocity": "v", "acceleration": "a"}


class _ColumnLayout(NamedTuple):
    """Column indices of the quantities in a CSV header (None: quantity absent)."""

    time: int
    position: tuple[int, ...]
    velocity: tuple[int, ...] | None
    acceleration: tuple[int, ...] | None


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


def _column_layout(header: list[str], source: str) -> _ColumnLayout:
    """Interprets a CSV header (names already stripped and lower-cased)."""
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
    return _ColumnLayout(seen["t"], position, columns["velocity"], columns["acceleration"])


def _read_csv(path: str) -> tuple[list[str], np.ndarray, list[int], dict[int, str]]:
    """Reads the header, the numeric table, the 1-based file line of every row, and the
    problem of every malformed row (wrong field count, a field that is not a number; the
    row is then NaN), by row index."""
    if not os.path.isfile(path):
        raise InputError(f"recorded trajectory file {path!r} does not exist (or is not a file)")
    try:
        with open(path, newline="", encoding="utf-8") as stream:
            lines = [
                (number, row)
                for number, row in enumerate(csv.reader(stream), start=1)
                if row
                and any(field.strip() for field in row)
                and not row[0].lstrip().startswith("#")
            ]
    except (OSError, UnicodeDecodeError, csv.Error) as error:
        raise InputError(f"cannot read recorded trajectory file {path!r}: {error}") from error
    if not lines:
        raise InputError(f"{path}: the file is empty; expected a header line such as 't,x,y'")
    header = [name.strip().lower() for name in lines[0][1]]
    table = np.full((len(lines) - 1, len(header)), np.nan)
    line_numbers = []
    malformed: dict[int, str] = {}
    for row_index, (number, row) in enumerate(lines[1:]):
        line_numbers.append(number)
        if len(row) != len(header):
            malformed[row_index] = (
                f"{path}, line {number}: {len(row)} fields, but the header has {len(header)}"
            )
            continue
        for column, field in enumerate(row):
            try:
                table[row_index, column] = float(field)
            except ValueError:
                malformed[row_index] = (
                    f"{path}, line {number}, column {header[column]!r}: {field!r} is not a number"
                )
                table[row_index, :] = np.nan
                break
    return header, table, line_numbers, malformed


class RecordingTable(NamedTuple):
    """A recording as read from its CSV file, before any check or repair.

    Attributes:
        source: The file name (in messages).
        header: Column names (stripped, lower-cased).
        layout: Where t, the position and the optional derivatives are.
        table: One row per data line, one column per header name; a malformed row is NaN.
        line_numbers: The 1-based file line of every row.
        malformed: Row index -> what is wrong with it (wrong field count, a non-number).
    """

    source: str
    header: list[str]
    layout: _ColumnLayout
    table: np.ndarray
    line_numbers: list[int]
    malformed: dict[int, str]

    @overload
    def columns(self, indices: tuple[int, ...]) -> np.ndarray: ...
    @overload
    def columns(self, indices: tuple[int, ...] | None) -> np.ndarray | None: ...
    def columns(self, indices: tuple[int, ...] | None) -> np.ndarray | None:

        """The table's columns ``indices`` (a quantity of :attr:`layout`), or None."""
        return None if indices is None else self.table[:, list(indices)]


def read_recording(path: str | os.PathLike[str]) -> RecordingTable:
    """Reads a recording's CSV file (format in the module docstring) without checking its rows.

    Raises:
        InputError: A missing or unreadable file, an empty one, or a header that does not
            name ``t`` and the position columns (unknown or duplicated columns).
    """
    name = os.fspath(path)
    header, table, line_numbers, malformed = _read_csv(name)
    return RecordingTable(
        name, header, _column_layout(header, name), table, line_numbers, malformed
    )


class RecordedRepair(NamedTuple):
    """What :meth:`RecordedTrajectory.from_csv` may repair in a recording with faults.

    Attributes:
        drop_bad_rows: Drop rows that are malformed or hold NaN/inf (else: an error).
        sort: Sort the rows by stamp (else: stamps out of order are an error).
        drop_duplicate_stamps: Keep the first of rows with the same stamp (else: an error).
        max_gap_s: Largest allowed spacing of consecutive stamps [s], or None (no limit).
        gaps: ``"error"``: a longer gap is an error; ``"flag"``: it is listed in the report
            (and the summary) and bridged by interpolation.
    """

    drop_bad_rows: bool = False
    sort: bool = False
    drop_duplicate_stamps: bool = False
    max_gap_s: float | None = None
    gaps: str = "error"


NO_REPAIR = RecordedRepair()
"""Nothing repaired: every fault of a recording is an error."""


class RepairReport(NamedTuple):
    """What was repaired: rows removed by reason, and the gaps longer than ``max_gap_s``.

    Attributes:
        rows_read: Data rows in the file.
        removed: Reason -> number of rows removed (``bad_rows``, ``duplicate_stamps``).
        sorted_rows: Rows that were out of stamp order before sorting.
        gaps: (start, end) stamps [s] of every gap longer than ``max_gap_s``.
    """

    rows_read: int
    removed: dict[str, int]
    sorted_rows: int
    gaps: tuple[tuple[float, float], ...]

    def as_dict(self) -> dict[str, object]:
        """Plain data for ``summary.json``."""
        return {
            "rows_read": self.rows_read,
            "rows_removed": dict(self.removed),
            "rows_out_of_order": self.sorted_rows,
            "gaps": [list(gap) for gap in self.gaps],
        }


def _checked_recording(
    name: str,
    times: np.ndarray,
    table: np.ndarray,
    line_numbers: list[int],
    malformed: dict[int, str],
    header: list[str],
    repair: RecordedRepair,
) -> tuple[np.ndarray, RepairReport]:
    """Every problem of a recording at once, or the rows kept after the repair (indices)."""
    problems: list[str] = []
    keep = np.ones(times.shape[0], dtype=bool)
    bad = np.zeros(times.shape[0], dtype=bool)
    for row in range(times.shape[0]):
        if row in malformed:
            bad[row] = True
            if not repair.drop_bad_rows:
                problems.append(malformed[row])
        elif not np.isfinite(table[row]).all():
            bad[row] = True
            if not repair.drop_bad_rows:
                column = int(np.flatnonzero(~np.isfinite(table[row]))[0])
                problems.append(
                    f"{name}, line {line_numbers[row]}, column {header[column]!r}: "
                    f"{shown(table[row, column])} is not a finite number"
                )
    keep &= ~bad
    rows = np.flatnonzero(keep)
    order = rows[np.argsort(times[rows], kind="stable")] if repair.sort else rows
    out_of_order = int(np.count_nonzero(order != rows))
    stamps = times[order]
    duplicate = np.zeros(order.shape[0], dtype=bool)
    for i in range(1, order.shape[0]):
        row, previous = order[i], order[i - 1]
        if stamps[i] == stamps[i - 1]:
            duplicate[i] = True
            if not repair.drop_duplicate_stamps:
                problems.append(
                    f"{name}, line {line_numbers[row]}, column 't': stamp {shown(stamps[i])} s "
                    f"repeats line {line_numbers[previous]}; stamps must strictly increase "
                    "(human.repair.drop_duplicate_stamps keeps the first)"
                )
        elif stamps[i] < stamps[i - 1] and not repair.sort:
            problems.append(
                f"{name}, line {line_numbers[row]}, column 't': time {shown(stamps[i])} s does not "
                f"exceed the previous time {shown(stamps[i - 1])} s (line "
                f"{line_numbers[previous]}); stamps must strictly increase (human.repair.sort "
                "sorts them)"
            )
    order = order[~duplicate]
    gaps = []
    if repair.max_gap_s is not None:
        stamps = times[order]
        for i in np.flatnonzero(np.diff(stamps) > repair.max_gap_s):
            start, end = float(stamps[i]), float(stamps[i + 1])
            gaps.append((start, end))
            if repair.gaps == "error":
                problems.append(
                    f"{name}, line {line_numbers[order[i + 1]]}: a gap of {end - start:g} s "
                    f"after t = {start:g} s (line {line_numbers[order[i]]}) exceeds max_gap_s = "
                    f"{repair.max_gap_s:g} s"
                )
    if problems:
        count = f"{len(problems)} problems" if len(problems) > 1 else "1 problem"
        raise InputError(f"{name}: {count} in the recording:\n  " + "\n  ".join(problems))
    removed = {}
    if bad.any():
        removed["bad_rows"] = int(bad.sum())
    if duplicate.any():
        removed["duplicate_stamps"] = int(duplicate.sum())
    return order, RepairReport(int(times.shape[0]), removed, out_of_order, tuple(gaps))


def smoothing_lam_for_cutoff(cutoff_hz: float, sample_period_s: float) -> float:
    """The smoothing parameter lam whose derivative estimate has gain 1/2 at ``cutoff_hz``.

    lam = 1 / (h (2 pi f_c)^4), from the filter model 1 / (1 + lam h w^4) (module docstring).

    Args:
        cutoff_hz: Cutoff frequency f_c > 0 [Hz].
        sample_period_s: Sample spacing h > 0 [s] of the record.

    Returns:
        lam [s^3].

    Raises:
        InputError: If an argument is not finite and > 0.
    """
    for name, value in (("cutoff_hz", cutoff_hz), ("sample_period_s", sample_period_s)):
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise InputError(f"{name} must be a finite number > 0, got {value!r}")
        if not (math.isfinite(float(value)) and value > 0.0):
            raise InputError(f"{name} must be a finite number > 0, got {value!r}")
    angular_cutoff = 2.0 * math.pi * float(cutoff_hz)
    return 1.0 / (float(sample_period_s) * angular_cutoff**4)


def _derivative_estimate(
    times: np.ndarray, values: np.ndarray, order: int, lam: float | None
) -> np.ndarray:
    """d^order/dt^order of a per-axis spline through (times, values), evaluated at the stamps."""
    # Fit in time relative to the first stamp (derivatives are unchanged), so that the spline's
    # knots and arithmetic do not carry a large offset such as a Unix time (~1.7e9 s).
    from scipy.interpolate import make_interp_spline, make_smoothing_spline  # only for recordings

    local_times = times - times[0]
    result = np.empty_like(values)
    for axis in range(values.shape[1]):
        if times.shape[0] >= _SMOOTHING_SPLINE_MINIMUM_ROWS:
            spline = make_smoothing_spline(local_times, values[:, axis], lam=lam)
        else:
            spline = make_interp_spline(local_times, values[:, axis], k=3)
        result[:, axis] = spline.derivative(order)(local_times)
    return result


class RecordedTrajectory(HumanTrajectory):
    """A trajectory stored as samples (t_k, p_k, v_k, a_k), evaluated with the shared rule.

    At a stamp (within 1e-12 s relative) :meth:`sample` returns the stored row bit for bit;
    between stamps, cubic Hermite position and linear velocity/acceleration; before the first
    (after the last) stamp, the first (last) position with zero velocity and acceleration.
    See the module docstring for how missing derivatives are estimated.
    """

    def __init__(
        self,
        times: object,
        positions: object,
        velocities: object | None = None,
        accelerations: object | None = None,
        *,
        lam: float | None = DEFAULT_SMOOTHING_LAM,
        source: str = "recorded trajectory",
        repair_report: RepairReport | None = None,
    ) -> None:
        """Builds the trajectory from arrays.

        Args:
            times: Stamps t_k, shape (m,), m >= 4, strictly increasing [s].
            positions: p_k, shape (m, n) [m].
            velocities: v_k, shape (m, n) [m/s]; ``None``: estimated by the smoothing spline.
            accelerations: a_k, shape (m, n) [m/s^2]; ``None``: estimated by the spline.
            lam: Smoothing parameter [s^3] (>= 0), or ``None`` for generalized cross-validation.
            source: Name of the data's origin used in error messages (the file name).
            repair_report: What :meth:`from_csv` repaired (kept as ``repair_report``).

        Raises:
            InputError: On bad shapes, NaN/inf, non-increasing times, fewer than 4 rows or a
                bad ``lam``; the message names the source, the row and the column.
        """
        self.repair_report = repair_report
        if lam is not None:
            if isinstance(lam, bool) or not isinstance(lam, (int, float, np.integer, np.floating)):
                raise InputError(f"{source}: lam must be a number >= 0 [s^3] or None, got {lam!r}")
            if not (math.isfinite(float(lam)) and lam >= 0.0):
                raise InputError(f"{source}: lam must be a number >= 0 [s^3] or None, got {lam!r}")
            lam = float(lam)
        time_array = self._checked_table(times, "t", source, None)[:, 0]
        rows = time_array.shape[0]
        if rows < MINIMUM_ROWS:
            raise InputError(
                f"{source}: {rows} sample row(s); a recorded trajectory needs at least "
                f"{MINIMUM_ROWS}"
            )
        steps = np.diff(time_array)
        if not (steps > 0.0).all():
            row = int(np.flatnonzero(~(steps > 0.0))[0]) + 1
            raise InputError(
                f"{source}: column 't' is not strictly increasing at row {row}: "
                f"t[{row - 1}] = {time_array[row - 1]!r} s, t[{row}] = {time_array[row]!r} s"
            )
        position_array = self._checked_table(positions, "position", source, rows)
        dimension = position_array.shape[1]
        velocity_array = (
            None
            if velocities is None
            else self._checked_table(velocities, "velocity", source, rows, dimension)
        )
        acceleration_array = (
            None
            if accelerations is None
            else self._checked_table(accelerations, "acceleration", source, rows, dimension)
        )
        try:
            if velocity_array is None:
                velocity_array = _derivative_estimate(time_array, position_array, 1, lam)
            if acceleration_array is None:
                if velocities is not None:
                    acceleration_array = _derivative_estimate(time_array, velocity_array, 1, lam)
                else:
                    acceleration_array = _derivative_estimate(time_array, position_array, 2, lam)
        except ValueError as error:
            raise InputError(
                f"{source}: cannot fit the derivative-estimating spline (lam={lam!r}): {error}"
            ) from error
        self._source = source
        self._lam = lam
        self._times = time_array
        self._positions = position_array
        self._velocities = velocity_array
        self._accelerations = acceleration_array
        for array in (time_array, position_array, velocity_array, acceleration_array):
            array.setflags(write=False)
        self._table = HumanSamples(time_array, position_array, velocity_array, acceleration_array)
        self._first_row = HumanSamples(*(field[:1] for field in self._table))

    @staticmethod
    def _checked_table(
        value: object, name: str, source: str, rows: int | None, columns: int | None = None
    ) -> np.ndarray:
        """Validates a (rows, columns) finite float table; a 1-D ``t`` becomes (rows, 1)."""
        try:
            array = np.array(value, dtype=np.float64)
        except (TypeError, ValueError) as error:
            raise InputError(f"{source}: {name} must be a numeric array") from error
        if name == "t":
            if array.ndim != 1:
                raise InputError(f"{source}: t must be 1-D, got shape {array.shape}")
            array = array[:, None]
        if array.ndim != 2 or array.shape[1] == 0:
            raise InputError(f"{source}: {name} must have shape (m, n), got shape {array.shape}")
        if rows is not None and array.shape[0] != rows:
            raise InputError(f"{source}: {name} has {array.shape[0]} rows, t has {rows}")
        if columns is not None and array.shape[1] != columns:
            raise InputError(
                f"{source}: {name} has {array.shape[1]} columns, the position has {columns}"
            )
        finite = np.isfinite(array)
        if not finite.all():
            row, column = (int(i) for i in np.argwhere(~finite)[0])
            label = "t" if name == "t" else f"{name} axis {column}"
            raise InputError(
                f"{source}: row {row}, {label} is {array[row, column]!r}; values must be finite"
            )
        return array

    @classmethod
    def from_csv(
        cls,
        path: str | os.PathLike[str],
        *,
        lam: float | None = DEFAULT_SMOOTHING_LAM,
        repair: RecordedRepair = NO_REPAIR,
    ) -> RecordedTrajectory:
        """Reads a recorded trajectory from a CSV file (format in the module docstring).

        Args:
            path: The CSV file.
            lam: Smoothing parameter [s^3] of the derivative estimate, or ``None`` for GCV.
            repair: What to repair (default nothing: every fault is an error). What was
                repaired is in the trajectory's ``repair_report``.

        Returns:
            The trajectory.

        Raises:
            InputError: If the file is missing or unreadable, has no ``t`` or position column,
                an unknown or duplicated column, a non-numeric, NaN or infinite value, times that
                do not strictly increase, or fewer than 4 rows. Messages name the file and the
                line (1-based, in the file) and column. Every problem of the file is listed at
                once, each with its line.
        """
        recording = read_recording(path)
        name, layout, table = recording.source, recording.layout, recording.table
        order, report = _checked_recording(
            name,
            table[:, layout.time],
            table,
            recording.line_numbers,
            recording.malformed,
            recording.header,
            repair,
        )
        kept = recording._replace(table=table[order])
        times = kept.table[:, layout.time]
        if times.shape[0] < MINIMUM_ROWS:
            raise InputError(
                f"{name}: {times.shape[0]} data row(s); a recorded trajectory needs at least "
                f"{MINIMUM_ROWS}"
            )
        return cls(
            times,
            kept.columns(layout.position),
            kept.columns(layout.velocity),
            kept.columns(layout.acceleration),
            lam=lam,
            source=name,
            repair_report=report,
        )

    @property
    def dimension(self) -> int:
        """Task-space dimension n."""
        return self._positions.shape[1]

    @property
    def source(self) -> str:
        """Where the samples came from (the file name)."""
        return self._source

    @property
    def smoothing_lam(self) -> float | None:
        """The spline smoothing parameter lam [s^3] (``None``: chosen by GCV)."""
        return self._lam

    @property
    def times(self) -> np.ndarray:
        """Stamps t_k, shape (m,) [s] (read-only)."""
        return self._times

    @property
    def positions(self) -> np.ndarray:
        """Recorded positions p_k, shape (m, n) [m] (read-only)."""
        return self._positions

    @property
    def velocities(self) -> np.ndarray:
        """Velocities v_k at the stamps, recorded or estimated, shape (m, n) [m/s] (read-only)."""
        return self._velocities

    @property
    def accelerations(self) -> np.ndarray:
        """Accelerations a_k at the stamps, recorded or estimated, (m, n) [m/s^2] (read-only)."""
        return self._accelerations

    @property
    def start_time(self) -> float:
        """First stamp [s]."""
        return float(self._times[0])

    @property
    def end_time(self) -> float:
        """Last stamp [s]."""
        return float(self._times[-1])

    def sample(self, t: float) -> HumanSample:
        """Evaluates the recorded trajectory at ``t``.

        Args:
            t: Time [s]; any finite value.

        Returns:
            The stored row at a stamp; the interpolated state between stamps; before the first
            (after the last) stamp, the first (last) position with zero velocity and
            acceleration, ``time == t``.

        Raises:
            InputError: If ``t`` is not finite.
        """
        return self._evaluate(np.array([checked_time(t)])).row(0)

    def samples(self, times: np.ndarray) -> HumanSamples:
        """:meth:`sample` at every time of ``times`` (shape (K,)), by the same function.

        Raises:
            InputError: If a time is not finite.
        """
        return self._evaluate(checked_times(times))

    def _evaluate(self, times: np.ndarray) -> HumanSamples:
        """The sampled-source rule (:func:`~safesync.human.sample_rule.samples_at`) on the
        recorded table, the first row as the first sample with the ``hold`` policy."""
        out = empty_samples(times.shape[0], self._positions.shape[1])
        samples_at(self._table, 0, self._times.shape[0], self._first_row, True, times, out)
        return out

    def __repr__(self) -> str:
        return (
            f"RecordedTrajectory(source={self._source!r}, rows={self._times.shape[0]}, "
            f"dimension={self.dimension}, span=[{self.start_time}, {self.end_time}] s)"
        )
