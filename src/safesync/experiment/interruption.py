"""Interruption by a signal: SIGINT (Ctrl-C), SIGTERM (``kill``, ``timeout``, a batch
scheduler, ``docker stop``) and SIGHUP (a closed terminal) all end a run the same way.

Inside :class:`InterruptionGuard` each of the three signals raises :class:`RunInterrupted`
(a :class:`KeyboardInterrupt`, so every ``except KeyboardInterrupt`` that keeps data keeps it for
all three), except within :meth:`InterruptionGuard.deferred`, where the signal is only noted and
the block (writing the summary and the series) finishes first. The exit status of an
interrupted run is the shell's convention 128 + signal number: 130, 143, 129.
"""

from __future__ import annotations

import _thread
import contextlib
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from types import FrameType
from typing import Any

HANDLED_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
"""The signals that interrupt a run instead of killing it."""

RESEND_DELAY_S = 0.01
"""How long after a finalizer swallowed a signal it is sent again [s]."""
PreviousHandler = Callable[[int, FrameType | None], Any] | int | signal.Handlers | None
"""What ``signal.signal`` returns: the handler it replaced (None: one not set from Python)."""



class RunInterrupted(KeyboardInterrupt):
    """A run was interrupted by a signal.

    Attributes:
        signal_number: The signal (``signal.SIGTERM``, ...).
    """

    def __init__(self, signal_number: int) -> None:
        self.signal_number = int(signal_number)
        super().__init__(f"interrupted by {signal_name(signal_number)}")

    @property
    def exit_status(self) -> int:
        """128 + the signal number (130 SIGINT, 143 SIGTERM, 129 SIGHUP)."""
        return 128 + self.signal_number


def signal_name(signal_number: int) -> str:
    """``SIGTERM`` for 15, and so on."""
    try:
        return signal.Signals(signal_number).name
    except ValueError:
        return f"signal {signal_number}"


def interruption_record(signal_number: int | None, during: str) -> dict[str, object]:
    """The ``interruption`` entry of ``summary.json``.

    Args:
        signal_number: The signal received; None for a plain :class:`KeyboardInterrupt`
            (counted as SIGINT, which is what Python raises it for).
        during: ``simulation``, ``writing`` or ``figures``.
    """
    number = int(signal.SIGINT if signal_number is None else signal_number)
    return {
        "signal": signal_name(number),
        "signal_number": number,
        "during": during,
        "exit_status": 128 + number,
    }


def _send_later(number: int) -> None:
    """Sends signal ``number`` to this process :data:`RESEND_DELAY_S` from now, from a thread
    started without waiting for it (``_thread``: ``threading`` waits until the thread runs)."""
    _thread.start_new_thread(_sleep_then_kill, (RESEND_DELAY_S, os.getpid(), number))


def _sleep_then_kill(delay_s: float, pid: int, number: int) -> None:
    time.sleep(delay_s)
    os.kill(pid, number)


class InterruptionGuard:
    """Turns SIGINT, SIGTERM and SIGHUP into :class:`RunInterrupted` while active.

    Handlers are installed on entry and the previous ones restored on exit; outside the main
    thread (where Python cannot install handlers) the guard does nothing.

    A signal that lands while a finalizer runs (``__del__``, a weakref callback: llvmlite's
    while numba compiles, for one) cannot interrupt anything there: Python would print
    "Exception ignored in ..." with a traceback and carry on as if no signal had come. While
    the guard is active, ``sys.unraisablehook`` takes such a :class:`RunInterrupted` silently and
    the signal is sent again :data:`RESEND_DELAY_S` later, when the finalizer is over. The hook
    is no place to raise either: a signal that lands while it runs (the one sent again, when
    the machine is so loaded that the hook outlasts the delay) is sent again in turn; and the
    hook starts the sending thread without waiting for it (``threading.Timer.start`` waits,
    and a signal handled in that wait was lost).

    Attributes:
        received: The last signal received while active, or None.
    """

    def __init__(self) -> None:
        self.received: int | None = None
        self._deferring = False
        self._in_unraisable_hook = False
        self._pending: int | None = None
        self._previous: dict[int, PreviousHandler] = {}
        self._previous_hook: Callable[[Any], object] | None = None

    def __enter__(self) -> InterruptionGuard:
        if threading.current_thread() is threading.main_thread():
            for number in HANDLED_SIGNALS:
                self._previous[number] = signal.signal(number, self._handle)
            self._previous_hook, sys.unraisablehook = sys.unraisablehook, self._unraisable
        return self

    def __exit__(self, *exc_info: object) -> None:
        for number, handler in self._previous.items():
            if handler is not None:  # None: a handler not installed from Python, left alone
                signal.signal(number, handler)

        self._previous.clear()
        if self._previous_hook is not None:
            sys.unraisablehook, self._previous_hook = self._previous_hook, None

    def _unraisable(self, unraisable: Any) -> None:
        """A :class:`RunInterrupted` raised in a finalizer: sent again once it is over."""
        error = unraisable.exc_value
        if isinstance(error, RunInterrupted):
            self._in_unraisable_hook = True
            try:
                _send_later(error.signal_number)
            finally:
                self._in_unraisable_hook = False  # no bytecode after it runs a handler
            return
        hook = self._previous_hook or sys.__unraisablehook__
        hook(unraisable)

    def _handle(self, number: int, frame: FrameType | None) -> None:
        self.received = number
        if self._deferring:
            self._pending = number
            return
        if self._in_unraisable_hook:  # raised here, it would be lost with the signal
            _send_later(number)
            return
        raise RunInterrupted(number)

    @contextlib.contextmanager
    def deferred(self) -> Iterator[None]:
        """A block that a signal does not cut short; see :meth:`take_pending` afterwards."""
        self._deferring = True
        try:
            yield
        finally:
            self._deferring = False

    def take_pending(self) -> int | None:
        """The signal received during the last :meth:`deferred` block (then forgotten)."""
        number, self._pending = self._pending, None
        return number
