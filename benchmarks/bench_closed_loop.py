"""Closed-loop benchmark: wall time against the plant floor, and the controller step.

Usage: ``python benchmarks/bench_closed_loop.py [--repeat 5] [--json] [--breakdown]`` (run from
the repository root). ``--breakdown`` adds, for the ideal-loop scenarios, where the wall time
goes (``safesync.benchmarking.breakdown_scenario``: each part re-timed alone on the run's data,
in units of the same run's plant floor). Prints the markdown table of ``docs/performance.md``
("Closed loop"): for each scenario the median over the repetitions of the wall time, the plant
floor measured in the same process (4 ``pin.aba`` per RK4 step plus one frame Jacobian per
control step), their ratio (taken per repetition) and the median controller step.

Targets: wall <= 2 x floor; controller step <= 10 us on the planar arm (issue 8; issue 3 asked
15 us) and <= 30 us (3-DoF); for the redundant arms (6 and 7 joints, every joint active) within
2 x the fastest 3-joint step of the same run (issue 17).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from safesync.benchmarking import breakdown_scenario, time_scenario

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = (
    "configs/paper_planar2dof_tuned.yaml",
    "configs/ur5_3dof.yaml",
    "configs/spatial_3dof_lissajous.yaml",
    "configs/paper_planar2dof_tuned_channel.yaml",
    "configs/ur5_6dof.yaml",
    "configs/panda_7dof.yaml",
)
STEP_TARGET_US = {2: 10.0, 3: 30.0}
"""Step targets by joint count; a redundant arm's target is twice the 3-joint step measured in
the same process (issue 17: the 7-joint step within 2x the 3-joint one)."""


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="repetitions per scenario")
    parser.add_argument("--json", action="store_true", help="print JSON instead of markdown")
    parser.add_argument("--breakdown", action="store_true", help="add the per-part breakdown")
    args = parser.parse_args()
    timings = [time_scenario(ROOT / path, repeat=args.repeat) for path in SCENARIOS]
    if args.json:
        print(json.dumps([t._asdict() for t in timings], indent=2))
        return 0
    print("| scenario | dof | simulated [s] | wall [s] | floor [s] | wall / floor | "
          "controller step [µs] | step target met | 2x floor met |")
    print("|---|---:|---:|---:|---:|---:|---:|---|---|")
    three = [t.controller_step_us for t in timings if t.dof == 3]
    redundant_target = 2.0 * min(three) if three else float("inf")
    for t in timings:
        step_ok = t.controller_step_us <= STEP_TARGET_US.get(t.dof, redundant_target)
        print(f"| {t.name} | {t.dof} | {t.simulated_s:.0f} | {t.wall_s:.3f} | {t.floor_s:.3f} | "
              f"{t.ratio:.2f} | {t.controller_step_us:.1f} | {'yes' if step_ok else 'no'} | "
              f"{'yes' if t.ratio <= 2.0 else 'no'} |")
    if args.breakdown:
        print()
        print("| scenario | wall | integrator (RK4) | controller | delay line | true human | "
              "measured p | rest of the loop |")
        print("|---|---:|---:|---:|---:|---:|---:|---:|")
        for path in SCENARIOS[:2]:
            b = breakdown_scenario(ROOT / path)
            parts = (b.wall_s, b.integrator_s, b.controller_s, b.delay_line_s, b.truth_s,
                     b.measurement_s, b.rest_s)
            print(f"| {b.name} | " + " | ".join(f"{x / b.floor_s:.2f}" for x in parts) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
