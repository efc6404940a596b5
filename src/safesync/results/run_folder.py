"""A run folder that belongs to its run: claimed, locked, listed, written atomically.

* **Atomic files.** Every file is written to a temporary name in its own folder and moved into
  place with ``os.replace`` (atomic on POSIX), so a reader never sees half a file, even if the
  run is killed. Files get the mode ``0o666 & ~umask`` (0644 under the usual umask 022), like
  any file the user's shell would create, instead of the 0600 of a temporary file.
* **Manifest.** ``manifest.json`` lists every file and folder the run created, each entry
  written *before* the file itself, so even a killed run leaves a complete list.
  ``--overwrite`` removes only what the previous run's manifest lists (regular files, and
  folders it created once they are empty), never a user's own file, never through a symbolic
  link.
* **Lock.** ``.safesync.lock`` holds the pid, host and process start time of the run that
  owns the folder; it is created atomically (``os.link`` of a complete file, which fails if the
  lock exists). A folder held by a live run is refused, with or without ``--overwrite``; a lock
  whose process is gone (or whose pid now belongs to another process) is stale and taken over.
* **Default names claimed atomically.** ``runs/<name>``, ``runs/<name>-2``, ... are claimed
  with ``mkdir`` without ``exist_ok``, so concurrent runs never share a folder.
* **Errors.** An unusable output path (a file, a path under a file, an unwritable or read-only
  folder, a held folder) is an :class:`~safesync.exceptions.OutputPathError` naming the path;
  a failed write (disk full, file-size limit) is an
  :class:`~safesync.exceptions.OutputWriteError` naming the file.
"""

from __future__ import annotations

import contextlib
import csv
import errno
import io
import json
import os
import socket
import stat
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import NamedTuple

import numpy as np
import yaml

from safesync.exceptions import OutputPathError, OutputWriteError

MANIFEST_NAME = "manifest.json"
"""The list of what the run created, relative to the run folder."""

LOCK_NAME = ".safesync.lock"
"""The lock file of the run that holds the folder."""

FIGURES_DIR = "figures"
"""The sub-folder of the figures."""

_FILE_MODE = 0o666


# --------------------------------------------------------------------------- atomic files


def current_umask() -> int:
    """The process umask, read without changing it where the OS allows (Linux ``/proc``)."""
    with contextlib.suppress(OSError, ValueError):
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _describe(error: OSError) -> str:
    if error.errno == errno.ENOSPC:
        return "no space left on the device"
    if error.errno == errno.EFBIG:
        return "file too large (file-size limit reached)"
    return error.strerror or str(error)


def _atomic_write(path: Path, write: Callable[[io.BufferedWriter], object]) -> None:
    """Writes ``path`` through ``write(handle)`` atomically, with the umask's mode.

    Raises:
        OutputWriteError: The file could not be written (naming it); nothing is left behind.
    """
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        with os.fdopen(fd, "wb") as handle:
            os.fchmod(handle.fileno(), _FILE_MODE & ~current_umask())
            write(handle)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        _discard(tmp)
        raise OutputWriteError(f"cannot write {path}: {_describe(exc)}") from exc
    except BaseException:
        _discard(tmp)
        raise


def _discard(tmp: str | None) -> None:
    if tmp is not None:
        with contextlib.suppress(OSError):
            os.unlink(tmp)


def write_bytes(path: Path, data: bytes) -> None:
    """Writes a binary file atomically."""
    _atomic_write(path, lambda handle: handle.write(data))


def write_text(path: Path, text: str) -> None:
    """Writes a text file atomically."""
    _atomic_write(path, lambda handle: handle.write(text.encode()))


def json_text(data: object) -> str:
    """JSON of plain data with NaN and inf written as null (JSON has no non-finite numbers)."""
    return json.dumps(_finite(data), indent=2, sort_keys=False, allow_nan=False) + "\n"


def write_json(path: Path, data: object) -> None:
    """Writes JSON atomically (NaN and inf written as null)."""
    write_text(path, json_text(data))


def write_yaml(path: Path, data: object) -> None:
    """Writes YAML atomically."""
    write_text(path, yaml.safe_dump(_plain(data), sort_keys=False))


def write_npz(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """Writes an .npz archive atomically."""
    _atomic_write(path, lambda handle: np.savez(handle, allow_pickle=True, **arrays))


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


# --------------------------------------------------------------------------- the lock


class LockHolder(NamedTuple):
    """Who holds a run folder.

    Attributes:
        pid: Process id.
        host: Host name (a lock from another host cannot be checked and counts as live).
        started: Start time of the process in clock ticks since boot (``/proc/<pid>/stat``
            field 22), which tells a reused pid from the holder; None where unknown.
    """

    pid: int
    host: str
    started: int | None

    def describe(self) -> str:
        """``pid 1234 on host``."""
        return f"pid {self.pid} on {self.host}"


def _process_start(pid: int) -> int | None:
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    # The command name (field 2) is parenthesized and may contain spaces.
    fields = text[text.rfind(")") + 2 :].split()
    try:
        return int(fields[19])
    except (IndexError, ValueError):
        return None


def this_process() -> LockHolder:
    """The holder record of the current process."""
    return LockHolder(os.getpid(), socket.gethostname(), _process_start(os.getpid()))


def holder_is_alive(holder: LockHolder) -> bool:
    """True unless the holder's process is known to be gone (or its pid reused)."""
    if holder.host != socket.gethostname():
        return True
    try:
        os.kill(holder.pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass
    started = _process_start(holder.pid)
    return holder.started is None or started is None or started == holder.started


def _read_holder(path: Path) -> LockHolder | None:
    """The holder recorded in a lock file; None when it is unreadable (a corrupt lock)."""
    try:
        data = json.loads(path.read_text())
        started = data.get("started")
        return LockHolder(
            int(data["pid"]), str(data["host"]), None if started is None else int(started)
        )
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None


def _acquire_lock(folder: Path) -> Path:
    """Creates ``folder/.safesync.lock`` for this process; takes over a stale lock.

    Raises:
        OutputPathError: A live run holds the folder, or the lock cannot be created.
    """
    lock = folder / LOCK_NAME
    me = this_process()
    record = json.dumps({"pid": me.pid, "host": me.host, "started": me.started}) + "\n"
    for _ in range(5):
        tmp = None
        try:
            fd, tmp = tempfile.mkstemp(prefix=".safesync.lock.", suffix=".tmp", dir=folder)
            with os.fdopen(fd, "w") as handle:
                handle.write(record)
            os.link(tmp, lock)  # atomic: fails if the lock exists; the content is complete
            return lock
        except FileExistsError:
            pass
        except OSError as exc:
            raise OutputPathError(f"cannot lock run folder {folder}: {_describe(exc)}") from exc
        finally:
            _discard(tmp)
        holder = _read_holder(lock)
        if holder is not None and holder_is_alive(holder):
            raise OutputPathError(
                f"run folder {folder} is in use by a running experiment ({holder.describe()}, "
                f"lock {lock}); wait for it to finish or choose another --out"
            )
        _take_over_stale_lock(lock, holder)
    raise OutputPathError(f"cannot lock run folder {folder}: its lock {lock} keeps changing")


def _take_over_stale_lock(lock: Path, stale: LockHolder | None) -> None:
    """Moves a stale lock aside; puts it back if another run replaced it in the meantime."""
    aside = lock.with_name(f"{LOCK_NAME}.stale.{os.getpid()}")
    try:
        os.replace(lock, aside)
    except FileNotFoundError:
        return
    moved = _read_holder(aside)
    if moved != stale:  # another run took the stale lock over first: give its lock back
        with contextlib.suppress(OSError):
            os.link(aside, lock)
    with contextlib.suppress(OSError):
        os.unlink(aside)


# --------------------------------------------------------------------------- the folder


def _inside(folder: Path, relative: str) -> Path | None:
    """``folder/relative`` if every component below ``folder`` is a real (non-link) entry
    inside it; None for an absolute or ``..`` path or one that passes through a link."""
    parts = Path(relative).parts
    if not parts or Path(relative).is_absolute() or ".." in parts:
        return None
    path = folder
    for part in parts[:-1]:
        path = path / part
        try:
            if not stat.S_ISDIR(os.lstat(path).st_mode):
                return None
        except OSError:
            return None
    return path / parts[-1]


def _remove_listed(folder: Path) -> None:
    """Removes what the previous run's manifest lists: regular files (never a link, never
    through a link) and the folders it created, once empty."""
    try:
        data = json.loads((folder / MANIFEST_NAME).read_text())
        files = [str(f) for f in data.get("files", [])]
        folders = [str(d) for d in data.get("folders", [])]
    except (OSError, ValueError, AttributeError, TypeError):
        return
    for relative in files:
        path = _inside(folder, relative)
        if path is None:
            continue
        with contextlib.suppress(OSError):
            if stat.S_ISREG(os.lstat(path).st_mode):
                path.unlink()
    for relative in sorted(folders, key=lambda d: -len(Path(d).parts)):
        path = _inside(folder, relative)
        if path is None:
            continue
        with contextlib.suppress(OSError):
            if stat.S_ISDIR(os.lstat(path).st_mode):
                path.rmdir()  # only when empty: a user's own file keeps it
    with contextlib.suppress(OSError):
        (folder / MANIFEST_NAME).unlink()


def check_output_location(path: Path, what: str = "run folder") -> None:
    """Refuses an output folder that cannot be created or written, without creating anything.

    Checks that ``path`` is a folder or does not exist, that no component above it is a file,
    and that the deepest existing folder is writable. Cheap: call it before the expensive part
    of a run, so a bad ``--out`` is refused in a second.

    Args:
        path: The folder.
        what: What the folder is, in the message (``run folder``, ``sweep folder``).

    Raises:
        OutputPathError: Naming the path and the problem.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputPathError(f"{what} {path} is a file, not a folder; choose another --out")
    check_creatable_below(path, path, f"{what} {path}")


def check_creatable_below(path: Path, start: Path, label: str) -> None:
    """Refuses a path whose deepest existing folder, from ``start`` upwards, is missing, a file,
    a broken symbolic link or not writable; the one rule of every output safesync writes.

    Args:
        path: The output (file or folder) about to be made.
        start: Where to begin the walk upwards (``path`` for a folder, its parent for a file).
        label: How the message names the output, e.g. ``"run folder runs/x"``.

    Raises:
        OutputPathError: Naming ``label`` and the component that stops it.
    """
    existing = start
    while not existing.exists():
        if existing.is_symlink():
            raise OutputPathError(f"{label}: {existing} is a broken symbolic link")
        existing = existing.parent
    if not existing.is_dir():
        raise OutputPathError(f"{label} cannot be created: {existing} is a file, not a folder")
    if not os.access(existing, os.W_OK | os.X_OK):
        kind = "read-only" if _read_only_filesystem(existing) else "not writable"
        raise OutputPathError(f"{label} cannot be written: {existing} is {kind}")


def _read_only_filesystem(path: Path) -> bool:
    try:
        return bool(os.statvfs(path).f_flag & os.ST_RDONLY)
    except OSError:
        return False


def _fail(path: Path, exc: OSError) -> OutputPathError:
    return OutputPathError(f"run folder {path} cannot be created: {_describe(exc)}")


class RunFolder:
    """A claimed run folder: the lock, and the manifest of what this run created.

    Use :func:`claim_run_folder` to create one; :meth:`release` (or ``with``) removes the lock.
    Write through the ``write_*`` methods: each records its file in the manifest first.

    Attributes:
        path: The folder.
        files: Files this run created, relative to ``path``, in creation order.
        folders: Sub-folders this run created, relative to ``path``.
    """

    def __init__(self, path: Path, lock: Path) -> None:
        self.path = path
        self.lock = lock
        self.files: list[str] = []
        self.folders: list[str] = []

    def __enter__(self) -> RunFolder:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.release()

    def release(self) -> None:
        """Removes the lock (only if it is still this process's)."""
        holder = _read_holder(self.lock)
        if holder is not None and holder.pid == os.getpid():
            with contextlib.suppress(OSError):
                self.lock.unlink()

    def declare(self, relatives: Iterable[str]) -> None:
        """Adds files (relative paths) to the manifest before they are written."""
        new = [r for r in relatives if r not in self.files]
        for relative in new:
            parent = Path(relative).parent
            while parent != Path(".") and str(parent) not in self.folders:
                if not (self.path / parent).exists():
                    self.folders.append(str(parent))
                parent = parent.parent
        if new:
            self.files.extend(new)
            write_json(
                self.path / MANIFEST_NAME,
                {"files": self.files, "folders": self.folders, "lock": LOCK_NAME},
            )

    def write(self, relative: str, write: Callable[[io.BufferedWriter], object]) -> Path:
        """Declares and writes ``relative`` through ``write(handle)``; returns its path."""
        path = self.path / relative
        self.declare([relative])
        _atomic_write(path, write)
        return path

    def write_text(self, relative: str, text: str) -> Path:
        """Writes a text file of the run."""
        return self.write(relative, lambda handle: handle.write(text.encode()))

    def write_json(self, relative: str, data: object) -> Path:
        """Writes JSON (NaN and inf as null)."""
        return self.write_text(relative, json_text(data))

    def write_yaml(self, relative: str, data: object) -> Path:
        """Writes YAML."""
        return self.write_text(relative, yaml.safe_dump(_plain(data), sort_keys=False))

    def write_npz(self, relative: str, arrays: dict[str, np.ndarray]) -> Path:
        """Writes an .npz archive."""
        return self.write(relative, lambda handle: np.savez(handle, allow_pickle=True, **arrays))

    def write_csv(self, relative: str, arrays: dict[str, np.ndarray]) -> Path:
        """Writes time series as CSV (see :func:`write_csv`)."""
        path = self.path / relative
        self.declare([relative])
        write_csv(path, arrays)
        return path


def lock_folder(path: Path) -> RunFolder:
    """Locks an existing folder the way a run locks its own, without claiming its content (no
    manifest, nothing removed): a sweep holds its folder so. Release with ``with`` or
    :meth:`RunFolder.release`.

    Raises:
        OutputPathError: A live run or sweep holds the folder.
    """
    return RunFolder(path, _acquire_lock(path))


def claim_run_folder(path: Path, *, explicit: bool, overwrite: bool) -> RunFolder:
    """Claims the run folder: creates it, locks it, clears what an earlier run listed.

    Args:
        path: Requested folder.
        explicit: True when the user named it (``--out``, ``output.dir``): an existing
            non-empty folder is an error unless ``overwrite``. Otherwise the first free name of
            ``path``, ``path-2``, ``path-3``, ... is claimed with an atomic ``mkdir``.
        overwrite: Allow an existing non-empty folder; the files and folders its previous
            run's manifest lists are removed first (nothing else).

    Returns:
        The claimed folder (locked by this process).

    Raises:
        OutputPathError: The path cannot be used (a file, under a file, not writable, a
            ``figures`` symbolic link), a live run holds it, or it is not empty and
            overwriting was not asked for.
    """
    path = Path(path)
    check_output_location(path)
    if explicit:
        try:
            path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise _fail(path, exc) from exc
    else:
        path = _claim_free_name(path)
    lock = _acquire_lock(path)
    folder = RunFolder(path, lock)
    try:
        figures = path / FIGURES_DIR
        if figures.is_symlink() or (figures.exists() and not figures.is_dir()):
            raise OutputPathError(
                f"run folder {path}: {figures} is a symbolic link or a file; a run writes only "
                "inside its own folder: remove it or choose another --out"
            )
        others = [p for p in path.iterdir() if p.name != LOCK_NAME]
        if others and not overwrite:
            raise OutputPathError(
                f"run folder {path} already exists and is not empty; choose another --out or "
                "pass --overwrite (output.overwrite: true)"
            )
        if others:
            _remove_listed(path)
    except BaseException:
        folder.release()
        raise
    return folder


def _claim_free_name(path: Path) -> Path:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise _fail(path, exc) from exc
    for k in range(1, 100_000):
        candidate = path if k == 1 else path.with_name(f"{path.name}-{k}")
        try:
            candidate.mkdir()
            return candidate
        except FileExistsError:
            continue
        except OSError as exc:
            raise _fail(candidate, exc) from exc
    raise OutputPathError(f"no free run folder name {path}-N below 100000")
