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
import json
import signal
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, NamedTuple

from safesync.exceptions import InputError, SweepError, SweepInterrupted
from safesync.experiment.interruption import InterruptionGuard
from safesync.results.config_files import pack
from safesync.results.run_folder import lock_folder, write_json
from safesync.settings import (
    ExperimentConfig,
    SweepConfig,
    load_experiment,
    sweep_from_dict,
)
from safesync.sweep.engines import (
    BatchedEngine,
    DaskEngine,
    Engine,
    ProcessEngine,
    SerialEngine,
)
from safesync.sweep.points import SweepPoint, distinct, expand
from safesync.sweep.table import (
    STATUS_COMPLETED,
    build_table,
    identity_columns,
    read_row,
    write_table,
)
from safesync.sweep.tasks import RunTask, store_record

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

    Attributes:
        base: The experiment (fixed overrides applied), with ``sweep`` the section used.
        points: Every point in expansion order (validated configs).
    """

    base: ExperimentConfig
    points: tuple[SweepPoint, ...]

    @property
    def sweep(self) -> SweepConfig:
        """The sweep section."""
        return self.base.sweep or SweepConfig()

    @property
    def keys(self) -> tuple[str, ...]:
        """The swept key paths (grid, then random)."""
        return self.sweep.keys

    @classmethod
    def from_config(
        cls, base: ExperimentConfig, sweep: Mapping[str, Any] | SweepConfig | None = None
    ) -> SweepSpec:
        """A sweep of ``base``; ``sweep`` (plain data in the YAML schema, or a section) is laid
        over ``base.sweep`` (see :func:`merge_sweep_sections`).

        Raises:
            ConfigError: An invalid section, or points whose values make invalid experiments.
        """
        section = merge_sweep_sections(base.sweep, sweep)
        base = dataclasses.replace(base, sweep=section)
        return cls(base, tuple(expand(base, section)))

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


def _write_spec(spec: SweepSpec, folder: Path) -> None:
    write_json(
        folder / SPEC_FILE,
        {
            "experiment": spec.base.to_dict(),
            "keys": list(spec.keys),
            "points": [
                {"point": p.order, "values": p.values, "seed": p.seed, "config_hash": p.key}
                for p in spec.points
            ],
        },
    )


def finished_keys(spec: SweepSpec, folder: Path) -> set[str]:
    """Keys of the points whose run has its row in ``folder``."""
    return {
        p.key
        for p in distinct(spec.points)
        if read_row(run_folder(folder, p.key), p.key) is not None
    }


def collect_table(spec: SweepSpec, folder: Path):
    """The results table: one row per distinct finished run, in point order."""
    rows = []
    for point in distinct(spec.points):
        facts = read_row(run_folder(folder, point.key), point.key)
        if facts is None:
            continue
        row = identity_columns(point.order, point.values, point.seed, point.key)
        row.update(facts)
        row["run_dir"] = str(Path(RUNS_DIR) / point.key)
        rows.append(row)
    return build_table(rows)


# ---------------------------------------------------------------------------------------------
# Running
# ---------------------------------------------------------------------------------------------


class SweepCounts(NamedTuple):
    """Where a sweep stands (what a progress callback gets).

    Attributes:
        done: Runs with a row (including ``resumed``).
        failed: Of those made now, runs that did not complete.
        running: Runs being made.
        total: Distinct runs of the sweep.
        resumed: Runs found finished when the sweep started.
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
        made: Runs made by this call.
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


def make_engine(
    engine: str, workers: int | None, scheduler: str | None, threads: int = 1
) -> Engine:
    """The engine named ``engine`` (``auto``: Dask with a scheduler, else the batched engine,
    which makes the runs that cannot batch on the process pool)."""
    if engine not in ENGINES:
        raise SweepError(f"--engine: must be one of {', '.join(ENGINES)}, got {engine!r}")
    if scheduler is not None and engine in ("auto", "dask"):
        return DaskEngine(scheduler, workers)
    if engine == "dask":
        return DaskEngine("local", workers)
    if scheduler is not None:
        raise SweepError(f"--scheduler needs the dask engine, not --engine {engine}")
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
        out: Sweep folder (created; an earlier sweep's folder is resumed).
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
        The result; its table has one row per distinct run.

    Raises:
        InputError: ``threads`` is not a whole number >= 1 (nothing is written).
        SweepInterrupted: A signal stopped the sweep; finished runs kept their rows (the
            table written holds them) and the same call again makes only the missing ones.
        OutputPathError: The folder is held by another live sweep or run.
        SweepError: The cluster is unreachable.
    """
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise InputError(f"--threads: must be a whole number >= 1, got {threads!r}")
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    with lock_folder(folder), InterruptionGuard():
        _write_spec(spec, folder)
        unique = distinct(spec.points)
        finished = finished_keys(spec, folder)
        pending = [p for p in unique if p.key not in finished]
        made = failed_now = 0
        runner = (
            make_engine(engine, workers, scheduler, threads) if isinstance(engine, str) else engine
        )

        def report() -> None:
            if progress is not None:
                done = len(finished) + made
                progress(SweepCounts(done, failed_now, runner.running, len(unique), len(finished)))

        try:
            with runner:
                by_key = {p.key: p for p in pending}
                tasks = [_task(p, folder, runner.returns_files, series, run_plots) for p in pending]
                report()
                for record in runner.run(tasks):
                    resolved = by_key[record.key].config.to_dict()
                    store_record(record, run_folder(folder, record.key), resolved)
                    if record.facts is not None:
                        made += 1
                        failed_now += record.facts["status"] != STATUS_COMPLETED
                    report()
        except KeyboardInterrupt as exc:
            table = collect_table(spec, folder)
            if len(table):
                write_table(table, folder)
            number = getattr(exc, "signal_number", signal.SIGINT)
            raise SweepInterrupted(len(table), len(unique) - len(table), int(number)) from None
        table = collect_table(spec, folder)
        write_table(table, folder)
        written: list[Path] = []
        if figures and len(table):
            from safesync.sweep.figures import write_sweep_figures

            written = write_sweep_figures(table, spec.sweep, folder / "figures", spec.base.name)
        failed = int((table["status"] != STATUS_COMPLETED).sum()) if len(table) else 0
        return SweepResult(folder, table, made, len(finished), failed, written)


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
