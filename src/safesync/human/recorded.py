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

A ROS 2 bag (a ``.mcap`` or ``.db3`` file or a bag folder) is read the same way, its topic's
messages as the rows ``t, x, y[, z]`` (:meth:`RecordedTrajectory.from_file` with a
:class:`~safesync.human.recorded_bag.BagTopic`; stamps from the message headers; see
:mod:`safesync.human.recorded_bag`).

Outside the recorded span the trajectory holds the first (before) or last (after) recorded
position with zero velocity and acceleration: a hand at rest where it was first / last seen.
"""

from __future__ import annotations

import math
import os
from typing import NamedTuple, overload

import numpy as np

from safesync.exceptions import InputError
from safesync.human.recorded_bag import BagTopic
from safesync.human.recorded_csv import BLOCK_BYTES, ColumnLayout, read_blocks, read_header
from safesync.human.recorded_window import (
    NO_REPAIR,
    WHOLE_RECORDING,
    RecordedRepair,
    RecordingWindow,
    RepairReport,
    scan_recording,
)
from safesync.human.sample_rule import empty_samples, samples_at
from safesync.human.trajectory import (
    HumanSample,
    HumanSamples,
    HumanTrajectory,
    checked_time,
    checked_times,
)

__all__ = [
    "DEFAULT_SMOOTHING_LAM",
    "BagTopic",
    "MINIMUM_ROWS",
    "NO_REPAIR",
    "WHOLE_RECORDING",
    "RecordedRepair",
    "RecordedTrajectory",
    "RecordingTable",
    "RecordingWindow",
    "RepairReport",
    "read_recording",
    "smoothing_lam_for_cutoff",
]

DEFAULT_SMOOTHING_LAM = 1e-4
"""Default smoothing parameter lam [s^3] of the derivative-estimating spline (module docstring)."""

MINIMUM_ROWS = 4
"""Fewest samples a recorded trajectory may have."""

_SMOOTHING_SPLINE_MINIMUM_ROWS = 5


_ColumnLayout = ColumnLayout  # the name before the block reader (recorded_csv) had it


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


def read_recording(path: str | os.PathLike[str], block_bytes: int = BLOCK_BYTES) -> RecordingTable:
    """Reads every row of a recording's CSV file (format in the module docstring) without
    checking them, block by block (:mod:`safesync.human.recorded_csv`). The whole table is
    held: the loaders (:meth:`RecordedTrajectory.from_csv`, ``RecordedStream.from_csv``) keep
    only the rows of a window instead.

    Raises:
        InputError: A missing or unreadable file, an empty one, or a header that does not
            name ``t`` and the position columns (unknown or duplicated columns).
    """
    header = read_header(path)
    tables, line_numbers, malformed = [], [], {}
    rows = 0
    for block in read_blocks(header, block_bytes):
        tables.append(block.table)
        line_numbers.extend(block.lines.tolist())
        malformed.update((rows + index, message) for index, message in block.malformed.items())
        rows += block.table.shape[0]
    table = np.concatenate(tables) if tables else np.empty((0, len(header.names)))
    return RecordingTable(
        header.source, header.names, header.layout, table, line_numbers, malformed
    )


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


def _checked_smoothing(lam: object, source: str) -> float | None:
    """The smoothing parameter lam [s^3] as a float >= 0, or None (cross-validation)."""
    if lam is None:
        return None
    if isinstance(lam, bool) or not isinstance(lam, (int, float, np.integer, np.floating)):
        raise InputError(f"{source}: lam must be a number >= 0 [s^3] or None, got {lam!r}")
    if not (math.isfinite(float(lam)) and lam >= 0.0):
        raise InputError(f"{source}: lam must be a number >= 0 [s^3] or None, got {lam!r}")
    return float(lam)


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
        window: RecordingWindow = WHOLE_RECORDING,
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
            window: The times the rows were kept for (kept as ``window``; :meth:`from_csv`).

        Raises:
            InputError: On bad shapes, NaN/inf, non-increasing times, fewer than 4 rows or a
                bad ``lam``; the message names the source, the row and the column.
        """
        self.repair_report = repair_report
        self.window = window
        lam = _checked_smoothing(lam, source)
        time_array = self._checked_times(times, source)
        rows = time_array.shape[0]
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

    @classmethod
    def _checked_times(cls, times: object, source: str) -> np.ndarray:
        """The stamps as a (rows,) float array: at least MINIMUM_ROWS, strictly increasing."""
        time_array = cls._checked_table(times, "t", source, None)[:, 0]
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
        return time_array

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
        window: RecordingWindow = WHOLE_RECORDING,
    ) -> RecordedTrajectory:
        """Reads a recorded trajectory from a CSV file: :meth:`from_file` of a CSV file."""
        return cls.from_file(path, lam=lam, repair=repair, window=window)

    @classmethod
    def from_file(
        cls,
        path: str | os.PathLike[str],
        *,
        bag: BagTopic | None = None,
        lam: float | None = DEFAULT_SMOOTHING_LAM,
        repair: RecordedRepair = NO_REPAIR,
        window: RecordingWindow = WHOLE_RECORDING,
    ) -> RecordedTrajectory:
        """Reads a recorded trajectory from a CSV file (format in the module docstring) or a
        topic of a ROS 2 bag (:mod:`safesync.human.recorded_bag`), a block at a time, keeping
        the rows of ``window`` (:mod:`safesync.human.recorded_window`).

        Args:
            path: The CSV file, or the bag (a ``.mcap`` or ``.db3`` file or a bag folder).
            bag: For a bag: its topic, child frame, axes and stamp origin (None for a CSV).
            lam: Smoothing parameter [s^3] of the derivative estimate, or ``None`` for GCV.
            repair: What to repair (default nothing: every fault is an error). What was
                repaired, read and kept is in the trajectory's ``repair_report``.
            window: The times [s] the trajectory will be evaluated at (a run: -T to its
                duration). Rows outside it and its margins are read, checked and counted,
                not kept; inside it the trajectory equals the whole file's (to rounding).
                Default: the whole recording.

        Returns:
            The trajectory.

        Raises:
            InputError: If the file is missing or unreadable, has no ``t`` or position column,
                an unknown or duplicated column, a non-numeric, NaN or infinite value, times that
                do not strictly increase, or fewer than 4 rows. Messages name the file and the
                line (1-based, in the file) and column. Every problem of the file is listed at
                once (the first 1000 of them), each with its line, wherever the window is.
                A bag's problems name the message instead of the line.
            RosbagError: A bag that cannot be read, or whose topic, type or frame does not
                fit (the valid ones listed).
            MissingExtraError: A bag, without the ``ros`` extra (rosbags) installed.
        """
        kept = scan_recording(path, repair, window, lam, bag=bag)
        name, layout = kept.header.source, kept.header.layout
        rows = kept.rows
        if rows < MINIMUM_ROWS:
            raise InputError(
                f"{name}: {rows} data row(s); a recorded trajectory needs at least {MINIMUM_ROWS}"
            )
        return cls(
            kept.columns[layout.time],
            kept.stacked(layout.position),
            kept.stacked(layout.velocity),
            kept.stacked(layout.acceleration),
            lam=lam,
            source=name,
            repair_report=kept.report,
            window=window,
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
