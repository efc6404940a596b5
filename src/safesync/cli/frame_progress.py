"""The progress of ``safesync animate``: frames written, with the rate and the ETA.

A ``progress(done, total)`` callback as :func:`safesync.visualization.video_writer.write_video`
takes it, in the style of :mod:`safesync.cli.progress`: a live tqdm bar on a terminal, one line
per 10 % otherwise (a log file, a batch job).
"""

from __future__ import annotations

import sys
import time
from typing import TextIO


class FrameProgress:
    """A progress bar on stderr over the frames of an animation.

    Args:
        label: What is written (the output file's name).
        stream: Where to write (stderr).
    """

    def __init__(self, label: str, stream: TextIO | None = None) -> None:
        self.label = label
        self.stream = sys.stderr if stream is None else stream
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._start = time.perf_counter()
        self._last_tenth = -1
        self._bar = None

    def __call__(self, done: int, total: int) -> None:
        if self.tty:
            if self._bar is None:
                from tqdm import tqdm

                self._bar = tqdm(
                    total=total, unit="frame", file=self.stream, desc=self.label,
                    mininterval=0.25, leave=True,
                )  # fmt: skip
            self._bar.update(done - self._bar.n)
            if done >= total:
                self.close()
            return
        tenth = int(10 * done / max(total, 1))
        if tenth == self._last_tenth:
            return
        self._last_tenth = tenth
        elapsed = time.perf_counter() - self._start
        rate = done / elapsed if elapsed > 0 else float("nan")
        eta = f", ETA {(total - done) / rate:.1f} s" if 0 < done < total and rate > 0 else ""
        self.stream.write(
            f"{self.label}: {10 * tenth:3d}% ({done} of {total} frames, {elapsed:.1f} s, "
            f"{rate:.1f} frames/s{eta})\n"
        )
        self.stream.flush()

    def close(self) -> None:
        """Ends the bar (also when the writing stopped early)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None
