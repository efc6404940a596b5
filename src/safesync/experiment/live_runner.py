"""One live run: a config in, the wall-clock loop against a robot, the usual run folder out.

:func:`run_live` assembles the experiment as :func:`~safesync.experiment.runner.run_experiment`
does, always with the supervised loop (a ``safety`` section or its defaults), binds the UDP
receiver (before the run folder is claimed: an address in use is an input error and nothing is
written), and runs :func:`~safesync.live.wall_clock_loop.run_wall_clock_loop` against the
simulated robot (:class:`~safesync.live.robot.SimulatedRobot`) for ``simulation.duration``
seconds. The folder is the one a simulated run writes (config.resolved.yaml, series,
summary.json, figures, manifest), so ``animate``, ``report`` and the sweep tables read it
unchanged; the summary adds the timing (``tick_latency_p50_s``, ``tick_latency_p99_s``,
``tick_latency_max_s``, ``late_ticks``, ``missed_deadlines``, ``skipped_ticks``, ``ticks``,
``control_period_s``), the receiver's counts (``datagrams_received``, ``datagrams_accepted``,
``datagrams_lost``, ``datagrams_dropped_<reason>``), ``human_source`` (the URL),
``receiver_error`` and, after a signal, ``interruption`` (``during: live loop``) and
``settled_after_stop``.

Signals: during the loop SIGINT, SIGTERM and SIGHUP are only noted (the guard's deferred
block); the loop reads them once per tick and makes the supervisor's operator stop, holds the
arm until it has settled, then ends; the data are written and the exit status is 128 + the
signal number. A signal during the assembly ends the run before the robot moves.
"""

from __future__ import annotations

import datetime
import gc
import logging
import socket
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np

from safesync.assembly.assembly import (
    ExperimentParts,
    assemble,
    build_experiment_robot,
    build_supervised_loop,
    safety_settings,
)
from safesync.experiment.interruption import InterruptionGuard, interruption_record, signal_name
from safesync.experiment.runner import (
    PreparedRun,
    RunOutcome,
    begin_run,
    finish_run,
    record_setup_interruption,
)
from safesync.human.messages import HumanMessage
from safesync.live.datagram import encode
from safesync.live.datagram_filter import DatagramFilter
from safesync.live.receiver import UdpReceiver, parse_udp_url
from safesync.live.robot import SimulatedRobot
from safesync.live.wall_clock_loop import (
    LiveResult,
    LoopClock,
    live_widths,
    run_wall_clock_loop,
)
from safesync.results.run_folder import check_output_location, claim_run_folder
from safesync.safety.supervisor_states import Mode
from safesync.settings import ExperimentConfig
from safesync.simulation.closed_loop import SimulationResult
from safesync.simulation.supervised_loop import MessageSource, SupervisedLoop

log = logging.getLogger(__name__)


def prepare_live(config: ExperimentConfig) -> tuple[PreparedRun, SupervisedLoop]:
    """The experiment's parts with the supervised loop (its channel is replaced by the
    receiver when the loop runs), and that loop."""
    robot = build_experiment_robot(config)
    parts = assemble(config, robot)
    config = parts.config if parts.config is not None else config
    loop = build_supervised_loop(config, parts)
    return PreparedRun(config, parts, loop), loop


WARM_UP_PASSES = 4
"""At most this many warm-up passes (see :func:`warm_up`)."""


def build_receiver(
    config: ExperimentConfig,
    dimension: int,
    host: str,
    port: int,
    senders: Sequence[str] | None = None,
) -> UdpReceiver:
    """The UDP receiver of a live run on (host, port), its :class:`DatagramFilter` from the
    config: the task dimension, ``safety.max_age_s``, ``live.max_human_speed``,
    ``bounds.human``, ``live.queue_size``, and ``senders`` (default ``live.senders``).

    Raises:
        InputError: The address cannot be bound.
    """
    checks = DatagramFilter(
        dimension,
        config.live.senders if senders is None else senders,
        0.0,
        safety_settings(config).resolved_max_age_s(config.delay.T),
        config.live.max_human_speed,
        config.bounds.human,
    )
    return UdpReceiver(host, port, checks, config.live.queue_size)


class WarmUpSender:
    """The warm-up's message source: before each tick's take it sends the hand held at
    ``position`` as a version-1 datagram (:func:`~safesync.live.datagram.encode`, stamped with
    ``time.time()``, the sequence counting up) over the loopback to the warm-up's own
    :class:`UdpReceiver`, then delivers what that receiver queued: the real receiver thread,
    filter and queue run on real datagrams. No datagram is sent at loop times in
    ``[gap_from_s, gap_to_s)`` (the supervisor's hold path runs), and ``stop_at_s`` is when
    the warm-up asks for the operator stop (the stop path runs).

    Args:
        config: The experiment (its receiver settings, :func:`build_receiver`).
        dimension: The task dimension n.
        position: The held hand [m].
        clock: The warm-up loop's clock.
        gap_from_s, gap_to_s, stop_at_s: Loop times [s].

    Attributes:
        receiver: The warm-up's own receiver on a free loopback port, accepting this sender
            only (started by the loop; :meth:`close` closes it and the sender).
    """

    def __init__(
        self,
        config: ExperimentConfig,
        dimension: int,
        position: np.ndarray,
        clock: LoopClock,
        gap_from_s: float,
        gap_to_s: float,
        stop_at_s: float,
    ) -> None:
        self.clock = clock
        self.position = tuple(float(x) for x in position)
        self.gap = (gap_from_s, gap_to_s)
        self.stop_at_s = stop_at_s
        self.socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.socket.bind(("127.0.0.1", 0))
        self.sequence = int(time.time() * 1e6)
        self.sent = 0
        try:
            self.receiver = build_receiver(config, dimension, "127.0.0.1", 0, (self.endpoint,))
        except BaseException:
            self.socket.close()
            raise

    @property
    def endpoint(self) -> str:
        """The sender's ``HOST:PORT`` (the warm-up receiver accepts this sender only)."""
        host, port = self.socket.getsockname()[:2]
        return f"{host}:{port}"

    def deliveries(self, t_from: float, t_to: float) -> Sequence[HumanMessage]:
        if not self.gap[0] <= self.clock() < self.gap[1]:
            self.sequence += 1
            data = encode(self.sequence, time.time(), self.position)
            self.socket.sendto(data, self.receiver.address)
            self.sent += 1
        return self.receiver.deliveries(t_from, t_to)

    def stop_requested(self) -> str | None:
        return "the warm-up's operator stop" if self.clock() >= self.stop_at_s else None

    def close(self) -> None:
        self.socket.close()
        self.receiver.close()


class WarmUpPass(NamedTuple):
    """One warm-up pass.

    Attributes:
        steady_ticks: Ticks of the supervisor's compiled steady tick.
        holds: Ticks that held (no fresh sample).
        stops: Stops the supervisor made (the warm-up's operator stop: 1).
        accepted: Datagrams the warm-up receiver accepted.
        missed_deadlines: Ticks whose latency exceeded the period.
    """

    steady_ticks: int
    holds: int
    stops: int
    accepted: int
    missed_deadlines: int


def warm_up_pass(config: ExperimentConfig) -> WarmUpPass:
    """One pass of the wall-clock loop on a throw-away assembly of the experiment, the human
    held at p_h(0) and sent as datagrams through a receiver of its own (:class:`WarmUpSender`,
    :func:`build_receiver` on a free loopback port, accepting the warm-up's sender only):
    datagrams for T + 0.1 s (the start pose, then the steady tick), none for T + 0.1 s (holds),
    datagrams for 0.15 s (the resumption), then the operator stop until the arm has settled
    (the stop's torque and the checks' reset). The run's own receiver is not touched."""
    (config, parts, _), loop = prepare_live(config)
    delay = config.delay.T
    clock = LoopClock()
    gap_from, gap_to = delay + 0.1, 2.0 * delay + 0.2
    position = parts.human.sample(0.0).position
    sender = WarmUpSender(
        config, len(parts.robot.task_axes), position, clock, gap_from, gap_to, gap_to + 0.15
    )
    receiver = sender.receiver
    try:
        live = _receive_and_run(
            (config, parts), loop, receiver, sender, clock, gap_to + 0.5, sender.stop_requested
        )
    finally:
        sender.close()
    steady = loop.supervisor.steady
    counters = loop.supervisor.counters
    return WarmUpPass(
        0 if steady is None else steady.steady_ticks,
        loop.mode_steps[Mode.HOLDING],
        counters.stops,
        receiver.checks.counts.accepted,
        live.timing.missed_deadlines,
    )


def warm_up(config: ExperimentConfig) -> list[WarmUpPass]:
    """Runs warm-up passes (:func:`warm_up_pass`) until one has no missed deadline, at most
    :data:`WARM_UP_PASSES`, then collects and freezes the garbage collector's heap
    (:func:`gc.freeze`: a collection in the loop does not scan the interpreter's, numba's and
    Pinocchio's objects), so that the first tick of the real loop, its first datagram, its
    first fresh sample, a hold and a stop find every compiled function loaded and every
    overload resolved. Measured: with a cold compile cache the first fresh sample of a run
    stalled the loop 4 s (the steady tick compiled in the loop), then, with a warm-up on a
    held hand outside the receiver, 0.5-1.5 s (the gate's push of a second sample, whose
    derivative estimates differ in type, compiled in the loop; a wall-clock warm-up whose
    first tick compiles skips the rest of its ticks), and the first stop 70-150 ms (the
    checks' reset). A pass without a missed deadline ran every tick at the loop's speed.

    Returns:
        The passes run.
    """
    passes: list[WarmUpPass] = []
    while len(passes) < WARM_UP_PASSES:
        passes.append(warm_up_pass(config))
        if passes[-1].missed_deadlines == 0:
            break
    if passes[-1].missed_deadlines:
        log.warning(
            "%s: the warm-up missed deadlines in each of its %d passes (a loaded machine?)",
            config.name, len(passes),
        )  # fmt: skip
    gc.collect()
    gc.freeze()
    return passes


def run_live(
    config: ExperimentConfig,
    human_url: str,
    out: Path | None = None,
    *,
    overwrite: bool | None = None,
    plots: bool | None = None,
    on_ready: Callable[[tuple[str, int]], None] | None = None,
    wait_for_human_s: float = 0.0,
) -> RunOutcome:
    """Runs the wall-clock loop with the human from ``udp://HOST:PORT`` and writes its folder.

    Args:
        config: The validated experiment (``simulation.duration`` is the run's length).
        human_url: Where to receive the human: ``udp://HOST:PORT`` (HOST is bound; 127.0.0.1
            keeps the socket on the loopback).
        out: Run folder (default: ``output.dir`` or ``runs/<name>``).
        overwrite: Allow an existing non-empty folder (default: ``output.overwrite``).
        plots: Write figures (default: ``output.plots``).
        on_ready: Called with the receiver's bound (host, port) after the warm-up, just
            before the loop starts or waits (e.g. to print it), or None.
        wait_for_human_s: After the warm-up, wait up to this long [s] for the first datagram
            before the loop's clock starts (0: start at once; the supervisor then waits
            ``safety.max_age_s`` for its first sample, as in simulation).

    Raises:
        InputError: Bad input or an address that cannot be bound (nothing is written).
        OutputPathError: The run folder cannot be used.
        OutputWriteError: A file could not be written.
        RunInterrupted: A signal before the loop started.
    """
    host, port = parse_udp_url(human_url)
    requested = Path(out) if out is not None else config.output_dir
    explicit = out is not None or config.output.dir is not None
    check_output_location(requested)
    started_utc = datetime.datetime.now(datetime.UTC)
    with InterruptionGuard() as guard:
        prepared, loop = prepare_live(config)
        config, parts, _ = prepared
        receiver = build_receiver(config, len(parts.robot.task_axes), host, port)
        try:
            with claim_run_folder(
                requested,
                explicit=explicit,
                overwrite=config.output.overwrite if overwrite is None else overwrite,
            ) as folder:
                begin_run(folder, config)
                try:
                    warm_up(config)
                    if on_ready is not None:
                        on_ready(receiver.address)
                    if wait_for_human_s > 0.0:
                        receiver.wait_readable(wait_for_human_s)
                except KeyboardInterrupt as exc:  # before the robot moved
                    number = getattr(exc, "signal_number", None)
                    record_setup_interruption(folder, config, guard, number)
                    raise
                try:
                    result, entries = _run_loop(prepared, loop, receiver, guard)
                finally:
                    gc.unfreeze()  # (frozen by the warm-up; the process may go on)
                entries = {"human_source": human_url, **entries}
                return finish_run(folder, prepared, result, guard, plots, started_utc, live=entries)
        finally:
            receiver.close()


def _receive_and_run(
    parts_of: tuple[ExperimentConfig, ExperimentParts],
    loop: SupervisedLoop,
    receiver: UdpReceiver,
    channel: MessageSource,
    clock: LoopClock,
    duration_s: float,
    stop_requested: Callable[[], str | None],
) -> LiveResult:
    """The loop against the simulated robot from the experiment's start, the human from
    ``channel`` (the receiver, or the warm-up's sender in front of its own receiver); the
    receiver's thread runs while the loop does (the one path of the real run and of the
    warm-up)."""
    config, parts = parts_of
    plant = parts.robot.plant
    widths = live_widths(plant.nq, plant.nv, len(plant.task_axes), loop)
    loop.channel = channel
    robot = SimulatedRobot(plant, parts.initial_state, config.simulation.plant_rate, clock)

    def start() -> None:
        clock.restart()
        receiver.checks.epoch_wall_s = clock.epoch_wall_s
        receiver.start()

    try:
        return run_wall_clock_loop(robot, loop, clock, duration_s, widths, stop_requested, start)
    finally:
        receiver.close()


def _run_loop(
    prepared: PreparedRun, loop: SupervisedLoop, receiver: UdpReceiver, guard: InterruptionGuard
) -> tuple[SimulationResult, dict[str, object]]:
    """The loop itself, signals deferred (read once per tick), and its summary entries."""
    config, parts, _ = prepared

    def stop_requested() -> str | None:
        number = guard.received
        return None if number is None else f"{signal_name(number)} received"

    with guard.deferred():
        log.info(
            "%s: live for %.1f s at %.0f Hz, the human from udp://%s:%d",
            config.name, config.simulation.duration, config.simulation.control_rate,
            *receiver.address,
        )  # fmt: skip
        live = _receive_and_run(
            (config, parts), loop, receiver, receiver, LoopClock(), config.simulation.duration,
            stop_requested,
        )  # fmt: skip
    signal_number = guard.take_pending()
    entries: dict[str, object] = {
        **live.timing.summary(live.result.series["tick_latency"]),
        **receiver.checks.counts.summary(),
        "receiver_error": receiver.error,
        "interruption": None
        if signal_number is None
        else interruption_record(signal_number, "live loop"),
    }
    if live.timing.stop_requested_at_s is not None:
        entries["settled_after_stop"] = live.timing.settled
    return live.result, entries
