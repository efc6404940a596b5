"""The UDP receiver: a thread that reads datagrams, filters them and queues the newest samples.

Threads: the receiver thread owns the socket and the :class:`~safesync.live.datagram_filter.
DatagramFilter` (its state and counters); the control thread only calls :meth:`UdpReceiver.
deliveries`, which takes the queued messages. The one object both threads touch is the
:class:`LatestQueue`, guarded by a lock held for a few list operations. The sample gate
(:class:`~safesync.safety.sample_gate.SampleGate`) and the supervisor are **not** thread-safe
(unguarded mutable state: the delay line's ring buffer, the counters) and are never touched by
the receiver thread: the control thread hands them the messages it took, inside its own tick.

A flood cannot starve the control thread: the queue holds at most ``live.queue_size`` messages
and a new one evicts the oldest (the newest sample wins; the evicted one is counted as
``stale``), the receiver thread gives up the interpreter lock at every ``recvfrom`` (a blocking
system call; the live loop also shortens the interpreter's switch interval, see
:mod:`~safesync.live.wall_clock_loop`, and the thread runs at a lower priority,
:data:`RECEIVER_NICE`), and what the kernel cannot buffer it drops before Python sees it
(counted by the sequence gaps, ``datagrams_lost``). The socket binds the loopback unless told
otherwise.
"""

from __future__ import annotations

import collections
import contextlib
import os
import select
import socket
import threading
import time
from collections.abc import Callable, Sequence

from safesync.exceptions import InputError
from safesync.human.messages import HumanMessage
from safesync.live.datagram import MAX_DATAGRAM_BYTES
from safesync.live.datagram_filter import DatagramFilter

POLL_S = 0.05
"""How often the receiver thread looks whether it should stop [s]."""
RECEIVER_NICE = 10
"""The receiver thread's nice increment (Linux): under a flood the kernel runs the control
thread first when both want a core."""


class LatestQueue:
    """A bounded FIFO of messages shared by two threads; when full, the oldest is evicted.

    Args:
        capacity: The most messages held, >= 1.
        on_evict: Called (in the putting thread) for every evicted message.
    """

    def __init__(self, capacity: int, on_evict: Callable[[], None]) -> None:
        if capacity < 1:
            raise InputError(f"the receive queue needs capacity >= 1, got {capacity}")
        self._items: collections.deque[HumanMessage] = collections.deque()
        self._capacity = int(capacity)
        self._lock = threading.Lock()
        self._on_evict = on_evict

    def put(self, message: HumanMessage) -> None:
        """Appends a message, evicting the oldest when full."""
        evicted = False
        with self._lock:
            if len(self._items) >= self._capacity:
                self._items.popleft()
                evicted = True
            self._items.append(message)
        if evicted:
            self._on_evict()

    def take_all(self) -> list[HumanMessage]:
        """Every queued message, oldest first; the queue is empty afterwards."""
        with self._lock:
            items = list(self._items)
            self._items.clear()
        return items


def parse_udp_url(url: str) -> tuple[str, int]:
    """(host, port) of ``udp://HOST:PORT``.

    Raises:
        InputError: Not of that form, or a port outside 0..65535.
    """
    prefix = "udp://"
    if not url.startswith(prefix) or ":" not in url[len(prefix) :]:
        raise InputError(
            f"--human must be udp://HOST:PORT (e.g. udp://127.0.0.1:9870), got {url!r}"
        )
    host, _, port_text = url[len(prefix) :].rpartition(":")
    return host, parse_port(port_text, url)


def parse_port(text: str, where: str) -> int:
    """A port number 0..65535 (0: any free port)."""
    try:
        port = int(text)
    except ValueError:
        port = -1
    if not 0 <= port <= 65535:
        raise InputError(f"{where}: the port must be an integer in 0..65535, got {text!r}")
    return port


class UdpReceiver:
    """Receives human datagrams on a UDP socket in its own thread.

    Args:
        host: Address to bind (``127.0.0.1`` by default in the command: the loopback).
        port: Port to bind (0: a free one, see :attr:`address`).
        checks: The filter (its counters are the receiver's).
        queue_size: Capacity of the newest-wins queue (``live.queue_size``).

    Raises:
        InputError: The address cannot be bound (in use, not an address of this host).
    """

    def __init__(self, host: str, port: int, checks: DatagramFilter, queue_size: int) -> None:
        self.checks = checks
        self.queue = LatestQueue(queue_size, checks.evicted)
        family = socket.AF_INET6 if ":" in host else socket.AF_INET
        self._socket = socket.socket(family, socket.SOCK_DGRAM)
        try:
            self._socket.bind((host, port))
        except (OSError, OverflowError) as exc:
            self._socket.close()
            raise InputError(f"cannot receive on udp://{host}:{port}: {exc}") from exc
        self._socket.settimeout(POLL_S)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="safesync-udp-receiver", daemon=True)
        self.error: str | None = None
        self.delivered = 0

    @property
    def address(self) -> tuple[str, int]:
        """The bound (host, port)."""
        host, port = self._socket.getsockname()[:2]
        return str(host), int(port)

    def start(self) -> None:
        """Starts the receiver thread."""
        self._thread.start()

    def wait_readable(self, timeout_s: float) -> bool:
        """Waits until a datagram is waiting on the socket (none is read: the thread reads
        it), at most ``timeout_s`` [s]; whether one is. Before :meth:`start` only."""
        readable, _, _ = select.select([self._socket], [], [], max(float(timeout_s), 0.0))
        return bool(readable)

    def _run(self) -> None:
        sock, checks, queue, stop = self._socket, self.checks, self.queue, self._stop
        wall = time.time
        with contextlib.suppress(OSError, AttributeError):  # Linux: a thread has its own nice
            os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), RECEIVER_NICE)
        try:
            while not stop.is_set():
                try:
                    data, address = sock.recvfrom(MAX_DATAGRAM_BYTES + 1)
                except TimeoutError:
                    continue
                except OSError:
                    if stop.is_set():
                        return
                    continue  # e.g. an ICMP error reported on the socket: nothing was received
                message = checks.check(data, address, wall())
                if message is not None:
                    queue.put(message)
        except Exception as exc:  # a defect: the stream is lost, the supervisor stops the robot
            self.error = f"{type(exc).__name__}: {exc}"

    def deliveries(self, t_from: float, t_to: float) -> Sequence[HumanMessage]:
        """The messages queued since the previous call (the loop's MessageSource); the times
        are not used: what arrived until now is what the control thread can have."""
        messages = self.queue.take_all()
        self.delivered += len(messages)
        return messages

    def close(self) -> None:
        """Stops the thread and closes the socket (idempotent)."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2 * POLL_S + 1.0)
        self._socket.close()

    def __enter__(self) -> UdpReceiver:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
