"""``safesync list [--json]``: the experiments and robots shipped with the package.

Each is shown with one line (the first comment of its file). A shipped experiment runs by name
from any folder (``safesync run paper_planar2dof_tuned``), a shipped robot inspects by name
(``safesync inspect planar_2dof``); ``--path`` also prints where the file is, to copy it.
"""

from __future__ import annotations

import argparse
import json


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Registers the flags of ``safesync list``."""
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--path", action="store_true", help="also print each file's location")


def execute(args: argparse.Namespace) -> int:
    """Prints the shipped experiments and robots."""
    from safesync.shipped import shipped_experiments, shipped_robots

    groups = {"experiments": shipped_experiments(), "robots": shipped_robots()}
    if args.json:
        data = {
            group: [{"name": i.name, "path": str(i.path), "summary": i.summary} for i in items]
            for group, items in groups.items()
        }
        print(json.dumps(data, indent=2))
        return 0
    width = max(len(item.name) for items in groups.values() for item in items)
    for group, items in groups.items():
        command = "safesync run NAME" if group == "experiments" else "safesync inspect NAME"
        print(f"{group} ({command}):")
        for item in items:
            print(f"  {item.name:<{width}}  {item.summary}")
            if args.path:
                print(f"  {'':<{width}}  {item.path}")
    return 0
