"""Sweeps and Monte-Carlo studies: many runs of one experiment, on all cores or a Dask cluster.

    from safesync.sweep import SweepSpec, run_sweep

    spec = SweepSpec.from_file("configs/ur5_3dof.yaml", ["simulation.duration=10"],
                               {"grid": {"delay.T": [0.0, 0.3, 0.6]}, "seeds": 3})
    result = run_sweep(spec, "sweeps/ur5_delay", workers=2)
    result.table   # pandas DataFrame: one row per run (swept values, seed, metrics, faults)

Modules: :mod:`~safesync.sweep.points` (expansion), :mod:`~safesync.results.hashing` (run keys),
:mod:`~safesync.results.config_files` (files that travel to workers), :mod:`~safesync.sweep.tasks`
(one run as a task), :mod:`~safesync.sweep.engines` (serial, process pool, Dask),
:mod:`~safesync.sweep.table` (rows, Parquet/CSV), :mod:`~safesync.sweep.figures`,
:mod:`~safesync.sweep.runner` (resume, lock, signals). The ``sweep:`` YAML section's schema is
in :mod:`safesync.settings` (:class:`~safesync.settings.SweepConfig`).
"""

from safesync.results.hashing import config_hash
from safesync.sweep.points import SweepPoint, expand
from safesync.sweep.runner import SweepResult, SweepSpec, load_table, run_sweep

__all__ = [
    "SweepPoint",
    "SweepResult",
    "SweepSpec",
    "config_hash",
    "expand",
    "load_table",
    "run_sweep",
]
