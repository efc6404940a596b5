"""Cost of the safety layer's additions per control step (issue 7 target: <= 2 us).

Measures, on the planar arm's sizes (n = 2) and the UR5's (n = 3), what the safety layer adds
per control tick, against what the supervisor did before it (the current barrier margin,
``barrier.margin_value``):

* supervised loop: the one compiled call :meth:`SafetyChecks.check
  <safesync.safety.safety_kernel.SafetyChecks.check>` that the supervisor makes per running
  tick (predicted barrier margin, predicted joint speeds with their three-tick history: the
  trend, the growing-alternation test and the stop's ramp, whose jerk is finite here; the
  speed stop test, the velocity brake), with the brake idle (every run that respects its
  limits) and engaged (plus the subtraction tau - b the supervisor then does). The speeds are
  the same on every call, so the alternation test exits at its first comparison (its full path
  is a few more multiplications);
* ideal loop: the effort-limit clip of the applied torque (``torque_guard.clipped``).

Medians over rounds of short batches, the cases round-robin within each round (so a change
of the machine's load hits them alike), in one process; the load average is printed.

    .venv/bin/python benchmarks/bench_safety_layer.py
"""

from __future__ import annotations

import os
import statistics
import time

import numpy as np

from safesync.control.barrier import margin_value
from safesync.safety.safety_kernel import SafetyChecks, SafetyParameters
from safesync.safety.torque_guard import clipped

BATCH = 5000
ROUNDS = 41


def batch_us(function, *args) -> float:
    """The time of one call [us], from one batch of BATCH calls."""
    start = time.perf_counter()
    for _ in range(BATCH):
        function(*args)
    return (time.perf_counter() - start) / BATCH * 1e6


def medians_us(cases: dict[str, tuple]) -> dict[str, float]:
    """Median over ROUNDS of each case's per-call time [us]; the cases go round-robin inside
    every round, so a change of the machine's load hits all of them alike."""
    times: dict[str, list[float]] = {name: [] for name in cases}
    for _ in range(ROUNDS):
        for name, (function, *args) in cases.items():
            times[name].append(batch_us(function, *args))
    return {name: statistics.median(values) for name, values in times.items()}


def checked_and_braked(checks: SafetyChecks, error, qdot, torque):
    """The supervisor's running tick: the check, and tau - b when the brake engaged."""
    _, _, braking = checks.check(error, qdot)
    return torque - checks.outputs.brake if braking else torque


def main() -> None:
    rng = np.random.default_rng(0)
    print(f"load average (1, 5, 15 min): {os.getloadavg()}")
    print("| n | before: margin [us] | check, brake idle [us] | check, brake engaged [us] "
          "| added per tick [us] | ideal-loop clip [us] |")  # fmt: skip
    print("|---|---|---|---|---|---|")
    for n in (2, 3):
        error = rng.uniform(-0.1, 0.1, n)
        bounds = np.full(n, 0.4)
        qdot, torque = rng.uniform(-1, 1, (2, n))
        limits = np.full(n, 3.0)
        checks = SafetyChecks(
            SafetyParameters(
                bounds, limits, np.full(n, 5.0), np.full(n, 2e3), 0.01, 0.02, 0.02, 0.9, 0.8
            ),
            n,
        )
        fast = np.full(n, 2.6)  # above the brake's 0.8 v_max, below the stop's 0.9 v_max
        checks.check(error, fast)
        assert checks.check(error, fast)[2], "the brake must engage in the engaged case"
        lower, upper = -np.full(n, 2.0), np.full(n, 2.0)
        t = medians_us(
            {
                "base": (margin_value, error, bounds),
                "idle": (checked_and_braked, checks, error, qdot, torque),
                "engaged": (checked_and_braked, checks, error, fast, torque),
                "clip": (clipped, torque, lower, upper),
            }
        )
        base, idle, engaged, clip = t["base"], t["idle"], t["engaged"], t["clip"]
        print(f"| {n} | {base:.2f} | {idle:.2f} | {engaged:.2f} | {idle - base:.2f} | {clip:.2f} |")


if __name__ == "__main__":
    main()
