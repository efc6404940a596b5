"""The output file of ``safesync animate``: checked before the work, written whole or not at all.

:func:`check_output_file` refuses, in a millisecond and before the run is read, an output that
cannot be a file: an existing folder, a path under a file, a folder that cannot be written.
:func:`replaced_at_end` gives the writer a temporary file beside the output (same folder, so
the rename is atomic) and moves it into place only when the writer finished; on any exception
(a full disk, an interrupted write: SIGINT, SIGTERM, SIGHUP) the temporary file is removed and
an existing output is left as it was. No half-written animation is ever visible under the
output's name.
"""

from __future__ import annotations

import contextlib
import errno
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

from safesync.exceptions import OutputPathError, OutputWriteError
from safesync.results.run_folder import check_creatable_below, current_umask


def check_output_file(path: Path, option: str = "--out") -> None:
    """Refuses an output path that cannot be written as a file, creating nothing.

    Args:
        path: The output file.
        option: The option that named it (for the message).

    Raises:
        OutputPathError: ``path`` is a folder, lies under a file, is a broken symbolic link's
            target folder, or its deepest existing folder is not writable.
    """
    if path.is_dir():
        raise OutputPathError(
            f"{option} {path} is a folder; give a file name, e.g. {path / 'animation.gif'}"
        )
    check_creatable_below(path, path.parent, f"{option} {path}")


def _describe(error: OSError) -> str:
    if error.errno == errno.ENOSPC:
        return "no space left on the device"
    if error.errno == errno.EFBIG:
        return "file too large (file-size limit reached)"
    return error.strerror or str(error)


@contextlib.contextmanager
def replaced_at_end(path: Path) -> Iterator[Path]:
    """A temporary file beside ``path``, renamed to ``path`` when the block ends normally.

    The temporary file is ``.<name>.<random><suffix>`` in the output's folder (created when
    missing), with the umask's permissions; the block writes it by name (a GIF stream, an
    ffmpeg process). On leaving the block by an exception it is deleted and the exception goes
    on; an ``OSError`` becomes :class:`~safesync.exceptions.OutputWriteError` naming the file.

    Raises:
        OutputWriteError: The folder or the file could not be written (disk full, ...).
    """
    tmp: str | None = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix, dir=path.parent)
        os.close(fd)
        os.chmod(tmp, 0o666 & ~current_umask())
        yield Path(tmp)
        with open(tmp, "rb+") as handle:
            os.fsync(handle.fileno())
        os.replace(tmp, path)
        tmp = None
    except OSError as error:
        raise OutputWriteError(f"cannot write {path}: {_describe(error)}") from error
    finally:
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
