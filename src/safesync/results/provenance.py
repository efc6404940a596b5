"""Where a run's numbers came from: versions, commit, time, command line, config hash.

:func:`provenance` is the ``provenance`` entry of ``summary.json``;
:func:`resolved_config_document` is what ``config.resolved.yaml`` holds: the validated config
with every default filled in, the output folder the run really used, and file paths relative to
the run folder where the two share a folder (absolute otherwise).
The config's hash is :func:`safesync.results.hashing.config_digest` (one rule for a run and a
sweep: files by content, the output section left out, so the same experiment gives the same hash
wherever it is run from and whatever folder it writes to).
"""

from __future__ import annotations

import datetime
import os
import platform
import subprocess
import sys
from collections.abc import Sequence
from functools import cache
from importlib import metadata
from pathlib import Path
from typing import Any

__all__ = ["git_commit", "provenance", "resolved_config_document"]


@cache
def git_commit() -> dict[str, object] | None:
    """The commit of the source checkout safesync runs from, or None for an installed package.

    Only a checkout in which the package's ``__init__.py`` is tracked counts (a wheel installed
    into a venv inside a checkout reports None, since its code need not match the checkout).

    Returns:
        ``{"commit": sha, "dirty": bool}`` (dirty: tracked files differ from the commit).
    """
    here = Path(__file__).resolve().parents[1] / "__init__.py"  # safesync/__init__.py

    def git(*args: str) -> str | None:
        try:
            done = subprocess.run(
                ["git", "-C", str(here.parent), *args],
                capture_output=True,
                text=True,
                timeout=5,
                check=False,
            )
        except (OSError, subprocess.SubprocessError):
            return None
        return done.stdout.strip() if done.returncode == 0 else None

    if git("ls-files", "--error-unmatch", here.name) is None:
        return None
    commit = git("rev-parse", "HEAD")
    if commit is None:
        return None
    status = git("status", "--porcelain", "--untracked-files=no")
    return {"commit": commit, "dirty": bool(status)}


def _version(distribution: str) -> str | None:
    try:
        return metadata.version(distribution)
    except metadata.PackageNotFoundError:
        return None


def provenance(
    config_sha256: str, started: datetime.datetime, argv: Sequence[str] | None = None
) -> dict[str, object]:
    """The ``provenance`` entry of ``summary.json``.

    Args:
        config_sha256: :func:`safesync.results.hashing.config_digest` of the run's config: the
            SHA-256 of what the run computes (files by content, output left out); its first 16
            hex digits are the run's key in a sweep.
        started: When the run started (UTC).
        argv: The command line (default ``sys.argv``).
    """
    import numpy as np
    import pinocchio as pin

    from safesync.version import __version__

    argv = list(sys.argv if argv is None else argv)
    if argv:
        argv[0] = Path(argv[0]).name
    return {
        "safesync": __version__,
        "pinocchio": pin.__version__,
        "numpy": np.__version__,
        "numba": _version("numba"),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "git": git_commit(),
        "started_utc": started.astimezone(datetime.UTC).isoformat(timespec="seconds"),
        "command_line": argv,
        "working_directory": os.getcwd(),
        "config_sha256": config_sha256,
    }


def _relative(path: Path, folder: Path) -> str:
    """``path`` relative to ``folder`` when they share a folder below the root, else absolute."""
    try:
        common = Path(os.path.commonpath([path, folder]))
    except ValueError:
        return str(path)
    if common == Path(common.anchor):
        return str(path)
    return os.path.relpath(path, folder)


def _relativize(value: Any, folder: Path) -> Any:
    if isinstance(value, dict):
        return {key: _relativize(item, folder) for key, item in value.items()}
    if isinstance(value, list):
        return [_relativize(item, folder) for item in value]
    if isinstance(value, str) and os.path.isabs(value) and Path(value).is_file():
        return _relative(Path(value), folder)
    return value


def resolved_config_document(document: dict[str, Any], folder: Path) -> dict[str, Any]:
    """What ``config.resolved.yaml`` holds for a run written to ``folder``.

    Args:
        document: :meth:`ExperimentConfig.to_dict` output (absolute file paths, defaults
            filled in).
        folder: The run folder the run really writes to.

    Returns:
        The document with every absolute path of an existing file made relative to ``folder``
        (when they share a folder; the loader resolves relative paths against the config
        file's folder, so the file loads back to the same experiment) and ``output.dir`` the
        absolute run folder.
    """
    folder = folder.resolve()
    resolved = {
        key: _relativize(value, folder) for key, value in document.items() if key != "output"
    }
    output = dict(document.get("output") or {})
    output["dir"] = str(folder)
    resolved["output"] = output
    return {key: resolved[key] for key in document}
