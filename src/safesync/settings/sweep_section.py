"""The ``sweep:`` section (``safesync sweep``): which keys to vary, how, and how many seeds.

The block moved from the experiment schema as it was (the grammar of grids, distributions and
seeds); its checks may be hardened here without touching the other sections.
"""

from __future__ import annotations

import copy
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any

from safesync.settings import sweep_rules
from safesync.settings.engine import (
    INVALID,
    Checker,
    Context,
    Flag,
    Integer,
    Nullable,
    Number,
    Section,
    Validated,
    Vector,
    describe,
    ok,
    suggestion,
)
from safesync.settings.rules import FINITE, IntegerRule
from safesync.settings.yaml_source import KeyPath

ANY = Number(FINITE)


@dataclass(frozen=True, kw_only=True)
class SweepDistribution(Validated):
    """A random swept value: uniform on [low, high], or log-uniform when ``log``.

    Written in YAML as ``{low: 0.1, high: 10, log: true}`` or as the strings ``"0.1:10"`` and
    ``"log:0.1:10"`` (the same text as ``safesync sweep --random key=log:0.1:10``).

    Attributes:
        low: Lower end (in the unit of the swept key), finite; > 0 when ``log``.
        high: Upper end, > low.
        log: Draw log(value) uniformly (for gains spanning decades).
    """

    low: Annotated[float, ANY]
    high: Annotated[float, ANY]
    log: Annotated[bool, Flag()] = False


SWEEP_FORBIDDEN_ROOTS = ("sweep", "output")
"""Top-level sections a sweep may not vary (a run's output place is the sweep's business)."""

EXPERIMENT_KEYS: list[str] = []
"""The experiment's top-level keys, the sections a swept key may name; filled by
:mod:`safesync.settings.experiment` once its section is defined (it imports this module, so
this one cannot import it)."""

_SWEEP_KEY = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z0-9_]+)*")


@dataclass(frozen=True)
class _SweepKeys(Checker):
    """A mapping from swept key paths (dotted, not under ``sweep``/``output``) to values."""

    value: Checker

    def check(self, value: Any, ctx: Context, path: KeyPath) -> Any:
        if not isinstance(value, Mapping):
            ctx.report(path, f"expected a mapping of key paths, got {describe(value)}")
            return INVALID
        result: dict[str, Any] = {}
        top_level = EXPERIMENT_KEYS
        for key, item in value.items():
            key_path = (*path, key)
            text = key if isinstance(key, str) else repr(key)
            if not isinstance(key, str) or _SWEEP_KEY.fullmatch(key) is None:
                ctx.report(
                    key_path, f"must be a dotted key path such as delay.T, got {describe(key)}"
                )
                result[text] = INVALID
                continue
            root = key.split(".")[0]
            if root not in top_level or root in SWEEP_FORBIDDEN_ROOTS:
                valid = [k for k in top_level if k not in SWEEP_FORBIDDEN_ROOTS]
                ctx.report(
                    key_path,
                    f"cannot sweep {key!r}: its section must be one of {', '.join(valid)}"
                    + suggestion(root, valid),
                )
                result[key] = INVALID
                continue
            result[key] = self.value.check(item, ctx, key_path)
        return result if ok(*result.values()) else INVALID

    def dump(self, value: Any) -> Any:
        return {k: self.value.dump(v) for k, v in value.items()}

    def schema(self) -> dict[str, Any]:
        return {
            "type": "object",
            "propertyNames": {"pattern": f"^(?:{_SWEEP_KEY.pattern})$"},
            "additionalProperties": self.value.schema(),
        }

    def words(self) -> tuple[str, str]:
        kind, bounds = self.value.words()
        return f"mapping key path -> {kind}", bounds


@dataclass(frozen=True, kw_only=True)
class GridSpacing(Validated):
    """``{start, stop, num}``: num evenly spaced numbers from start to stop inclusive.

    Attributes:
        start: The first value.
        stop: The last value.
        num: How many values, >= 1.
    """

    start: Annotated[float, ANY]
    stop: Annotated[float, ANY]
    num: Annotated[int, Integer(IntegerRule(1))]


@dataclass(frozen=True)
class _GridValues(Checker):
    """A non-empty list of values, or ``{start, stop, num}`` (num evenly spaced numbers)."""

    def check(self, value: Any, ctx: Context, path: KeyPath) -> Any:
        if isinstance(value, Mapping):
            spec = Section(GridSpacing).check(value, ctx, path)
            if spec is INVALID:
                return INVALID
            start, stop, num = spec.start, spec.stop, spec.num
            problem = sweep_rules.linspace_problem(start, stop, num)  # before a value is made
            if problem is not None:
                ctx.report(path, problem)
                return INVALID
            if num == 1:
                return (start,)
            return tuple(start + (stop - start) * i / (num - 1) for i in range(num))
        if not isinstance(value, list | tuple) or not value:
            ctx.report(
                path,
                "expected a non-empty list of values or {start, stop, num}, got "
                f"{describe(value)}",
            )
            return INVALID
        problems = sweep_rules.grid_values_problems(value)
        for problem in problems:
            ctx.report(path, problem)
        return INVALID if problems else tuple(value)

    def dump(self, value: Any) -> Any:
        return [list(v) if isinstance(v, tuple) else v for v in value]

    def schema(self) -> dict[str, Any]:
        return {"oneOf": [{"type": "array", "minItems": 1}, Section(GridSpacing).schema()]}

    def words(self) -> tuple[str, str]:
        return "non-empty list of values, or {start, stop, num}", ""


def parse_distribution(text: str) -> tuple[float, float, bool] | None:
    """``"lo:hi"`` -> (lo, hi, False), ``"log:lo:hi"`` -> (lo, hi, True); None if malformed."""
    parts = [p.strip() for p in text.split(":")]
    log = len(parts) == 3 and parts[0] == "log"
    if log:
        parts = parts[1:]
    if len(parts) != 2:
        return None
    try:
        return float(parts[0]), float(parts[1]), log
    except ValueError:
        return None


@dataclass(frozen=True)
class _Distribution(Checker):
    """``{low, high, log}`` or ``"low:high"`` / ``"log:low:high"``; low < high, low > 0 if log."""

    def check(self, value: Any, ctx: Context, path: KeyPath) -> Any:
        if isinstance(value, str):
            parsed = parse_distribution(value)
            if parsed is None:
                ctx.report(
                    path,
                    "expected 'low:high' or 'log:low:high' (e.g. 0.1:2 or log:0.01:10), got "
                    f"{describe(value)}",
                )
                return INVALID
            value = dict(zip(("low", "high", "log"), parsed, strict=True))
        distribution = Section(SweepDistribution).check(value, ctx, path)
        if distribution is INVALID:
            return INVALID
        problem = sweep_rules.distribution_problem(
            distribution.low, distribution.high, distribution.log
        )
        if problem is not None:
            ctx.report(path, problem)
            return INVALID
        return distribution

    def dump(self, value: Any) -> Any:
        return {"low": value.low, "high": value.high, "log": value.log}

    def schema(self) -> dict[str, Any]:
        text = {"type": "string", "pattern": r"^\s*(log\s*:)?[^:]+:[^:]+$"}
        return {"oneOf": [text, Section(SweepDistribution).schema()]}

    def words(self) -> tuple[str, str]:
        return "{low, high, log} or 'low:high' / 'log:low:high'", "low < high; low > 0 if log"


@dataclass(frozen=True)
class _Seeds(Checker):
    """A count K >= 1 (seeds seed .. seed + K - 1) or a list of distinct integers >= 0."""

    def check(self, value: Any, ctx: Context, path: KeyPath) -> Any:
        if isinstance(value, list | tuple):
            seeds = Vector(Integer(IntegerRule(0)), what="seeds").check(value, ctx, path)
            if seeds is INVALID:
                return INVALID
            if len(set(seeds)) != len(seeds):
                ctx.report(path, f"must be distinct seeds, got {list(seeds)}")
                return INVALID
            return seeds
        return Integer(IntegerRule(1)).check(value, ctx, path)

    def dump(self, value: Any) -> Any:
        return list(value) if isinstance(value, tuple) else value

    def schema(self) -> dict[str, Any]:
        seeds = {"type": "array", "items": {"type": "integer", "minimum": 0}, "minItems": 1}
        return {"oneOf": [{"type": "integer", "minimum": 1}, {**seeds, "uniqueItems": True}]}

    def words(self) -> tuple[str, str]:
        return "integer or list of integers", "a count >= 1, or distinct seeds >= 0"


def _check_sweep(values: dict, raw: Mapping, ctx: Context, path: KeyPath) -> None:
    grid, random, samples, seeds = (values[k] for k in ("grid", "random", "samples", "seeds"))
    if ok(random) and random and samples is None:
        ctx.report((*path, "random"), "needs sweep.samples (how many random draws)")
        values["samples"] = INVALID
    if ok(random, samples) and samples is not None and not random:
        ctx.report((*path, "samples"), "is used only with sweep.random")
        values["samples"] = INVALID
    if ok(grid, random):
        for key in set(grid) & set(random):
            ctx.report((*path, "random", key), f"is also in sweep.grid; give {key!r} once")
            values["random"] = INVALID
        if seeds is not None and "seed" in (*grid, *random):
            ctx.report((*path, "seeds"), "cannot be used when 'seed' itself is swept")
            values["seeds"] = INVALID
    if ok(grid, random, samples, seeds):  # before any point is made (10^9 used to hang)
        lengths = {key: len(grid_values) for key, grid_values in grid.items()}
        problem = sweep_rules.count_problem(lengths, samples if random else None, seeds)
        if problem is not None:
            ctx.report(path, problem)
            values["grid"] = INVALID


@dataclass(frozen=True, kw_only=True)
class SweepConfig(Validated):
    """The ``sweep:`` section: a set of runs made from this experiment.

    The points are the Cartesian product of the ``grid`` values (keys in the order written),
    times ``samples`` random draws of the ``random`` keys (all drawn from one generator seeded by
    ``random_seed``), times the ``seeds`` (each point is run once per seed, which sets the
    experiment's ``seed``). Keys are dotted key paths of this schema (``delay.T``,
    ``controller.k_r``, ``initial.zeta_j.1``), applied like ``--set``.

    Attributes:
        grid: Key path -> the values it takes (a list, or ``{start, stop, num}`` for
            ``num`` evenly spaced numbers from start to stop inclusive).
        random: Key path -> its distribution.
        samples: Number of random draws, >= 1 (required with ``random``, refused without).
        seeds: Seeds each point is run with: a count K (seeds ``seed``, ``seed + 1``, ...,
            ``seed + K - 1``, see :meth:`seed_values`) or a tuple of distinct seeds >= 0.
            None: the experiment's ``seed`` only.
        random_seed: Seed of the random draws, >= 0.
    """

    KEY = ("sweep",)
    SECTION_CHECKS = (_check_sweep,)
    grid: Annotated[dict[str, tuple[Any, ...]], _SweepKeys(_GridValues())] = field(
        default_factory=dict
    )
    random: Annotated[dict[str, SweepDistribution], _SweepKeys(_Distribution())] = field(
        default_factory=dict
    )
    samples: Annotated[int | None, Nullable(Integer(IntegerRule(1)))] = None
    seeds: Annotated[tuple[int, ...] | int | None, Nullable(_Seeds())] = None
    random_seed: Annotated[int, Integer(IntegerRule(0))] = 0

    @property
    def keys(self) -> tuple[str, ...]:
        """The swept key paths: grid keys, then random keys."""
        return (*self.grid, *self.random)

    def seed_values(self, base_seed: int) -> tuple[int, ...]:
        """The seeds each point runs with, given the experiment's ``seed``."""
        if self.seeds is None:
            return (base_seed,)
        if isinstance(self.seeds, int):
            return tuple(range(base_seed, base_seed + self.seeds))
        return self.seeds


SWEEP = Section(SweepConfig)
"""The checker of the ``sweep`` section."""


def sweep_from_dict(data: Mapping[str, Any], source: str = "the command line") -> SweepConfig:
    """Validate a ``sweep:`` section given as plain data (e.g. built from command-line flags).

    Args:
        data: The section, same schema as in the YAML file.
        source: Name used in messages instead of a file name.

    Returns:
        The validated section.

    Raises:
        ConfigError: Listing every problem found.
    """
    ctx = Context(source, lambda _path: None, Path.cwd(), False)
    sweep = SWEEP.check(copy.deepcopy(dict(data)), ctx, ("sweep",))
    ctx.raise_problems()
    return sweep
