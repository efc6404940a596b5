"""From an experiment and its ``sweep:`` section to the list of runs (points) it stands for.

A point is one run: the swept values (grid and random keys, in the order the section gives
them), the seed, and the point's own validated :class:`ExperimentConfig` (the base experiment
with the swept values applied like ``--set`` and ``sweep: null``), keyed by the hash of that
config (:func:`safesync.results.hashing.config_hash`).

Order: the Cartesian product of the grid values (the first grid key varies slowest), times the
random draws (one generator seeded by ``random_seed``: draw i gives every random key a value, in
key order), times the seeds. The same section always gives the same points.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from safesync.exceptions import ConfigError
from safesync.results.hashing import config_hash
from safesync.settings import (
    ExperimentConfig,
    SweepConfig,
    SweepDistribution,
    experiment_from_dict,
)
from safesync.settings.sweep_rules import run_count


@dataclasses.dataclass(frozen=True, slots=True)
class SweepPoint:
    """One run of a sweep.

    Attributes:
        index: Position in the expansion order (0-based).
        values: Swept key path -> value, in the order of :attr:`SweepConfig.keys`.
        seed: The experiment ``seed`` of this run.
        config: The run's validated config (``sweep`` is None).
        key: :func:`~safesync.results.hashing.config_hash` of ``config`` (names its run folder).
    """

    index: int
    values: dict[str, Any]


    seed: int
    config: ExperimentConfig
    key: str


def draw(distribution: SweepDistribution, u: float) -> float:
    """The value at quantile u in [0, 1) of a uniform or log-uniform distribution."""
    low, high = distribution.low, distribution.high
    if distribution.log:
        return math.exp(math.log(low) + (math.log(high) - math.log(low)) * u)
    return low + (high - low) * u


def iter_values(sweep: SweepConfig, base_seed: int) -> Iterator[tuple[dict[str, Any], int]]:
    """The swept values and seed of every point, in the expansion order, one at a time (no
    config involved; nothing of the size of the sweep is held but the random draws, one
    float per sample and random key).

    Args:
        sweep: The validated section.
        base_seed: The experiment's ``seed`` (the first of ``seeds: K``).

    Yields:
        (values, seed) per point; values maps every swept key to its value.
    """
    grid_keys = list(sweep.grid)
    random_keys = list(sweep.random)
    draws = np.empty((1, 0))
    if sweep.random:  # row i: the quantiles of draw i, in key order (one generator, in order)
        generator = np.random.default_rng(sweep.random_seed)
        draws = generator.random((sweep.samples or 0, len(random_keys)))
    seeds = sweep.seed_values(base_seed)
    for combination in itertools.product(*(sweep.grid[k] for k in grid_keys)):
        grid_values = dict(zip(grid_keys, combination, strict=True))
        for quantiles in draws:
            random_values = {
                k: draw(sweep.random[k], float(u))
                for k, u in zip(random_keys, quantiles, strict=True)
            }
            values = {**grid_values, **random_values}
            for seed in seeds:
                yield values, int(values.get("seed", seed))


def expand_values(sweep: SweepConfig, base_seed: int) -> list[tuple[dict[str, Any], int]]:
    """:func:`iter_values` as a list."""
    return list(iter_values(sweep, base_seed))


def point_count(sweep: SweepConfig) -> int:
    """How many points ``sweep`` expands to (from its factors, nothing expanded)."""
    lengths = {key: len(values) for key, values in sweep.grid.items()}
    return run_count(lengths, sweep.samples if sweep.random else None, sweep.seeds)


def override_text(key: str, value: Any) -> str:
    """The ``--set`` text that applies a swept value (JSON is valid YAML flow syntax)."""
    return f"{key}={json.dumps(value, allow_nan=False)}"


def point_config(
    base_data: Mapping[str, Any],
    values: Mapping[str, Any],
    seed: int,
    source: str,
    base_dir: Path | None = None,
) -> ExperimentConfig:
    """The validated config of one point: ``base_data`` with the swept values applied.

    A swept file path (``human.path``, ``robot.file``) is resolved against ``base_dir``, the
    folder of the sweep's config file, as a ``--set`` path of ``safesync run`` is (None: the
    working directory, for a config that came from no file).

    Raises:
        ConfigError: The swept values make an invalid experiment (messages name the value).
    """
    data = dict(base_data)
    data["sweep"] = None
    data["seed"] = seed
    overrides = [override_text(k, v) for k, v in values.items() if k != "seed"]
    return experiment_from_dict(data, source, overrides=overrides, base_dir=base_dir)


@dataclasses.dataclass(frozen=True, slots=True)
class InvalidPoint:
    """A point whose values make an invalid experiment, found while a large sweep streams (the
    first :data:`CHECKED_POINTS` are checked before anything runs). It is a row of status
    ``error`` (kind ``ConfigError``), made without a run.

    Attributes:
        index: Position in the expansion order.
        values: Swept key path -> value.
        seed: The experiment ``seed``.
        key: A key made from the base experiment's key, the values and the seed.
        problems: What is wrong, one line per problem naming the point and the key.
    """

    index: int
    values: dict[str, Any]
    seed: int
    key: str
    problems: tuple[str, ...]


#: Points checked before a sweep runs: every problem among them is listed and nothing runs.
#: The points after them are checked as they stream to the workers (a 10^6-point grid used to
#: be checked whole first, about 4 ms a point: an hour before the first run).
CHECKED_POINTS = 1000


class _Expansion(NamedTuple):
    base_data: dict[str, Any]
    source: str
    base_dir: Path | None


def _expansion(base: ExperimentConfig) -> _Expansion:
    source = str(base.source_path) if base.source_path is not None else base.name
    base_dir = Path(base.source_path).parent if base.source_path is not None else None
    return _Expansion(base.to_dict(), source, base_dir)


def _problems(index: int, values: Mapping[str, Any], seed: int, exc: ConfigError) -> list[str]:
    described = ", ".join(f"{k}={v!r}" for k, v in values.items())
    return [
        f"sweep point {index} ({described}, seed {seed}): {problem.removeprefix('--set ')}"
        for problem in getattr(exc, "problems", [str(exc)])  # the swept value is the location
    ]


def iter_points(
    base: ExperimentConfig, sweep: SweepConfig | None = None, start: int = 0
) -> Iterator[SweepPoint | InvalidPoint]:
    """The points of a sweep from ``start`` on, each validated as it is made; a point whose
    values make an invalid experiment is an :class:`InvalidPoint`."""
    sweep = (base.sweep or SweepConfig()) if sweep is None else sweep
    made = _expansion(base)
    base_key = None
    values_seeds = itertools.islice(iter_values(sweep, base.seed), start, None)
    for index, (values, seed) in enumerate(values_seeds, start):
        try:
            config = point_config(made.base_data, values, seed, made.source, made.base_dir)
        except ConfigError as exc:
            base_key = base_key or config_hash(dataclasses.replace(base, sweep=None))
            text = json.dumps([base_key, values, seed], sort_keys=True, default=repr)
            key = hashlib.sha256(text.encode()).hexdigest()[:16]
            yield InvalidPoint(index, values, seed, key, tuple(_problems(index, values, seed, exc)))
            continue
        yield SweepPoint(index, values, seed, config, config_hash(config))


def expand(
    base: ExperimentConfig, sweep: SweepConfig | None = None, limit: int | None = None
) -> list[SweepPoint]:
    """The points of a sweep, validated: all of them, or the first ``limit``.

    Args:
        base: The experiment (with its fixed ``--set`` overrides already applied).
        sweep: The section; default ``base.sweep`` (None: one point, the experiment itself).
        limit: Most points made (None: all).

    Returns:
        The points in expansion order.

    Raises:
        ConfigError: Listing every point (of those made) whose values make an invalid
            experiment.
    """
    points: list[SweepPoint] = []
    problems: list[str] = []
    for point in itertools.islice(iter_points(base, sweep), limit):
        if isinstance(point, InvalidPoint):
            problems.extend(point.problems)
            continue
        points.append(point)
    if problems:
        shown = problems[:20] + (
            [f"... and {len(problems) - 20} more"] if len(problems) > 20 else []
        )
        error = ConfigError("\n".join(shown))
        error.problems = problems
        raise error
    return points


def distinct(points: Sequence[SweepPoint]) -> list[SweepPoint]:
    """The points with distinct keys (the first of identical configs), in order."""
    seen: set[str] = set()
    unique = []
    for point in points:
        if point.key not in seen:
            seen.add(point.key)
            unique.append(point)
    return unique
