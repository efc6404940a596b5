"""The checks a datagram passes before its sample may reach the controller.

The socket is an attack surface, not a trusted wire: anyone who can reach the port can send
anything. :class:`DatagramFilter` decides for every datagram, in this order (the first failed
check names the drop reason, each reason has its own counter):

1. ``sender``: the source address is not one of ``live.senders`` (checked before a byte is read);
2. ``malformed``: wrong size, magic, dimension or flags (:func:`safesync.live.datagram.decode`);
3. ``version``: a version this receiver does not read;
4. ``non_finite``: a NaN or inf stamp or position component;
5. ``workspace``: a position outside the human workspace |p_i| <= k_h,i (``bounds.human``; no
   check when the bounds are given as ``k_m`` only);
6. ``reordered``: a sequence number not above the newest accepted one (a duplicate, a late or a
   replayed datagram);
7. ``stale``: a stamp older than ``max_age_s`` on arrival, more than :data:`CLOCK_TOLERANCE_S` in
   the future (a sender clock ahead, a forged stamp), or not after the newest accepted stamp;
   also a valid sample that a newer one replaced in the full queue before the control thread
   took it (:class:`~safesync.live.receiver.LatestQueue`);
8. ``jump``: |p - p_last| / (t - t_last) > ``live.max_human_speed`` against the newest accepted
   sample: faster than a human hand moves; or a sequence number further ahead of the newest
   accepted one than 1 + :data:`MAX_SEQUENCE_RATE` (t - t_last): a forged number that would
   make every later true datagram ``reordered``.

The first datagram accepted starts the stream: a sender that can use an accepted address before
the true one could start it (give ``live.senders`` as ``HOST:PORT`` to accept one socket only).

A datagram that passes becomes a :class:`~safesync.human.messages.HumanMessage` stamped on the
loop's time base (sender stamp minus the wall-clock time of the loop's start). The filter is
used by one thread only (the receiver's); its counters are plain integers that another thread
may read (a stale read is at most one datagram behind).

``lost`` counts the sequence numbers skipped between consecutive accepted datagrams (loss on
the wire or in the kernel's full receive buffer, or datagrams dropped here in between).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from safesync.human.messages import HumanMessage
from safesync.live.datagram import DecodeFailure, all_finite, decode

DROP_REASONS = (
    "malformed",
    "version",
    "non_finite",
    "sender",
    "workspace",
    "jump",
    "stale",
    "reordered",
)
"""The drop reasons, each a summary key ``datagrams_dropped_<reason>``."""

MAX_SEQUENCE_RATE = 1e6
"""The fastest a sender's sequence number may advance [per second of its stamps]: a sender
counts one per sample, and restarts at its start's wall-clock time in microseconds (docs/live.md),
so a number further ahead than this is forged."""
CLOCK_TOLERANCE_S = 0.005
"""How far a stamp may be ahead of the receiver's wall clock [s] (clocks of two hosts agree to a
few ms under NTP; on one host they are the same clock)."""


class DatagramCounts:
    """Cumulative counts of one receiver.

    Attributes:
        received: Datagrams read from the socket (accepted or dropped).
        accepted: Datagrams that passed every check and were not replaced in the full queue
            (received = accepted + the sum of the drops).
        lost: Sequence numbers skipped between consecutive accepted datagrams.
        dropped: Reason -> datagrams dropped for it (every reason of :data:`DROP_REASONS`).
    """

    def __init__(self) -> None:
        self.received = 0
        self.accepted = 0
        self.lost = 0
        self.dropped: dict[str, int] = dict.fromkeys(DROP_REASONS, 0)

    def summary(self) -> dict[str, int]:
        """The summary keys: ``datagrams_received``, ``datagrams_accepted``, ``datagrams_lost``,
        ``datagrams_dropped_<reason>``."""
        out = {
            "datagrams_received": self.received,
            "datagrams_accepted": self.accepted,
            "datagrams_lost": self.lost,
        }
        out.update({f"datagrams_dropped_{reason}": n for reason, n in self.dropped.items()})
        return out


class DatagramFilter:
    """Decodes and checks datagrams (see the module docstring for the order of the checks).

    Args:
        dimension: The task dimension n.
        senders: Accepted source hosts (``"127.0.0.1"``) or host:port pairs
            (``"127.0.0.1:9000"``), numeric addresses as the socket reports them.
        epoch_wall_s: The wall-clock time [s] of the loop's t = 0 (``time.time()``).
        max_age_s: The largest age of a sample on arrival [s].
        max_speed_m_s: The jump filter's speed limit [m/s], > 0.
        workspace: |p_i| <= workspace_i [m] per axis, or None (no workspace check).
    """

    def __init__(
        self,
        dimension: int,
        senders: Sequence[str],
        epoch_wall_s: float,
        max_age_s: float,
        max_speed_m_s: float,
        workspace: Sequence[float] | None,
    ) -> None:
        self.dimension = int(dimension)
        self.hosts = frozenset(s for s in senders if ":" not in s)
        self.endpoints = frozenset(s for s in senders if ":" in s)
        self.epoch_wall_s = float(epoch_wall_s)
        self.max_age_s = float(max_age_s)
        self.max_speed = float(max_speed_m_s)
        self.workspace = None if workspace is None else tuple(float(x) for x in workspace)
        self.counts = DatagramCounts()
        self._last_sequence: int | None = None
        self._last_stamp = -math.inf
        self._last_position: tuple[float, ...] | None = None

    def allowed(self, address: tuple) -> bool:
        """Whether a source address (host, port, ...) is one of the configured senders."""
        host = str(address[0])
        return host in self.hosts or f"{host}:{address[1]}" in self.endpoints

    def evicted(self) -> None:
        """Counts an accepted datagram that a newer one replaced in the full queue as a
        ``stale`` drop instead (so received = accepted + every drop, always)."""
        self.counts.accepted -= 1
        self.counts.dropped["stale"] += 1

    def check(self, data: bytes, address: tuple, now_wall_s: float) -> HumanMessage | None:
        """The message of one received datagram, or None (dropped and counted).

        Args:
            data: The datagram's bytes.
            address: Its source address as ``recvfrom`` returns it.
            now_wall_s: The receiver's wall clock at arrival [s].
        """
        counts = self.counts
        counts.received += 1
        reason = self._reason(data, address, now_wall_s)
        if isinstance(reason, str):
            counts.dropped[reason] += 1
            return None
        sequence, stamp, position = reason
        if self._last_sequence is not None:
            counts.lost += sequence - self._last_sequence - 1
        self._last_sequence, self._last_stamp, self._last_position = sequence, stamp, position
        counts.accepted += 1
        return HumanMessage(stamp - self.epoch_wall_s, np.array(position))

    def _reason(
        self, data: bytes, address: tuple, now: float
    ) -> str | tuple[int, float, tuple[float, ...]]:
        """The drop reason, or the accepted (sequence, stamp, position)."""
        if not self.allowed(address):
            return "sender"
        decoded = decode(data, self.dimension)
        if isinstance(decoded, DecodeFailure):
            return decoded.reason
        sequence, stamp, position = decoded
        if not (math.isfinite(stamp) and all_finite(position)):
            return "non_finite"
        workspace = self.workspace
        if workspace is not None and any(
            abs(x) > bound for x, bound in zip(position, workspace, strict=True)
        ):
            return "workspace"
        if self._last_sequence is not None and sequence <= self._last_sequence:
            return "reordered"
        if not (now - self.max_age_s <= stamp <= now + CLOCK_TOLERANCE_S):
            return "stale"
        if not stamp > self._last_stamp:
            return "stale"
        last, last_sequence = self._last_position, self._last_sequence
        if last is not None and last_sequence is not None:
            elapsed = stamp - self._last_stamp
            if math.dist(position, last) > self.max_speed * elapsed:
                return "jump"
            if sequence - last_sequence > 1 + MAX_SEQUENCE_RATE * elapsed:
                return "jump"  # a forged number far ahead would lock out the true sender
        return sequence, stamp, position
