"""A sweep from start to table: expand, skip what is finished, run the rest, write the table.

The sweep folder ``OUT/``::

    sweep.json             the experiment, the sweep section and every point (values, seed, key)
    .safesync.lock         held while a sweep runs here (the run folders' lock,
                           :func:`~safesync.results.run_folder.lock_folder`): a second
                           sweep, or a run, in this folder is refused
    runs/<config_hash>/    one folder per run (config.resolved.yaml, summary.json, series, ...,
                           and row.json, written last)
    results.parquet        the results table (:mod:`safesync.sweep.table`), also as CSV
    results.csv
    figures/               a figure per metric against each swept key, heat maps for two keys

Resume: a run is finished when its ``row.json`` exists; ``run_sweep`` on the same folder makes
only the runs without one, whatever stopped the earlier sweep (Ctrl-C, SIGTERM, SIGHUP, a
killed worker, a power cut). Every file is written atomically, so no row is ever partial, and
rows are keyed by the config hash, so none is ever duplicated. Points whose configs are equal
(the same hash) are one run and one row.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import json
import logging
import signal
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any, NamedTuple

from safesync.exceptions import ConfigError, InputError, SweepInterrupted
from safesync.experiment.interruption import InterruptionGuard
from safesync.results.config_files import pack
from safesync.results.run_folder import lock_folder, write_json, write_text
from safesync.settings import (
    ExperimentConfig,
    SweepConfig,
    load_experiment,
    sweep_from_dict,
    sweep_rules,
)
from safesync.sweep.engines import (
    BatchedEngine,
    DaskEngine,
    Engine,
    ProcessEngine,
    SerialEngine,
)
from safesync.sweep.points import (
    CHECKED_POINTS,
    InvalidPoint,
    SweepPoint,
    distinct,
    expand,
    iter_points,
    point_count,
)
from safesync.sweep.sweep_folder import (
    check_sweep_folder,
    finished_row,
    make_sweep_folder,
    mark_sweep_folder,
    repair_run_folder,
)
from safesync.sweep.table import (
    STATUS_COMPLETED,
    build_table,
    error_facts,
    identity_columns,
    write_row,
    write_table,
)
from safesync.sweep.tasks import RunRecord, RunTask, store_record
from safesync.version import __version__

log = logging.getLogger("safesync.sweep")

RUNS_DIR = "runs"
SPEC_FILE = "sweep.json"
ENGINES = ("auto", "batched", "process", "dask", "serial")


# ---------------------------------------------------------------------------------------------
# What to run
# ---------------------------------------------------------------------------------------------


def merge_sweep_sections(
    written: SweepConfig | None, given: Mapping[str, Any] | SweepConfig | None
) -> SweepConfig:
    """The YAML ``sweep:`` section with command-line (or API) entries laid over it.

    A key given in ``given``'s grid or random replaces the same key in either part of
    ``written``; ``samples``, ``seeds`` and ``random_seed`` replace the written ones when given.
    The result is validated as one section.

    Raises:
        ConfigError: The merged section is invalid.
    """
    if isinstance(given, SweepConfig):
        given = _sweep_as_data(given)
    given = dict(given or {})
    merged: dict[str, Any] = _sweep_as_data(written) if written is not None else {}
    overridden = set(given.get("grid", {})) | set(given.get("random", {}))
    for part in ("grid", "random"):
        kept = {k: v for k, v in merged.get(part, {}).items() if k not in overridden}
        merged[part] = {**kept, **given.get(part, {})}
    for name in ("samples", "seeds", "random_seed"):
        if given.get(name) is not None:
            merged[name] = given[name]
    if not merged["random"] and given.get("samples") is None:
        merged["samples"] = None  # its random keys were all replaced by grid keys
    return sweep_from_dict(merged)


def _sweep_as_data(sweep: SweepConfig) -> dict[str, Any]:
    return {
        "grid": {k: list(v) for k, v in sweep.grid.items()},
        "random": {k: dataclasses.asdict(d) for k, d in sweep.random.items()},
        "samples": sweep.samples,
        "seeds": list(sweep.seeds) if isinstance(sweep.seeds, tuple) else sweep.seeds,
        "random_seed": sweep.random_seed,
    }


@dataclasses.dataclass(frozen=True)
class SweepSpec:
    """A sweep: the experiment, its sweep section and the points they expand to.

    The first :data:`~safesync.sweep.points.CHECKED_POINTS` points are made and validated when
    the spec is made (every problem among them is listed, nothing runs); the others are made
    as the sweep streams them to its workers (:meth:`iter_points`), so a sweep of 10^6 points
    starts its first run in seconds.

    Attributes:
        base: The experiment (fixed overrides applied), with ``sweep`` the section used.
        checked: The first points, validated, in expansion order.
        count: How many points the section expands to (equal points included).
    """

    base: ExperimentConfig
    checked: tuple[SweepPoint, ...]
    count: int

    @property
    def sweep(self) -> SweepConfig:
        """The sweep section."""
        return self.base.sweep or SweepConfig()

    @property
    def keys(self) -> tuple[str, ...]:
        """The swept key paths (grid, then random)."""
        return self.sweep.keys

    @functools.cached_property
    def points(self) -> tuple[SweepPoint, ...]:
        """Every point, validated (made on first use for a sweep larger than :attr:`checked`).

        Raises:
            ConfigError: A point after :attr:`checked` makes an invalid experiment.
        """
        if len(self.checked) == self.count:
            return self.checked
        return tuple(expand(self.base, self.sweep))

    def iter_points(self) -> Iterator[SweepPoint | InvalidPoint]:
        """Every point in expansion order, one at a time: :attr:`checked`, then the others
        made as they are asked for (an invalid one is an :class:`InvalidPoint`)."""
        yield from self.checked
        if len(self.checked) < self.count:
            yield from iter_points(self.base, self.sweep, start=len(self.checked))

    @classmethod
    def from_config(
        cls, base: ExperimentConfig, sweep: Mapping[str, Any] | SweepConfig | None = None
    ) -> SweepSpec:
        """A sweep of ``base``; ``sweep`` (plain data in the YAML schema, or a section) is laid
        over ``base.sweep`` (see :func:`merge_sweep_sections`).

        Raises:
            ConfigError: An invalid section (more than
                :data:`~safesync.settings.sweep_rules.MAX_SWEEP_RUNS` runs, a NaN in a grid,
                ...), or
                checked points whose values make invalid experiments.
        """
        section = merge_sweep_sections(base.sweep, sweep)
        base = dataclasses.replace(base, sweep=section)
        checked = expand(base, section, limit=CHECKED_POINTS)
        return cls(base, tuple(checked), point_count(section))

    @classmethod
    def from_file(
        cls,
        path: str | Path,
        overrides: Sequence[str] = (),
        sweep: Mapping[str, Any] | SweepConfig | None = None,
    ) -> SweepSpec:
        """A sweep of the experiment file ``path`` with ``--set`` style ``overrides``."""
        return cls.from_config(load_experiment(path, overrides), sweep)


# ---------------------------------------------------------------------------------------------
# The sweep folder
# ---------------------------------------------------------------------------------------------


def run_folder(folder: Path, key: str) -> Path:
    """The folder of the run with config hash ``key`` in the sweep folder ``folder``."""
    return folder / RUNS_DIR / key


#: Points listed in ``sweep.json`` (a larger sweep lists the first ones; the section and the
#: count give the others: the expansion is deterministic).
LISTED_POINTS = 10_000


def _write_spec(spec: SweepSpec, folder: Path) -> None:
    listed = (
        itertools.islice(spec.iter_points(), LISTED_POINTS)
        if spec.count <= LISTED_POINTS
        else spec.checked
    )
    write_json(
        folder / SPEC_FILE,
        {
            "experiment": spec.base.to_dict(),
            "keys": list(spec.keys),
            "point_count": spec.count,
            "points": [
                {"point": p.index, "values": p.values, "seed": p.seed, "config_hash": p.key}
                for p in listed
            ],
        },
    )


class _Ledger:
    """One pass over a sweep's points: which are distinct, which have their row, which are
    handed out to be made (lazily: a point is made when the engine asks for the next run).

    Attributes:
        identities: (index, values, seed, key) of the distinct points seen, in order.
        finished: Of those, runs found finished.
        made, failed: Rows written by this sweep, and of those the ones not ``completed``.
        exhausted: Every point has been seen.
    """

    def __init__(self, spec: SweepSpec, folder: Path) -> None:
        self.spec = spec
        self.folder = folder
        self.identities: list[tuple[int, dict[str, Any], int, str]] = []
        self.pending: dict[str, SweepPoint] = {}
        self.finished = self.made = self.failed = 0
        self.exhausted = False
        self._seen: set[str] = set()

    @property
    def total(self) -> int:
        """Distinct runs (the planned point count until every point has been seen)."""
        return len(self._seen) if self.exhausted else max(self.spec.count, len(self._seen))

    def to_make(self) -> Iterator[SweepPoint]:
        """The points whose run is missing, in order; damaged run folders are set aside and
        an invalid point's error row is written on the way."""
        for point in self.spec.iter_points():
            if point.key in self._seen:
                continue
            self._seen.add(point.key)
            self.identities.append((point.index, point.values, point.seed, point.key))
            place = run_folder(self.folder, point.key)
            if finished_row(place, point.key) is not None:
                self.finished += 1
                continue
            note = repair_run_folder(place, point.key)
            if note is not None:
                log.warning("%s", note)
            if isinstance(point, InvalidPoint):
                self._write_invalid(point, place)
                continue
            self.pending[point.key] = point
            yield point
        self.exhausted = True

    def _write_invalid(self, point: InvalidPoint, place: Path) -> None:
        place.mkdir(parents=True, exist_ok=True)
        write_text(place / "error.txt", "\n".join(point.problems) + "\n")
        write_row(
            place, point.key, error_facts(ConfigError("; ".join(point.problems)), 0.0, __version__)
        )
        self.made += 1
        self.failed += 1

    def stored(self, record: RunRecord) -> None:
        """Writes a record the engine returned and counts it."""
        point = self.pending.pop(record.key)
        store_record(record, run_folder(self.folder, record.key), point.config.to_dict())
        if record.facts is not None:
            self.made += 1
            self.failed += record.facts["status"] != STATUS_COMPLETED

    def table(self):
        """The results table of the distinct points seen (and of the checked ones not yet
        seen, when the pass stopped early), one row per finished run, in point order."""
        identities = list(self.identities)
        for point in self.spec.checked[len(identities) :]:
            if point.key not in self._seen:
                identities.append((point.index, point.values, point.seed, point.key))
        return _table(self.folder, identities)


def _table(folder: Path, identities: Sequence[tuple[int, dict[str, Any], int, str]]):
    rows = []
    for index, values, seed, key in identities:
        facts = finished_row(run_folder(folder, key), key)
        if facts is None:
            continue
        row = identity_columns(index, values, seed, key)
        row.update(facts)
        row["run_dir"] = str(Path(RUNS_DIR) / key)
        rows.append(row)
    return build_table(rows)


def collect_table(spec: SweepSpec, folder: Path):
    """The results table: one row per distinct finished run, in point order."""
    unique = distinct(spec.points)
    return _table(folder, [(p.index, p.values, p.seed, p.key) for p in unique])


# ---------------------------------------------------------------------------------------------
# Running
# ---------------------------------------------------------------------------------------------


class SweepCounts(NamedTuple):
    """Where a sweep stands (what a progress callback gets).

    Attributes:
        done: Runs with a row (including ``resumed``).
        failed: Of those made now, runs that did not complete.
        running: Runs being made.
        total: Distinct runs of the sweep (the point count while a large sweep streams).
        resumed: Runs found finished so far.
    """

    done: int
    failed: int
    running: int
    total: int
    resumed: int


class SweepResult(NamedTuple):
    """Outcome of :func:`run_sweep`.

    Attributes:
        folder: The sweep folder.
        table: The results table (pandas DataFrame), one row per distinct run.
        made: Runs made by this call (0: every row was there, nothing was run).
        skipped: Runs found finished (resume).
        failed: Rows whose status is not ``completed``.
        figures: Figure files written.
    """

    folder: Path
    table: Any
    made: int
    skipped: int
    failed: int
    figures: list[Path]


def check_run_options(
    engine: str | Engine, workers: object, scheduler: object, threads: object
) -> None:
    """The options of :func:`run_sweep`, checked by the rules every door shares
    (:mod:`safesync.settings.sweep_rules`) before anything is made.

    Raises:
        InputError: Naming the flag (``--engine``, ``--workers``, ``--scheduler``,
            ``--threads``) and the valid values.
    """
    if isinstance(engine, str) and engine not in ENGINES:
        raise InputError(f"--engine: must be one of {', '.join(ENGINES)}, got {engine!r}")
    for flag, problem in (
        ("--workers", sweep_rules.worker_count_problem(workers)),
        ("--scheduler", sweep_rules.scheduler_address_problem(scheduler)),
        ("--threads", sweep_rules.thread_count_problem(threads)),
    ):
        if problem is not None:
            raise InputError(f"{flag}: {problem}")
    if scheduler is not None and engine in ("batched", "process", "serial"):
        raise InputError(f"--scheduler needs the dask engine, not --engine {engine}")


def make_engine(
    engine: str, workers: int | None, scheduler: str | None, threads: int = 1
) -> Engine:
    """The engine named ``engine`` (``auto``: Dask with a scheduler, else the batched engine,
    which makes the runs that cannot batch on the process pool)."""
    check_run_options(engine, workers, scheduler, threads)
    if scheduler is not None and engine in ("auto", "dask"):
        return DaskEngine(scheduler, workers)
    if engine == "dask":
        return DaskEngine("local", workers)
    if engine == "serial":
        return SerialEngine()
    if engine == "process":
        return ProcessEngine(workers)
    return BatchedEngine(workers, threads)


def run_sweep(
    spec: SweepSpec,
    out: str | Path,
    *,
    engine: str | Engine = "auto",
    workers: int | None = None,
    scheduler: str | None = None,
    threads: int = 1,
    series: bool = True,
    run_plots: bool = False,
    figures: bool = True,
    progress: Callable[[SweepCounts], None] | None = None,
) -> SweepResult:
    """Makes every missing run of ``spec`` in ``out`` and writes the results table.

    Args:
        spec: The sweep.
        out: Sweep folder: created (or an empty folder adopted) and marked
            (:mod:`~safesync.sweep.sweep_folder`); an earlier sweep's folder is resumed.
        engine: ``auto`` (Dask when ``scheduler`` is given, else ``batched``), ``batched``
            (runs that share a robot and a time base in lockstep in this process,
            :mod:`~safesync.sweep.batching`; the others on the process pool), ``process``,
            ``dask`` (a LocalCluster without ``scheduler``), ``serial`` (this process), or an
            :class:`~safesync.sweep.engines.Engine`.
        workers: Local processes / LocalCluster workers (default: all cores).
        scheduler: ``"local"`` or a Dask scheduler address ``tcp://host:port``.
        threads: Threads of ``pinocchio.abaInParallel`` in the batched engine.
        series: Keep each run's time series (False: ``--summaries-only``).
        run_plots: Write each run's own figures.
        figures: Write the sweep's figures.
        progress: Called with the :class:`SweepCounts` at the start and after every run
            (e.g. :class:`safesync.cli.sweep_progress.SweepProgress`).

    Returns:
        The result; its table has one row per distinct run. When every row was there already
        nothing is started (``made`` 0).

    Raises:
        InputError: A bad ``engine``, ``workers``, ``scheduler`` or ``threads`` (nothing is
            written).
        SweepInterrupted: A signal stopped the sweep; finished runs kept their rows (the
            table written holds them) and the same call again makes only the missing ones.
        OutputPathError: The folder is unusable (a file, under a file, read-only), was not
            made by a sweep and is not empty, or is held by another live sweep or run.
        SweepError: The cluster is unreachable.
    """
    check_run_options(engine, workers, scheduler, threads)
    folder = Path(out)
    make_sweep_folder(folder)
    with lock_folder(folder), InterruptionGuard():
        check_sweep_folder(folder)  # again, under the lock
        mark_sweep_folder(folder)
        _write_spec(spec, folder)
        ledger = _Ledger(spec, folder)
        try:
            _make_missing(ledger, engine, workers, scheduler, threads, series, run_plots, progress)
        except KeyboardInterrupt as exc:
            table = ledger.table()
            if len(table):
                write_table(table, folder)
            number = getattr(exc, "signal_number", signal.SIGINT)
            raise SweepInterrupted(len(table), ledger.total - len(table), int(number)) from None
        table = ledger.table()
        write_table(table, folder)
        written: list[Path] = []
        if figures and len(table):
            from safesync.sweep.figures import write_sweep_figures

            written = write_sweep_figures(table, spec.sweep, folder / "figures", spec.base.name)
        failed = int((table["status"] != STATUS_COMPLETED).sum()) if len(table) else 0
        return SweepResult(folder, table, ledger.made, ledger.finished, failed, written)


def _make_missing(
    ledger: _Ledger,
    engine: str | Engine,
    workers: int | None,
    scheduler: str | None,
    threads: int,
    series: bool,
    run_plots: bool,
    progress: Callable[[SweepCounts], None] | None,
) -> None:
    """Streams the missing runs to the engine and stores what it returns; starts no engine
    when nothing is missing."""
    missing = ledger.to_make()
    first = next(missing, None)

    def report(running: int) -> None:
        if progress is not None:
            done = ledger.finished + ledger.made
            progress(SweepCounts(done, ledger.failed, running, ledger.total, ledger.finished))

    if first is None:  # every row is there: nothing to start
        report(0)
        return
    runner = make_engine(engine, workers, scheduler, threads) if isinstance(engine, str) else engine
    with runner:
        folder = ledger.folder
        tasks = (
            _task(p, folder, runner.returns_files, series, run_plots)
            for p in itertools.chain([first], missing)
        )
        report(runner.running)
        for record in runner.run(tasks):
            ledger.stored(record)
            report(runner.running)


def _task(
    point: SweepPoint, folder: Path, returns_files: bool, series: bool, plots: bool
) -> RunTask:
    if returns_files:
        return RunTask(point.key, None, pack(point.config), None, series, plots)
    return RunTask(
        point.key, point.config.to_dict(), None, str(run_folder(folder, point.key)), series, plots
    )


def load_table(folder: str | Path):
    """The results table of a sweep folder (``results.parquet``) as a pandas DataFrame."""
    import pandas as pd

    return pd.read_parquet(Path(folder) / "results.parquet")


def read_spec(folder: str | Path) -> dict[str, Any]:
    """The ``sweep.json`` record of a sweep folder."""
    return json.loads((Path(folder) / SPEC_FILE).read_text())
