"""The sender of ``safesync stream``: a human trajectory as datagrams, at its rate, impaired.

Sample k is the trajectory at tau_k = k / rate - lead_in (held at tau = 0 during the lead-in:
the hand waits at its start), stamped with the wall-clock time it refers to,
stamp_k = start + k / rate, and sent at stamp_k + delay + jitter_k (jitter_k uniform in
[0, jitter]), unless lost. Impairments (:class:`Impairments`), each drawn independently per
sample from one seeded generator:

* ``loss``: the probability a sample is never sent;
* ``duplicate``: the probability it is sent twice (the copy with its own jitter);
* ``reorder``: the probability it is held back by two sample periods more (it arrives after a
  newer one; jitter larger than a period reorders too).

The sequence numbers start at the wall-clock time of the stream's start in microseconds (unless
given), so a restarted sender continues upward and a receiver does not take its datagrams for
replays. The stream ends after ``duration_s`` (or at the caller's stop).
"""

from __future__ import annotations

import contextlib
import dataclasses
import heapq
import math
import socket
import time
from collections.abc import Callable, Sequence
from typing import NamedTuple

import numpy as np

from safesync.exceptions import InputError
from safesync.live.datagram import encode


@dataclasses.dataclass(frozen=True)
class Impairments:
    """What the sender does to the stream (see the module docstring).

    Attributes:
        delay_s: Added constant delay [s], >= 0.
        jitter_s: Largest added uniform jitter [s], >= 0.
        loss: Probability a sample is lost, in [0, 1].
        duplicate: Probability a sample is sent twice, in [0, 1].
        reorder: Probability a sample is held back two periods, in [0, 1].
        seed: Seed of the draws (None: fresh entropy).
    """

    delay_s: float = 0.0
    jitter_s: float = 0.0
    loss: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0
    seed: int | None = None

    def __post_init__(self) -> None:
        for name in ("delay_s", "jitter_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                flag = "--" + name.removesuffix("_s")
                raise InputError(f"{flag} must be a finite number of seconds >= 0, got {value!r}")
        for name in ("loss", "duplicate", "reorder"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise InputError(f"--{name} must be a fraction in [0, 1], got {value!r}")


class StreamReport(NamedTuple):
    """What a stream sent.

    Attributes:
        samples: Samples taken from the trajectory.
        sent: Datagrams sent (duplicates included).
        lost: Samples not sent (``loss``).
        duplicated: Samples sent twice.
        reordered: Samples held back.
    """

    samples: int
    sent: int
    lost: int
    duplicated: int
    reordered: int


def check_lead_in(lead_in_s: float) -> None:
    """The lead-in is a finite number of seconds >= 0 (else InputError)."""
    if not (math.isfinite(lead_in_s) and lead_in_s >= 0):
        raise InputError(f"--lead-in must be a finite number of seconds >= 0, got {lead_in_s!r}")


def stream_positions(
    position_at: Callable[[float], Sequence[float]],
    target: tuple[str, int],
    rate_hz: float,
    duration_s: float,
    impairments: Impairments = Impairments(),
    lead_in_s: float = 0.0,
    first_sequence: int | None = None,
    should_stop: Callable[[], bool] = lambda: False,
    bind: tuple[str, int] | None = None,
) -> StreamReport:
    """Sends ``position_at(tau)`` at ``rate_hz`` to ``target`` for ``duration_s`` seconds.

    Args:
        position_at: The position p_h(tau) [m] at trajectory time tau [s].
        target: The receiver's (host, port).
        rate_hz: Samples per second, > 0.
        duration_s: How long to send [s] (the lead-in included).
        impairments: Delay, jitter, loss, duplication, reordering.
        lead_in_s: Seconds the hand holds p_h(0) before it moves, >= 0.
        first_sequence: The first sequence number (None: microseconds since the epoch).
        should_stop: Asked between datagrams; True ends the stream.
        bind: The local (host, port) to send from, or None (any).

    Raises:
        InputError: A rate, duration or lead-in out of range.
    """
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise InputError(f"--rate must be a finite number of Hz > 0, got {rate_hz!r}")
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise InputError(f"--duration must be a finite number of seconds > 0, got {duration_s!r}")
    check_lead_in(lead_in_s)
    sender = _Sender(impairments, 1.0 / rate_hz)
    start = time.time()
    sequence = int(start * 1e6) if first_sequence is None else int(first_sequence)
    period = sender.period
    samples = 0
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        if bind is not None:
            try:
                sock.bind(bind)
            except (OSError, OverflowError) as exc:
                raise InputError(f"--from: cannot send from {bind[0]}:{bind[1]}: {exc}") from exc
        while not should_stop():
            sender.send_due(sock, target, time.time())
            stamp = start + samples * period
            if stamp - start > duration_s and not sender.pending:
                break
            if stamp <= time.time() and stamp - start <= duration_s:
                tau = max(samples * period - lead_in_s, 0.0)
                sender.schedule(encode(sequence + samples, stamp, position_at(tau)), stamp)
                samples += 1
                continue
            next_event = stamp if stamp - start <= duration_s else math.inf
            if sender.pending:
                next_event = min(next_event, sender.pending[0][0])
            time.sleep(max(0.0, min(next_event - time.time(), 0.05)))
    return StreamReport(samples, sender.sent, sender.lost, sender.duplicated, sender.reordered)


class _Sender:
    """The impairments' draws and the datagrams waiting for their send time."""

    def __init__(self, impairments: Impairments, period_s: float) -> None:
        self.impairments = impairments
        self.period = period_s
        self.rng = np.random.default_rng(impairments.seed)
        self.pending: list[tuple[float, int, bytes]] = []  # (send time, order, datagram)
        self.order = self.sent = self.lost = self.duplicated = self.reordered = 0

    def schedule(self, datagram: bytes, stamp: float) -> None:
        """Loses the sample, or queues it (and its duplicate) at its send time."""
        imp = self.impairments
        draws = self.rng.random(5)
        if draws[0] < imp.loss:
            self.lost += 1
            return
        extra = 2 * self.period if draws[1] < imp.reorder else 0.0
        self.reordered += extra > 0
        due = stamp + imp.delay_s + extra
        copies = (draws[2], draws[4]) if draws[3] < imp.duplicate else (draws[2],)
        self.duplicated += len(copies) - 1
        for draw in copies:
            heapq.heappush(self.pending, (due + imp.jitter_s * draw, self.order, datagram))
            self.order += 1

    def send_due(self, sock: socket.socket, target: tuple[str, int], now: float) -> None:
        """Sends every queued datagram whose time has come."""
        pending = self.pending
        while pending and pending[0][0] <= now:
            _, _, datagram = heapq.heappop(pending)
            with contextlib.suppress(OSError):  # nobody listening (an ICMP error): as if lost
                sock.sendto(datagram, target)
            self.sent += 1
