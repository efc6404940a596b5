"""Runs of a sweep made in lockstep: which runs can share a batch, and one batch made.

Runs share a batch when they share the true plant and the time base: the batch key
(:func:`batch_key`) is the hash of the ``robot`` section with its files by content (the
``nominal`` model left out: it is the controller's, not the plant's), the simulation's rates,
duration and integrator, and the loop kind. The ideal loop alone batches (a ``channel`` or
``safety`` section selects the supervised loop, which reacts to the channel tick by tick), and
only with the fixed-step ``rk4`` integrator and the Pinocchio plant (``plant.engine: mujoco`` steps
MuJoCo run by run); such runs get no key and are made one by one (the
process pool). A gain grid, a delay grid, seeds, perturbed initial estimates and nominal models,
controller variants and torque limits all batch.

:func:`execute_batch` makes a batch: each run is assembled and its folder claimed and begun
as by ``safesync run`` (:func:`~safesync.experiment.runner.prepare_run`,
:func:`~safesync.experiment.runner.begin_run`), the simulations run together
(:func:`~safesync.simulation.batched_loop.run_batched_closed_loop`), and each folder is
finished by the runner's own writer (:func:`~safesync.experiment.runner.finish_run`), then its
``row.json``: each run's folder and row are those of its one-by-one run (its ``run_wall_s`` is
its assembly and writing plus its share of the batch's simulation).
"""

from __future__ import annotations

import contextlib
import datetime
import hashlib
import json
import signal
import time
import traceback
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

from safesync.experiment.interruption import InterruptionGuard
from safesync.results.hashing import canonical_config
from safesync.results.run_folder import claim_run_folder, write_text
from safesync.settings import ExperimentConfig
from safesync.settings.variants import VARIANTS
from safesync.sweep.table import error_facts, run_facts, write_row
from safesync.sweep.tasks import INTERRUPTED, RunRecord, RunTask, load_task_config
from safesync.version import __version__

if TYPE_CHECKING:
    from safesync.experiment.runner import PreparedRun


#: Loop kind of a batched run (the part of the key that says which loop it runs).
IDEAL_LOOP = "ideal"


def batch_key(config: ExperimentConfig) -> str | None:
    """The key of the runs ``config`` can share a batch with, or None (made one by one).

    See the module docstring for what the key holds.
    """
    if config.supervised or config.plant.integrator != "rk4":
        return None
    if config.plant.engine != "pinocchio":  # the batch integrates Pinocchio's ABA in parallel
        return None
    robot = dict(canonical_config(config)["robot"])
    robot.pop("nominal", None)
    s = config.simulation
    data = {
        "robot": robot,
        "simulation": [s.duration, s.plant_rate, s.control_rate, config.plant.integrator],
        "loop": IDEAL_LOOP,
        "prediction": VARIANTS[config.controller.variant].prediction,
    }
    text = json.dumps(data, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def reference_key(config: ExperimentConfig) -> str | None:
    """Runs with equal keys see the same human at every tick (the human, the delay, the time
    base); None for the predictive variant (its reference also depends on its predictor)."""
    if VARIANTS[config.controller.variant].prediction:
        return None
    s = config.simulation
    return repr((config.human, config.delay, s.control_rate, s.duration))


def batch_capacity(config: ExperimentConfig, available_bytes: int | None, sharing: int) -> int:
    """How many runs like ``config`` one batch may hold: a batch keeps every member's recorder,
    controller state and delay line at once (then writes the members one by one), in
    ``available_bytes`` shared by ``sharing`` batches at a time (None: no limit known).

    Raises:
        InputError: The config's robot cannot be built (the run would be refused anyway).
    """
    if available_bytes is None:
        return 1 << 30
    from safesync.assembly.assembly import build_experiment_robot
    from safesync.preflight.resources import estimate_experiment_memory

    estimate = estimate_experiment_memory(config, build_experiment_robot(config), plots=False)
    member = estimate.series_bytes + estimate.controller_bytes + estimate.delay_line_bytes
    budget = available_bytes / max(1, sharing) - estimate.peak_bytes
    return max(1, int(budget // max(1, member)))


def batch_member(prepared):
    """The :class:`~safesync.simulation.batched_loop.BatchMember` of a prepared run
    (:func:`~safesync.experiment.runner.prepare_run`), its reference shared by the runs of one
    :func:`reference_key`."""
    from safesync.simulation.batched_loop import BatchMember

    config, parts, loop = prepared
    return BatchMember(
        parts.robot.plant, loop, parts.human, parts.initial_state, reference_key(config)
    )


def _interrupted(task: RunTask, number: int | None) -> RunRecord:
    return RunRecord(task.key, None, interrupted_by=int(number or signal.SIGINT))


def execute_batch(tasks: Sequence[RunTask], threads: int = 1) -> list[RunRecord]:
    """Makes ``tasks`` (of one batch key, each with its ``folder``) in lockstep.

    Never raises for a bad run: a config refused at assembly is an ``error`` row, a fault is a
    ``fault`` row (the others go on); a run a signal interrupted has no row (``interrupted_by``)
    and is made again when the sweep is resumed. Members the batch cannot take after all
    (continuous joints, another plant) are made one by one
    (:func:`~safesync.sweep.tasks.execute_task`).

    Args:
        tasks: Runs with ``folder`` set (this filesystem).
        threads: Threads of ``pinocchio.abaInParallel``.

    Returns:
        One record per task, in order.
    """
    from safesync.simulation.batched_loop import check_batch
    from safesync.sweep.tasks import execute_task

    version = __version__
    records: dict[int, RunRecord] = {}
    members: list[_Member] = []
    with InterruptionGuard() as guard, contextlib.ExitStack() as folders:
        for index, task in enumerate(tasks):
            try:
                prepared = _prepare_member(task, version)
            except _PreparationInterrupted as stop:
                return [records.get(i) or _interrupted(t, stop.number) for i, t in enumerate(tasks)]
            if isinstance(prepared, RunRecord):
                records[index] = prepared
            else:
                members.append(_Member(index, *prepared))
        batch = [batch_member(member.prepared) for member in members]
        alone: list[int] = []
        if batch:
            try:
                check_batch(batch, members[0].prepared.parts.simulation)
            except Exception:  # another plant or loop after all: one by one
                alone = [member.task_index for member in members]
                members, batch = [], []
        for index in alone:
            records[index] = execute_task(tasks[index])
        if batch:
            records.update(_run_members(tasks, members, batch, guard, folders, threads, version))
    return [records[i] for i in range(len(tasks))]


class _Member(NamedTuple):
    """A task of the batch that assembled: its index in the task list, the prepared run, the
    time it took [s] and when it started."""

    task_index: int
    prepared: PreparedRun
    setup_s: float
    started: datetime.datetime


class _PreparationInterrupted(Exception):
    """A signal (``number``, None if unknown) interrupted the preparation of a member."""

    def __init__(self, number: int | None) -> None:
        super().__init__(number)
        self.number = number


def _task_folder(task: RunTask) -> Path:
    """The run folder of a batched task (a batch writes its members' folders itself)."""
    if task.folder is None:
        raise ValueError("execute_batch needs tasks with a folder")
    return Path(task.folder)


def _prepare_member(
    task: RunTask, version: str
) -> tuple[PreparedRun, float, datetime.datetime] | RunRecord:
    """Prepares one task's run in its folder: (prepared run, seconds taken, start time), or
    the ``error`` row of a config refused at assembly (written to the folder).

    Raises:
        _PreparationInterrupted: A signal interrupted the preparation.
    """
    from safesync.experiment.runner import prepare_run

    start = time.perf_counter()
    folder = _task_folder(task)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "error.txt").unlink(missing_ok=True)  # of an earlier, unfinished attempt
    try:
        prepared = prepare_run(load_task_config(task))
    except KeyboardInterrupt as exc:
        raise _PreparationInterrupted(getattr(exc, "signal_number", None)) from exc
    except Exception as exc:  # refused at assembly (or a bug): a row, not a crash
        facts = error_facts(exc, time.perf_counter() - start, version)
        write_text(folder / "error.txt", traceback.format_exc())
        write_row(folder, task.key, facts)
        return RunRecord(task.key, facts, stored=True)
    return prepared, time.perf_counter() - start, datetime.datetime.now(datetime.UTC)


def _run_members(
    tasks: Sequence[RunTask],
    members: list[_Member],
    batch: list,
    guard: InterruptionGuard,
    folders: contextlib.ExitStack,
    threads: int,
    version: str,
) -> dict[int, RunRecord]:
    """Claims the members' run folders (closed by ``folders``), runs them in lockstep and
    finishes each folder; returns the record of each member by task index (an interrupted
    run's record has no row)."""
    from safesync.experiment.runner import begin_run, finish_run
    from safesync.simulation.batched_loop import run_batched_closed_loop

    records: dict[int, RunRecord] = {}
    claimed = []
    for member in members:
        task = tasks[member.task_index]
        claimed.append(folders.enter_context(
            claim_run_folder(_task_folder(task), explicit=True, overwrite=True)
        ))  # fmt: skip
        begin_run(claimed[-1], member.prepared.config)
    results = run_batched_closed_loop(batch, members[0].prepared.parts.simulation, threads)
    for member, folder, result in zip(members, claimed, results, strict=True):
        task = tasks[member.task_index]
        start = time.perf_counter()
        outcome = finish_run(
            folder, member.prepared, result, guard, task.plots, member.started, task.series
        )
        fault = outcome.summary.get("fault")
        interruption = outcome.summary.get("interruption")
        if interruption is not None or (fault and fault.get("kind") == INTERRUPTED):
            number = (interruption or {}).get("signal_number", guard.received)
            records[member.task_index] = _interrupted(task, number)
            continue
        wall = member.setup_s + result.wall_s + time.perf_counter() - start
        facts = run_facts(outcome.summary, wall, version)
        write_row(_task_folder(task), task.key, facts)
        records[member.task_index] = RunRecord(task.key, facts, stored=True)
    return records
