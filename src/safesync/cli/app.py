"""The ``safesync`` console script: one sub-command per module in this package.

Adding a sub-command
--------------------
Write ``safesync/cli/<name>_command.py`` with two functions and add one row to
:data:`COMMANDS`:

* ``add_arguments(parser)`` registers the command's flags. It must stay cheap: the module is
  imported only when its command is the one being run (or asked ``--help``), and at its top it
  imports nothing heavier than the standard library and :mod:`safesync.exceptions`;
* ``execute(args) -> int`` does the work and returns the exit status. Import pinocchio, numba,
  numpy, matplotlib and the safesync layers *inside* it, so that ``safesync --help`` and
  ``safesync <name> --help`` answer in well under 0.3 s.

Every command gets ``-v/--verbose`` and ``-q/--quiet`` from :func:`_common_flags` (they set the
level of the ``safesync`` logger: WARNING with ``-q``, INFO by default, DEBUG with ``-v``; use
``args.quiet`` to switch off progress bars). The library reports through :mod:`logging` and never
prints; only the commands write to stdout.

Errors derived from :class:`safesync.exceptions.InputError` are printed as one clear line and give
exit status 2, never a traceback; a failed write of an output file
(:class:`~safesync.exceptions.OutputWriteError`) gives one line and status 3; an interruption
(SIGINT, or SIGTERM/SIGHUP during a run) gives one line and 128 + the signal number.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
import warnings
from collections.abc import Sequence
from typing import NamedTuple

from safesync.exceptions import InputError, OutputWriteError, RenamedSettingWarning
from safesync.version import __version__


class Command(NamedTuple):
    """One sub-command.

    Attributes:
        module: The module with ``add_arguments`` and ``execute``, imported only when used.
        summary: One line for ``safesync --help``.
    """

    module: str
    summary: str


COMMANDS: dict[str, Command] = {
    "list": Command("safesync.cli.list_command", "List the shipped experiments and robots."),
    "inspect": Command(
        "safesync.cli.inspect_command", "Inspect a robot model and check its identities."
    ),
    "check": Command("safesync.cli.check_command", "Preflight an experiment without running it."),
    "init": Command(
        "safesync.cli.init_command",
        "Write a complete first experiment (YAML) for a robot nobody has tuned for.",
    ),
    "run": Command("safesync.cli.run_command", "Run one experiment (YAML) and write a run folder."),
    "live": Command(
        "safesync.cli.live_command",
        "Run an experiment against the clock, the human received over UDP.",
    ),
    "stream": Command(
        "safesync.cli.stream_command",
        "Send an experiment's human over UDP (with delay, jitter, loss, ...).",
    ),
    "bench": Command("safesync.cli.bench_command", "Benchmark the paper and a 3-DoF scenario."),
    "schema": Command(
        "safesync.cli.schema_command", "Print the JSON Schema (or key reference) of experiments."
    ),
    "animate": Command(
        "safesync.cli.animate_command",
        "Animate a run: GIF/MP4 (matplotlib) or an offline HTML replay (meshcat).",
    ),
    "export": Command(
        "safesync.cli.export_command",
        "Export a run folder as ROS 2 messages (MCAP) for Foxglove and ros2 bag.",
    ),
    "compare": Command(
        "safesync.cli.compare_command",
        "Compare two run folders: series column by column, summaries key by key.",
    ),
    "sweep": Command(
        "safesync.cli.sweep_command",
        "Run many variants of an experiment (grid, random, seeds) on all cores or a Dask cluster.",
    ),
    "report": Command(
        "safesync.cli.report_command",
        "Run the studies of configs/studies and regenerate docs/results.md.",
    ),
}

EXIT_STATUSES = """exit status:
  0    success (run completed, identities hold, preflight clean)
  1    the run stopped on a fault, an identity failed, or the preflight predicts a failure
  2    invalid input (file, key or value) or an unusable output folder; nothing was run
  3    a file of the run folder could not be written (disk full; summary.json is written first)
  129  interrupted by SIGHUP, 130 by SIGINT (Ctrl-C), 143 by SIGTERM (the run folder keeps
       what was recorded up to then)
  141  the reader of the output closed it (e.g. `| head`); the rest of the output dropped"""


def _common_flags() -> argparse.ArgumentParser:
    """``-v/--verbose`` and ``-q/--quiet``, accepted before and after the sub-command."""
    common = argparse.ArgumentParser(add_help=False)
    group = common.add_mutually_exclusive_group()
    group.add_argument(
        "-v",
        "--verbose",
        action="count",
        default=argparse.SUPPRESS,
        help="more detail on stderr (debug messages)",
    )
    group.add_argument(
        "-q",
        "--quiet",
        action="store_true",
        default=argparse.SUPPRESS,
        help="only warnings and errors on stderr, no progress bar",
    )
    return common


def _selected_command(argv: Sequence[str]) -> str | None:
    """The sub-command named in ``argv`` (the first word that is not a flag), if any."""
    for word in argv:
        if word == "--":
            return None
        if not word.startswith("-"):
            return word if word in COMMANDS else None
    return None


def build_parser(argv: Sequence[str] = ()) -> argparse.ArgumentParser:
    """The argument parser; only the command named in ``argv`` is imported and given its flags.

    Args:
        argv: The command line (without the program name), used to find the one sub-command
            whose module must be imported.
    """
    import importlib

    common = _common_flags()
    parser = argparse.ArgumentParser(
        prog="safesync",
        description="Safe task-space synchronization of robots with time-delayed human motion.",
        epilog=EXIT_STATUSES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
        parents=[common],
    )
    parser.add_argument("--version", action="version", version=f"safesync {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    selected = _selected_command(argv)
    for name, command in COMMANDS.items():
        subparser = sub.add_parser(
            name,
            help=command.summary,
            description=command.summary,
            epilog=EXIT_STATUSES,
            formatter_class=argparse.RawDescriptionHelpFormatter,
            parents=[common],
        )
        if name == selected:
            module = importlib.import_module(command.module)
            module.add_arguments(subparser)
            subparser.set_defaults(_execute=module.execute)
    return parser


class _CliHandler(logging.StreamHandler):
    """The stderr handler :func:`configure_logging` installs (and replaces on a second call)."""


def configure_logging(verbosity: int, quiet: bool) -> None:

    """Sends the ``safesync`` logger to stderr: WARNING if quiet, INFO by default, DEBUG with -v.

    Idempotent: a second call (a second ``main`` in one process, as the tests do) replaces the
    handler installed by the first instead of adding another.
    """
    logger = logging.getLogger("safesync")
    for handler in list(logger.handlers):
        if isinstance(handler, _CliHandler):
            logger.removeHandler(handler)
    handler = _CliHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("safesync: %(message)s"))
    logger.addHandler(handler)
    logger.setLevel(logging.WARNING if quiet else logging.DEBUG if verbosity > 0 else logging.INFO)
    logger.propagate = False


def _log_renamed_settings(message, category, filename, lineno, file=None, line=None):  # noqa: ANN001, ANN202
    """``warnings.showwarning`` of the CLI: a setting's old spelling is one ``safesync:`` line
    (its message names the file:line and the new key); other warnings as Python shows them."""
    if issubclass(category, RenamedSettingWarning):
        logging.getLogger("safesync").warning("%s", message)
    else:
        _SHOW_WARNING(message, category, filename, lineno, file, line)


_SHOW_WARNING = warnings.showwarning


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    args.verbose = int(getattr(args, "verbose", 0) or 0)
    args.quiet = bool(getattr(args, "quiet", False))
    configure_logging(args.verbose, args.quiet)
    warnings.showwarning = _log_renamed_settings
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
    except BrokenPipeError:
        # The reader of stdout went away (`safesync compare A B | head`): what it read was
        # written, the rest is dropped without a traceback, as a Unix tool does (128 + SIGPIPE).
        _drop_stdout()
        return 141


def _drop_stdout() -> None:
    """Points stdout at /dev/null, so that the interpreter's flush at exit does not meet the
    closed pipe again (and print 'Exception ignored ... BrokenPipeError')."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):  # no file descriptor (a caller's stream): nothing to redirect
        pass


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
