"""The rules of the sweep grammar that every door shares: pure functions, no safesync import.

A sweep's values reach ``safesync sweep`` through several doors: the YAML ``sweep:`` section,
``--set sweep.grid.delay.T=[...]``, the flags ``--grid``, ``--random``, ``--samples``,
``--seeds``, ``--workers``, ``--scheduler``, and the Python API (``SweepSpec``, ``run_sweep``).
Each door calls the same function here, so one input gets one answer whichever door it came
through. Every function returns None when the input is fine, else the problem as one line that
names the value (the caller adds the key or the flag, as its door spells it, and the file and
line when there is one).

The module sits below the settings (it imports nothing of safesync), so the experiment schema,
the sweep command and the sweep runner can all call it.

Limits:

* :data:`MAX_SWEEP_RUNS` runs in one sweep (grid points x random samples x seeds), checked from
  the factors before any point is made: a 10^9-point grid used to end in a MemoryError or to
  hang while every point was built.
* Grid values and distribution ends are finite numbers wherever they are numbers (NaN and inf
  have no JSON form, no run takes them, and a NaN end makes every draw NaN).
* ``workers`` is a whole number >= 1 (or None: all cores); ``threads`` a whole number >= 1; a
  scheduler address is ``local`` or ``[scheme://]host:port`` with a port in 1..65535.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from typing import TypeGuard

#: Most runs one sweep may hold. Its results table holds about 1 kB a row (some 60 columns of
#: 8 bytes, in Arrow and again in pandas, plus the row files read back), so 10^6 rows need about
#: 1 GB at the end; at 0.1 s a run, 10^6 runs already take more than half a day on 2 cores.
MAX_SWEEP_RUNS = 1_000_000

#: Schemes of a Dask scheduler address.
SCHEDULER_SCHEMES = ("tcp", "tls", "ws", "wss", "ucx", "inproc")

_ADDRESS = re.compile(
    r"(?:(?P<scheme>[A-Za-z][A-Za-z0-9+.-]*)://)?"
    r"(?P<host>\[[0-9A-Fa-f:.]+\]|[^\s:/\[\]]+)"
    r"(?::(?P<port>[^/]*))?/?"
)
_EXAMPLE_ADDRESS = "e.g. tcp://127.0.0.1:8786, or local"


def _number_text(value: float) -> str:
    return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")


def _shown(value: float) -> str:
    """``25`` for an integral number, else ``repr(float(value))`` (as the schema shows them)."""
    return (
        str(int(value)) if float(value).is_integer() and abs(value) < 1e15 else repr(float(value))
    )


def _count_text(count: int) -> str:
    """``1,000,000,000`` (digits grouped: the size is read at a glance)."""
    return f"{count:,}"


def _is_number(value: object) -> TypeGuard[int | float]:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _end_problem(name: str, end: object) -> str | None:
    """An end of a range that is not a finite number."""
    if not _is_number(end):
        return f"{name}: expected a number, got {end!r}"
    if not math.isfinite(end):
        return f"{name}: must be a finite number, got {_number_text(float(end))}"
    return None


def _value_problem(value: object) -> tuple[str, str] | None:
    """(where inside ``value``, what) of its first non-finite number; None when there is none."""
    if isinstance(value, float) and not math.isfinite(value):
        return "", f"must be a finite number, got {_number_text(value)}"
    items = (
        ((f".{key}", item) for key, item in value.items())
        if isinstance(value, Mapping)
        else ((f"[{i}]", item) for i, item in enumerate(value))
        if isinstance(value, list | tuple)
        else ()
    )
    for where, item in items:
        found = _value_problem(item)
        if found is not None:
            return where + found[0], found[1]
    return None


def grid_value_problem(value: object) -> str | None:
    """A grid value no run can take: a non-finite number, at any depth of a list or mapping
    (``bounds.robot: [[1, .nan]]``). None when fine (other types are the key's own business:
    the point's config check names them)."""
    found = _value_problem(value)
    if found is None:
        return None
    where, what = found
    return f"{where.lstrip('.')}: {what}" if where else what


def grid_values_problems(values: Sequence[object]) -> list[str]:
    """``[i]: problem`` for every value of one grid key that :func:`grid_value_problem`
    refuses (``[2][1]: ...`` inside a list value); one problem for an empty list."""
    if len(values) == 0:
        return ["expected a non-empty list of values, got an empty list"]
    problems = []
    for index, value in enumerate(values):
        found = _value_problem(value)
        if found is not None:
            problems.append(f"[{index}]{found[0]}: {found[1]}")
    return problems


def linspace_problem(
    start: object, stop: object, num: object, limit: int = MAX_SWEEP_RUNS
) -> str | None:
    """``{start, stop, num}`` that cannot be a grid: ends that are not finite numbers, ``num``
    not a whole number in 1..``limit``. Checked before any value is made."""
    problem = _end_problem("start", start) or _end_problem("stop", stop)
    if problem is not None:
        return problem
    if isinstance(num, bool) or not isinstance(num, int) or num < 1:
        return f"num: must be a whole number >= 1, got {num!r}"
    if num > limit:
        return (
            f"num: {_count_text(num)} values is more than the {_count_text(limit)} runs one "
            "sweep may hold"
        )
    if _is_number(start) and _is_number(stop) and not math.isfinite((stop - start) * (num - 1)):
        # the values are start + (stop - start) * i / (num - 1): this product must be finite
        return (
            f"start {_shown(start)} and stop {_shown(stop)} are too far apart: the values overflow"
        )
    return None


def distribution_problem(low: object, high: object, log: bool) -> str | None:
    """A random key's ``low``/``high``: finite numbers, ``high > low``, ``low > 0`` if ``log``."""
    problem = _end_problem("low", low) or _end_problem("high", high)
    if problem is not None or not (_is_number(low) and _is_number(high)):
        return problem
    if not high > low:
        return f"high must be > low, got low {_shown(low)}, high {_shown(high)}"
    if log and not low > 0:
        return f"a log-uniform range needs low > 0, got {_shown(low)}"
    return None


def seed_count(seeds: int | Sequence[int] | None) -> int:
    """How many seeds each point runs with (a count K, a list, or None: the experiment's)."""
    if seeds is None:
        return 1
    if isinstance(seeds, int):
        return seeds
    return len(seeds)


def run_count(
    grid_lengths: Mapping[str, int], samples: int | None, seeds: int | Sequence[int] | None
) -> int:
    """Points of a sweep: the product of the grid lengths, times the samples, times the seeds
    (computed from the factors, never expanded)."""
    return math.prod(grid_lengths.values()) * (samples or 1) * seed_count(seeds)


def count_problem(
    grid_lengths: Mapping[str, int],
    samples: int | None,
    seeds: int | Sequence[int] | None,
    limit: int = MAX_SWEEP_RUNS,
) -> str | None:
    """A sweep of more than ``limit`` runs, with the factors that make it; None when fine.

    Args:
        grid_lengths: Grid key -> how many values it takes (``num`` of a linspace).
        samples: Random draws (None: no random keys).
        seeds: ``sweep.seeds`` (a count, a list, or None).
        limit: Most runs allowed.
    """
    total = run_count(grid_lengths, samples, seeds)
    if total <= limit:
        return None
    factors = [f"grid {key} {_count_text(length)}" for key, length in grid_lengths.items()]
    if samples is not None:
        factors.append(f"samples {_count_text(samples)}")
    factors.append(f"seeds {_count_text(seed_count(seeds))}")
    return (
        f"{_count_text(total)} runs ({' x '.join(factors)}) is more than the "
        f"{_count_text(limit)} runs one sweep may hold; split it into several sweeps"
    )


def worker_count_problem(workers: object) -> str | None:
    """``--workers``: None (all cores) or a whole number >= 1."""
    if workers is None:
        return None
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        return f"must be a whole number >= 1 (or left out: all cores), got {workers!r}"
    return None


def thread_count_problem(threads: object) -> str | None:
    """``--threads``: a whole number >= 1."""
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        return f"must be a whole number >= 1, got {threads!r}"
    return None


def scheduler_address_problem(address: object) -> str | None:
    """``--scheduler``: None, ``local`` or ``[scheme://]host:port`` (scheme one of
    :data:`SCHEDULER_SCHEMES`, port 1..65535)."""
    if address is None or address == "local":
        return None
    if not isinstance(address, str) or not address.strip():
        return f"expected local or a scheduler address ({_EXAMPLE_ADDRESS}), got {address!r}"
    match = _ADDRESS.fullmatch(address.strip())
    if match is None:
        return f"{address!r} is not a scheduler address ({_EXAMPLE_ADDRESS})"
    scheme, port = match.group("scheme"), match.group("port")
    if scheme is not None and scheme.lower() not in SCHEDULER_SCHEMES:
        return (
            f"{address!r}: unknown scheme {scheme!r}, expected one of "
            f"{', '.join(SCHEDULER_SCHEMES)} ({_EXAMPLE_ADDRESS})"
        )
    if scheme is not None and scheme.lower() == "inproc":
        return None  # an in-process address has no port
    if not port:
        return f"{address!r} has no port ({_EXAMPLE_ADDRESS})"
    if not port.isdigit() or not 1 <= int(port) <= 65535:
        return (
            f"{address!r}: the port must be a number in 1..65535, got {port!r} ({_EXAMPLE_ADDRESS})"
        )
    return None
