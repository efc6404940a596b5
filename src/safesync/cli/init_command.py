"""``safesync init ROBOT [--task-frame F] [--task-offset x,y,z] [--task-axes A] [--lock J,...]
[--out FILE]``: a complete, commented first experiment for a robot nobody has tuned for.

ROBOT is what ``safesync inspect`` takes: a URDF, an example-robot-data name or a robot file.
The rules that choose every number are in :mod:`safesync.preflight.experiment_generator`.
Without ``--out`` the YAML is printed. Exit status 0, or 2 on bad input.
"""

from __future__ import annotations

import argparse
import logging
import os
from pathlib import Path

from safesync.exceptions import ConfigError, InputError, OutputPathError

log = logging.getLogger(__name__)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Registers the flags of ``safesync init``."""
    parser.add_argument("robot", help="URDF path, example-robot-data name or robot file")
    parser.add_argument("--task-frame", default=None, help="frame carrying the task point")
    parser.add_argument("--task-offset", default=None, help="task-point offset x,y,z [m]")
    parser.add_argument("--task-axes", default=None, help="controlled world axes, e.g. xy, xyz")
    parser.add_argument(
        "--lock",
        default=None,
        help="joints to lock, comma separated; NAME locks at the neutral value, NAME=ANGLE at "
        "ANGLE [rad]",
    )
    parser.add_argument("--out", type=Path, default=None, help="write the YAML here")
    parser.add_argument("--name", default=None, help="experiment name")
    parser.add_argument("--delay", type=float, default=0.3, help="delay T [s]")
    parser.add_argument("--duration", type=float, default=30.0, help="run length [s]")
    parser.add_argument(
        "--control-rate",
        type=float,
        default=None,
        help="control rate [Hz] (default 100; for a redundant arm the rate its velocity loop "
        "needs, up to 1000)",
    )
    parser.add_argument("--overwrite", action="store_true", help="replace an existing --out file")


def _offset(text: str | None) -> tuple[float, float, float] | None:
    if text is None:
        return None
    try:
        values = tuple(float(x) for x in text.split(","))
    except ValueError as exc:
        raise InputError(f"--task-offset: expected x,y,z in metres, got {text!r}") from exc
    if len(values) != 3:
        raise InputError(f"--task-offset: expected 3 numbers x,y,z, got {text!r}")
    x, y, z = values
    return x, y, z



def _robot_text(robot: str, out: Path | None) -> str:
    path = Path(robot)
    if not path.suffix:
        return robot  # an example-robot-data name
    resolved = path.resolve()
    if out is None:
        return str(resolved)
    return os.path.relpath(resolved, out.resolve().parent)


def execute(args: argparse.Namespace) -> int:
    """Generates the experiment and writes or prints it."""
    import yaml

    from safesync.cli.inspect_command import lock_flag_errors, parse_lock
    from safesync.preflight.experiment_generator import generate_experiment, render_experiment
    from safesync.preflight.friction_chatter import CHATTER_RESIDUAL_LIMIT
    from safesync.results.run_folder import check_output_location, write_text
    from safesync.settings import experiment_from_dict
    from safesync.settings.setting_rules import CONTROL_RATE, DELAY, DURATION

    # The experiment schema's rules for the keys these flags become (one definition each).
    DELAY.check(args.delay, "--delay")
    DURATION.check(args.duration, "--duration")
    if args.control_rate is not None:
        CONTROL_RATE.check(args.control_rate, "--control-rate")
    if args.out is not None:
        if args.out.exists() and not args.out.is_file():
            raise OutputPathError(f"--out: {args.out} exists and is not a file")
        if args.out.exists() and not args.overwrite:
            raise InputError(f"--out: {args.out} exists; pass --overwrite to replace it")
        check_output_location(args.out.parent)  # under a file, read-only: one line, now
    lock = None if args.lock is None else parse_lock(args.lock)
    with lock_flag_errors(lock):
        spec = generate_experiment(
            args.robot,
            task_frame=args.task_frame,
            task_offset=_offset(args.task_offset),
            task_axes=args.task_axes,
            lock=lock or {},
            delay_s=args.delay,
            duration_s=args.duration,
            control_rate_hz=args.control_rate,
            plant_rate_hz=None if args.control_rate is None else 10.0 * args.control_rate,
            name=args.name,
        )
    text = render_experiment(spec, _robot_text(args.robot, args.out))
    if spec.friction_chatter > CHATTER_RESIDUAL_LIMIT:
        log.warning(
            "even at %g Hz the fixed-step plant does not resolve the URDF's smoothed Coulomb "
            "friction: its chatter biases the ICL data by about %.2g of a window's displacement "
            "(limit %g), and zeta_j-hat may converge off the truth (safesync check names a "
            "plant rate that does not)",
            spec.plant_rate_hz, spec.friction_chatter, CHATTER_RESIDUAL_LIMIT,
        )  # fmt: skip
    base = Path.cwd() if args.out is None else args.out.parent
    # What `safesync run` would refuse (a --name that cannot name a folder, ...) is not written.
    try:
        experiment_from_dict(
            yaml.safe_load(text), "safesync init", base_dir=base, check_files=False
        )
    except ConfigError as error:
        raise InputError(f"the generated experiment would be refused: {error}") from error
    if args.out is None:
        print(text, end="")
    else:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        write_text(args.out, text)  # atomic; a full disk is a one-line error naming the file
        log.info("wrote %s (check it with: safesync check %s)", args.out, args.out)
    return 0
