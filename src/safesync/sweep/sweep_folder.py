"""The sweep folder belongs to its sweep: made by safesync, marked, and its run folders checked.

* **Marker.** A sweep writes only into a folder it made itself, or an empty one it adopts:
  either gets ``.safesync-sweep`` (a small JSON record) before anything else. A folder that
  holds anything else and no marker (the user's own ``results.csv`` and ``sweep.json``, a run
  folder of ``safesync run``, any other folder) is refused with an
  :class:`~safesync.exceptions.OutputPathError` naming it, and nothing in it is touched.
* **Location.** An ``--out`` that is a file, lies under a file or cannot be written is refused
  the same way, before the folder is made
  (:func:`~safesync.results.run_folder.check_output_location`).
* **Run folders.** ``runs/<key>`` is finished when its ``row.json`` is whole and names the key,
  and the run's ``summary.json`` is there (a row of status ``error`` has none: its
  ``error.txt`` says why). Anything else in that place is redone: a file or a link where the
  folder should be is moved aside to ``runs/<key>.damaged-<n>`` (kept, never deleted), a row
  whose summary was deleted is moved aside to ``row.json.damaged-<n>``.
"""

from __future__ import annotations

import json
import logging
import os
import stat
from pathlib import Path
from typing import Any

from safesync.exceptions import OutputPathError
from safesync.results.run_folder import LOCK_NAME, MANIFEST_NAME, check_output_location, write_json
from safesync.sweep.table import ROW_FILE, STATUS_ERROR, read_row
from safesync.version import __version__

log = logging.getLogger("safesync.sweep")

#: The marker of a folder made (or adopted while empty) by ``safesync sweep``.
MARKER_NAME = ".safesync-sweep"

#: What the marker says (``made_by``).
MARKER_MAKER = "safesync sweep"

#: Files that make a folder a run folder of ``safesync run``.
RUN_FOLDER_FILES = ("summary.json", MANIFEST_NAME, "config.resolved.yaml")


def has_marker(folder: Path) -> bool:
    """``folder/.safesync-sweep`` is a regular file whose record says a sweep made the folder."""
    marker = folder / MARKER_NAME
    try:
        if not stat.S_ISREG(os.lstat(marker).st_mode):
            return False
        return json.loads(marker.read_text()).get("made_by") == MARKER_MAKER
    except (OSError, ValueError, AttributeError):
        return False


def _foreign_entries(folder: Path) -> list[str]:
    """Names in ``folder`` other than a lock (of this or another live sweep: the lock says)."""
    return sorted(p.name for p in folder.iterdir() if not p.name.startswith(LOCK_NAME))


def check_sweep_folder(folder: Path) -> None:
    """Refuses a sweep folder the sweep may not write into; creates nothing.

    Raises:
        OutputPathError: ``folder`` is a file or under one, cannot be written, is the run
            folder of a run, or holds files and no ``.safesync-sweep`` marker.
    """
    folder = Path(folder)
    check_output_location(folder, what="sweep folder")
    if not folder.is_dir() or has_marker(folder):
        return
    entries = _foreign_entries(folder)
    if not entries:
        return  # an empty folder: adopted
    run_files = [name for name in RUN_FOLDER_FILES if name in entries]
    if run_files:
        raise OutputPathError(
            f"sweep folder {folder} is the run folder of a safesync run (it holds "
            f"{', '.join(run_files)}), not a sweep folder; choose another --out"
        )
    shown = ", ".join(entries[:5]) + (f" and {len(entries) - 5} more" if len(entries) > 5 else "")
    raise OutputPathError(
        f"sweep folder {folder} holds files safesync sweep did not write ({shown}) and no "
        f"{MARKER_NAME} marker; a sweep writes only into a folder it made or an empty one: "
        "choose another --out"
    )


def make_sweep_folder(folder: Path) -> None:
    """Creates (or adopts, when empty) the sweep folder and writes its marker.

    Raises:
        OutputPathError: As :func:`check_sweep_folder`, or the folder cannot be created.
    """
    folder = Path(folder)
    check_sweep_folder(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputPathError(f"sweep folder {folder} cannot be created: {exc.strerror}") from exc


def mark_sweep_folder(folder: Path) -> None:
    """Writes the marker (under the sweep's lock, after :func:`check_sweep_folder` passed)."""
    if not has_marker(folder):
        write_json(folder / MARKER_NAME, {"made_by": MARKER_MAKER, "version": __version__})


def _aside(path: Path) -> Path:
    """The first free ``<path>.damaged-<n>``."""
    for n in range(1, 10_000):
        candidate = path.with_name(f"{path.name}.damaged-{n}")
        if not os.path.lexists(candidate):
            return candidate
    raise OutputPathError(f"{path}: too many damaged copies beside it; remove some")


def finished_row(run_dir: Path, key: str) -> dict[str, Any] | None:
    """The row of a finished run in ``run_dir`` (see the module docstring), else None."""
    facts = read_row(run_dir, key)
    if facts is None:
        return None
    if facts.get("status") != STATUS_ERROR and not (run_dir / "summary.json").is_file():
        return None
    return facts


def repair_run_folder(run_dir: Path, key: str) -> str | None:
    """Makes ``run_dir`` ready for its run to be made again; says what was moved aside.

    A file or link in its place, or a ``row.json`` whose run has lost its summary, is moved to
    a ``.damaged-<n>`` name beside it (nothing is deleted). Call it only for a run that is
    not :func:`finished_row`.
    """
    try:
        mode = os.lstat(run_dir).st_mode
    except FileNotFoundError:
        return None
    if not stat.S_ISDIR(mode):
        aside = _aside(run_dir)
        os.replace(run_dir, aside)
        return f"{run_dir} was not a folder: moved to {aside.name}, the run is made again"
    row = run_dir / ROW_FILE
    if read_row(run_dir, key) is not None:  # a row whose summary is gone
        aside = _aside(row)
        os.replace(row, aside)
        return f"{run_dir} had a row but no summary.json: row moved to {aside.name}, run again"
    return None
