"""Per-tick cost of ``SafetySupervisor.step`` (issue 18, item 1) inside a supervised run.

Runs a shipped supervised config (default: the tuned paper channel scenario, 10 s) with the
supervisor's ``step`` wrapped by a timer (``time.thread_time_ns``: CPU time of this thread, which
the other processes on shared cores inflate less than the wall clock) and prints the median,
p90 and the count of ticks per mode; ``--profile`` runs cProfile over the same run instead and
prints the functions under ``SafetySupervisor.step`` by own time.

    PYTHONPATH=src .venv/bin/python benchmarks/bench_supervisor_step.py [--duration 10] [--profile]
"""

from __future__ import annotations

import argparse
import cProfile
import os
import pstats
import statistics
import tempfile
import time
from pathlib import Path

from safesync.experiment.runner import run_experiment
from safesync.safety.supervisor import SafetySupervisor
from safesync.settings.experiment import load_experiment


def timed_run(config_name: str, duration: float, profile: bool) -> list[float]:
    config = load_experiment(config_name, [f"simulation.duration={duration}"])
    ticks: list[float] = []
    original = SafetySupervisor.step

    profiler = cProfile.Profile()

    def timed(self, *args, **kwargs):
        if profile and len(ticks) >= 100:  # warm ticks only
            out = profiler.runcall(original, self, *args, **kwargs)
            ticks.append(0.0)
            return out
        start = time.thread_time_ns()
        out = original(self, *args, **kwargs)
        ticks.append((time.thread_time_ns() - start) / 1e3)
        return out

    SafetySupervisor.step = timed  # type: ignore[method-assign]
    try:
        with tempfile.TemporaryDirectory() as folder:
            run_experiment(config, Path(folder) / "run", plots=False, series=False)
            if profile:
                pstats.Stats(profiler).sort_stats("tottime").print_stats(40)
    finally:
        SafetySupervisor.step = original  # type: ignore[method-assign]
    return ticks


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--config", default="paper_planar2dof_tuned_channel")
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--profile", action="store_true")
    args = parser.parse_args()
    ticks = timed_run(args.config, args.duration, args.profile)
    warm = ticks[100:]
    warm.sort()
    print(
        f"{args.config} {args.duration:g} s, load {os.getloadavg()[0]:.2f}: "
        f"{len(warm)} warm ticks, "
        f"median {statistics.median(warm):.1f} us, p10 {warm[len(warm) // 10]:.1f} us, "
        f"p90 {warm[9 * len(warm) // 10]:.1f} us"
    )


if __name__ == "__main__":
    main()
