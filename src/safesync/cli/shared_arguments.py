"""The flags several commands share, defined once: ``--set``, and the run folder's ``--out``,
``--overwrite`` and ``--no-plots``."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_overrides(parser: argparse.ArgumentParser, help_text: str | None = None) -> None:
    """``--set KEY.PATH=VALUE`` (repeatable) into ``args.overrides``, applied like the YAML."""
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY.PATH=VALUE",
        help=help_text or "override a config value (YAML syntax)",
    )


def add_run_folder(parser: argparse.ArgumentParser) -> None:
    """``--out``, ``--overwrite`` and ``--no-plots`` of a command that writes a run folder."""
    parser.add_argument("--out", type=Path, default=None, help="run folder (default runs/<name>)")
    parser.add_argument(
        "--overwrite",
        action="store_true",
        default=None,
        help="allow writing into an existing non-empty run folder",
    )
    parser.add_argument(
        "--no-plots", dest="plots", action="store_false", default=None, help="skip the figures"
    )
