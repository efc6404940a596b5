"""``safesync check CONFIG [--set ...] [--json] [--strict] [--rate HZ]``: a preflight.

Reports whether the start lies inside the bounds (a run would be refused otherwise), whether
the human stays inside its bounds, which parts of the reference are unreachable, the Jacobian
conditioning along it, and the findings that predict a failed run (sampled-data stability,
first-tick torque, joint limits, missing limits; :mod:`safesync.preflight.failure_prediction`),
each with the key to change and a value that would pass, and the memory the run would need
(:mod:`safesync.preflight.resources`, the estimate ``safesync run`` checks before it builds
anything). Exit status: 1 when the run would be refused (the start outside the bounds, more
memory than is available: then nothing else is checked) or a finding predicts divergence (or,
with ``--strict``, on any warning), 0 otherwise.
"""

from __future__ import annotations

import argparse
import dataclasses

from safesync.cli.shared_arguments import add_overrides
from safesync.exceptions import InputError

MAX_PREFLIGHT_SAMPLES = 10**6
"""The most reference samples a preflight checks (each is one inverse kinematics solve)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Registers the flags of ``safesync check``."""
    parser.add_argument(
        "config", help="experiment YAML file, or the name of a shipped one (safesync list)"
    )
    add_overrides(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--strict", action="store_true", help="exit 1 on any warning")
    parser.add_argument("--rate", type=float, default=20.0, help="reference samples per second")
    parser.add_argument(
        "--singular-threshold",
        type=float,
        default=0.05,
        help="sigma_min [m/rad] below which J_p counts as near-singular",
    )


def _memory_check(config, robot) -> tuple[dict, str]:
    """The memory estimate of the run as ``check --json`` reports it (``problem``: the
    refusal ``run`` would give, located at its key, or None) and its one-line text."""
    from safesync.preflight.resources import (
        available_memory_bytes,
        estimate_experiment_memory,
        format_bytes,
        memory_problem,
    )
    from safesync.settings.located_errors import locate_error

    estimate = estimate_experiment_memory(config, robot)
    available = available_memory_bytes()
    problem = memory_problem(estimate, available)
    if problem is not None:
        problem = locate_error(config, InputError(problem)) or problem
    memory = {
        "peak_bytes": estimate.peak_bytes,
        "available_bytes": available,
        "parts": estimate.parts(),
        "problem": problem,
    }
    memory_line = (
        f"  memory: about {format_bytes(estimate.peak_bytes)} at the peak ("
        + ", ".join(f"{k} {format_bytes(v)}" for k, v in estimate.parts().items() if v)
        + ("" if available is None else f"); {format_bytes(available)} available")
        + ("" if available is not None else ")")
    )
    return memory, memory_line


def _print_report(config, robot, report, warnings: list[str], bounds, memory_line: str) -> None:
    """The preflight report as text: start errors, samples, Jacobian, memory, warnings."""
    import numpy as np

    print(f"experiment {config.name}: robot {robot.loaded.urdf_path}, task axes {robot.task_axes}")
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
    if report.min_joint_limit_margin_rad is not None:
        redundant = robot.redundant
        print(
            "  joint limits along the reference's "
            + ("minimum-norm " if redundant else "")
            + f"IK: smallest margin {report.min_joint_limit_margin_rad:.4f} rad "
            f"({report.min_joint_limit_margin_joint})"
            + (
                "; the run's self-motion is not predicted and can come closer "
                '(docs/theory.md, "What check cannot predict on a redundant arm")'
                if redundant
                else ""
            )
        )
    if report.self_motion_joints:
        print(
            "  joints the task does not move (zero Jacobian column along the reference): "
            + ", ".join(report.self_motion_joints)
            + "; only the null-space objective holds them, through k_r"
        )
    print(memory_line)
    for line in warnings:
        label = "FAIL" if line.startswith("predicted divergence") else "WARN"
        print(f"  {label} {line}")
    if not warnings:
        print("  OK: no problems found")


def execute(args: argparse.Namespace) -> int:
    """Runs the preflight and prints its report."""
    import numpy as np

    from safesync.assembly.assembly import assemble_parts, build_experiment_robot
    from safesync.preflight.preflight import preflight
    from safesync.results.run_folder import json_text
    from safesync.settings import load_experiment
    from safesync.settings.rules import NumberRule

    preflight_rate = NumberRule(0.0, strict=True, hi=1000.0, unit="Hz")  # samples per second
    singular_threshold = NumberRule(0.0, strict=True)  # [m/rad]
    rate = preflight_rate.check(args.rate, "--rate")
    threshold = singular_threshold.check(args.singular_threshold, "--singular-threshold")
    config = load_experiment(args.config, args.overrides)
    robot = build_experiment_robot(config)
    memory, memory_line = _memory_check(config, robot)
    if memory["problem"] is not None:  # the run would be refused before building anything
        if args.json:
            print(json_text({"refused": True, "memory": memory}), end="")
        else:
            print(f"experiment {config.name}: robot {robot.loaded.urdf_path}")
            print(memory_line)
            print(f"  FAIL {memory['problem']}")
        return 1
    samples = config.simulation.duration * rate + 1
    if samples > MAX_PREFLIGHT_SAMPLES:
        raise InputError(
            f"--rate: {rate:g} Hz over simulation.duration = {config.simulation.duration:g} s is "
            f"{samples:.3g} reference samples, more than {MAX_PREFLIGHT_SAMPLES:.0e}; lower --rate "
            "or check a shorter duration (--set simulation.duration=...)"
        )
    parts = assemble_parts(config, robot)
    bounds = np.array(config.bounds.k_m, dtype=float)
    human_bounds = None if config.bounds.human is None else np.array(config.bounds.human)
    report = preflight(parts, bounds, human_bounds, rate, threshold, config.seed)
    warnings = report.warnings
    if args.json:
        data = dataclasses.asdict(report)
        data["warnings"] = warnings
        data["refused"] = not report.start_inside_bounds
        data["diverges"] = report.diverges
        data["memory"] = memory
        print(json_text(data), end="")  # NaN and inf as null: valid JSON
    else:
        _print_report(config, robot, report, warnings, bounds, memory_line)
    if not report.start_inside_bounds or report.diverges:
        return 1
    return 1 if (args.strict and warnings) else 0
