"""Per-tick cost of the supervisor's step (issue 18, item 1) inside a supervised run.

Runs a shipped supervised config (default: the tuned paper channel scenario, 10 s) with the
method the supervised loop calls, ``SafetySupervisor.step_into`` (``step`` in a tree before it),
wrapped by a timer (``time.thread_time_ns``: CPU time of this thread, which the other processes
on shared cores inflate less than the wall clock; about 1 us per reading on this machine) and
prints the median, p10 and p90; ``--phases`` times the methods of :data:`PHASES` too,
``--profile`` runs cProfile over the same run instead and prints the functions under the step
by own time, ``--memory`` the traced peak per step. The same script times the trees before and
after a change (``PYTHONPATH=<tree>/src``), alternated one process each. ``--ideal CONFIG``
times instead the reference of issue 18's target in the same measure: the ideal loop's tick
(``IdealDelayLoop.tick``: the compiled controller step, its commit and its recording in one
call, and the Python around it) of an unsupervised config (``paper_planar2dof_tuned``: the same
robot, gains and human), and the compiled call alone (``IdealDelayLoop.step_durations_ns``,
wall clock). ``--paired ROUNDS`` runs both in one process, alternated ROUNDS times (a
supervised run, then an ideal run, per round), and prints each round's medians and their
ratio: the two sides of a round see the same machine (this machine's speed changes by up to
1.6x between processes and from one minute to the next: a ratio of two separate processes
carries that noise).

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
import tracemalloc
from pathlib import Path

from safesync.control.synchronization_controller import SynchronizationController
from safesync.experiment.runner import run_experiment
from safesync.safety.supervisor import SafetySupervisor
from safesync.settings.experiment import load_experiment
from safesync.simulation.control_loops import IdealDelayLoop


def timed_run(
    config_name: str, duration: float, profile: bool, memory: bool = False,
    clock=time.thread_time_ns,
) -> tuple[list[float], list[float]]:  # fmt: skip
    """Per-tick times [us] on ``clock`` (CPU time by default) of ``SafetySupervisor.step`` and,
    inside it, of the controller's ``compute_into`` (empty when the tree's supervisor does not
    call it); with ``memory`` the traced peak of each step [B] (tracemalloc) instead."""
    config = load_experiment(config_name, [f"simulation.duration={duration}"])
    ticks: list[float] = []
    computes: list[float] = []
    # what the supervised loop calls: step_into (a tree before it: step)
    method = "step_into" if hasattr(SafetySupervisor, "step_into") else "step"
    original = getattr(SafetySupervisor, method)
    original_compute = SynchronizationController.compute_into

    def timed_compute(self, *args, **kwargs):
        start = clock()
        out = original_compute(self, *args, **kwargs)
        computes.append((clock() - start) / 1e3)
        return out

    profiler = cProfile.Profile()

    def timed(self, *args, **kwargs):
        if memory:
            before = tracemalloc.get_traced_memory()[0]
            tracemalloc.reset_peak()
            out = original(self, *args, **kwargs)
            ticks.append(float(tracemalloc.get_traced_memory()[1] - before))
            return out
        if profile and len(ticks) >= 100:  # warm ticks only
            out = profiler.runcall(original, self, *args, **kwargs)
            ticks.append(0.0)
            return out
        start = clock()
        out = original(self, *args, **kwargs)
        ticks.append((clock() - start) / 1e3)
        return out

    setattr(SafetySupervisor, method, timed)
    if not (profile or memory):
        SynchronizationController.compute_into = timed_compute  # type: ignore[method-assign]
    try:
        with tempfile.TemporaryDirectory() as folder:
            run_experiment(config, Path(folder) / "run", plots=False, series=False)
            if profile:
                pstats.Stats(profiler).sort_stats("tottime").print_stats(40)
    finally:
        setattr(SafetySupervisor, method, original)
        SynchronizationController.compute_into = original_compute  # type: ignore[method-assign]
    return ticks, computes


def timed_ideal_run(
    config_name: str, duration: float, clock=time.thread_time_ns
) -> tuple[list[float], list[float]]:
    """Per-tick CPU times [us] of ``IdealDelayLoop.tick`` and the wall times [us] of its
    compiled call (``step_durations_ns``) in a run of an unsupervised config."""
    config = load_experiment(config_name, [f"simulation.duration={duration}"])
    ticks: list[float] = []
    durations: list[int] = []
    original = IdealDelayLoop.tick
    original_init = IdealDelayLoop.__init__

    def collecting_init(self, *args, **kwargs):
        original_init(self, *args, **kwargs)
        self.step_durations_ns = durations

    def timed(self, *args, **kwargs):
        start = clock()
        out = original(self, *args, **kwargs)
        ticks.append((clock() - start) / 1e3)
        return out

    IdealDelayLoop.tick = timed  # type: ignore[method-assign]  # the benchmark's timer
    IdealDelayLoop.__init__ = collecting_init  # type: ignore[method-assign]  # (as above)
    try:
        with tempfile.TemporaryDirectory() as folder:
            run_experiment(config, Path(folder) / "run", plots=False, series=False)
    finally:
        IdealDelayLoop.tick = original  # type: ignore[method-assign]
        IdealDelayLoop.__init__ = original_init  # type: ignore[method-assign]
    return ticks, [d / 1e3 for d in durations]


def paired_rounds(config_name: str, ideal_name: str, duration: float, rounds: int) -> None:
    """``--paired``: per round, on the wall clock (``perf_counter_ns``: one clock for the three
    figures; a reading costs about 0.1 us, ``thread_time_ns`` about 1 us), the supervised run's
    ``step_into`` median, the ideal run's tick median and its compiled call's, and the ratios
    of the first to the other two; then the median of each ratio over the rounds."""
    to_tick, to_call = [], []
    for round_number in range(1, rounds + 1):
        ticks, _ = timed_run(config_name, duration, profile=False, clock=time.perf_counter_ns)
        ideal_ticks, calls = timed_ideal_run(ideal_name, duration, clock=time.perf_counter_ns)
        step, tick = statistics.median(ticks[100:]), statistics.median(ideal_ticks[100:])
        call = statistics.median(calls[100:])
        to_tick.append(step / tick)
        to_call.append(step / call)
        print(
            f"round {round_number}, load {os.getloadavg()[0]:.2f}: supervisor step {step:.1f} us,"
            f" ideal tick {tick:.1f} us, its compiled call {call:.1f} us; ratios "
            f"{to_tick[-1]:.2f} (tick), {to_call[-1]:.2f} (call)"
        )
    for name, ratios in (("ideal tick", to_tick), ("compiled call", to_call)):
        print(
            f"{config_name} against {ideal_name}'s {name}, {duration:g} s, {rounds} rounds, wall "
            f"clock: median ratio {statistics.median(ratios):.2f} (range {min(ratios):.2f}-"
            f"{max(ratios):.2f})"
        )


PHASES = (
    ("safesync.safety.supervisor", "SafetySupervisor", "_checked_inputs"),
    ("safesync.safety.supervisor", None, "checked_tick_inputs"),
    ("safesync.safety.sample_gate", "SampleGate", "receive"),
    ("safesync.safety.sample_gate", "SampleGate", "reference"),
    ("safesync.safety.sample_gate", "SampleGate", "reference_into"),
    ("safesync.safety.supervisor", "SafetySupervisor", "_choose_reference"),
    ("safesync.safety.supervisor", "SafetySupervisor", "_check_reference"),
    ("safesync.safety.supervisor", "SafetySupervisor", "_controlled_step"),
    ("safesync.control.synchronization_controller", "SynchronizationController", "commit"),
    ("safesync.safety.torque_guard", "TorqueGuard", "apply"),
    ("safesync.safety.torque_guard", "TorqueGuard", "apply_into"),
    ("safesync.safety.supervisor", "SafetySupervisor", "_output"),
    ("safesync.safety.supervisor", "SafetySupervisor", "_finish"),
)
"""The methods ``--phases`` times (class attributes, or module functions where the class is
None, wrapped by a timer; nested ones overlap; a name the tree does not have is skipped, so
one script times the trees before and after a change)."""


def wrap_phases() -> dict[str, list[float]]:
    """Wraps the methods of :data:`PHASES` with ``thread_time_ns`` timers; returns their lists."""
    import importlib

    times: dict[str, list[float]] = {}
    for module_name, class_name, method in PHASES:
        module = importlib.import_module(module_name)
        owner = module if class_name is None else getattr(module, class_name)
        inner = getattr(owner, method, None)
        if inner is None:
            continue
        values: list[float] = []
        times[f"{class_name or module_name}.{method}"] = values

        def timed(*args, _inner=inner, _values=values, **kwargs):
            start = time.thread_time_ns()
            out = _inner(*args, **kwargs)
            _values.append((time.thread_time_ns() - start) / 1e3)
            return out

        setattr(owner, method, timed)
    return times


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--config", default="paper_planar2dof_tuned_channel")
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--profile", action="store_true")
    parser.add_argument("--memory", action="store_true", help="traced peak per step [B]")
    parser.add_argument("--phases", action="store_true", help="median per-call of PHASES")
    parser.add_argument("--ideal", metavar="CONFIG", help="time the ideal loop's tick instead")
    parser.add_argument(
        "--paired", type=int, metavar="ROUNDS", help="alternate with --ideal (default: "
        "paper_planar2dof_tuned) in one process, ROUNDS rounds, and print the ratios",
    )  # fmt: skip
    args = parser.parse_args()
    if args.paired:
        paired_rounds(
            args.config, args.ideal or "paper_planar2dof_tuned", args.duration, args.paired
        )
        return
    if args.ideal:
        ticks, calls = timed_ideal_run(args.ideal, args.duration)
        warm, compiled = sorted(ticks[100:]), calls[100:]
        print(
            f"{args.ideal} {args.duration:g} s, load {os.getloadavg()[0]:.2f}: ideal loop tick "
            f"(CPU time) median {statistics.median(warm):.1f} us, p10 {warm[len(warm) // 10]:.1f}"
            f" us, p90 {warm[9 * len(warm) // 10]:.1f} us; its compiled call (wall) median "
            f"{statistics.median(compiled):.1f} us ({len(warm)} warm ticks)"
        )
        return
    phases = wrap_phases() if args.phases else {}
    if args.memory:
        tracemalloc.start()
    ticks, computes = timed_run(args.config, args.duration, args.profile, args.memory)
    if args.memory:
        peaks = ticks[100:]
        print(
            f"traced peak per step: median {statistics.median(peaks):.0f} B, max {max(peaks):.0f} B"
        )
        return
    for name, values in phases.items():
        if len(values) > 100:
            print(
                f"  {name}: median {statistics.median(values[100:]):.1f} us ({len(values)} calls)"
            )
    warm = ticks[100:]
    warm.sort()
    if len(computes) > 100:
        print(
            f"controller compute_into inside it: median {statistics.median(computes[100:]):.1f} us"
        )
    print(
        f"{args.config} {args.duration:g} s, load {os.getloadavg()[0]:.2f}: "
        f"{len(warm)} warm ticks, "
        f"median {statistics.median(warm):.1f} us, p10 {warm[len(warm) // 10]:.1f} us, "
        f"p90 {warm[9 * len(warm) // 10]:.1f} us"
    )


if __name__ == "__main__":
    main()
