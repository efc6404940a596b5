"""The wall-clock loop: the supervised controller stepped at the control rate against the clock.

Releases are on a fixed grid of the loop's monotonic clock, r_k = k P (P = 1 / control rate,
t = 0 at the loop's start). Per tick: ``robot.idle(r_k)`` and sleep until r_k; read the robot's
state; take the messages the receiver queued (:class:`~safesync.live.receiver.UdpReceiver`);
step the supervised loop (:class:`~safesync.simulation.supervised_loop.SupervisedLoop`: gate,
supervisor, guarded torque) at t = r_k; write the torque; record the row. Timing, per tick:

* ``tick_latency`` (a series, and ``tick_latency_p50_s``, ``_p99_s``, ``_max_s`` in the
  summary): from the release r_k to the torque written [s], so it includes the wake-up delay of
  the operating system;
* ``late_ticks``: ticks whose latency exceeded half the period (:data:`LATE_FRACTION`): the
  torque acted for less than half its period;
* ``missed_deadlines``: ticks whose latency exceeded the period (the next release had passed).
  The loop then skips the releases it missed (the robot holds the last torque through them, as
  a driver does) and runs the first release after the late tick; the supervisor sees the true
  time, so a skipped release ages the sample as a lost one would (the existing hold and stop
  paths), and ``skipped_ticks`` counts the skipped releases.

The series are the simulator's (:data:`~safesync.simulation.closed_loop.BASE_SERIES`) and the
supervised loop's, with two differences: ``p_h`` is the newest sample the receiver passed at the
tick (NaN before the first: the true hand is not known in the lab; with a small true delay it
is p_h(t) to within that delay), and ``tick_latency`` is added.

Stopping: ``stop_requested`` (a signal, checked once per tick) makes the supervisor's operator
stop (:meth:`~safesync.safety.supervisor.SafetySupervisor.stop`); the loop then keeps holding
q_stop until every joint speed is below :data:`SETTLED_SPEED` or :data:`STOP_SETTLE_S` has passed,
and only then ends, so the data are written with the robot at rest. A lost stream, a stale
sample or a late tick stop through the supervisor's own paths and the loop goes on (holding the
stop) to its duration, as in simulation.
"""

from __future__ import annotations

import gc
import math
import sys
import time
from collections.abc import Callable, Sequence
from typing import NamedTuple

import numpy as np

from safesync.human.messages import HumanMessage
from safesync.live.robot import Robot
from safesync.records import FaultRecord, fault_record
from safesync.simulation.closed_loop import SimulationResult, TimeSeriesRecorder
from safesync.simulation.integrators import PlantState
from safesync.simulation.supervised_loop import MessageSource, SupervisedLoop

LATE_FRACTION = 0.5
"""A tick is late when its latency exceeds this fraction of the period."""
SETTLED_SPEED = 0.05
"""After an operator stop the loop ends once every |qdot_i| is below this [rad/s]..."""
STOP_SETTLE_S = 2.0
"""... or this long after the stop began [s]."""
SWITCH_INTERVAL_S = 2e-4
"""The interpreter's thread switch interval while the loop runs [s] (Python's default is
5 ms): a receiver thread busy with a flood holds the interpreter lock at most this long before
the control thread, woken for its release, gets it."""
YOUNG_OBJECTS_COLLECTED = 700
"""While the loop runs the garbage collector is disabled; between ticks (before the sleep)
the two young generations are collected once this many objects were allocated since the last
collection (Python's own generation-0 threshold), so that no collection runs inside a tick and
none scans the old generation (frozen after the warm-up: :func:`gc.freeze`)."""
LIVE_SERIES = (("tick_latency", None),)
"""The series the wall-clock loop adds."""


class LoopClock:
    """Seconds since the loop's start on the monotonic clock, and the wall-clock time of that
    start (to put the senders' stamps on the loop's time base)."""

    def __init__(self) -> None:
        self.restart()

    def restart(self) -> None:
        """t = 0 now."""
        self.epoch_wall_s = time.time()
        self._epoch = time.monotonic()

    def __call__(self) -> float:
        """The loop's time now [s]."""
        return time.monotonic() - self._epoch


class LiveTiming(NamedTuple):
    """The loop's timing (see the module docstring).

    Attributes:
        period_s: The control period P [s].
        ticks: Ticks run.
        late_ticks: Ticks with latency > LATE_FRACTION P.
        missed_deadlines: Ticks with latency > P.
        skipped_ticks: Releases skipped after missed deadlines.
        stop_requested_at_s: When a stop was requested (loop time) [s], or None.
        settled: After a requested stop, whether the arm settled before the loop ended.
    """

    period_s: float
    ticks: int
    late_ticks: int
    missed_deadlines: int
    skipped_ticks: int
    stop_requested_at_s: float | None
    settled: bool | None

    def summary(self, latencies: np.ndarray) -> dict[str, object]:
        """The summary keys of the timing."""
        finite = latencies[np.isfinite(latencies)]

        def quantile(q: float) -> float | None:
            return float(np.quantile(finite, q)) if finite.size else None

        return {
            "control_period_s": self.period_s,
            "tick_latency_p50_s": quantile(0.5),
            "tick_latency_p99_s": quantile(0.99),
            "tick_latency_max_s": float(finite.max()) if finite.size else None,
            "late_ticks": self.late_ticks,
            "missed_deadlines": self.missed_deadlines,
            "skipped_ticks": self.skipped_ticks,
            "ticks": self.ticks,
        }


class LiveResult(NamedTuple):
    """A live run: what the simulator's result holds (so the run folder is the usual one) and
    the timing."""

    result: SimulationResult
    timing: LiveTiming


class _Tap:
    """The receiver as the supervised loop's message source, remembering the newest message."""

    def __init__(self, source: MessageSource) -> None:
        self.source = source
        self.newest: np.ndarray | None = None

    def deliveries(self, t_from: float, t_to: float) -> Sequence[HumanMessage]:
        messages = self.source.deliveries(t_from, t_to)
        if messages:
            self.newest = np.asarray(messages[-1].position, dtype=float)
        return messages


def sleep_until(clock: Callable[[], float], release_s: float) -> None:
    """Sleeps until the clock reads ``release_s`` (returns at once when it has passed)."""
    remaining = release_s - clock()
    while remaining > 0.0:
        time.sleep(remaining)
        remaining = release_s - clock()


def live_widths(robot_nq: int, robot_nv: int, task_dimension: int, loop: SupervisedLoop):
    """The series widths of a live run (None: a scalar)."""
    m = task_dimension
    widths: dict[str, int | None] = {
        "t": None, "q": robot_nq, "qdot": robot_nv, "tau": robot_nv, "p": m, "p_h": m, "e_p": m,
    }  # fmt: skip
    widths.update(dict(loop.series))
    widths.update(dict(LIVE_SERIES))
    return widths


class _Ticker:
    """The release grid and the timing counts."""

    def __init__(self, period_s: float, last_release: int) -> None:
        self.period_s = period_s
        self.last_release = last_release
        self.k = 0
        self.late = self.missed = self.skipped = 0

    def next_release(self, done_s: float, latency_s: float) -> None:
        period = self.period_s
        if latency_s > LATE_FRACTION * period:
            self.late += 1
        if latency_s > period:
            self.missed += 1
            following = math.floor(done_s / period) + 1
            self.skipped += min(following, self.last_release + 1) - self.k - 1
            self.k = following
        else:
            self.k += 1


def run_wall_clock_loop(
    robot: Robot,
    loop: SupervisedLoop,
    clock: Callable[[], float],
    duration_s: float,
    widths: dict[str, int | None],
    stop_requested: Callable[[], str | None],
    start: Callable[[], None],
) -> LiveResult:
    """Runs the loop for ``duration_s`` of its clock (see the module docstring).

    Args:
        robot: The robot (:class:`~safesync.live.robot.Robot`).
        loop: The supervised loop; its channel is the receiver (a ``deliveries`` source).
        clock: The loop's clock [s] (:class:`LoopClock`).
        duration_s: How long to run [s].
        widths: The series widths (:func:`live_widths`).
        stop_requested: Called once per tick: why to stop (e.g. ``"SIGTERM received"``), or
            None to go on.
        start: Called once, after the series are allocated and just before the first tick:
            starts the clock (t = 0) and the receiver. (Measured: allocating the series after
            the clock had started made the first tick about 4 ms late, 7 ms in all.)

    Returns:
        The series up to the end, the fault that ended the loop early (None when it ran to
        its duration or settled after a requested stop), and the timing.
    """
    supervisor = loop.supervisor
    period = supervisor.period_s
    total = int(math.floor(duration_s / period + 1e-9))
    recorder = TimeSeriesRecorder(total + 1, widths)
    arrays = recorder.arrays
    start()
    tap = _Tap(loop.channel)
    loop.channel = tap
    ticker = _Ticker(period, total)
    stop_at: float | None = None
    settled: bool | None = None
    fault: FaultRecord | None = None
    t = 0.0
    started = time.perf_counter()
    switch_interval = sys.getswitchinterval()
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    collecting = gc.isenabled()
    gc.disable()
    try:
        while ticker.k <= total:
            t = ticker.k * period
            if gc.get_count()[0] >= YOUNG_OBJECTS_COLLECTED:
                gc.collect(1)
            robot.idle(t)
            sleep_until(clock, t)
            reason = stop_requested() if stop_at is None else None
            if reason is not None:
                stop_at = t
                supervisor.stop(t, reason)
            state = robot.read_state()
            row = recorder.count
            torque = loop.tick(row, t, state.q, state.qdot, state.position, arrays)
            robot.write_torque(torque)
            latency = clock() - t
            _record_row(arrays, row, t, state.q, state.qdot, torque, state.position, tap.newest)
            arrays["tick_latency"][row] = latency
            recorder.count = row + 1
            if stop_at is not None and (
                np.all(np.abs(state.qdot) < SETTLED_SPEED) or t - stop_at >= STOP_SETTLE_S
            ):
                settled = bool(np.all(np.abs(state.qdot) < SETTLED_SPEED))
                break
            ticker.next_release(t + latency, latency)
    except (Exception, KeyboardInterrupt) as exc:
        fault = fault_record(exc, t)
    finally:
        if collecting:
            gc.enable()
        sys.setswitchinterval(switch_interval)
        loop.channel = tap.source
        robot.close()
    wall = time.perf_counter() - started
    final_state = _last_state(arrays, recorder.count)
    completed = fault is None and stop_at is None
    result = SimulationResult(recorder.series(), completed, fault, wall, final_state)
    timing = LiveTiming(
        period, recorder.count, ticker.late, ticker.missed, ticker.skipped, stop_at, settled
    )
    return LiveResult(result, timing)


def _record_row(arrays, row, t, q, qdot, torque, position, human) -> None:
    arrays["t"][row] = t
    arrays["q"][row] = q
    arrays["qdot"][row] = qdot
    arrays["tau"][row] = torque
    arrays["p"][row] = position
    if human is not None:
        arrays["p_h"][row] = human
        arrays["e_p"][row] = human - position


def _last_state(arrays: dict[str, np.ndarray], count: int) -> PlantState:
    """The last recorded robot state (NaN before the first tick)."""
    row = max(count - 1, 0)
    return PlantState(arrays["q"][row].copy(), arrays["qdot"][row].copy())
