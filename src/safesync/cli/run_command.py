"""``safesync run CONFIG [--out DIR] [--set key.path=value ...] [--overwrite] [--no-plots]``.

CONFIG is an experiment file or the name of a shipped experiment (``safesync list``). Exit
status: 0 when the run completed, 1 when it stopped on a fault (the summary says why), 2 on invalid
input or an unusable output folder (nothing is run), 3 when a file of the run folder could not be
written (disk full; ``summary.json`` is written first), and 128 + the signal number when
interrupted: 130 SIGINT, 143 SIGTERM, 129 SIGHUP (the summary names it).
"""

from __future__ import annotations

import argparse
import json

from safesync.cli.progress import ProgressBar
from safesync.cli.shared_arguments import add_overrides, add_run_folder


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Registers the flags of ``safesync run``."""
    parser.add_argument(
        "config", help="experiment YAML file, or the name of a shipped one (safesync list)"
    )
    add_run_folder(parser)
    add_overrides(parser)


def execute(args: argparse.Namespace) -> int:
    """Runs the experiment; prints the run folder and the key numbers of the summary."""
    from safesync.experiment.interruption import InterruptionGuard
    from safesync.experiment.runner import run_experiment
    from safesync.preflight.failure_prediction import idle_gains_auto_findings
    from safesync.settings import GAIN_KEYS, load_experiment

    with InterruptionGuard():  # a signal while the config is read: one line and 128 + signal
        config = load_experiment(args.config, args.overrides)
    progress = None if args.quiet else ProgressBar(config.name, config.simulation.control_dt)
    try:
        outcome = run_experiment(
            config, args.out, overwrite=args.overwrite, progress=progress, plots=args.plots
        )
    finally:
        if progress is not None:
            progress.close()
    s = outcome.summary
    keys = (
        "completed",
        "fault",
        "max_abs_ep_over_km",
        "rms_ep_last10s",
        "rms_epT_last10s",
        "zeta_j_final",
        "zeta_j_true",
        "zeta_j_max_rel_err",
        "zeta_j_norm_rel_err",
        "wall_s",
        "realtime_factor",
    )
    print(f"run folder: {outcome.folder}")
    for finding in idle_gains_auto_findings(config):
        print(f"WARN {finding}")
    designed = s.get("designed_gains")
    if designed is not None:
        chosen = ", ".join(f"{k} = {_gain_text(designed[k])}" for k in GAIN_KEYS)
        print(f"designed gains (controller.gains: auto; config.resolved.yaml): {chosen}")
    print(json.dumps({k: s[k] for k in keys}, indent=2))
    interruption = s.get("interruption")
    if interruption is not None:
        return int(interruption["exit_status"])
    return 0 if s["completed"] else 1


def _gain_text(value: float | list[float]) -> str:
    """A designed gain: a number, or a diagonal (``controller.k_r`` of a redundant arm)."""
    if isinstance(value, list | tuple):
        return "[" + ", ".join(f"{v:.4g}" for v in value) + "]"
    return f"{value:.4g}"
