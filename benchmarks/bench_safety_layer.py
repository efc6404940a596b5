"""Cost of the safety layer's additions per control step (issue 7 target: <= 2 us).

Measures, on the planar arm's sizes (n = 2) and the UR5's (n = 3), what the supervisor does per
running tick when a :class:`~safesync.control.joint_safety.JointSafety` record is given: the
predicted barrier margin, the predicted joint-speed check (with its two-tick history) and the
velocity brake. Medians of repeated batches, in one process.

    .venv/bin/python benchmarks/bench_safety_layer.py
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from safesync.control.barrier import margin_value
from safesync.control.margin_prediction import predicted_relative_margin, predicted_speed
from safesync.control.velocity_guard import velocity_brake

BATCH = 20000
REPEATS = 7


def per_call_us(function, *args) -> float:
    """Median over REPEATS batches of the time of one call [us]."""
    times = []
    for _ in range(REPEATS):
        start = time.perf_counter()
        for _ in range(BATCH):
            function(*args)
        times.append((time.perf_counter() - start) / BATCH * 1e6)
    return statistics.median(times)


def additions(error, previous, bounds, qdot, older, limits, gains, torque):
    """The supervisor's per-tick additions (see SafetySupervisor.step)."""
    predicted_relative_margin(error, previous, bounds, 0.01, 0.02)
    speed = predicted_speed(qdot, older, 0.02, 0.02)
    np.any(np.abs(speed) > 0.9 * limits)
    velocity_brake(torque, qdot, limits, gains)


def baseline(error, bounds):
    """What the supervisor did before: the current margin."""
    margin_value(error, bounds)


def main() -> None:
    rng = np.random.default_rng(0)
    print("| n | baseline margin [us] | with the additions [us] | added [us] |")
    print("|---|---|---|---|")
    for n in (2, 3):
        error, previous = rng.uniform(-0.1, 0.1, (2, n))
        bounds = np.full(n, 0.4)
        qdot, older, torque = rng.uniform(-1, 1, (3, n))
        limits = np.full(n, 3.0)
        gains = np.full(n, 5.0)
        base = per_call_us(baseline, error, bounds)
        total = per_call_us(additions, error, previous, bounds, qdot, older, limits, gains, torque)
        print(f"| {n} | {base:.2f} | {base + total:.2f} | {total:.2f} |")


if __name__ == "__main__":
    main()
