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

from safesync.exceptions import ConfigError

STUDY_KEYS = ("title", "experiment", "set", "quick", "quick_seeds", "sweep", "figures")
SWEEP_KEYS = ("grid", "seeds")
SUMMARY_METRICS = (
    "min_joint_limit_margin_rad",
    "max_joint_speed_over_limit",
    "max_torque_over_limit",
    "torque_saturated_rows",
)
"""Summary keys the results table takes as they are (one number each)."""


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

        The file is read like an experiment file (:func:`safesync.settings.yaml_source.
        load_yaml`): UTF-8, duplicate keys refused with both lines, YAML 1.2 floats.

        Raises:
            ConfigError: An unreadable or non-UTF-8 file, duplicate, unknown or missing keys, a
                missing experiment file, a bad grid, seeds that are not whole numbers >= 1
                (``true`` included).
        """
        from safesync.settings.yaml_source import load_yaml

        path = Path(path)
        document = load_yaml(path).data
        if not isinstance(document, Mapping):
            raise ConfigError(f"{path}: a study file is a mapping with keys {STUDY_KEYS}")
        data: Mapping[str, Any] = document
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
            if value is not None and not _whole_number(value):
                raise ConfigError(f"{path}: {key}: a whole number >= 1, got {value!r}")
        if not isinstance(data.get("figures", False), bool):
            raise ConfigError(f"{path}: figures: true or false, got {data['figures']!r}")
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
            figures=data.get("figures", False),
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


def _whole_number(value: object) -> bool:
    """An int >= 1 that is not a bool (``True`` is an int to Python, not a seed count)."""
    return isinstance(value, int) and not isinstance(value, bool) and value >= 1


def load_studies(folder: str | Path) -> dict[str, Study]:
    """Every ``*.yaml`` study of a folder, by name.

    Raises:
        ConfigError: The folder does not exist, is not a folder or holds no ``*.yaml``
            study; or a study file is invalid (:meth:`Study.load`).
    """
    folder = Path(folder)
    if not folder.is_dir():
        what = "does not exist" if not folder.exists() else "is not a folder"
        raise ConfigError(f"--studies {folder}: {what}; give a folder of study files")
    paths = sorted(p for p in folder.glob("*.yaml") if p.is_file())
    if not paths:
        raise ConfigError(f"--studies {folder}: no study file (*.yaml) in it")
    return {p.stem: Study.load(p) for p in paths}


def study_spec(study: Study, quick: bool):
    """The study as a :class:`safesync.sweep.SweepSpec`: every point's config built and
    validated, nothing run.

    Raises:
        ConfigError: A point's config is invalid (named with the study file).
    """
    from safesync.sweep import SweepSpec

    overrides = [*study.overrides, *(study.quick if quick else ())]
    try:
        return SweepSpec.from_file(study.experiment, overrides, study.sweep_section(quick))
    except ConfigError as error:
        raise ConfigError(f"study {study.source}: {error}") from error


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
    relative error of zeta_j-hat at the end, ``peak_torque`` max_i max_t |tau_i| [N m],
    ``bound_ratio_after_stop`` the same ratio as ``max_bound_ratio`` after a supervisor's stop
    (the arm held, no longer synchronized; None without a stop); ``min_joint_limit_margin_rad``,
    ``max_joint_speed_over_limit``, ``max_torque_over_limit`` and ``torque_saturated_rows`` are
    the summary's (:mod:`safesync.results.summary`; None in a summary written before they were).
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
        "bound_ratio_after_stop": largest("max_abs_ep_over_km_after_stop"),
        **{key: summary.get(key) for key in SUMMARY_METRICS},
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
    from safesync.sweep import run_sweep
    from safesync.sweep.runner import run_folder

    spec = study_spec(study, quick)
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
