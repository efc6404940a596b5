"""The ``safesync`` console script: one sub-command per module in this package.

Each sub-command module exposes ``add_arguments(parser)`` and ``execute(args) -> int``. Errors
derived from :class:`safesync.exceptions.InputError` are printed as one clear line and give exit
status 2, never a traceback; a failed write of an output file
(:class:`~safesync.exceptions.OutputWriteError`) gives one line and status 3; an interruption
(SIGINT, or SIGTERM/SIGHUP during a run) gives one line and 128 + the signal number.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from safesync.exceptions import InputError, OutputWriteError

COMMANDS = {
    "inspect": ("safesync.cli.inspect_command", "Inspect a robot model and check its identities."),
    "run": ("safesync.cli.run_command", "Run one experiment (YAML) and write a run folder."),
    "check": ("safesync.cli.check_command", "Preflight an experiment without running it."),
    "bench": ("safesync.cli.bench_command", "Benchmark the paper and a 3-DoF scenario."),
    "animate": (
        "safesync.cli.animate_command",
        "Animate a run: GIF/MP4 (matplotlib) or an offline HTML replay (meshcat).",
    ),
}


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every sub-command registered."""
    parser = argparse.ArgumentParser(
        prog="safesync",
        description="Safe task-space synchronization of robots with time-delayed human motion.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    for name, (module_name, help_text) in COMMANDS.items():
        module = importlib.import_module(module_name)
        command = sub.add_parser(name, help=help_text, description=help_text)
        module.add_arguments(command)
        command.set_defaults(_execute=module.execute)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args._execute(args))
    except InputError as exc:
        print(f"safesync {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except OutputWriteError as exc:
        print(f"safesync {args.command}: error: {exc}", file=sys.stderr)
        return 3
    except KeyboardInterrupt as exc:
        status = int(getattr(exc, "exit_status", 130))
        print(f"safesync {args.command}: {exc or 'interrupted'}", file=sys.stderr)
        return status


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
