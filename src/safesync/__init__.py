"""safesync: safe task-space synchronization of robots with time-delayed human motion.

Implements Bhattacharya, Guthikonda and Dani, "Safe Task Space Synchronization with
Time-Delayed Information": a Barrier Lyapunov Function keeps each Cartesian error inside its
bound, an integral concurrent learning (ICL) law learns the kinematic parameters and a gradient
law learns the dynamic ones, for any fully actuated arm described by a URDF.
"""

from safesync.compile_cache import use_source_keyed_cache as _use_source_keyed_cache
from safesync.version import __version__

_use_source_keyed_cache()  # before any compiled function is made (see safesync.compile_cache)

__all__ = ["__version__", "compare_runs", "load_run"]


def __getattr__(name: str):
    """``safesync.load_run`` and ``safesync.compare_runs`` without importing numpy at
    ``import safesync`` (PEP 562)."""
    if name == "load_run":
        from safesync.results.series_format import load_run

        return load_run
    if name == "compare_runs":
        from safesync.results.run_comparison import compare_runs

        return compare_runs
    raise AttributeError(f"module 'safesync' has no attribute {name!r}")
