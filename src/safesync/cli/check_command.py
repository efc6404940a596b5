"""``safesync check CONFIG [--set ...] [--json] [--strict] [--rate HZ]``: a preflight.

Reports whether the start lies inside the bounds (a run would be refused otherwise), whether
the human stays inside its bounds, which parts of the reference are unreachable, and the
Jacobian conditioning along it. Exit status: 1 when the start is outside the bounds (or, with
``--strict``, on any warning), 0 otherwise.
"""

from __future__ import annotations

import argparse
import dataclasses
import json

from safesync.exceptions import InputError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Registers the flags of ``safesync check``."""
    parser.add_argument(
        "config", help="experiment YAML file, or the name of a shipped one (safesync list)"
    )
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY.PATH=VALUE",
        help="override a config value",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--strict", action="store_true", help="exit 1 on any warning")
    parser.add_argument("--rate", type=float, default=20.0, help="reference samples per second")
    parser.add_argument(
        "--singular-threshold",
        type=float,
        default=0.05,
        help="sigma_min [m/rad] below which J_p counts as near-singular",
    )


def execute(args: argparse.Namespace) -> int:
    """Runs the preflight and prints its report."""
    import numpy as np

    from safesync.experiment.assembly import assemble_parts
    from safesync.experiment.config import load_experiment
    from safesync.experiment.preflight import preflight

    if not args.rate > 0:
        raise InputError(f"--rate: must be > 0, got {args.rate}")
    config = load_experiment(args.config, args.overrides)
    parts = assemble_parts(config)
    robot = parts.robot
    bounds = np.array(config.bounds.k_m, dtype=float)
    human_bounds = None if config.bounds.human is None else np.array(config.bounds.human)
    report = preflight(parts, bounds, human_bounds, args.rate, args.singular_threshold, config.seed)
    warnings = report.warnings
    if args.json:
        data = dataclasses.asdict(report)
        data["warnings"] = warnings
        data["refused"] = not report.start_inside_bounds
        print(json.dumps(data, indent=2))
    else:
        print(
            f"experiment {config.name}: robot {robot.loaded.urdf_path}, task axes {robot.task_axes}"
        )
        print(
            f"  start error e_p(0) = {np.round(report.start_error, 6).tolist()} m, "
            f"e_pT(0) = {np.round(report.start_error_delayed, 6).tolist()} m, "
            f"k_m = {np.round(bounds, 6).tolist()} m"
        )
        print(
            f"  reference samples checked: {report.samples}; unreachable fraction "
            f"{report.unreachable_fraction:.3f}"
        )
        print(
            f"  Jacobian along the reference: min sigma_min {report.sigma_min_min:.4f} m/rad, "
            f"max condition number {report.condition_max:.1f}"
        )
        for line in warnings:
            print(f"  WARN {line}")
        if not warnings:
            print("  OK: no problems found")
    if not report.start_inside_bounds:
        return 1
    return 1 if (args.strict and warnings) else 0
