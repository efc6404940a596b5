"""Wall time of ``safesync init`` and ``safesync check`` on 3-DoF arms (issue 7 target: under
5 s each, numba compilation aside).

Each command runs as a user runs it (a fresh ``safesync`` process: interpreter start, imports,
robot loading, the work), in a scratch folder; one warm-up run fills numba's cache, then the
median of REPEATS runs is reported with the load average.

    .venv/bin/python benchmarks/bench_init_check.py
"""

from __future__ import annotations

import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
REPEATS = 3
ARMS = {
    "spatial_3dof (URDF)": [str(ROOT / "robots" / "spatial_3dof.urdf"), "--task-frame", "tool"],
    "ur5, wrist locked": ["ur5", "--lock", "wrist_1_joint,wrist_2_joint,wrist_3_joint",
                          "--task-frame", "tool0"],  # fmt: skip
    "so100, wrist and gripper locked": ["so100", "--lock", "wrist_flex,wrist_roll,gripper",
                                        "--task-frame", "gripper"],  # fmt: skip
}


def seconds(argv: list[str], folder: Path) -> float:
    """Wall time of one ``safesync`` command [s] (it must exit 0)."""
    start = time.perf_counter()
    subprocess.run(argv, cwd=folder, check=True, capture_output=True)
    return time.perf_counter() - start


def main() -> None:
    safesync = str(Path(sys.executable).with_name("safesync"))
    if not Path(safesync).exists():
        safesync = shutil.which("safesync") or "safesync"
    print(f"load average (1, 5, 15 min): {os.getloadavg()}")
    print("| arm | init [s] | check [s] |")
    print("|---|---:|---:|")
    with tempfile.TemporaryDirectory() as scratch:
        folder = Path(scratch)
        for name, robot in ARMS.items():
            init = [safesync, "-q", "init", *robot, "--out", "arm.yaml", "--overwrite"]
            check = [safesync, "-q", "check", "arm.yaml"]
            seconds(init, folder)  # warm-up: numba's cache
            seconds(check, folder)
            inits = [seconds(init, folder) for _ in range(REPEATS)]
            checks = [seconds(check, folder) for _ in range(REPEATS)]
            print(f"| {name} | {statistics.median(inits):.2f} | {statistics.median(checks):.2f} |")
    print(f"load average (1, 5, 15 min): {os.getloadavg()}")


if __name__ == "__main__":
    main()
