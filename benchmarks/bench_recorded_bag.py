"""Throughput and peak memory of the ROS 2 bag loader (``human.recorded`` from a bag's topic).

Writes a bag of MESSAGES ``geometry_msgs/msg/PointStamped`` messages at 1 kHz (the paper's
circle with a slow drift) with rosbags, in MCAP or sqlite3 storage, into a scratch folder; then
loads it in a fresh process as a run does (``RecordedTrajectory.from_file`` with the window
-0.45 .. 2.5 s of a 2.5 s run: every message decoded, checked and repaired, the window's rows
kept) and reports the wall and CPU time, the messages per second, and the child's peak resident
memory (``ru_maxrss`` from ``os.wait4``) beside a child that loads a 10^4-message bag (the
imports and the process). The bags are deleted afterwards.

    .venv/bin/python benchmarks/bench_recorded_bag.py                       # 10^6, both storages
    .venv/bin/python benchmarks/bench_recorded_bag.py --messages 100000 --storage mcap
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

RATE_HZ = 1000.0
BASELINE_MESSAGES = 10_000

CHILD = """
import sys, time
from safesync.human.recorded import BagTopic, RecordedTrajectory
from safesync.human.recorded_window import RecordingWindow
start = time.perf_counter()
trajectory = RecordedTrajectory.from_file(
    sys.argv[1], bag=BagTopic("/hand", axes=("x", "y")), window=RecordingWindow(-0.45, 2.5)
)
report = trajectory.repair_report
print(time.perf_counter() - start, report.rows_read, report.rows_kept)
"""


def write_bag(path: Path, storage: str, messages: int) -> int:
    """A bag of ``messages`` PointStamped at 1 kHz; returns its size [B]."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    typestore = get_typestore(Stores.LATEST)
    types = typestore.types
    plugin = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}[storage]
    with Writer(path, version=9, storage_plugin=plugin) as writer:
        connection = writer.add_connection("/hand", "geometry_msgs/msg/PointStamped",
                                           typestore=typestore)  # fmt: skip
        for start in range(0, messages, 100_000):
            k = np.arange(start, min(start + 100_000, messages))
            t = k / RATE_HZ
            drift = 0.01 * np.sin(2 * np.pi * t / 600.0)
            x = 0.55 + 0.2 * np.cos(0.5 * t) + drift
            y = 0.25 + 0.2 * np.sin(0.5 * t) - drift
            for index, a, b in zip(k.tolist(), x.tolist(), y.tolist(), strict=True):
                ns = index * 1_000_000
                stamp = types["builtin_interfaces/msg/Time"](ns // 10**9, ns % 10**9)
                message = types["geometry_msgs/msg/PointStamped"](
                    types["std_msgs/msg/Header"](stamp, "world"),
                    types["geometry_msgs/msg/Point"](a, b, 0.0),
                )
                data = typestore.serialize_cdr(message, "geometry_msgs/msg/PointStamped")
                writer.write(connection, ns + 100_000, data)
    return sum(p.stat().st_size for p in path.iterdir())


def load_in_child(bag: Path) -> dict[str, float]:
    """Loads the bag in a fresh process: wall and CPU [s], peak RSS [MiB], rows."""
    start = time.perf_counter()
    process = subprocess.Popen([sys.executable, "-c", CHILD, str(bag)], stdout=subprocess.PIPE,
                               text=True)  # fmt: skip
    _, status, usage = os.wait4(process.pid, 0)
    wall = time.perf_counter() - start
    assert process.stdout is not None
    out = process.stdout.read().split()
    if status != 0 or len(out) != 3:
        raise SystemExit(f"the child failed (status {status}): {out}")
    return {
        "wall_s": wall,
        "load_s": float(out[0]),
        "cpu_s": usage.ru_utime + usage.ru_stime,
        "peak_rss_mib": usage.ru_maxrss / 1024.0,
        "rows_read": int(out[1]),
        "rows_kept": int(out[2]),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--messages", type=int, nargs="+", default=[1_000_000])
    parser.add_argument("--storage", choices=("mcap", "sqlite3"), nargs="+",
                        default=["mcap", "sqlite3"])  # fmt: skip
    args = parser.parse_args()
    scratch = Path(tempfile.mkdtemp(prefix="bench-bag-"))
    try:
        for storage in args.storage:
            baseline: dict[str, float] = {}
            for count in (BASELINE_MESSAGES, *args.messages):
                bag = scratch / f"{storage}-{count}"
                started = time.perf_counter()
                size = write_bag(bag, storage, count)
                written = time.perf_counter() - started
                result = load_in_child(bag)
                rate = result["rows_read"] / result["load_s"]
                print(f"{storage:8s} {count:>9,d} messages ({size / 2**20:6.1f} MiB, written in "
                      f"{written:5.1f} s): load {result['load_s']:6.2f} s ({rate:,.0f} msg/s), "
                      f"child wall {result['wall_s']:6.2f} s, CPU {result['cpu_s']:6.2f} s, "
                      f"peak RSS {result['peak_rss_mib']:6.1f} MiB, kept {result['rows_kept']}"
                      f" of {result['rows_read']}", flush=True)  # fmt: skip
                if count == BASELINE_MESSAGES:
                    baseline = result
                else:  # the cost per message beyond the fixed part (imports, spline, process)
                    extra = count - BASELINE_MESSAGES
                    load = result["load_s"] - baseline["load_s"]
                    cpu = result["cpu_s"] - baseline["cpu_s"]
                    rss = result["peak_rss_mib"] - baseline["peak_rss_mib"]
                    print(f"{'':8s} over the 10^4 bag: {extra / load:,.0f} msg/s of load wall, "
                          f"{extra / cpu:,.0f} msg/s of CPU, peak RSS {rss:+.1f} MiB",
                          flush=True)  # fmt: skip
                shutil.rmtree(bag)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


if __name__ == "__main__":
    main()
