"""Sweep benchmark: process-pool throughput for 1 and 2 workers, and the sweep machinery's
overhead against bare in-process runs.

Usage: ``python benchmarks/bench_sweep.py [--runs 24] [--duration 5] [--repeat 3]`` (from the
repository root). One delay grid of the tuned paper scenario (``--runs`` delays in [0, 0.9] s,
``--duration`` s each, time series written, no figures), made four ways in this one process,
``--repeat`` times (medians; the machine is noisy):

* ``bare``: :func:`safesync.experiment.runner.run_experiment` per point, one after the other in
  this process (what a user's loop would do; warm: numba kernels already loaded);
* ``serial``: :func:`safesync.sweep.run_sweep` with the serial engine: the same runs through the
  sweep machinery (expansion, hashing, row files, the table) in this process. Overhead =
  serial / bare - 1 (target <= 5 %);
* ``process, 1 worker`` and ``process, 2 workers``: the fork-server process pool, pool start
  included. Throughput ratio = runs/s with 2 workers / runs/s with 1 (target >= 1.8 on 2 cores).

Prints the markdown table of ``docs/performance.md`` ("Sweeps").
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import tempfile
import time
from pathlib import Path

from safesync.experiment.runner import run_experiment
from safesync.sweep import SweepSpec, run_sweep

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "paper_planar2dof_tuned.yaml"


def _timed(work) -> float:
    start = time.perf_counter()
    work()
    return time.perf_counter() - start


def measure(spec: SweepSpec, scratch: Path) -> dict[str, float]:
    """Wall time [s] of each way of making the sweep's runs (fresh folders each time)."""
    if scratch.exists():
        shutil.rmtree(scratch)

    def bare() -> None:
        for point in spec.points:
            run_experiment(point.config, scratch / "bare" / point.key, plots=False)

    def sweep(name: str, **engine) -> None:
        run_sweep(spec, scratch / name, figures=False, **engine)

    return {
        "bare": _timed(bare),
        "serial": _timed(lambda: sweep("serial", engine="serial")),
        "process, 1 worker": _timed(lambda: sweep("p1", engine="process", workers=1)),
        "process, 2 workers": _timed(lambda: sweep("p2", engine="process", workers=2)),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=24, help="runs in the sweep")
    parser.add_argument("--duration", type=float, default=5.0, help="simulated time per run [s]")
    parser.add_argument("--repeat", type=int, default=3, help="repetitions (medians)")
    args = parser.parse_args()
    spec = SweepSpec.from_file(
        CONFIG,
        [f"simulation.duration={args.duration}"],
        {"grid": {"delay.T": {"start": 0.0, "stop": 0.9, "num": args.runs}}},
    )
    with tempfile.TemporaryDirectory(prefix="bench-sweep-") as tmp:
        run_experiment(spec.points[0].config, Path(tmp) / "warm", plots=False)  # load kernels
        one = SweepSpec.from_config(spec.base, {"grid": {"delay.T": [0.0]}})
        run_sweep(one, Path(tmp) / "warm-sweep", engine="serial", figures=False)  # pandas, ...
        samples = [measure(spec, Path(tmp) / f"r{i}") for i in range(args.repeat)]
    wall = {k: statistics.median(s[k] for s in samples) for k in samples[0]}
    overhead = statistics.median(s["serial"] / s["bare"] - 1 for s in samples)
    ratio = statistics.median(
        s["process, 1 worker"] / s["process, 2 workers"] for s in samples
    )  # runs/s(2) / runs/s(1) = wall(1) / wall(2)
    runs = len(spec.points)
    print(f"{runs} runs of {args.duration:g} s (tuned paper scenario, delay grid), "
          f"medians of {args.repeat}")  # fmt: skip
    print()
    print("| how | wall [s] | runs/s |")
    print("|---|---:|---:|")
    for name, seconds in wall.items():
        print(f"| {name} | {seconds:.2f} | {runs / seconds:.2f} |")
    print()
    print(f"sweep machinery overhead (serial / bare - 1): {100 * overhead:+.1f} % (target <= 5 %)")
    print(f"2 workers / 1 worker throughput: {ratio:.2f}x (target >= 1.8x on 2 cores)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
