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
import logging
from collections.abc import Callable
from pathlib import Path

from safesync.assembly.assembly import (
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
from safesync.live.datagram_filter import DatagramFilter
from safesync.live.receiver import UdpReceiver, parse_udp_url
from safesync.live.robot import SimulatedRobot
from safesync.live.wall_clock_loop import (
    HeldHand,
    LoopClock,
    live_widths,
    run_wall_clock_loop,
)
from safesync.results.run_folder import check_output_location, claim_run_folder
from safesync.settings import ExperimentConfig
from safesync.simulation.closed_loop import SimulationResult
from safesync.simulation.supervised_loop import SupervisedLoop

log = logging.getLogger(__name__)


def prepare_live(config: ExperimentConfig) -> tuple[PreparedRun, SupervisedLoop]:
    """The experiment's parts with the supervised loop (its channel is replaced by the
    receiver when the loop runs), and that loop."""
    robot = build_experiment_robot(config)
    parts = assemble(config, robot)
    config = parts.config if parts.config is not None else config
    loop = build_supervised_loop(config, parts)
    return PreparedRun(config, parts, loop), loop


WARM_UP_S = 0.1
"""How long the warm-up loop runs [s] beyond the delay T (see :func:`warm_up`)."""


def warm_up(config: ExperimentConfig) -> int:
    """Runs the wall-clock loop for T + :data:`WARM_UP_S` on a second, throw-away assembly of
    the experiment (the hand held at p_h(0), one message a tick; the robot from its start), so
    that the first tick of the real loop, and its first fresh sample, find every compiled
    function loaded and every overload resolved: measured, the first tick of a cold loop took
    over a second, and with a cold cache the first fresh sample of a run stalled it 4 s (the
    supervisor's steady tick and the message paths compiled inside the loop: a
    ``BarrierMarginFault``). Returns the warm-up's steady ticks (> 0: that path ran)."""
    (config, parts, _), loop = prepare_live(config)
    plant = parts.robot.plant
    loop.channel = HeldHand(parts.human.sample(0.0).position)
    clock = LoopClock()
    robot = SimulatedRobot(plant, parts.initial_state, config.simulation.plant_rate, clock)
    widths = live_widths(plant.nq, plant.nv, len(plant.task_axes), loop)
    clock.restart()
    run_wall_clock_loop(robot, loop, clock, config.delay.T + WARM_UP_S, widths, lambda: None)
    steady = loop.supervisor.steady
    return 0 if steady is None else steady.steady_ticks


def run_live(
    config: ExperimentConfig,
    human_url: str,
    out: Path | None = None,
    *,
    overwrite: bool | None = None,
    plots: bool | None = None,
    on_ready: Callable[[tuple[str, int]], None] | None = None,
) -> RunOutcome:
    """Runs the wall-clock loop with the human from ``udp://HOST:PORT`` and writes its folder.

    Args:
        config: The validated experiment (``simulation.duration`` is the run's length).
        human_url: Where to receive the human: ``udp://HOST:PORT`` (HOST is bound; 127.0.0.1
            keeps the socket on the loopback).
        out: Run folder (default: ``output.dir`` or ``runs/<name>``).
        overwrite: Allow an existing non-empty folder (default: ``output.overwrite``).
        plots: Write figures (default: ``output.plots``).
        on_ready: Called with the receiver's bound (host, port) just before the loop starts
            (e.g. to print it), or None.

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
        robot_model = parts.robot
        max_age = safety_settings(config).resolved_max_age_s(config.delay.T)
        workspace = config.bounds.human
        checks = DatagramFilter(
            len(robot_model.task_axes),
            config.live.senders,
            0.0,
            max_age,
            config.live.max_human_speed,
            workspace,
        )
        receiver = UdpReceiver(host, port, checks, config.live.queue_size)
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
                except KeyboardInterrupt as exc:  # before the robot moved
                    number = getattr(exc, "signal_number", None)
                    record_setup_interruption(folder, config, guard, number)
                    raise
                result, entries = _run_loop(prepared, loop, receiver, guard)
                entries = {"human_source": human_url, **entries}
                return finish_run(folder, prepared, result, guard, plots, started_utc, live=entries)
        finally:
            receiver.close()


def _run_loop(
    prepared: PreparedRun, loop: SupervisedLoop, receiver: UdpReceiver, guard: InterruptionGuard
) -> tuple[SimulationResult, dict[str, object]]:
    """The loop itself, signals deferred (read once per tick), and its summary entries."""
    config, parts, _ = prepared
    plant = parts.robot.plant
    widths = live_widths(plant.nq, plant.nv, len(plant.task_axes), loop)
    loop.channel = receiver
    clock = LoopClock()
    robot = SimulatedRobot(plant, parts.initial_state, config.simulation.plant_rate, clock)
    checks = receiver.checks

    def stop_requested() -> str | None:
        number = guard.received
        return None if number is None else f"{signal_name(number)} received"

    with guard.deferred():
        clock.restart()
        checks.epoch_wall_s = clock.epoch_wall_s
        receiver.start()
        log.info(
            "%s: live for %.1f s at %.0f Hz, the human from udp://%s:%d",
            config.name, config.simulation.duration, config.simulation.control_rate,
            *receiver.address,
        )  # fmt: skip
        live = run_wall_clock_loop(
            robot, loop, clock, config.simulation.duration, widths, stop_requested
        )
        receiver.close()
    signal_number = guard.take_pending()
    entries: dict[str, object] = {
        **live.timing.summary(live.result.series["tick_latency"]),
        **checks.counts.summary(),
        "receiver_error": receiver.error,
        "interruption": None
        if signal_number is None
        else interruption_record(signal_number, "live loop"),
    }
    if live.timing.stop_requested_at_s is not None:
        entries["settled_after_stop"] = live.timing.settled
    return live.result, entries
