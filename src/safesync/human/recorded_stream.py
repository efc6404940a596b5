"""A recording as the raw stream of a sensor: every CSV row one message, faults and all.

:class:`~safesync.human.recorded.RecordedTrajectory` is the recording *repaired* (bad rows
dropped, stamps sorted, duplicates removed, gaps bridged): the best estimate of where the hand
was, used as the true p_h(t). :class:`RecordedStream` is the same file *as it was received*:
row k of the file is sensor sample k, with its own stamp and content, unrepaired. Fed to
:class:`~safesync.human.channel.SimulatedChannel` (``channel.source: recorded``), its faults
reach the :class:`~safesync.safety.sample_gate.SampleGate` and the safety supervisor exactly as
a live channel's would:

* a row that holds NaN or inf (a tracking drop-out) is a message with a non-finite value: the
  gate rejects it (``rejected_non_finite``);
* a row that cannot be parsed (a wrong field count, a field that is not a number) is a
  malformed message (its position has shape (0,)): ``rejected_shape``;
* a row whose stamp repeats or precedes an earlier row's is sent after that row (file order is
  the order of sending): ``rejected_stale``;
* a gap in the stamps is a time without messages: the gate holds the last sample and the
  supervisor stops once the hold or the sample age exceeds its limits;
* the end of the file is the end of the data: the same hold and stop, if the run is longer.

Sending time. Row k is sent at s_k = max(t_0, ..., t_k) over the finite stamps so far (rows
before the first finite stamp: at that stamp): the sender's clock never runs backwards, so a
row stamped earlier than its predecessor leaves with it and arrives after it. The channel adds
its delay, jitter and the rest of its model to s_k (:mod:`safesync.human.channel`).

Derivatives. A message carries the recorded velocity and acceleration columns when the file has
them (raw, NaN included). Columns the file lacks are either taken from the repaired trajectory
at the row's stamp (its smoothing-spline estimates: a sender that filters its derivatives; the
default, as the simulated channel sends the trajectory's) or left out, so that the gate
estimates them by backward differences of the accepted positions.
"""

from __future__ import annotations

import math
import os
from typing import NamedTuple

import numpy as np

from safesync.exceptions import InputError
from safesync.human.recorded_bag import BagTopic
from safesync.human.recorded_source import open_recording
from safesync.human.recorded_window import WHOLE_RECORDING, WINDOW_MARGIN_S, RecordingWindow
from safesync.human.trajectory import HumanTrajectory

MALFORMED_POSITION = np.empty(0)
"""The position of a row that could not be parsed: shape (0,), which the gate calls malformed."""
MALFORMED_POSITION.flags.writeable = False


class StreamRow(NamedTuple):
    """One row of a recording as it is sent.

    Attributes:
        send_s: When it leaves the sender [s] (the running maximum of the stamps).
        stamp_s: Its stamp [s] as recorded (NaN for a row that could not be parsed).
        position: Its position [m], shape (n,), or shape (0,) for a malformed row.
        velocity: Its velocity [m/s], shape (n,), or None (not sent).
        acceleration: Its acceleration [m/s^2], shape (n,), or None (not sent).
        malformed: Whether the row could not be parsed.
    """

    send_s: float
    stamp_s: float
    position: np.ndarray
    velocity: np.ndarray | None
    acceleration: np.ndarray | None
    malformed: bool


class RecordedStream:
    """The rows of a recording in file order, as the sensor samples of a channel.

    Arrays are read-only; :meth:`row` hands out views of them (the channel copies a position
    before adding noise or corrupting it).
    """

    def __init__(
        self,
        source: str,
        stamps: np.ndarray,
        positions: np.ndarray,
        velocities: np.ndarray | None,
        accelerations: np.ndarray | None,
        malformed: np.ndarray,
        line_numbers: object,
    ) -> None:
        """Builds the stream from the rows of a recording (:meth:`from_csv` reads a file).

        Args:
            source: Where the rows came from (the file name, in messages).
            stamps: Recorded stamps t_k [s], shape (m,); NaN allowed.
            positions: Recorded positions [m], shape (m, n); NaN allowed.
            velocities: Velocities [m/s] to send, shape (m, n), or None.
            accelerations: Accelerations [m/s^2] to send, shape (m, n), or None.
            malformed: Rows that could not be parsed, shape (m,) bool.
            line_numbers: The file line of every row (a sequence of int, or an int array).

        Raises:
            InputError: Arrays of the wrong shapes, or no row with a finite stamp (nothing
                could ever be sent in time).
        """
        stamps = _float_array(stamps, "stamps", source, 1)
        rows = stamps.shape[0]
        positions = _float_array(positions, "positions", source, 2, (rows, None))
        shape = positions.shape
        velocities = (
            None if velocities is None else _float_array(velocities, "velocities", source, 2, shape)
        )
        accelerations = (
            None
            if accelerations is None
            else _float_array(accelerations, "accelerations", source, 2, shape)
        )
        malformed = np.asarray(malformed, dtype=bool)
        lines = np.array(line_numbers, dtype=np.int64)
        if malformed.shape != (rows,) or lines.shape != (rows,):
            raise InputError(
                f"{source}: malformed and line_numbers need one entry per row ({rows}), got "
                f"{malformed.shape} and {lines.shape[0] if lines.ndim else lines.shape}"
            )
        finite = np.isfinite(stamps)
        if not finite.any():
            raise InputError(f"{source}: no row has a finite stamp 't'; nothing can be sent")
        send = np.where(finite, stamps, -np.inf)
        send = np.maximum.accumulate(send)
        send[~np.isfinite(send)] = stamps[finite][0]  # rows before the first finite stamp
        self._source = source
        self._send = send
        self._stamps = stamps
        self._positions = positions
        self._velocities = velocities
        self._accelerations = accelerations
        self._malformed = malformed
        self._lines = lines
        for array in (send, stamps, positions, velocities, accelerations, malformed, lines):
            if array is not None:
                array.setflags(write=False)

    @classmethod
    def from_csv(
        cls,
        path: str | os.PathLike[str],
        derivatives_from: HumanTrajectory | None = None,
        window: RecordingWindow = WHOLE_RECORDING,
    ) -> RecordedStream:
        """Reads the rows of a CSV recording: :meth:`from_file` of a CSV file."""
        return cls.from_file(path, derivatives_from, window)

    @classmethod
    def from_file(
        cls,
        path: str | os.PathLike[str],
        derivatives_from: HumanTrajectory | None = None,
        window: RecordingWindow = WHOLE_RECORDING,
        bag: BagTopic | None = None,
    ) -> RecordedStream:
        """Reads the rows of a recording, unrepaired (format: :mod:`safesync.human.recorded`;
        a bag topic's messages: :mod:`safesync.human.recorded_bag`), a block at a time, up to
        the last row sent by the end of ``window``.

        Args:
            path: The CSV file, or the bag (a ``.mcap`` or ``.db3`` file or a bag folder).
            derivatives_from: The trajectory whose velocity and acceleration are sent where the
                file has no such columns (the repaired recording), or None: those messages
                carry positions only.
            window: The times of the run (``end_s``: its duration). Kept are the rows from the
                file's first to the last one sent by ``end_s`` plus
                :data:`~safesync.human.recorded_window.WINDOW_MARGIN_S` (send times never
                decrease, so no later row can reach the run); the file is read no further.
                Default: every row.
            bag: For a bag: its topic, child frame, axes and stamp origin (None for a CSV).

        Raises:
            InputError: A missing or unreadable file, a bad header, a position dimension that
                differs from ``derivatives_from``'s, or no row with a finite stamp; for a bag,
                a RosbagError (its topic, type or frame does not fit, or it is corrupt).
        """
        header, blocks = open_recording(path, bag)
        layout = header.layout
        last_send = window.end_s + WINDOW_MARGIN_S
        tables, lines, malformed = [], [], []
        latest = -math.inf  # the running maximum of the finite stamps: the send time
        for block in blocks:
            stamps = block.table[:, layout.time]
            sends = np.maximum.accumulate(np.where(np.isfinite(stamps), stamps, -math.inf))
            sends = np.maximum(sends, latest)
            # Rows up to the file's first finite stamp are sent at it: kept, whatever the window.
            keep = (sends <= last_send) | (sends == -math.inf)
            if latest == -math.inf and np.isfinite(sends).any():
                keep[int(np.argmax(np.isfinite(sends)))] = True
            if sends.size:
                latest = float(sends[-1])
            count = int(np.argmin(keep)) if not keep.all() else keep.size
            flags = np.zeros(block.table.shape[0], dtype=bool)
            flags[list(block.malformed)] = True
            tables.append(block.table[:count])
            lines.append(block.lines[:count])
            malformed.append(flags[:count])
            if count < keep.size:
                break
        table = np.concatenate(tables) if tables else np.empty((0, len(header.names)))

        def columns(indices: tuple[int, ...] | None) -> np.ndarray | None:
            return None if indices is None else table[:, list(indices)]

        stamps = table[:, layout.time].copy()
        positions = table[:, list(layout.position)]
        velocities = columns(layout.velocity)
        accelerations = columns(layout.acceleration)
        if derivatives_from is not None and (velocities is None or accelerations is None):
            if derivatives_from.dimension != positions.shape[1]:
                raise InputError(
                    f"{header.source}: {positions.shape[1]}-D positions, but the trajectory "
                    f"for the derivatives is {derivatives_from.dimension}-D"
                )
            estimated = _derivatives_at(derivatives_from, stamps)
            velocities = estimated[0] if velocities is None else velocities
            accelerations = estimated[1] if accelerations is None else accelerations
        return cls(
            header.source,
            stamps,
            positions,
            velocities,
            accelerations,
            np.concatenate(malformed) if malformed else np.zeros(0, dtype=bool),
            np.concatenate(lines) if lines else np.zeros(0, dtype=np.int64),
        )

    @property
    def source(self) -> str:
        """The file name."""
        return self._source

    @property
    def rows(self) -> int:
        """Rows in the recording (m)."""
        return self._stamps.shape[0]

    @property
    def dimension(self) -> int:
        """Position dimension n."""
        return self._positions.shape[1]

    @property
    def send_times(self) -> np.ndarray:
        """When each row is sent [s], shape (m,), non-decreasing (read-only)."""
        return self._send

    @property
    def stamps(self) -> np.ndarray:
        """The recorded stamps [s], shape (m,) (read-only; NaN where unparsed)."""
        return self._stamps

    @property
    def malformed(self) -> np.ndarray:
        """Which rows could not be parsed, shape (m,) (read-only)."""
        return self._malformed

    @property
    def nbytes(self) -> int:
        """Bytes held by the stream's arrays."""
        arrays = (
            self._send,
            self._stamps,
            self._positions,
            self._velocities,
            self._accelerations,
            self._malformed,
        )
        return sum(a.nbytes for a in arrays if a is not None)

    def line(self, index: int) -> int:
        """The file line of row ``index``."""
        return int(self._lines[index])

    def row(self, index: int) -> StreamRow:
        """Row ``index`` (0 <= index < rows) as it is sent."""
        if self._malformed[index]:
            return StreamRow(
                float(self._send[index]), float("nan"), MALFORMED_POSITION, None, None, True
            )
        velocities, accelerations = self._velocities, self._accelerations
        return StreamRow(
            float(self._send[index]),
            float(self._stamps[index]),
            self._positions[index],
            None if velocities is None else velocities[index],
            None if accelerations is None else accelerations[index],
            False,
        )

    def __repr__(self) -> str:
        return (
            f"RecordedStream(source={self._source!r}, rows={self.rows}, dimension={self.dimension})"
        )


def _float_array(
    value: object, name: str, source: str, ndim: int, shape: tuple | None = None
) -> np.ndarray:
    """``value`` as a float64 array of ``ndim`` dimensions (and ``shape``, None = any size)."""
    try:
        array = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise InputError(f"{source}: {name} must be a numeric array") from error
    expected = shape or (None,) * ndim
    if array.ndim != ndim or any(
        e is not None and a != e for a, e in zip(array.shape, expected, strict=True)
    ):
        wanted = tuple("any" if e is None else e for e in expected)
        raise InputError(f"{source}: {name} must have shape {wanted}, got {array.shape}")
    return array


def _derivatives_at(
    trajectory: HumanTrajectory, stamps: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The trajectory's velocity and acceleration at each finite stamp (NaN at the others)."""
    shape = (stamps.shape[0], trajectory.dimension)
    velocities = np.full(shape, np.nan)
    accelerations = np.full(shape, np.nan)
    finite = np.isfinite(stamps)
    block = trajectory.samples(stamps[finite])  # row for row what sample() gives
    velocities[finite] = block.velocity
    accelerations[finite] = block.acceleration
    return velocities, accelerations
