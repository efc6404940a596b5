"""Where numba keeps safesync's compiled functions: one folder per version of the sources.

numba's on-disk cache (``cache=True``) decides whether a compiled function is still valid from
the time stamp and size of *its own* source file. The machine code of a compiled function also
holds every compiled function it calls and every module constant it reads, from other files:
the safety check compiles in the speed prediction of :mod:`safesync.safety.margin_prediction`,
the control tick compiles in the whole controller step. After an edit of such another file,
numba would load the old machine code and silently run the old law.

So safesync's compiled functions are cached under a folder named by a digest of all of
safesync's Python sources (:func:`source_digest`): an edit anywhere in the package starts a
fresh cache, unchanged sources reuse theirs (across processes, pool workers and runs). The
folder is made at ``import safesync`` (:func:`use_source_keyed_cache`), in
``$SAFESYNC_CACHE_DIR``, else in ``$NUMBA_CACHE_DIR`` if the user set one, else in
``$XDG_CACHE_HOME/safesync`` (``~/.cache/safesync``). The newest :data:`FOLDERS_KEPT` folders
are kept; older ones are removed once unused for :data:`UNUSED_DAYS_BEFORE_REMOVAL` days. Where
no such folder can be made (a read-only home), numba's own cache is left as it is.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import shutil
import sys
import time
from pathlib import Path

FOLDER_PREFIX = "safesync-src-"
"""Name prefix of a cache folder; the rest is the first 16 hex digits of the sources' digest."""

FOLDERS_KEPT = 4
"""Cache folders always kept (the most recently used), for several checkouts or versions."""

UNUSED_DAYS_BEFORE_REMOVAL = 7.0
"""A folder beyond the newest :data:`FOLDERS_KEPT` is removed once unused this long [days]
(never sooner: a long sweep of an older version may still be compiling into it)."""

PACKAGE_DIR = Path(__file__).resolve().parent


def source_digest(package_dir: Path = PACKAGE_DIR) -> str:
    """SHA-256 (hex) of every ``*.py`` file under ``package_dir``: relative paths and contents,
    in sorted order, so a file added, removed, renamed or edited changes it."""
    digest = hashlib.sha256()
    for path in sorted(package_dir.rglob("*.py")):
        if "__pycache__" in path.parts:
            continue
        digest.update(path.relative_to(package_dir).as_posix().encode())
        digest.update(b"\0")
        digest.update(path.read_bytes())
        digest.update(b"\0")
    return digest.hexdigest()


def cache_base(environ: os._Environ | dict[str, str] = os.environ) -> Path:
    """The folder that holds the cache folders (see the module docstring for the order).

    A ``NUMBA_CACHE_DIR`` that names a cache folder (set by :func:`use_source_keyed_cache` in a
    parent process) stands for its parent folder.
    """
    if environ.get("SAFESYNC_CACHE_DIR"):
        return Path(environ["SAFESYNC_CACHE_DIR"])
    numba_dir = environ.get("NUMBA_CACHE_DIR")
    if numba_dir:
        path = Path(numba_dir)
        return path.parent if path.name.startswith(FOLDER_PREFIX) else path
    xdg = environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(xdg) / "safesync"


def use_source_keyed_cache(package_dir: Path = PACKAGE_DIR) -> Path | None:
    """Points numba's cache at the folder of these sources (made if missing), removes the old
    cache folders (see :data:`UNUSED_DAYS_BEFORE_REMOVAL`), and returns the folder (None when
    it cannot be made: numba's own cache is then used)."""
    base = cache_base()
    folder = base / f"{FOLDER_PREFIX}{source_digest(package_dir)[:16]}"
    try:
        folder.mkdir(parents=True, exist_ok=True)
        os.utime(folder)  # marks it the most recently used
    except OSError:
        return None
    os.environ["NUMBA_CACHE_DIR"] = str(folder)
    numba_config = sys.modules.get("numba.core.config")
    if numba_config is not None:  # numba has read its environment already
        vars(numba_config)["CACHE_DIR"] = str(folder)  # the module's attributes (untyped: numba)

    _remove_old_folders(base, keep=folder)
    return folder


def _remove_old_folders(base: Path, keep: Path) -> None:
    try:
        folders = [p for p in base.iterdir() if p.name.startswith(FOLDER_PREFIX) and p != keep]
        folders.sort(key=lambda p: p.stat().st_mtime, reverse=True)
    except OSError:
        return
    unused_since = time.time() - UNUSED_DAYS_BEFORE_REMOVAL * 86400.0
    for old in folders[FOLDERS_KEPT - 1 :]:
        with contextlib.suppress(OSError):
            if old.stat().st_mtime < unused_since:
                shutil.rmtree(old, ignore_errors=True)
