"""The wire format of one human sample over UDP (version 1).

One datagram carries one sample; every field is little-endian::

    offset  size  type     field
    0       4     bytes    magic  b"SSHS" (safesync human sample)
    4       1     uint8    version = 1
    5       1     uint8    dimension n (1 <= n <= 6), the number of position components
    6       2     uint16   flags = 0 (reserved; a datagram with any bit set is malformed)
    8       8     uint64   sequence number (the sender counts 0, 1, 2, ... per stream)
    16      8     float64  sender stamp [s]: the time the position refers to, on the sender's
                           CLOCK_REALTIME (seconds since the Unix epoch, ``time.time()``)
    24      8 n   float64  position p_h [m], in the robot's task frame, task-axis order

so a datagram of version 1 is exactly 24 + 8 n bytes (40 bytes for a planar hand, 48 for a
spatial one). Velocity and acceleration are not sent: the receiving sample gate estimates them by
backward differences (:mod:`safesync.safety.sample_gate`).

The stamp is on the sender's wall clock because the sender and the receiver are separate
processes (often separate machines): the receiver turns it into its own time base by
subtracting the wall-clock time of its start
(:class:`~safesync.live.datagram_filter.DatagramFilter`), so both clocks must agree (the same
host, or NTP/PTP between hosts); a sender clock ahead of the receiver's is caught as a stamp
from the future (``stale``).

A later version changes ``version`` and may change everything after byte 5; a receiver counts a
datagram with an unknown version as ``version`` and drops it (never guessing its layout). The
magic, version and dimension come first so that the check is possible on any datagram of at least
8 bytes.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence
from typing import NamedTuple

from safesync.exceptions import InputError

MAGIC = b"SSHS"
"""The first four bytes of every datagram."""
VERSION = 1
"""The version this module writes and reads."""
MAX_DIMENSION = 6
"""The largest number of position components."""
HEADER = struct.Struct("<4sBBHQd")
"""magic, version, dimension, flags, sequence, stamp (24 bytes)."""
PREFIX = struct.Struct("<4sBB")
"""magic, version, dimension: the part every version shares (6 bytes)."""
MAX_DATAGRAM_BYTES = HEADER.size + 8 * MAX_DIMENSION
"""The largest valid datagram (72 bytes); a receiver reads at most one byte more."""
_POSITIONS = tuple(struct.Struct(f"<{n}d") for n in range(MAX_DIMENSION + 1))


class HumanDatagram(NamedTuple):
    """A decoded datagram.

    Attributes:
        sequence: The sender's sequence number (>= 0).
        stamp_s: The sender stamp [s] (CLOCK_REALTIME, seconds since the Unix epoch).
        position: The position components [m].
    """

    sequence: int
    stamp_s: float
    position: tuple[float, ...]


class DecodeFailure(NamedTuple):
    """Why a datagram could not be decoded.

    Attributes:
        reason: ``malformed`` (size, magic, dimension, flags) or ``version``.
        detail: What exactly, in words.
    """

    reason: str
    detail: str


def encode(sequence: int, stamp_s: float, position: Sequence[float]) -> bytes:
    """One version-1 datagram.

    Args:
        sequence: Sequence number, 0 <= sequence < 2**64.
        stamp_s: Sender stamp [s] (any float; the receiver checks it).
        position: 1 to 6 position components [m] (any floats: NaN is encodable, to test
            receivers).

    Raises:
        InputError: A sequence number out of range or a position of the wrong length.
    """
    values = [float(x) for x in position]
    if not 1 <= len(values) <= MAX_DIMENSION:
        raise InputError(
            f"a datagram carries 1 to {MAX_DIMENSION} position components, got {len(values)}"
        )
    if not 0 <= int(sequence) < 2**64:
        raise InputError(f"sequence must be in [0, 2**64), got {sequence!r}")
    header = HEADER.pack(MAGIC, VERSION, len(values), 0, int(sequence), float(stamp_s))
    return header + _POSITIONS[len(values)].pack(*values)


def decode(data: bytes, dimension: int) -> HumanDatagram | DecodeFailure:
    """The datagram's fields, or why it is refused (never raises on any bytes).

    Args:
        data: The received bytes.
        dimension: The task dimension the receiver expects.

    Returns:
        The decoded datagram (its numbers may still be NaN or inf: the filter counts those),
        or a :class:`DecodeFailure`.
    """
    size = len(data)
    if size < PREFIX.size:
        detail = f"{size} bytes, shorter than the {PREFIX.size}-byte prefix"
        return DecodeFailure("malformed", detail)
    magic, version, count = PREFIX.unpack_from(data)
    if magic != MAGIC:
        return DecodeFailure("malformed", f"magic {magic!r}, expected {MAGIC!r}")
    if version != VERSION:
        return DecodeFailure("version", f"version {version}, this receiver reads {VERSION}")
    if count != dimension:
        return DecodeFailure("malformed", f"dimension {count}, expected {dimension}")
    expected = HEADER.size + 8 * count
    if size != expected:
        return DecodeFailure("malformed", f"{size} bytes, version 1 of n = {count} is {expected}")
    _, _, _, flags, sequence, stamp = HEADER.unpack_from(data)
    if flags != 0:
        return DecodeFailure("malformed", f"flags {flags:#06x}, version 1 defines none")
    return HumanDatagram(sequence, stamp, _POSITIONS[count].unpack_from(data, HEADER.size))


def all_finite(values: Sequence[float]) -> bool:
    """Whether every value is a finite number."""
    return all(map(math.isfinite, values))
