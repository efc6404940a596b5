"""safesync: safe task-space synchronization of robots with time-delayed human motion.

Implements Bhattacharya, Guthikonda and Dani, "Safe Task Space Synchronization with
Time-Delayed Information": a Barrier Lyapunov Function keeps each Cartesian error inside its
bound, an integral concurrent learning (ICL) law learns the kinematic parameters and a gradient
law learns the dynamic ones, for any fully actuated arm described by a URDF.
"""

__version__ = "0.1.0"

from safesync.compile_cache import use_source_keyed_cache as _use_source_keyed_cache

_use_source_keyed_cache()  # before any compiled function is made (see safesync.compile_cache)

__all__ = ["__version__", "load_run"]


def __getattr__(name: str):
    """``safesync.load_run`` without importing numpy at ``import safesync`` (PEP 562)."""
    if name == "load_run":
        from safesync.experiment.series_format import load_run

        return load_run
    raise AttributeError(f"module 'safesync' has no attribute {name!r}")
