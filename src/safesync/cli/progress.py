"""The progress bar of long commands (tqdm on stderr, with rate and ETA).

:class:`ProgressBar` is a ``progress(step, total)`` callback as the closed loops take it. On a
terminal it is a live tqdm bar over the simulated time; when stderr is not a terminal (a log file,
a batch job) it writes one line per 10 % with the elapsed time and the ETA instead of carriage
returns.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO


class ProgressBar:
    """A progress callback over control steps, shown in simulated seconds.

    Args:
        label: What is running (the experiment name).
        control_dt: Control period [s], to show the simulated time rather than step counts.
        stream: Where to write (stderr).
    """

    def __init__(self, label: str, control_dt: float = 0.01, stream: TextIO | None = None) -> None:
        self.label = label
        self.control_dt = control_dt
        self.stream = sys.stderr if stream is None else stream
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._bar = None
        self._done = 0
        self._last_tenth = -1
        self._start: float | None = None

    def __call__(self, step: int, total: int) -> None:
        if self._start is None:  # the clock starts with the simulation, not at construction
            self._start = time.perf_counter()
        if self.tty:
            self._tty(step, total)
        else:
            self._lines(step, total)

    def _tty(self, step: int, total: int) -> None:
        if self._bar is None:
            from tqdm import tqdm

            self._bar = tqdm(
                total=round(total * self.control_dt, 6),
                desc=f"{self.label}: simulating",
                unit=" s sim",
                unit_scale=False,
                file=self.stream,
                mininterval=0.25,
                bar_format="{desc} {percentage:3.0f}%|{bar}| {n:.1f}/{total:.1f} s sim "
                "[{elapsed}<{remaining}, {rate_fmt}]",
                leave=True,
            )
        if step > self._done:
            simulated = min(step, total) * self.control_dt  # no float drift past the total
            self._bar.update(min(simulated, self._bar.total) - self._bar.n)
            self._done = step
        if step >= total:
            self.close()

    def _lines(self, step: int, total: int) -> None:
        tenth = int(10 * step / max(total, 1))
        if tenth == self._last_tenth:
            return
        self._last_tenth = tenth
        start = time.perf_counter() if self._start is None else self._start  # set by __call__
        elapsed = time.perf_counter() - start

        eta = elapsed * (total - step) / step if step > 0 else float("nan")
        eta_text = f", ETA {eta:.1f} s" if step < total and step > 0 else ""
        self.stream.write(
            f"{self.label}: simulating {10 * tenth:3d}% ({step * self.control_dt:.1f} of "
            f"{total * self.control_dt:.1f} s simulated, {elapsed:.1f} s elapsed{eta_text})\n"
        )
        self.stream.flush()

    def close(self) -> None:
        """Ends the bar (also when the run stopped early)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None
