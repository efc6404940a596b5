"""``safesync schema [--markdown]``: the schema of an experiment file.

Prints the JSON Schema (draft 2020-12) of an experiment YAML file, generated from the loader's own
schema. Save it and start a config with ``# yaml-language-server: $schema=experiment.schema.json``
to have an editor check keys, types and bounds as you type. ``--markdown`` prints the key
reference instead (the text of ``docs/config_reference.md``).
"""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Registers the flags of ``safesync schema``."""
    parser.add_argument(
        "--markdown", action="store_true", help="print the Markdown key reference instead"
    )


def execute(args: argparse.Namespace) -> int:
    """Prints the JSON Schema or the Markdown reference."""
    from safesync.settings.schema import json_schema_text, markdown_reference

    print(markdown_reference() if args.markdown else json_schema_text(), end="")
    return 0
