"""A warm start for the process pools' workers: imported once by their fork server.

A fresh worker's first run costs far more than its later ones (measured in
``docs/performance.md``, "Sweeps": 0.7 s against 0.11 s for a 5 s run of the tuned paper
scenario): it loads every compiled kernel of the loop from numba's cache (about 0.45 s) and
imports the series writers' libraries (pyarrow, and pandas through it; about 0.35 s). A process
pool's workers are forked from a fork server that imports :data:`~safesync.sweep.engines.
WORKER_PRELOAD` first; this module is one of them, and importing it makes two tiny runs of
shipped scenarios (:data:`WARM_UP_EXPERIMENTS`: the ideal loop and the supervised loop, 0.05 s
each, no series files, no figures) in a temporary folder, so the fork server holds the loops'
kernels and every worker forked from it, at the start or after a death, starts with them. The
series writers' libraries are left to the workers' first runs: importing pandas (which pyarrow's
writers use) starts jemalloc's background thread, which a fork server must not hold.

Nothing of a warm-up run reaches a sweep: no file outside the temporary folder, no state (the
kernels are pure functions; each run builds its own plant, controller and records). It starts
no thread: none of the kernels it loads is numba-parallel (which would start numba's thread
pool) and it writes no series, so the fork server forks with the threads its imports made. A
warm-up that fails (a broken install, a full temporary disk) is skipped: a worker then starts
cold, and its own runs report what is wrong.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

#: Shipped experiments run once in the fork server, 0.05 s each: one per loop kind.
WARM_UP_EXPERIMENTS = ("paper_planar2dof_tuned", "paper_planar2dof_tuned_channel")


def warm_up(duration_s: float = 0.05) -> bool:
    """Makes the warm-up runs (module docstring); returns whether they all completed."""
    from safesync.experiment.runner import run_experiment
    from safesync.settings import load_experiment
    from safesync.shipped import experiment_path

    try:
        with tempfile.TemporaryDirectory(prefix="safesync-warm-up-") as folder:
            for name in WARM_UP_EXPERIMENTS:
                config = load_experiment(
                    experiment_path(name), [f"simulation.duration={duration_s}"]
                )
                run_experiment(
                    config, Path(folder) / name, overwrite=True, plots=False, series=False
                )
    except Exception:  # noqa: BLE001 - a cold worker is slower, not wrong (module docstring)
        return False
    return True


warm_up()
