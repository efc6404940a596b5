"""The checks of the sweep grammar that every door shares: pure functions, no safesync import.

A sweep's values reach ``safesync sweep`` through several doors: the YAML ``sweep:`` section,
``--set sweep.grid.delay.T=[...]``, and the flags ``--grid``, ``--random``, ``--samples``,
``--seeds``, ``--workers``, ``--scheduler``. Each door calls the same function here, so one
input gets one answer whichever door it came through. Every function returns None when the
input is fine, else the problem as one line that names the value (the caller adds the key or
the flag, as its door spells it).

Limits:

* :data:`MAX_SWEEP_RUNS` runs in one sweep (grid points x random samples x seeds): above it a
  sweep is refused before any point is made (a 10^9-point grid used to end in a MemoryError or
  to hang while every point was built).
* Grid values are finite (NaN and inf have no JSON form, and no run uses them).
* ``--workers`` is a whole number >= 1; a scheduler address is ``local`` or
  ``[scheme://]host:port`` with a port in 1..65535.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence

#: Most runs one sweep may hold: its table (about 60 columns of 8 bytes a row, in Arrow and
#: again in pandas) stays below ~10 GB, and at 0.1 s a run it already takes 6 days on 2 cores.
MAX_SWEEP_RUNS = 10_000_000

#: Schemes of a Dask scheduler address.
SCHEDULER_SCHEMES = ("tcp", "tls", "ws", "wss", "ucx")

_ADDRESS = re.compile(r"(?:(?P<scheme>[A-Za-z]+)://)?(?P<host>\[[0-9A-Fa-f:.]+\]|[^\s:/\[\]]+)"
                      r"(?::(?P<port>[^/]*))?/?")  # fmt: skip


def _number_text(value: float) -> str:
    return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")


def grid_value_problem(value: object) -> str | None:
    """A grid value that no run can take: a non-finite number, at any depth of a list or
    mapping (``bounds.robot: [[1, .nan]]``). None when fine."""
    if isinstance(value, bool):
        return None
    if isinstance(value, float) and not math.isfinite(value):
        return f"must be a finite number, got {_number_text(value)}"
    if isinstance(value, Mapping):
        for key, item in value.items():
            problem = grid_value_problem(item)
            if problem is not None:
                return f"{key}: {problem}"
    elif isinstance(value, list | tuple):
        for index, item in enumerate(value):
            problem = grid_value_problem(item)
            if problem is not None:
                return f"[{index}]: {problem}" if isinstance(item, list | tuple) else problem
    return None


def grid_values_problems(key: str, values: Sequence[object]) -> list[str]:
    """``key[i]: problem`` for every value of one grid key that :func:`grid_value_problem`
    refuses, and ``key: ...`` for an empty list."""
    if not values:
        return [f"{key}: expected a non-empty list of values, got an empty list"]
    problems = []
    for index, value in enumerate(values):
        problem = grid_value_problem(value)
        if problem is not None:
            problems.append(f"{key}[{index}]: {problem}")
    return problems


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
    """Runs of a sweep: the product of the grid lengths, times the samples, times the seeds
    (computed, never expanded)."""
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
    factors = [f"grid {key} {length}" for key, length in grid_lengths.items()]
    if samples is not None:
        factors.append(f"samples {samples}")
    factors.append(f"seeds {seed_count(seeds)}")
    return (
        f"{total:.3g} runs ({' x '.join(factors)}) is more than the {limit:.0e} runs one sweep may "
        f"hold; split it into several sweeps, or draw fewer --samples"
    ).replace("e+0", "e+")


def linspace_problem(start: object, stop: object, num: object, limit: int = MAX_SWEEP_RUNS) -> str | None:
    """``{start, stop, num}`` that cannot be a grid: non-finite ends, ``num`` not a whole number
    in 1..``limit`` (checked before any value is made)."""
    for name, end in (("start", start), ("stop", stop)):
        if isinstance(end, bool) or not isinstance(end, int | float):
            return f"{name}: expected a number, got {end!r}"
        if not math.isfinite(end):
            return f"{name}: must be a finite number, got {_number_text(float(end))}"
    if isinstance(num, bool) or not isinstance(num, int) or num < 1:
        return f"num: must be a whole number >= 1, got {num!r}"
    if num > limit:
        return f"num: {num:.3g} values is more than the {limit:.0e} runs one sweep may hold".replace(
            "e+0", "e+"
        )
    return None


def worker_count_problem(workers: object) -> str | None:
    """``--workers``: None (all cores) or a whole number >= 1."""
    if workers is None:
        return None
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        return f"must be a whole number >= 1 (or left out: all cores), got {workers!r}"
    return None


def scheduler_address_problem(address: object) -> str | None:
    """``--scheduler``: ``local`` or ``[scheme://]host:port`` (scheme one of
    :data:`SCHEDULER_SCHEMES`, port 1..65535)."""
    if address is None or address == "local":
        return None
    example = "e.g. tcp://127.0.0.1:8786, or local"
    if not isinstance(address, str) or not address.strip():
        return f"expected local or a scheduler address ({example}), got {address!r}"
    match = _ADDRESS.fullmatch(address.strip())
    if match is None:
        return f"{address!r} is not a scheduler address ({example})"
    scheme, port = match.group("scheme"), match.group("port")
    if scheme is not None and scheme.lower() not in SCHEDULER_SCHEMES:
        return (
            f"{address!r}: unknown scheme {scheme!r}, expected one of "
            f"{', '.join(SCHEDULER_SCHEMES)} ({example})"
        )
    if port is None or port == "":
        return f"{address!r} has no port ({example})"
    if not port.isdigit() or not 1 <= int(port) <= 65535:
        return f"{address!r}: the port must be a number in 1..65535, got {port!r} ({example})"
    return None
