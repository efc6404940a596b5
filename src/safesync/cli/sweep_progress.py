"""One progress bar for a whole sweep: runs done, failed and running, with the ETA.

A ``progress(counts)`` callback as :func:`safesync.sweep.runner.run_sweep` takes it (tqdm on a
terminal, one line per 10 % otherwise), in the style of :mod:`safesync.cli.progress`.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO


class SweepProgress:
    """A progress bar on stderr over the runs of a sweep.

    Args:
        stream: Where to write (stderr).
    """

    def __init__(self, stream: TextIO | None = None) -> None:
        self.stream = sys.stderr if stream is None else stream
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._start = time.perf_counter()
        self._last_tenth = -1
        self._bar = None

    def __call__(self, counts) -> None:
        """Shows :class:`~safesync.sweep.runner.SweepCounts` (called once per finished run and
        once at the start)."""
        text = f"done={counts.done} failed={counts.failed} running={counts.running}"
        if self.tty:
            if self._bar is None:
                from tqdm import tqdm

                self._bar = tqdm(
                    total=counts.total, initial=counts.done, unit="run", file=self.stream,
                    dynamic_ncols=True, desc="sweep",
                )  # fmt: skip
            self._bar.set_postfix_str(text, refresh=False)
            self._bar.update(counts.done - self._bar.n)
            return
        tenth = 10 * counts.done // max(counts.total, 1)
        if tenth == self._last_tenth and counts.done < counts.total:
            return
        self._last_tenth = tenth
        elapsed = time.perf_counter() - self._start
        made = counts.done - counts.resumed
        eta = f"{elapsed / made * (counts.total - counts.done):.1f} s" if made else "?"
        self.stream.write(
            f"sweep {counts.done}/{counts.total} ({text}), {elapsed:.1f} s, ETA {eta}\n"
        )
        self.stream.flush()

    def close(self) -> None:
        """Ends the bar."""
        if self._bar is not None:
            self._bar.close()
