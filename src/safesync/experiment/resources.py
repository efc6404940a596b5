"""The memory a run will need, estimated before anything large is allocated.

The rates, durations and sizes of a run have documented upper bounds (checked by the schema,
:mod:`safesync.setting_rules`); within them a long run can still need more memory than the
machine has. :func:`estimate_run_memory` adds up what the run allocates in proportion to its
length, with the robot's real sizes:

* the recorded series: (control steps + 1) x (values per step) x 8 B, preallocated;
* writing them: a copy of the series, plus the table the writer builds (about the same again);
* the delay line of the ideal loop: (T + 4 sample periods) x sample rate x (1 + 3 m) x 8 B.

:func:`check_run_memory` refuses a run whose estimate exceeds the memory available
(``MemAvailable`` of ``/proc/meminfo``), naming the estimate and the keys to change.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import NamedTuple

from safesync.exceptions import InputError

WRITE_FACTOR = 3.0
"""Peak memory of the series while they are written, in multiples of the recorder."""


class MemoryEstimate(NamedTuple):
    """What a run needs in proportion to its length.

    Attributes:
        control_steps: Control periods of the run (+1 sample at t = 0).
        values_per_step: Floats recorded per control period.
        series_bytes: The preallocated recorder [B].
        delay_line_bytes: The ideal loop's delay line [B].
        peak_bytes: Recorder x WRITE_FACTOR + delay line [B].
    """

    control_steps: int
    values_per_step: int
    series_bytes: int
    delay_line_bytes: int
    peak_bytes: int


def estimate_run_memory(
    control_steps: int,
    widths: dict[str, int | None],
    delay_s: float,
    sample_rate_hz: float,
    task_dimension: int,
) -> MemoryEstimate:
    """Estimates the memory of a run.

    Args:
        control_steps: Control periods (``SimulationSettings.control_steps``).
        widths: Recorded series and their widths
            (:func:`~safesync.simulation.closed_loop.series_widths`).
        delay_s: The delay T [s].
        sample_rate_hz: Human samples per second in the delay line [Hz].
        task_dimension: m.
    """
    values = sum(1 if width is None else int(width) for width in widths.values())
    series = (control_steps + 1) * values * 8
    line = int((delay_s + 4.0 / sample_rate_hz) * sample_rate_hz + 1) * (1 + 3 * task_dimension) * 8
    return MemoryEstimate(control_steps, values, series, line, int(series * WRITE_FACTOR) + line)


def available_memory_bytes() -> int | None:
    """``MemAvailable`` of ``/proc/meminfo`` [B], or None where unknown."""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def _gib(nbytes: float) -> str:
    return f"{nbytes / 2**30:.3g} GiB"


def check_run_memory(estimate: MemoryEstimate, available: int | None) -> None:
    """Refuses a run that needs more memory than is available.

    Raises:
        InputError: ``simulation.duration: the run needs about ... GiB ...`` (the assembly
            adds the file and line).
    """
    if available is None or estimate.peak_bytes <= available:
        return
    raise InputError(
        f"simulation.duration: the run needs about {_gib(estimate.peak_bytes)} of memory "
        f"({estimate.control_steps} control steps x {estimate.values_per_step} recorded values "
        f"x 8 B = {_gib(estimate.series_bytes)}, x{WRITE_FACTOR:g} while writing, plus "
        f"{_gib(estimate.delay_line_bytes)} of delay line), but {_gib(available)} is "
        "available; shorten simulation.duration or lower simulation.control_rate "
        f"(at most about {math.floor(estimate.control_steps * available / estimate.peak_bytes)} "
        "control steps fit)"
    )
