"""Running one experiment: config in, run folder out.

The folder holds ``config.resolved.yaml`` (the validated config with every default filled in,
the output folder really used, paths relative to the folder where possible;
:mod:`~safesync.results.provenance`), ``timeseries.npz``, ``timeseries.parquet`` and
``timeseries.csv`` (control-rate series: t, q, qdot, tau, p, p_h, p_hT, e_p, e_pT, eta, zeta_j,
zeta_y, lambda_min, sigma_min, damping_sq, barrier_value, barrier_margin, stack_size; named
columns and units, :mod:`~safesync.results.series_format`), ``summary.json`` (with
``provenance`` and the column ``series.units``), ``figures/``
(:mod:`~safesync.results.plots`) and ``manifest.json`` (every file
the run created; see :mod:`~safesync.results.run_folder`). A run that faults, raises or is
interrupted (SIGINT, SIGTERM, SIGHUP) still writes its series up to that moment and a summary
naming the fault and, in ``interruption``, the signal and the stage it arrived in.

A config with a ``channel`` or ``safety`` section runs the supervised loop
(:class:`~safesync.simulation.supervised_loop.SupervisedLoop`); its series add mode,
tau_unguarded, saturated, adapted, sample_age, used_stamp, messages and ``count_*`` counters,
and the summary adds ``faults``, ``counters``, ``mode_fractions`` and ``channel``. A controlled
stop does not end the simulation (the stop is simulated to the end) but makes the run not
``completed`` and names the first stop in ``fault``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime
import logging
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from safesync.assembly.assembly import (
    ExperimentParts,
    assemble,
    build_control_loop,
    build_experiment_robot,
)
from safesync.assembly.true_plant import plant_identity
from safesync.exceptions import OutputWriteError
from safesync.experiment.interruption import InterruptionGuard, interruption_record
from safesync.model.plant_parameters import plant_parameters
from safesync.model.robot_model import RobotModel
from safesync.preflight.preflight import unreachable_intervals
from safesync.preflight.resources import (
    available_memory_bytes,
    check_run_memory,
    estimate_experiment_memory,
)
from safesync.results.hashing import config_digest
from safesync.results.provenance import provenance, resolved_config_document
from safesync.results.run_folder import (
    FIGURES_DIR,
    RunFolder,
    check_output_location,
    claim_run_folder,
)
from safesync.results.series_format import (
    SERIES_FILES,
    ColumnNames,
    series_table,
    write_series,
)
from safesync.results.summary import JointPositionLimits, summarize
from safesync.settings import ExperimentConfig
from safesync.settings.located_errors import located
from safesync.simulation.closed_loop import SimulationResult, run_closed_loop
from safesync.simulation.control_loops import ControlLoop
from safesync.simulation.supervised_loop import SupervisedLoop

if TYPE_CHECKING:  # matplotlib (0.5 s to import) only when figures are drawn
    from safesync.results.plots import NullSpaceView, RunContext

log = logging.getLogger(__name__)


class RunOutcome(NamedTuple):
    """What a run produced.

    Attributes:
        folder: The run folder.
        summary: The content of ``summary.json``.
        result: The simulation result (series, fault, wall time).
    """

    folder: Path
    summary: dict[str, Any]  # a JSON document: its values' types vary by key
    result: SimulationResult


def run_experiment(
    config: ExperimentConfig,
    out: Path | None = None,
    *,
    overwrite: bool | None = None,
    progress: Callable[[int, int], None] | None = None,
    plots: bool | None = None,
    series: bool = True,
) -> RunOutcome:
    """Runs an experiment and writes its folder.

    Order of writing: ``config.resolved.yaml`` before the simulation; then ``summary.json``
    (small, first, so a disk that fills still leaves it), the series and ``error.txt``; the
    figures last, after which ``summary.json`` is rewritten with their names. SIGINT, SIGTERM
    and SIGHUP (see :mod:`~safesync.experiment.interruption`) end the simulation with the data
    recorded so far; a signal while the summary and series are written is held until they are
    complete; a signal during the figures stops them. Either way ``summary.json`` names the
    signal and the stage in ``interruption``, and an interrupted run writes no figures.

    Args:
        config: The validated experiment.
        out: Run folder (default: ``output.dir`` or ``runs/<name>``).
        overwrite: Allow an existing non-empty folder (default: ``output.overwrite``); only
            the files its previous run's manifest lists are removed.
        progress: Progress callback(step, total), e.g.
            :class:`safesync.cli.progress.ProgressBar`; its ``close()``, if it has one, is
            called when the simulation ends.
        plots: Write figures (default: ``output.plots``).
        series: Write the time series files (False: only the config, the summary and, if
            asked, the figures; ``safesync sweep --summaries-only``).

    Returns:
        The outcome. Input errors (robot, trajectory, initial state, an unusable output
        folder) raise before the folder is created; faults during the run are reported in the
        summary.

    Raises:
        InputError: Bad input (nothing is run, no folder is created).
        OutputPathError: The run folder cannot be used or is held by a live run.
        OutputWriteError: A file could not be written (disk full); ``summary.json`` was
            written first if it fit.
        RunInterrupted: A signal arrived after the folder was claimed but before the
            simulation started (the folder then holds a summary naming it).
    """
    requested = Path(out) if out is not None else config.output_dir
    explicit = out is not None or config.output.dir is not None
    check_output_location(requested)  # a bad --out is refused before the expensive assembly
    started_utc = datetime.datetime.now(datetime.UTC)
    with InterruptionGuard() as guard:
        prepared = prepare_run(config, plots)
        with claim_run_folder(
            requested,
            explicit=explicit,
            overwrite=prepared.config.output.overwrite if overwrite is None else overwrite,
        ) as folder:
            return _run_into(folder, prepared, guard, progress, plots, started_utc, series)


class PreparedRun(NamedTuple):
    """A run ready to simulate: the resolved config, its parts and its control loop."""

    config: ExperimentConfig
    parts: ExperimentParts
    loop: ControlLoop


def prepare_run(config: ExperimentConfig, plots: bool | None = None) -> PreparedRun:
    """Checks a run's memory estimate and assembles it (nothing is written).

    Args:
        config: The validated experiment.
        plots: Whether its figures will be drawn (default: ``output.plots``; the estimate
            counts the plotting phase).

    Raises:
        InputError: Bad input, as :func:`run_experiment`.
        InputError: Also when the run would not fit in memory (``check_run_memory``).
    """
    started = time.perf_counter()
    log.info(
        "%s: assembling the robot model and the controller "
        "(the first run on this machine compiles the numba kernels, about 15 s)",
        config.name,
    )
    robot = build_experiment_robot(config)
    draw = config.output.plots if plots is None else plots
    with located(config):  # from the sizes alone, before anything of the run is built
        check_run_memory(estimate_experiment_memory(config, robot, draw), available_memory_bytes())
    parts = assemble(config, robot)
    config = parts.config if parts.config is not None else config
    loop = build_control_loop(config, parts)
    log.info("%s: assembled in %.1f s", config.name, time.perf_counter() - started)
    return PreparedRun(config, parts, loop)


def _run_into(
    folder: RunFolder,
    prepared: PreparedRun,
    guard: InterruptionGuard,
    progress: Callable[[int, int], None] | None,
    plots: bool | None,
    started_utc: datetime.datetime,
    series: bool = True,
) -> RunOutcome:
    config, parts, loop = prepared
    try:
        begin_run(folder, config)
        try:
            result = run_closed_loop(
                parts.robot.plant, loop, parts.human, parts.initial_state, parts.simulation,
                progress, parts.plant_hold,
            )  # fmt: skip
        finally:
            close = getattr(progress, "close", None)
            if close is not None:  # a progress bar ends with the simulation
                close()

    except KeyboardInterrupt as exc:  # before the loop's own handler took over
        record_setup_interruption(folder, config, guard, getattr(exc, "signal_number", None))
        raise
    return finish_run(folder, prepared, result, guard, plots, started_utc, series)


def begin_run(folder: RunFolder, config: ExperimentConfig) -> None:
    """What a run folder holds before the simulation: ``config.resolved.yaml``."""
    folder.write_yaml(
        "config.resolved.yaml", resolved_config_document(config.to_dict(), folder.path)
    )
    log.info(
        "%s: simulating %.1f s at %.0f Hz control / %.0f Hz plant",
        config.name,
        config.simulation.duration,
        config.simulation.control_rate,
        config.simulation.plant_rate,
    )


def record_setup_interruption(
    folder: RunFolder, config: ExperimentConfig, guard: InterruptionGuard, signal_number
) -> None:
    """The summary of a run a signal stopped before its simulation started."""
    record = interruption_record(signal_number, "setup")
    with guard.deferred(), contextlib.suppress(OutputWriteError):
        folder.write_json(
            "summary.json",
            {
                "name": config.name,
                "completed": False,
                "fault": None,
                "interruption": record,
                "series": {"files": [], "rows": 0, "units": {}},  # stopped before the first tick
            },
        )


def finish_run(
    folder: RunFolder,
    prepared: PreparedRun,
    result: SimulationResult,
    guard: InterruptionGuard,
    plots: bool | None,
    started_utc: datetime.datetime,
    series: bool = True,
    live: dict[str, object] | None = None,
) -> RunOutcome:
    """Writes a simulated run's folder: the summary, the series, the figures (see
    :func:`run_experiment` for the order and what a signal does); the simulation may have been
    made one by one or in a batch (:mod:`safesync.simulation.batched_loop`).

    ``live``: the summary entries of a wall-clock run (:mod:`safesync.experiment.live_runner`),
    its ``interruption`` included (the signal that stopped it, or None); its figures mark no
    unreachable intervals (the true human is not known to the loop)."""
    config, parts, loop = prepared
    if result.fault is not None:
        log.warning(
            "%s: stopped at t = %.3f s: %s (%s)",
            config.name,
            result.fault.time_s,
            result.fault.kind,
            result.fault.reason,
        )
    log.info("%s: writing the summary and the series to %s", config.name, folder.path)
    with guard.deferred():
        summary = _summarize(config, parts, loop, result)
        engine = plant_identity(config.plant)
        summary["provenance"] = provenance(config_digest(config), started_utc) | {
            key: engine[key] for key in ("plant_engine", "plant_engine_version")
        }
        interrupted = result.fault is not None and result.fault.kind == "interrupted"
        summary["interruption"] = (
            interruption_record(guard.received, "simulation") if interrupted else None
        )
        if live is not None:
            summary.update(live)
        _write_results(folder, summary, result, column_names(parts), series)
    pending = guard.take_pending()
    if pending is not None and summary["interruption"] is None:
        summary["interruption"] = interruption_record(pending, "writing")
        _rewrite_summary(folder, summary, guard)
    if (config.output.plots if plots is None else plots) and summary["interruption"] is None:
        log.info("%s: plotting the figures", config.name)
        _write_figures(folder, summary, result, config, parts, guard, human_known=live is None)
    log.info("%s: done, results in %s", config.name, folder.path)
    return RunOutcome(folder.path, summary, result)


def position_limits(robot: RobotModel) -> JointPositionLimits:
    """The limited joints of ``robot`` as the summary reads them."""
    lower, upper = robot.joint_position_limits()
    limited = np.isfinite(lower) & np.isfinite(upper)
    return JointPositionLimits(
        np.asarray(robot.structure.idx_q, dtype=np.int64)[limited], lower[limited], upper[limited]
    )


def null_space_view(
    config: ExperimentConfig, robot: RobotModel, series: dict[str, np.ndarray]
) -> NullSpaceView | None:
    """The null-space figure's inputs: a redundant arm (n > m) with limited joints, else None."""
    from safesync.results.plots import NullSpaceView

    lower, upper = robot.joint_position_limits()
    limited = np.isfinite(lower) & np.isfinite(upper)
    if not robot.redundant or not limited.any() or series["q"].shape[0] == 0:
        return None
    columns = np.asarray(robot.structure.idx_q, dtype=np.int64)[limited]
    settings = config.controller.null_space
    posture = None
    if settings.objective == "posture":
        home = settings.posture
        posture = series["q"][0, columns] if home == "start" else np.asarray(home)[limited]
    names = tuple(np.asarray(robot.structure.joint_names, dtype=object)[limited])
    return NullSpaceView(
        settings.objective, columns, names, lower[limited], upper[limited], posture
    )


def applied_torque_limits(loop: ControlLoop) -> np.ndarray | None:
    """The torque limits ``loop`` applies [N m]: the supervisor's torque guard, the ideal loop's
    actuator clip (``torque_limits``), or None (no limit)."""
    if isinstance(loop, SupervisedLoop):
        return np.asarray(loop.supervisor.guard.limits, dtype=float)
    limits = getattr(loop, "torque_limits", None)
    return None if limits is None else np.asarray(limits, dtype=float)


def _summarize(
    config: ExperimentConfig, parts: ExperimentParts, loop: ControlLoop, result: SimulationResult
) -> dict[str, object]:
    robot = parts.robot
    supervision = loop.report() if isinstance(loop, SupervisedLoop) else None
    torque_limits = applied_torque_limits(loop)
    names = {"zeta_j": robot.kinematic.names, "zeta_y": robot.dynamic.names}
    plant = plant_parameters(robot, config.plant)  # the URDF's zeta_y unless an effect moves it
    summary = summarize(
        result,
        np.array(config.bounds.k_m, dtype=float),
        robot.kinematic.zeta_true,
        plant.zeta_y,
        config.simulation.duration,
        names,
        supervision,
        velocity_limits=np.asarray(robot.plant.model.velocityLimit, dtype=float),
        position_limits=position_limits(robot),
        torque_limits=torque_limits,
    )
    if supervision is None:  # a supervised run's report names its guard's limits already
        summary["torque_limits"] = None if torque_limits is None else torque_limits.tolist()
    summary["name"] = config.name
    summary["null_space_objective"] = config.controller.null_space.objective
    summary["robot"] = robot.loaded.urdf_path
    summary["task_axes"] = robot.task_axes
    summary.update(plant_identity(config.plant, robot))
    summary["plant_unmodelled"] = list(plant.unmodelled)
    if parts.designed_gains is not None:
        summary["designed_gains"] = dataclasses.asdict(parts.designed_gains)
    report = getattr(parts.human, "repair_report", None)
    if report is not None:
        summary["recording"] = report.as_dict()  # rows read, kept, removed and why, gaps
    return summary


def column_names(parts: ExperimentParts) -> ColumnNames:
    """What the components of a run's series are called (joints, axes, parameters)."""
    robot = parts.robot
    return ColumnNames(
        robot.structure.joint_names, robot.task_axes, robot.kinematic.names, robot.dynamic.names
    )


def _write_results(
    folder: RunFolder,
    summary: dict[str, object],
    result: SimulationResult,
    names: ColumnNames,
    series: bool = True,
) -> None:
    """summary.json first (small, with the column units), then the series (NPZ, Parquet, CSV;
    unless ``series`` is False) and error.txt; a failed write is named in the summary (if that
    still fits) and raised."""
    table = series_table(result.series, names)
    summary["series"] = {
        "files": list(SERIES_FILES) if series else [],
        "rows": int(result.series["t"].size),
        "units": table.units,
    }
    folder.write_json("summary.json", summary)
    try:
        if series:
            write_series(folder, result.series, table)
        if result.fault is not None and result.fault.traceback:
            folder.write_text("error.txt", result.fault.traceback)
    except OutputWriteError as exc:
        summary["output_error"] = str(exc)
        with contextlib.suppress(OutputWriteError):
            folder.write_json("summary.json", summary)
        raise


def _rewrite_summary(
    folder: RunFolder, summary: dict[str, object], guard: InterruptionGuard
) -> None:
    with guard.deferred():
        folder.write_json("summary.json", summary)


def _figure_context(
    config: ExperimentConfig,
    parts: ExperimentParts,
    summary: dict[str, Any],
    result: SimulationResult,
    human_known: bool = True,
) -> RunContext:
    """Run name, robot, T, the fault (or first stop), the unreachable reference intervals and
    the recording's flagged gaps (neither when the human is not known: a live run)."""
    from safesync.results.plots import RunContext

    fault = summary.get("fault") or {}
    report = getattr(parts.human, "repair_report", None) if human_known else None
    t = result.series["t"]
    end = float(t[-1]) if t.size else 0.0
    reach = () if not human_known else unreachable_intervals(
        parts.robot.plant,
        parts.human,
        max(end - config.delay.T, 0.0),
        parts.initial_state.q,
        config.seed,
    )
    return RunContext(
        name=config.name,
        robot=Path(config.robot.file).stem,
        delay_s=config.delay.T,
        fault_kind=fault.get("kind"),
        fault_time_s=fault.get("time_s"),

        unreachable=tuple((iv.start_s, iv.end_s) for iv in reach),
        max_age_s=None if config.safety is None else config.safety.max_age_s,
        gaps=() if report is None else report.gaps,
    )


def _write_figures(
    folder: RunFolder,
    summary: dict[str, object],
    result: SimulationResult,
    config: ExperimentConfig,
    parts: ExperimentParts,
    guard: InterruptionGuard,
    human_known: bool = True,
) -> None:
    """The figures, last; a signal stops them and is named in the summary."""
    from safesync.results.plots import figure_files, write_figures

    robot = parts.robot
    formats = config.output.figure_format
    null_space = null_space_view(config, robot, result.series)
    folder.declare(
        f"{FIGURES_DIR}/{name}"
        for name in figure_files(
            formats, supervised="mode" in result.series, redundant=null_space is not None
        )
    )
    try:
        written = write_figures(
            folder.path / FIGURES_DIR,
            result.series,
            np.array(config.bounds.k_m, dtype=float),
            robot.task_axes,
            robot.structure.joint_names,
            robot.kinematic.zeta_true,
            robot.dynamic.zeta_true,
            robot.kinematic.names,
            _figure_context(config, parts, summary, result, human_known),
            formats,
            config.output.dpi,
            null_space,
        )
    except KeyboardInterrupt as exc:
        summary["interruption"] = interruption_record(
            getattr(exc, "signal_number", None), "figures"
        )
    except OutputWriteError as exc:
        summary["output_error"] = str(exc)
        with contextlib.suppress(OutputWriteError):
            _rewrite_summary(folder, summary, guard)
        raise
    else:
        folder.declare(f"{FIGURES_DIR}/{name}" for name in written)
        summary["figures"] = written
    _rewrite_summary(folder, summary, guard)
    pending = guard.take_pending()
    if pending is not None and summary["interruption"] is None:
        summary["interruption"] = interruption_record(pending, "writing")
        _rewrite_summary(folder, summary, guard)
