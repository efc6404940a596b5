"""Per-call cost of the model layer (plant and structural regressors) against bare Pinocchio.

Usage::

    python benchmarks/bench_model.py [--json] [--repeats R] [--batch-ms T]

For each robot (the paper's planar arm, ``spatial_3dof`` and ``ur5_3dof``) and each operation,
the operation is called in batches of B calls (B chosen so that one batch lasts about T ms),
timed with ``time.perf_counter_ns``, R times after a warm-up; the reported figure is the median
over the R batches of (batch time / B), in microseconds. The R rounds go round-robin over all
robots and operations, so a transient slowdown of the machine does not bias one figure. Every
call uses the same fixed random state. The "empty call" row times a Python no-op with the same
arguments: the loop and call overhead included in every figure.

Targets (from the issue): W_y <= 10 us on the planar arm and <= 20 us on the 3-DoF arms;
W_j, J-hat and p+J <= 5 us each.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import platform
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numba
import numpy as np
import pinocchio as pin

from safesync.model import load_robot
from safesync.model.identities import sample_states

ROBOTS_DIR = Path(__file__).resolve().parents[1] / "robots"
ROBOTS = {
    "planar_2dof": ROBOTS_DIR / "planar_2dof.yaml",
    "spatial_3dof": ROBOTS_DIR / "spatial_3dof.yaml",
    "ur5_3dof": ROBOTS_DIR / "ur5_3dof.yaml",
}

OPERATIONS = (
    ("p+J", "plant.task_kinematics(q)"),
    ("W_j", "kinematic.regressor(q, v)"),
    ("J-hat", "kinematic.jacobian(q, zeta_j)"),
    ("J-hat + rate", "kinematic.jacobian_and_rate(q, v, zeta_j, zeta_j_rate)"),
    ("W_y", "dynamic.regressor(q, v, vr, ar)"),
    ("W_y (into)", "dynamic.regressor_into(q, v, vr, ar, out)"),
    ("forward dynamics", "plant.forward_dynamics(q, v, tau)"),
    ("pin.aba", "pin.aba(model, data, q, v, tau)"),
    ("pin.computeJointTorqueRegressor", "pin.computeJointTorqueRegressor(model, data, q, v, a)"),
    ("pin.computeFrameJacobian", "pin.computeFrameJacobian(model, data, q, frame, LWA)"),
    ("np.linalg.solve 3x3", "np.linalg.solve(A, b)"),
    ("empty call", "noop(q, v, vr, ar)"),
)


def targets_us(robot: str) -> dict[str, float]:
    """Per-call targets [us] of the issue for one robot."""
    return {
        "W_y": 10.0 if robot == "planar_2dof" else 20.0,
        "W_j": 5.0,
        "J-hat": 5.0,
        "p+J": 5.0,
    }


def _noop(*_args) -> None:
    return None


def bound_calls(robot_name: str) -> dict[str, tuple[Callable, tuple]]:
    """Operation label -> (function, arguments) for one robot at a fixed random state."""
    robot = load_robot(ROBOTS[robot_name])
    plant, kin, dyn = robot.plant, robot.kinematic, robot.dynamic
    states = sample_states(robot, 1, 0)
    q, v, vr, ar = (np.ascontiguousarray(x[0]) for x in states)
    rng = np.random.default_rng(1)
    zeta_j = kin.zeta_true * (1.0 + 0.1 * rng.standard_normal(kin.size))
    zeta_j_rate = 0.01 * rng.standard_normal(kin.size)
    tau = plant.inverse_dynamics(q, v, ar)
    out = np.empty((robot.dof, dyn.size))
    model = plant.model
    data = model.createData()
    frame = plant.task_frame_id
    A = rng.standard_normal((3, 3)) + 3.0 * np.eye(3)
    b = rng.standard_normal(3)
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    return {
        "p+J": (plant.task_kinematics, (q,)),
        "W_j": (kin.regressor, (q, v)),
        "J-hat": (kin.jacobian, (q, zeta_j)),
        "J-hat + rate": (kin.jacobian_and_rate, (q, v, zeta_j, zeta_j_rate)),
        "W_y": (dyn.regressor, (q, v, vr, ar)),
        "W_y (into)": (dyn.regressor_into, (q, v, vr, ar, out)),
        "forward dynamics": (plant.forward_dynamics, (q, v, tau)),
        "pin.aba": (pin.aba, (model, data, q, v, tau)),
        "pin.computeJointTorqueRegressor": (
            pin.computeJointTorqueRegressor,
            (model, data, q, v, ar),
        ),
        "pin.computeFrameJacobian": (pin.computeFrameJacobian, (model, data, q, frame, lwa)),
        "np.linalg.solve 3x3": (np.linalg.solve, (A, b)),
        "empty call": (_noop, (q, v, vr, ar)),
    }


def _batch_ns(function: Callable, args: tuple, count: int) -> int:
    repeat = itertools.repeat
    clock = time.perf_counter_ns
    start = clock()
    for _ in repeat(None, count):
        function(*args)
    return clock() - start


def calibrate(function: Callable, args: tuple, batch_ms: float) -> int:
    """Warms ``function`` up and returns the number of calls that last about ``batch_ms``."""
    _batch_ns(function, args, 200)  # warm-up (JIT-compiled kernels are loaded on first call)
    probe = max(_batch_ns(function, args, 200) / 200.0, 1.0)
    return max(50, int(batch_ms * 1e6 / probe))


def summarize(per_call_us: list[float], count: int) -> dict[str, float]:
    """Median and quartiles [us] of the per-call times of the batches."""
    quartiles = statistics.quantiles(per_call_us, n=4) if len(per_call_us) > 1 else per_call_us * 3
    return {
        "median_us": statistics.median(per_call_us),
        "q1_us": quartiles[0],
        "q3_us": quartiles[2],
        "calls_per_batch": count,
    }


def machine() -> dict[str, object]:
    """The machine and library versions the figures were measured with."""
    return {
        "nproc": os.cpu_count(),
        "cpu": _cpu_model(),
        "platform": platform.platform(),
        "python": sys.version.split()[0],
        "numpy": np.__version__,
        "pinocchio": pin.__version__,
        "numba": numba.__version__,
    }


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def run(repeats: int, batch_ms: float) -> dict[str, object]:
    """Measures every operation on every robot."""
    spin_until = time.perf_counter() + 0.5  # let the CPU clock ramp up before measuring
    while time.perf_counter() < spin_until:
        pass
    calls = {name: bound_calls(name) for name in ROBOTS}
    counts = {
        (name, label): calibrate(function, args, batch_ms)
        for name, ops in calls.items()
        for label, (function, args) in ops.items()
    }
    samples: dict[tuple[str, str], list[float]] = {key: [] for key in counts}
    # Round robin over robots and operations, so that a transient slowdown of the machine
    # (other processes, clock changes) spreads over every figure instead of biasing one.
    for _ in range(repeats):
        for (name, label), count in counts.items():
            function, args = calls[name][label]
            samples[(name, label)].append(_batch_ns(function, args, count) / count / 1e3)
    results = {
        name: {label: summarize(samples[(name, label)], counts[(name, label)]) for label in ops}
        for name, ops in calls.items()
    }
    verdicts = []
    for name, ops in results.items():
        for label, target in targets_us(name).items():
            value = ops[label]["median_us"]
            verdicts.append(
                {"robot": name, "operation": label, "median_us": value, "target_us": target,
                 "met": value <= target}
            )
    return {
        "machine": machine(),
        "method": {
            "repeats": repeats,
            "batch_ms": batch_ms,
            "statistic": "median over repeats of batch time / calls per batch",
        },
        "results": results,
        "targets": verdicts,
    }


def format_table(report: dict[str, object]) -> str:
    """Markdown table: median us per call and ratio to pin.aba, one column per robot."""
    results = report["results"]
    robots = list(results)
    header = "| operation | " + " | ".join(f"{r} [us] (x aba)" for r in robots) + " |"
    lines = [header, "|---|" + "---:|" * len(robots)]
    for label, expression in OPERATIONS:
        cells = []
        for r in robots:
            value = results[r][label]["median_us"]
            ratio = value / results[r]["pin.aba"]["median_us"]
            cells.append(f"{value:.2f} ({ratio:.2f})")
        lines.append(f"| {label} `{expression}` | " + " | ".join(cells) + " |")
    lines.append("")
    lines.append("| target | robot | median [us] | target [us] | met |")
    lines.append("|---|---|---:|---:|---|")
    for v in report["targets"]:
        lines.append(
            f"| {v['operation']} | {v['robot']} | {v['median_us']:.2f} | {v['target_us']:.0f} | "
            f"{'yes' if v['met'] else 'NO'} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--repeats", type=int, default=25, help="batches per operation")
    parser.add_argument("--batch-ms", type=float, default=4.0, help="duration of one batch [ms]")
    args = parser.parse_args(argv)
    report = run(args.repeats, args.batch_ms)
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        m = report["machine"]
        print(
            f"nproc {m['nproc']}, {m['cpu']}, python {m['python']}, numpy {m['numpy']}, "
            f"pinocchio {m['pinocchio']}, numba {m['numba']}"
        )
        print(f"median of {args.repeats} batches of ~{args.batch_ms:g} ms each, after warm-up\n")
        print(format_table(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
