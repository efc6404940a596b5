"""Batched engine benchmark: the cost per scenario of K runs in lockstep against the single-run
plant floor measured in the same process.

Usage: ``python benchmarks/bench_batched.py [--scenarios 64] [--duration 50] [--repeat 3]
[--threads 1 2]`` (from the repository root). The scenarios are the tuned paper scenario
(``configs/paper_planar2dof_tuned.yaml``, 50 s) on a k_r x delay grid (``--scenarios`` points:
k_r in [0.05, 0.2] times T in [0, 0.45] s, as square as the number allows). Per repetition:

* ``floor``: the single-run plant floor of the grid's first point
  (:func:`safesync.benchmarking.plant_floor_s`: four ``pinocchio.aba`` calls from Python per
  plant step and one forward kinematics with Jacobian per control step, over the states of its
  one-by-one run), timed before and after each batched measurement (the median);
* ``single``: that one-by-one run's closed loop (``run_closed_loop``), for scale;
* ``batched, N thread(s)``: :func:`safesync.simulation.batched_loop.run_batched_closed_loop` of
  all the scenarios (assembled beforehand, as the batched engine does; the human references,
  the record stacking and the loop are timed), divided by the number of scenarios;
* ``batched, W worker processes``: W processes (``--workers``), each running its share of the
  scenarios as one batch with one thread, started together after their assembly (what
  ``safesync sweep --workers W`` does with its batches); from the first start to the last end,
  divided by the number of scenarios.

Each ratio (per scenario / floor) is taken within a repetition, then the median over the
repetitions (the machine is noisy). For one thread the CPU-time ratio (``time.process_time``
of the batch against that of the floor) is printed too: on a machine shared with other work it
does not move with the load the way wall times do. Targets (issue 12): <= 0.8 with one
thread, <= 0.5 with two (threads, or two worker processes). Prints the markdown table of
``docs/performance.md`` ("Batched engine").
"""

from __future__ import annotations

import argparse
import math
import multiprocessing
import statistics
import time
from pathlib import Path

import numpy as np

from safesync.benchmarking import plant_floor_s
from safesync.experiment.runner import prepare_run
from safesync.settings import load_experiment
from safesync.simulation.batched_loop import run_batched_closed_loop
from safesync.simulation.closed_loop import run_closed_loop
from safesync.sweep.batching import batch_member

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "paper_planar2dof_tuned.yaml"


def grid(scenarios: int) -> list[list[str]]:
    """The k_r x delay overrides of ``scenarios`` points."""
    delays = int(math.sqrt(scenarios))
    while scenarios % delays:
        delays -= 1
    gains = scenarios // delays
    return [
        [f"controller.k_r={k_r:.6g}", f"delay.T={delay:.6g}"]
        for delay in np.linspace(0.0, 0.45, delays)
        for k_r in np.linspace(0.05, 0.2, gains)
    ]


def _prepared(overrides: list[str], duration: float):
    return prepare_run(load_experiment(CONFIG, [f"simulation.duration={duration}", *overrides]))


def _members(points: list[list[str]], duration: float):
    """The batch members of ``points`` (assembled as the engine does) and their time base."""
    prepared = [_prepared(p, duration) for p in points]
    return [batch_member(p) for p in prepared], prepared[0].parts.simulation


def _half_batch(args) -> tuple[float, float, int]:
    """A worker's batch: prepared, then run after the barrier; (start, end) [s], completed."""
    points, duration, barrier = args
    members, settings = _members(points, duration)
    barrier.wait()
    start = time.perf_counter()  # CLOCK_MONOTONIC: comparable between the processes
    results = run_batched_closed_loop(members, settings, 1)
    return start, time.perf_counter(), sum(r.completed for r in results)


def measure_workers(points: list[list[str]], duration: float, workers: int) -> tuple[float, int]:
    """Wall [s] per scenario of ``workers`` processes each running its share of the batch at
    once (one thread each), from the first start to the last end; and the runs completed."""
    context = multiprocessing.get_context("forkserver")
    shares = [points[i::workers] for i in range(workers)]
    with context.Manager() as manager, context.Pool(workers) as pool:
        barrier = manager.Barrier(workers)
        spans = pool.map(_half_batch, [(share, duration, barrier) for share in shares])
        # The workers end normally, not by the pool's terminate (SIGTERM) on leaving the block:
        # a worker that ran a batch holds numba's thread-launch lock (a multiprocessing RLock,
        # a POSIX semaphore in the resource tracker), which only its exit handlers release.
        pool.close()
        pool.join()
    wall = max(end for _, end, _ in spans) - min(start for start, _, _ in spans)
    return wall / len(points), sum(done for _, _, done in spans)


def measure(
    points: list[list[str]], duration: float, threads: list[int], workers: int
) -> dict[str, float]:
    """One repetition: floor, single run and the batched walls [s] (fresh objects each).

    The floor is timed before and after each batched measurement (its median is the
    repetition's floor), so a change of the machine's load during the repetition hits both.
    """
    single = _prepared(points[0], duration)
    parts = single.parts
    result = run_closed_loop(
        parts.robot.plant, single.loop, parts.human, parts.initial_state, parts.simulation
    )
    floors, floor_cpu = [], []

    def floor() -> None:
        cpu = time.process_time()
        floors.append(plant_floor_s(parts, result.series))
        floor_cpu.append(time.process_time() - cpu)

    floor()
    walls = {"single": result.wall_s}
    for count in threads:
        members, settings = _members(points, duration)
        start, cpu = time.perf_counter(), time.process_time()
        results = run_batched_closed_loop(members, settings, count)
        walls[f"batched, {count} thread(s)"] = (time.perf_counter() - start) / len(points)
        walls[f"cpu, {count}"] = (time.process_time() - cpu) / len(points)
        walls[f"completed, {count}"] = sum(r.completed for r in results)
        floor()
    if workers > 1:
        wall, done = measure_workers(points, duration, workers)
        walls[f"batched, {workers} worker processes"] = wall
        walls[f"completed, {workers} workers"] = done
        floor()
    walls["floor"] = statistics.median(floors)
    walls["floor cpu"] = statistics.median(floor_cpu)
    return walls


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenarios", type=int, default=64, help="scenarios in the batch")
    parser.add_argument("--duration", type=float, default=50.0, help="simulated time [s]")
    parser.add_argument("--repeat", type=int, default=3, help="repetitions (medians)")
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2],
                        help="abaInParallel threads to measure")  # fmt: skip
    parser.add_argument(
        "--workers",
        type=int,
        default=2,
        help="worker processes, each with its share of the batch (1: skip)",
    )
    args = parser.parse_args()
    points = grid(args.scenarios)
    measure(points[:4], 0.1, args.threads, args.workers)  # load every compiled kernel
    samples = [
        measure(points, args.duration, args.threads, args.workers) for _ in range(args.repeat)
    ]
    print(f"{len(points)} scenarios of {args.duration:g} s (tuned paper scenario, k_r x T grid), "
          f"medians of {args.repeat}")  # fmt: skip
    print()
    print("| what | wall per scenario [s] | / single-run floor |")
    print("|---|---:|---:|")
    names = ["floor", "single", *(f"batched, {t} thread(s)" for t in args.threads)]
    if args.workers > 1:
        names.append(f"batched, {args.workers} worker processes")
    for name in names:
        wall = statistics.median(s[name] for s in samples)
        ratio = statistics.median(s[name] / s["floor"] for s in samples)
        print(f"| {name} | {wall:.4f} | {ratio:.2f} |")
    if 1 in args.threads:
        ratio = statistics.median(s["cpu, 1"] / s["floor cpu"] for s in samples)
        print(f"| batched, 1 thread, CPU time (process_time, robust to the load) | "
              f"{statistics.median(s['cpu, 1'] for s in samples):.4f} | {ratio:.2f} |")  # fmt: skip
    print()
    for t in args.threads:
        done = min(s[f"completed, {t}"] for s in samples)
        print(f"batched, {t} thread(s): {done} of {len(points)} scenarios completed")
    if args.workers > 1:
        done = min(s[f"completed, {args.workers} workers"] for s in samples)
        print(f"batched, {args.workers} workers: {done} of {len(points)} scenarios completed")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
