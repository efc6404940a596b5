"""Records shared by the layers that stop a run and the layers that report it.

A :class:`FaultRecord` is made by the safety supervisor (a fault it stopped on) and by the
simulators (what ended a run), and read by the summary, the plots and the sweep table; it lives
below all of them.
"""

from __future__ import annotations

import dataclasses
import traceback

from safesync.exceptions import RuntimeFault


@dataclasses.dataclass(frozen=True)
class FaultRecord:
    """Why and when a run stopped early.

    Attributes:
        kind: Exception class name (e.g. ``BarrierViolation``) or ``interrupted``.
        reason: Human-readable message.
        time_s: Simulated time of the fault [s].
        traceback: Python traceback text for unexpected errors (a bug), else None.
    """

    kind: str
    reason: str
    time_s: float
    traceback: str | None = None


def fault_record(exc: BaseException, time_s: float) -> FaultRecord:
    """The record of what ended a run at ``time_s`` [s] (call it in the ``except`` clause):

    * a :class:`~safesync.exceptions.RuntimeFault` (a barrier violation, a non-finite state):
      its class name and message;
    * ``KeyboardInterrupt`` (Ctrl-C, or SIGTERM/SIGHUP under the runner's guard):
      ``interrupted``;
    * anything else is a bug: its class, ``unexpected error: ...`` and the traceback, so the
      data and the reason are kept and the run is never lost.
    """
    if isinstance(exc, RuntimeFault):
        return FaultRecord(type(exc).__name__, str(exc), time_s)
    if isinstance(exc, KeyboardInterrupt):
        return FaultRecord("interrupted", str(exc) or "interrupted by the user (Ctrl-C)", time_s)
    return FaultRecord(
        type(exc).__name__, f"unexpected error: {exc}", time_s, traceback.format_exc()
    )
