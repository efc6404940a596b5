"""``safesync export RUN_DIR --format mcap [--out FILE]``.

Writes a finished run as ROS 2 messages in an MCAP file (:mod:`safesync.results.mcap_export`:
joint states, the hand, the delayed hand, the task point, the errors and their bound, the
faults as log messages), which Foxglove and ``ros2 bag`` open. Needs the ``ros`` extra.

Exit status: 0 when the file was written; 2 on invalid input (a folder that is not a run, one
without series, an output that is a folder or lies under a file, the ``ros`` extra missing); 3
when the file could not be written (disk full); 130, 143, 129 when interrupted by SIGINT,
SIGTERM, SIGHUP. The file is written under a temporary name and renamed when complete, so an
error or an interruption leaves nothing half-written.
"""

from __future__ import annotations

import argparse
from pathlib import Path

FORMATS = ("mcap",)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Registers the flags of ``safesync export``."""
    parser.add_argument("run_dir", type=Path, help="a run folder written by `safesync run`")
    parser.add_argument(
        "--format", choices=FORMATS, default="mcap", help="output format (default mcap)"
    )
    parser.add_argument(
        "--out", type=Path, default=None, help="output file (default RUN_DIR/run.FORMAT)"
    )


def execute(args: argparse.Namespace) -> int:
    """Writes the export and prints its path and message counts."""
    from safesync.exceptions import OutputPathError
    from safesync.experiment.interruption import InterruptionGuard
    from safesync.results.mcap_export import export_mcap
    from safesync.results.run_folder import check_creatable_below

    out = args.out if args.out is not None else args.run_dir / f"run.{args.format}"
    if out.is_dir():
        raise OutputPathError(f"--out {out} is a folder; give a file name, e.g. {out / 'run.mcap'}")
    check_creatable_below(out, out.parent, f"--out {out}")
    with InterruptionGuard():
        report = export_mcap(args.run_dir, out)
    total = sum(report.messages.values())
    print(f"export ({report.ticks} ticks, {total} messages on {len(report.messages)} topics): "
          f"{report.path}")  # fmt: skip
    return 0
