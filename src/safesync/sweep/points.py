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

import itertools
import json
import math
from collections.abc import Mapping, Sequence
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


class SweepPoint(NamedTuple):
    """One run of a sweep.

    Attributes:
        order: Position in the expansion order (0-based; the summary's ``point``).
        values: Swept key path -> value, in the order of :attr:`SweepConfig.keys`.
        seed: The experiment ``seed`` of this run.
        config: The run's validated config (``sweep`` is None).
        key: :func:`~safesync.results.hashing.config_hash` of ``config`` (names its run folder).
    """

    order: int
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


def expand_values(sweep: SweepConfig, base_seed: int) -> list[tuple[dict[str, Any], int]]:
    """The swept values and seed of every point, in the expansion order (no config involved).

    Args:
        sweep: The validated section.
        base_seed: The experiment's ``seed`` (the first of ``seeds: K``).

    Returns:
        (values, seed) per point; values maps every swept key to its value.
    """
    grid_keys = list(sweep.grid)
    grid_points = [
        dict(zip(grid_keys, combination, strict=True))
        for combination in itertools.product(*(sweep.grid[k] for k in grid_keys))
    ]
    random_points: list[dict[str, Any]] = [{}]
    if sweep.random:
        generator = np.random.default_rng(sweep.random_seed)
        random_points = []
        for _ in range(sweep.samples or 0):
            random_points.append(
                {k: draw(d, float(generator.random())) for k, d in sweep.random.items()}
            )
    seeds = sweep.seed_values(base_seed)
    points = []
    for grid_values, random_values, seed in itertools.product(grid_points, random_points, seeds):
        values = {**grid_values, **random_values}
        points.append((values, int(values.get("seed", seed))))
    return points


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


def expand(base: ExperimentConfig, sweep: SweepConfig | None = None) -> list[SweepPoint]:
    """Every point of a sweep, validated.

    Args:
        base: The experiment (with its fixed ``--set`` overrides already applied).
        sweep: The section; default ``base.sweep`` (None: one point, the experiment itself).

    Returns:
        The points in expansion order.

    Raises:
        ConfigError: Listing every point whose values make an invalid experiment.
    """
    sweep = base.sweep if sweep is None else sweep
    if sweep is None:
        sweep = SweepConfig()
    base_data = base.to_dict()
    source = str(base.source_path) if base.source_path is not None else base.name
    base_dir = Path(base.source_path).parent if base.source_path is not None else None
    points: list[SweepPoint] = []
    problems: list[str] = []
    for index, (values, seed) in enumerate(expand_values(sweep, base.seed)):
        try:
            config = point_config(base_data, values, seed, source, base_dir)
        except ConfigError as exc:
            described = ", ".join(f"{k}={v!r}" for k, v in values.items())
            for problem in getattr(exc, "problems", [str(exc)]):
                problem = problem.removeprefix("--set ")  # the swept value is the location
                problems.append(f"sweep point {index} ({described}, seed {seed}): {problem}")
            continue
        points.append(SweepPoint(index, values, seed, config, config_hash(config)))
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
