"""``safesync bench [--json] [--config FILE ...]``: closed-loop speed against the plant floor."""

from __future__ import annotations

import argparse
import json

from safesync.exceptions import InputError

DEFAULT_SCENARIOS = ("paper_planar2dof_tuned", "paper_planar2dof_tuned_channel", "ur5_3dof")
"""Shipped experiments timed when no ``--config`` is given (found from any folder)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Registers the flags of ``safesync bench``."""
    parser.add_argument(
        "--config",
        dest="configs",
        action="append",
        default=None,
        help="scenario config file or shipped experiment name (repeatable); default: "
        + " and ".join(DEFAULT_SCENARIOS),
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument(
        "--repeat", type=int, default=3, help="runs per scenario; medians are reported (default 3)"
    )


def execute(args: argparse.Namespace) -> int:
    """Runs each scenario once and prints wall time, floor, ratio and controller step."""
    import logging

    from safesync.benchmarking import time_scenario

    if args.repeat < 1:
        raise InputError(f"--repeat: must be >= 1, got {args.repeat}")
    log = logging.getLogger("safesync.bench")
    timings = []
    for config in args.configs or DEFAULT_SCENARIOS:
        log.info(
            "timing %s: %d run(s) and the plant floor (the first run compiles the kernels)",
            config,
            args.repeat,
        )
        timings.append(time_scenario(config, repeat=args.repeat))
    if args.json:
        print(
            json.dumps(
                {
                    "scenarios": [
                        {
                            "name": t.name,
                            "plant": t.plant,
                            "dof": t.dof,
                            "wall_s": t.wall_s,
                            "floor_s": t.floor_s,
                            "ratio": t.ratio,
                            "controller_step_us": t.controller_step_us,
                            "api_step_us": t.api_step_us,
                            "api_reference_us": t.api_reference_us,
                            "supervisor_step_us": t.supervisor_step_us,
                            "simulated_s": t.simulated_s,
                            "completed": t.completed,
                        }
                        for t in timings
                    ]
                },
                indent=2,
            )
        )
        return 0
    print(
        f"{'scenario':32s} {'plant':>14s} {'dof':>3s} {'sim [s]':>8s} {'wall [s]':>9s} "
        f"{'floor [s]':>9s} {'ratio':>6s} {'ctrl step [us]':>14s} {'api step [us]':>13s} "
        f"{'api ref [us]':>12s} {'sup step [us]':>13s}"
    )
    for t in timings:
        print(
            f"{t.name:32s} {t.plant:>14s} {t.dof:3d} {t.simulated_s:8.1f} {t.wall_s:9.3f} "
            f"{t.floor_s:9.3f} {t.ratio:6.2f} {t.controller_step_us:14.1f} {t.api_step_us:13.1f} "
            f"{t.api_reference_us:12.1f} {t.supervisor_step_us:13.1f}"
        )
    return 0
