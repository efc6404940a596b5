"""Running one experiment: config in, run folder out.

The folder holds ``config.resolved.yaml`` (the validated config with every default filled in),
``timeseries.npz`` and ``timeseries.csv`` (control-rate series: t, q, qdot, tau, p, p_h, p_hT,
e_p, e_pT, eta, zeta_j, zeta_y, lambda_min, sigma_min, damping_sq, barrier_value,
barrier_margin, stack_size), ``summary.json`` and ``figures/``. A run that faults, raises or is
interrupted still writes its series up to that moment and a summary naming the fault.

A config with a ``channel`` or ``safety`` section runs the supervised loop
(:class:`~safesync.simulation.supervised_loop.SupervisedLoop`); its series add mode,
tau_unguarded, saturated, adapted, sample_age, used_stamp, messages and ``count_*`` counters,
and the summary adds ``faults``, ``counters``, ``mode_fractions`` and ``channel``. A controlled
stop does not end the simulation (the stop is simulated to the end) but makes the run not
``completed`` and names the first stop in ``fault``.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import numpy as np

from safesync.experiment.assembly import assemble, build_control_loop
from safesync.experiment.config import ExperimentConfig
from safesync.experiment.plots import write_figures
from safesync.experiment.run_folder import (
    prepare_run_folder,
    write_csv,
    write_json,
    write_npz,
    write_text,
    write_yaml,
)
from safesync.experiment.summary import summarize
from safesync.simulation.closed_loop import SimulationResult, run_closed_loop
from safesync.simulation.supervised_loop import SupervisedLoop


class RunOutcome(NamedTuple):
    """What a run produced.

    Attributes:
        folder: The run folder.
        summary: The content of ``summary.json``.
        result: The simulation result (series, fault, wall time).
    """

    folder: Path
    summary: dict[str, object]
    result: SimulationResult


class TextProgress:
    """A dependency-free progress bar on stderr (a line per 10 % when not a terminal)."""

    def __init__(self, label: str, stream=sys.stderr) -> None:
        self.label = label
        self.stream = stream
        self.tty = stream.isatty()
        self.last = -1
        self.start = time.perf_counter()

    def __call__(self, step: int, total: int) -> None:
        fraction = step / max(total, 1)
        percent = int(100 * fraction)
        if self.tty:
            if percent != self.last:
                bar = "#" * (percent // 4)
                self.stream.write(f"\r{self.label} [{bar:<25}] {percent:3d}%")
                if step >= total:
                    self.stream.write(f"  {time.perf_counter() - self.start:.1f} s\n")
                self.stream.flush()
        elif percent // 10 != self.last // 10 or step >= total:
            self.stream.write(f"{self.label}: {percent}%\n")
            self.stream.flush()
        self.last = percent


def run_experiment(
    config: ExperimentConfig,
    out: Path | None = None,
    *,
    overwrite: bool | None = None,
    progress: Callable[[int, int], None] | None = None,
    plots: bool | None = None,
) -> RunOutcome:
    """Runs an experiment and writes its folder.

    Args:
        config: The validated experiment.
        out: Run folder (default: ``output.dir`` or ``runs/<name>``).
        overwrite: Allow an existing non-empty folder (default: ``output.overwrite``).
        progress: Progress callback(step, total), e.g. :class:`TextProgress`.
        plots: Write figures (default: ``output.plots``).

    Returns:
        The outcome. Input errors (robot, trajectory, initial state) raise before the folder is
        created; faults during the run are reported in the summary.
    """
    parts = assemble(config)
    loop = build_control_loop(config, parts)
    explicit = out is not None or config.output.dir is not None
    folder = prepare_run_folder(
        Path(out) if out is not None else config.output_dir,
        explicit=explicit,
        overwrite=config.output.overwrite if overwrite is None else overwrite,
    )
    write_yaml(folder / "config.resolved.yaml", config.to_dict())
    robot = parts.robot
    result = run_closed_loop(
        robot.plant, loop, parts.human, parts.initial_state, parts.simulation, progress
    )
    supervision = loop.report() if isinstance(loop, SupervisedLoop) else None
    bounds = np.array(config.bounds.k_m, dtype=float)
    names = {"zeta_j": robot.kinematic.names, "zeta_y": robot.dynamic.names}
    summary = summarize(
        result,
        bounds,
        robot.kinematic.zeta_true,
        robot.dynamic.zeta_true,
        config.simulation.duration,
        names,
        supervision,
    )
    summary["name"] = config.name
    summary["robot"] = robot.loaded.urdf_path
    summary["task_axes"] = robot.task_axes
    write_npz(folder / "timeseries.npz", result.series)
    write_csv(folder / "timeseries.csv", result.series)
    if result.fault is not None and result.fault.traceback:
        write_text(folder / "error.txt", result.fault.traceback)
    if config.output.plots if plots is None else plots:
        summary["figures"] = write_figures(
            folder / "figures",
            result.series,
            bounds,
            robot.task_axes,
            robot.structure.joint_names,
            robot.kinematic.zeta_true,
            robot.dynamic.zeta_true,
            robot.kinematic.names,
        )
    write_json(folder / "summary.json", summary)
    return RunOutcome(folder, summary, result)
