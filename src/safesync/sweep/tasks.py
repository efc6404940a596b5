"""One run of a sweep as a task any engine can execute: plain data in, a record out.

A :class:`RunTask` carries the run's experiment either as a path-resolving config dict (the
worker shares this filesystem: process pool, serial) or as a :class:`~safesync.sweep.
config_files.Bundle` (a Dask worker, which may not), and says where the run folder goes:

* ``folder`` given: the worker writes the run folder there itself and ``row.json`` last;
* ``folder`` None: the worker writes into a temporary folder and returns every file's bytes in
  the record; the client stores them (:func:`store_record`), ``row.json`` last.

:func:`execute_task` never raises for a bad run: an input the experiment refuses at assembly
(e.g. a start outside the bounds at this delay) and an unexpected exception are rows with
status ``error``; a fault in the loop is a row with status ``fault``. A run interrupted by a
signal (its summary's fault is ``interrupted``) is not a result: its record has ``row`` None and
the run is made again when the sweep is resumed.
"""

from __future__ import annotations

import contextlib
import signal
import tempfile
import time
import traceback
from collections.abc import Iterator
from pathlib import Path
from typing import Any, NamedTuple

from safesync.exceptions import InputError
from safesync.results.config_files import Bundle, unpack
from safesync.results.run_folder import write_bytes, write_text, write_yaml
from safesync.settings import experiment_from_dict
from safesync.sweep.table import error_facts, run_facts, write_row
from safesync.version import __version__

#: Kind of the fault that marks a run stopped by a signal (not a result).
INTERRUPTED = "interrupted"


class RunTask(NamedTuple):
    """Everything a worker needs to make one run.

    Attributes:
        key: The run's config hash.
        config: The experiment as plain data with absolute paths (``bundle`` None), else unused.
        bundle: The experiment with the content of its files, for workers without this
            filesystem; None to load ``config`` as it is.
        folder: Run folder the worker writes (same filesystem), or None to return the files.
        series: Write the time series (False: ``--summaries-only``).
        plots: Write the run's own figures.
    """

    key: str
    config: dict[str, Any] | None
    bundle: Bundle | None
    folder: str | None
    series: bool = True
    plots: bool = False


class RunRecord(NamedTuple):
    """What a worker returns.

    Attributes:
        key: The run's config hash.
        facts: The row facts (:mod:`safesync.sweep.table`), or None when interrupted.
        files: Relative path -> bytes of the run folder when the task had no ``folder``.
        stored: The worker wrote ``row.json`` itself (the task had a ``folder``).
        interrupted_by: The signal that interrupted the run (then ``facts`` is None).
    """

    key: str
    facts: dict[str, Any] | None
    files: dict[str, bytes] | None = None
    stored: bool = False
    interrupted_by: int | None = None


@contextlib.contextmanager
def _output_folder(task: RunTask) -> Iterator[Path]:
    if task.folder is not None:
        folder = Path(task.folder)
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "error.txt").unlink(missing_ok=True)  # of an earlier, unfinished attempt
        yield folder
    else:
        with tempfile.TemporaryDirectory(prefix="safesync-run-") as tmp:
            yield Path(tmp)


def load_task_config(task: RunTask):
    """The validated experiment of a task (from its bundle or its config)."""
    if task.bundle is not None:
        return experiment_from_dict(
            task.bundle.data, f"run {task.key}", base_dir=unpack(task.bundle)
        )
    if task.config is None:
        raise InputError(f"run {task.key}: the task has neither a config nor a bundle")
    return experiment_from_dict(task.config, f"run {task.key}")



def _folder_files(folder: Path) -> dict[str, bytes]:
    return {
        str(path.relative_to(folder)): path.read_bytes()
        for path in sorted(folder.rglob("*"))
        if path.is_file()
    }


def execute_task(task: RunTask) -> RunRecord:
    """Makes one run (see the module docstring); never raises for a bad run."""
    from safesync.experiment.runner import run_experiment  # heavy: imported on the worker

    start = time.perf_counter()
    version = __version__
    with _output_folder(task) as folder:
        try:
            config = load_task_config(task)
            outcome = run_experiment(
                config, folder, overwrite=True, plots=task.plots, series=task.series
            )
        except KeyboardInterrupt as exc:  # a signal before the loop started: not a result
            number = getattr(exc, "signal_number", signal.SIGINT)
            return RunRecord(task.key, None, interrupted_by=int(number))
        except Exception as exc:  # input refused at assembly, or a bug: a row, not a crash
            facts = error_facts(exc, time.perf_counter() - start, version)
            write_text(folder / "error.txt", traceback.format_exc())
        else:
            interruption = outcome.summary.get("interruption")
            fault = outcome.summary.get("fault")
            if interruption is not None or (fault is not None and fault.get("kind") == INTERRUPTED):
                number = (interruption or {}).get("signal_number", signal.SIGINT)
                return RunRecord(task.key, None, interrupted_by=int(number))
            facts = run_facts(outcome.summary, time.perf_counter() - start, version)
        if task.folder is not None:
            write_row(folder, task.key, facts)
            return RunRecord(task.key, facts, stored=True)
        return RunRecord(task.key, facts, _folder_files(folder))


def store_record(record: RunRecord, folder: Path, resolved_config: dict[str, Any]) -> None:
    """Writes what the worker did not on the client's side: a returned run folder's files and
    the resolved config as the client knows it (the worker's names the bundle's cache paths),
    then ``row.json`` (also for a run whose worker died, which wrote nothing)."""
    if record.stored:
        return
    for name, content in (record.files or {}).items():
        write_bytes(folder / name, content)
    if record.files is not None:
        write_yaml(folder / "config.resolved.yaml", resolved_config)
    if record.facts is not None:
        write_row(folder, record.key, record.facts)
