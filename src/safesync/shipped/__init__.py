"""The experiments and robots shipped inside the package, found by name.

The package carries ``configs/*.yaml`` (experiments) and ``robots/*.yaml`` (robot files, with
their URDFs) as package data, read through :mod:`importlib.resources`, so
``safesync run paper_planar2dof_tuned`` and ``safesync inspect planar_2dof`` work from any
folder after ``pip install``. The top-level ``configs`` and ``robots`` folders of a source
checkout are symlinks to ``src/safesync/shipped/configs`` and ``src/safesync/shipped/robots``, so
a relative path between the two (``robot.file: ../robots/planar_2dof.yaml`` in a config) resolves
the same way in a checkout, through the symlinks, and in an installed wheel.

A name is looked up only when the argument is not an existing file: a path still works as it
always did, and a file of the same name in the working folder wins over the shipped one.
"""

from __future__ import annotations

import re
from importlib.resources import files
from pathlib import Path
from typing import Literal, NamedTuple

from safesync.exceptions import InputError

__all__ = [
    "ShippedItem",
    "experiment_path",
    "shipped_dir",
    "shipped_experiments",
    "shipped_robot_path",
    "shipped_robots",
]

Kind = Literal["configs", "robots"]


class ShippedItem(NamedTuple):
    """One shipped experiment or robot.

    Attributes:
        name: The name to pass on the command line (the file stem).
        path: The file inside the installed package.
        summary: The first comment line of the file (what it is, in one line).
    """

    name: str
    path: Path
    summary: str


def shipped_dir(kind: Kind) -> Path:
    """The folder of shipped ``configs`` or ``robots`` inside the installed package."""
    return Path(str(files(__name__) / kind))  # this package: its __init__ is the module


def _summary(path: Path, limit: int = 100) -> str:
    """The first sentence of the file's leading comment (editor directives such as
    ``# yaml-language-server: ...`` skipped), shortened to ``limit`` characters."""
    words: list[str] = []
    for line in path.read_text(encoding="utf-8").splitlines():
        text = line.strip()
        if not text.startswith("#"):
            break
        comment = text.lstrip("#").strip()
        if comment.startswith("yaml-language-server:"):
            continue
        if not comment:
            if words:
                break
            continue
        words.append(comment)
    paragraph = " ".join(words)
    match = re.search(r"[.:](\s|$)", paragraph)
    sentence = paragraph[: match.start()] if match else paragraph
    return sentence if len(sentence) <= limit else sentence[: limit - 3].rstrip() + "..."


def _items(kind: Kind) -> list[ShippedItem]:
    return [
        ShippedItem(path.stem, path, _summary(path))
        for path in sorted(shipped_dir(kind).glob("*.yaml"))
    ]


def shipped_experiments() -> list[ShippedItem]:
    """Every shipped experiment (``configs/*.yaml``), sorted by name."""
    return _items("configs")


def shipped_robots() -> list[ShippedItem]:
    """Every shipped robot file (``robots/*.yaml``), sorted by name."""
    return _items("robots")


def _is_bare_name(text: str) -> bool:
    return bool(text) and "/" not in text and "\\" not in text and not Path(text).suffix


def shipped_robot_path(name: str) -> Path | None:
    """The shipped robot file called ``name`` (``planar_2dof``), or None when there is none."""
    if not _is_bare_name(name):
        return None
    path = shipped_dir("robots") / f"{name}.yaml"
    return path if path.is_file() else None


def experiment_path(config: str | Path) -> Path:
    """Where an experiment argument points: the file itself, or a shipped experiment by name.

    Args:
        config: A path to an experiment YAML file (absolute, or relative to the working
            folder), or the name of a shipped experiment (``paper_planar2dof_tuned``).

    Returns:
        ``config`` as a path when it names an existing file or is not a bare name (so a missing
        file is reported by the loader as before); otherwise the shipped file of that name.

    Raises:
        InputError: A bare name that is neither a file nor a shipped experiment; the message
            lists the shipped ones.
    """
    path = Path(config).expanduser()
    text = str(config)
    if path.exists() or not _is_bare_name(text):
        return path
    shipped = shipped_dir("configs") / f"{text}.yaml"
    if shipped.is_file():
        return shipped
    names = ", ".join(item.name for item in shipped_experiments())
    raise InputError(
        f"experiment {text!r}: no such file and no shipped experiment of that name; "
        f"shipped: {names} (safesync list shows them)"
    )
