"""Studies: the experiments behind ``docs/results.md``, one YAML file each in
``configs/studies/``.

A study file names a base experiment, fixed overrides, the overrides that shorten it for
``--quick``, and a ``sweep:`` section in the form of ``safesync sweep`` (``grid``: key -> list
of values, Cartesian product; ``seeds``: repeat each point with seeds 0 .. K-1 through the
experiment's ``seed``)::

    title: Every controller variant on the planar arm
    experiment: ../paper_planar2dof_tuned.yaml
    set: []
    quick: [simulation.duration=4]
    sweep:
      grid:
        controller.variant: [paper, no_icl, known_model, predictive]

Running a study gives one :class:`StudyRow` per run: the swept values, the seed, and the numbers
of its ``summary.json`` that the report uses (:func:`row_metrics`). :func:`run_study_with_sweep`
runs a study through ``safesync sweep``'s engine (all cores, resume, a Dask cluster);
:func:`run_study_serially` runs it in this process, one run after the other.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

from safesync.exceptions import ConfigError

STUDY_KEYS = ("title", "experiment", "set", "quick", "quick_seeds", "sweep", "figures")
SWEEP_KEYS = ("grid", "seeds")


@dataclasses.dataclass(frozen=True)
class Study:
    """One study file.

    Attributes:
        name: The file's stem (``variants_planar``).
        title: One line for the report.
        experiment: The base experiment file (absolute).
        overrides: ``key.path=value`` applied to every run.
        quick: Extra overrides for ``--quick`` (short horizons).
        grid: Swept key -> values (Cartesian product, in file order).
        seeds: Repeat every point with experiment seeds 0 .. seeds-1 (None: the file's seed).
        quick_seeds: The number of seeds under ``--quick`` (None: ``seeds``).
        figures: Keep each run's figures (the report copies some of them).
        source: The study file.
    """

    name: str
    title: str
    experiment: Path
    overrides: tuple[str, ...]
    quick: tuple[str, ...]
    grid: dict[str, tuple[Any, ...]]
    seeds: int | None
    quick_seeds: int | None
    figures: bool
    source: Path

    @classmethod
    def load(cls, path: str | Path) -> Study:
        """Reads and checks a study file.

        Raises:
            ConfigError: Unknown or missing keys, a missing experiment file, a bad grid.
        """
        path = Path(path)
        try:
            data = yaml.safe_load(path.read_text())
        except (OSError, yaml.YAMLError) as exc:
            raise ConfigError(f"{path}: cannot read the study file: {exc}") from exc
        if not isinstance(data, Mapping):
            raise ConfigError(f"{path}: a study file is a mapping with keys {STUDY_KEYS}")
        unknown = sorted(set(data) - set(STUDY_KEYS))
        if unknown:
            raise ConfigError(f"{path}: unknown keys {unknown}; valid: {', '.join(STUDY_KEYS)}")
        for key in ("title", "experiment"):
            if not isinstance(data.get(key), str):
                raise ConfigError(f"{path}: {key}: required, a string")
        experiment = (path.parent / data["experiment"]).resolve()
        if not experiment.is_file():
            raise ConfigError(f"{path}: experiment: {data['experiment']} not found ({experiment})")
        sweep = data.get("sweep") or {}
        if not isinstance(sweep, Mapping) or set(sweep) - set(SWEEP_KEYS):
            raise ConfigError(f"{path}: sweep: a mapping with keys {', '.join(SWEEP_KEYS)}")
        grid = sweep.get("grid") or {}
        if not isinstance(grid, Mapping) or not all(
            isinstance(v, list) and v for v in grid.values()
        ):
            raise ConfigError(f"{path}: sweep.grid: key.path -> a non-empty list of values")
        seeds, quick_seeds = sweep.get("seeds"), data.get("quick_seeds")
        for key, value in (("sweep.seeds", seeds), ("quick_seeds", quick_seeds)):
            if value is not None and not (isinstance(value, int) and value >= 1):
                raise ConfigError(f"{path}: {key}: an integer >= 1, got {value!r}")
        lists = {}
        for key in ("set", "quick"):
            value = data.get(key) or []
            if not (isinstance(value, list) and all(isinstance(v, str) for v in value)):
                raise ConfigError(f"{path}: {key}: a list of key.path=value strings")
            lists[key] = tuple(value)
        return cls(
            name=path.stem,
            title=data["title"],
            experiment=experiment,
            overrides=lists["set"],
            quick=lists["quick"],
            grid={str(k): tuple(v) for k, v in grid.items()},
            seeds=seeds,
            quick_seeds=quick_seeds,
            figures=bool(data.get("figures", False)),
            source=path.resolve(),
        )

    def points(self, quick: bool = False) -> list[tuple[dict[str, Any], int | None]]:
        """Every (swept values, seed) of the study, grid in file order, seeds innermost."""
        keys = list(self.grid)
        count = self.seed_count(quick)
        seeds: Sequence[int | None] = range(count) if count else (None,)
        return [
            (dict(zip(keys, values, strict=True)), seed)
            for values in itertools.product(*(self.grid[k] for k in keys))
            for seed in seeds
        ]

    def seed_count(self, quick: bool) -> int | None:
        """The number of seeds of a run of the study (None: the experiment's own seed)."""
        return self.quick_seeds if quick and self.quick_seeds else self.seeds

    def sweep_section(self, quick: bool) -> dict[str, Any]:
        """The study as a ``sweep:`` section of ``safesync sweep`` (seeds 0 .. K-1)."""
        section: dict[str, Any] = {"grid": {k: list(v) for k, v in self.grid.items()}}
        count = self.seed_count(quick)
        if count:
            section["seeds"] = list(range(count))
        return section

    def overrides_for(self, values: Mapping[str, Any], seed: int | None, quick: bool) -> list[str]:
        """The ``--set`` list of one run."""
        out = list(self.overrides) + (list(self.quick) if quick else [])
        out += [f"{k}={json.dumps(v)}" for k, v in values.items()]
        if seed is not None:
            out.append(f"seed={seed}")
        return out


def load_studies(folder: str | Path) -> dict[str, Study]:
    """Every ``*.yaml`` study of a folder, by name."""
    return {p.stem: Study.load(p) for p in sorted(Path(folder).glob("*.yaml"))}


@dataclasses.dataclass(frozen=True)
class StudyRow:
    """One run of a study: what was swept and what came out.

    Attributes:
        study: The study's name.
        values: The swept values of this run.
        seed: The experiment seed (None: the file's).
        folder: The run folder (series, summary, figures).
        metrics: :func:`row_metrics` of its summary.
    """

    study: str
    values: dict[str, Any]
    seed: int | None
    folder: Path
    metrics: dict[str, Any]


def row_metrics(summary: Mapping[str, Any]) -> dict[str, Any]:
    """The report's numbers from one ``summary.json`` (None where the run has none).

    ``max_bound_ratio`` is max_i max_t |e_p,i| / k_m,i (the true error against its bound),
    ``rms_ep`` and ``rms_epT`` the RMS errors over the last 10 s, ``zeta_j_error`` the largest
    relative error of zeta_j-hat at the end, ``peak_torque`` max_i max_t |tau_i| [N m].
    """
    fault = summary.get("fault") or {}

    def largest(key: str) -> float | None:
        values = [v for v in summary.get(key) or [] if v is not None]
        return max(values) if values else None

    return {
        "completed": bool(summary.get("completed")),
        "fault_kind": fault.get("kind"),
        "fault_time_s": fault.get("time_s"),
        "simulated_s": summary.get("simulated_s"),
        "max_bound_ratio": largest("max_abs_ep_over_km"),
        "rms_ep": summary.get("rms_ep_last10s"),
        "rms_epT": summary.get("rms_epT_last10s"),
        "zeta_j_error": summary.get("zeta_j_max_rel_err"),
        "peak_torque": largest("max_abs_tau"),
        "lambda_min_final": summary.get("lambda_min_final"),
    }


RunStudy = Callable[[Study, Path, bool], list[StudyRow]]


def run_study_serially(study: Study, folder: Path, quick: bool) -> list[StudyRow]:
    """Runs every point of a study one after the other, in this process.

    Each run writes ``folder/<index>`` (series and summary; figures when the study asks).
    """
    from safesync.experiment.runner import run_experiment
    from safesync.settings import load_experiment

    rows = []
    for index, (values, seed) in enumerate(study.points(quick)):
        config = load_experiment(study.experiment, study.overrides_for(values, seed, quick))
        outcome = run_experiment(
            config, folder / f"{index:04d}", overwrite=True, plots=study.figures
        )
        metrics = row_metrics(outcome.summary)
        rows.append(StudyRow(study.name, values, seed, outcome.folder, metrics))
    return rows


def run_study_with_sweep(
    study: Study,
    folder: Path,
    quick: bool,
    *,
    engine: str = "auto",
    workers: int | None = None,
    scheduler: str | None = None,
) -> list[StudyRow]:
    """Runs a study through the sweep engine (:func:`safesync.sweep.run_sweep`) into
    ``folder`` (resumed when run again: only missing runs are made).

    Rows come in the study's point order; a run that raised instead of producing a summary is a
    row that did not complete, with the exception's name as its fault.
    """
    from safesync.sweep import SweepSpec, run_sweep
    from safesync.sweep.runner import run_folder

    overrides = [*study.overrides, *(study.quick if quick else ())]
    spec = SweepSpec.from_file(study.experiment, overrides, study.sweep_section(quick))
    result = run_sweep(
        spec, folder, engine=engine, workers=workers, scheduler=scheduler,
        run_plots=study.figures, figures=False,
    )  # fmt: skip
    by_key = {row["config_hash"]: row for row in result.table.to_dict("records")}
    counted = study.seed_count(quick) is not None
    rows = []
    for point in spec.points:
        run = run_folder(folder, point.key)
        summary_path = run / "summary.json"
        if summary_path.is_file():
            metrics = row_metrics(json.loads(summary_path.read_text()))
        else:
            facts = by_key.get(point.key, {})
            metrics = row_metrics(
                {"completed": False, "fault": {"kind": facts.get("fault_kind", "error")}}
            )
        values = {k: point.values[k] for k in study.grid}
        rows.append(StudyRow(study.name, values, point.seed if counted else None, run, metrics))
    return rows
