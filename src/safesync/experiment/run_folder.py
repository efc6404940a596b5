"""A run folder, written so that nothing is half-written or silently overwritten.

Every file is written to a temporary name in the same folder and moved into place with
``os.replace`` (atomic on POSIX), so a reader never sees half a file, even if the run is killed.
An existing non-empty folder is never reused unless ``overwrite`` is asked for; the default
folder ``runs/<name>`` gets a numbered sibling (``runs/<name>-2``, ...) instead.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import yaml

from safesync.exceptions import InputError


def _atomic_write(path: Path, write: Callable[[io.BufferedWriter], None]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as handle:
            write(handle)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def write_text(path: Path, text: str) -> None:
    """Writes a text file atomically."""
    _atomic_write(path, lambda handle: handle.write(text.encode()))


def write_json(path: Path, data: object) -> None:
    """Writes JSON atomically (NaN and inf written as null)."""
    write_text(path, json.dumps(_finite(data), indent=2, sort_keys=False) + "\n")


def write_yaml(path: Path, data: object) -> None:
    """Writes YAML atomically."""
    write_text(path, yaml.safe_dump(_plain(data), sort_keys=False))


def write_npz(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """Writes an .npz archive atomically."""
    _atomic_write(path, lambda handle: np.savez(handle, **arrays))


def write_csv(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """Writes time series as CSV: one column per scalar, ``name[i]`` for vector components."""
    columns, header = [], []
    for name, array in arrays.items():
        if array.ndim == 1:
            columns.append(array)
            header.append(name)
        else:
            for i in range(array.shape[1]):
                columns.append(array[:, i])
                header.append(f"{name}[{i}]")
    buffer = io.StringIO()
    writer = csv.writer(buffer)
    writer.writerow(header)
    for row in zip(*columns, strict=True):
        writer.writerow([repr(float(x)) for x in row])
    write_text(path, buffer.getvalue())


def _plain(data: object) -> object:
    if isinstance(data, dict):
        return {str(k): _plain(v) for k, v in data.items()}
    if isinstance(data, list | tuple):
        return [_plain(v) for v in data]
    if isinstance(data, np.ndarray):
        return _plain(data.tolist())
    if isinstance(data, np.generic):
        return data.item()
    if isinstance(data, Path):
        return str(data)
    return data


def _finite(data: object) -> object:
    data = _plain(data)
    if isinstance(data, dict):
        return {k: _finite(v) for k, v in data.items()}
    if isinstance(data, list):
        return [_finite(v) for v in data]
    if isinstance(data, float) and not np.isfinite(data):
        return None
    return data


RUN_ARTIFACTS = (
    "config.resolved.yaml",
    "timeseries.npz",
    "timeseries.csv",
    "summary.json",
    "error.txt",
)
"""Files a run writes at the top of its folder (figures go to ``figures/*.png``)."""


def _remove_previous_artifacts(folder: Path) -> None:
    """Removes what an earlier run wrote (and only that), so nothing stale stays beside the new
    run's files; the user's own files in the folder are left alone."""
    for name in RUN_ARTIFACTS:
        (folder / name).unlink(missing_ok=True)
    figures = folder / "figures"
    if figures.is_dir():
        for png in figures.glob("*.png"):
            png.unlink()


def prepare_run_folder(path: Path, *, explicit: bool, overwrite: bool) -> Path:
    """Chooses and creates the run folder.

    Args:
        path: Requested folder.
        explicit: True when the user named it (``--out``); then an existing non-empty folder is
            an error unless ``overwrite``. Otherwise a numbered sibling is used.
        overwrite: Allow writing into an existing folder; what an earlier run wrote there
            (``RUN_ARTIFACTS`` and ``figures/*.png``) is removed first.

    Returns:
        The folder, created.

    Raises:
        InputError: The folder exists, is not empty, and overwriting was not asked for.
    """

    def busy(p: Path) -> bool:
        return p.exists() and (not p.is_dir() or any(p.iterdir()))

    if busy(path) and overwrite and path.is_dir():
        _remove_previous_artifacts(path)
    if busy(path) and not overwrite:
        if explicit:
            raise InputError(
                f"run folder {path} already exists and is not empty; choose another --out or "
                "pass --overwrite (output.overwrite: true)"
            )
        k = 2
        while busy(path.with_name(f"{path.name}-{k}")):
            k += 1
        path = path.with_name(f"{path.name}-{k}")
    path.mkdir(parents=True, exist_ok=True)
    return path
