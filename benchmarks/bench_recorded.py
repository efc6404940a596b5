"""Wall time and peak memory of a short run driven by a long recorded hand trajectory (issue 16).

Writes a 1 kHz recording of a smooth hand path (the paper's circle plus a slow drift, columns
``t,x,y``, about 30 B per line) of ROWS rows into a scratch folder, then times ``safesync run``
of a 2.5 s experiment (``configs/paper_planar2dof_tuned.yaml`` with ``human.source: recorded``
pointing at the file, ``--no-plots``) as a user runs it: a fresh process. The peak resident
memory is the child's ``ru_maxrss`` (``os.wait4``). The recording is deleted afterwards.

    .venv/bin/python benchmarks/bench_recorded.py                 # 10^6 and 10^7 rows
    .venv/bin/python benchmarks/bench_recorded.py --rows 1000000 --timeout 600
    .venv/bin/python benchmarks/bench_recorded.py --channel        # channel.source: recorded

A run still going after ``--timeout`` seconds is killed and reported as such.
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
RATE_HZ = 1000.0
DURATION_S = 2.5
WRITE_ROWS = 500_000


def write_recording(path: Path, rows: int) -> int:
    """A 1 kHz smooth hand path of ``rows`` rows (the paper's circle, slowly drifting)."""
    with open(path, "w", encoding="utf-8") as stream:
        stream.write("t,x,y\n")
        for start in range(0, rows, WRITE_ROWS):
            t = np.arange(start, min(start + WRITE_ROWS, rows)) / RATE_HZ
            drift = 0.01 * np.sin(2 * np.pi * t / 600.0)
            x = 0.55 + 0.2 * np.cos(0.5 * t) + drift
            y = 0.25 + 0.2 * np.sin(0.5 * t) - drift
            stream.write(
                "".join(
                    f"{a:.3f},{b:.6f},{c:.6f}\n"
                    for a, b, c in zip(t.tolist(), x.tolist(), y.tolist(), strict=True)
                )
            )
    return path.stat().st_size


def write_config(folder: Path, recording: Path, channel: bool) -> Path:
    config = yaml.safe_load((ROOT / "configs/paper_planar2dof_tuned.yaml").read_text())
    config["robot"]["file"] = str(ROOT / "robots/planar_2dof.yaml")
    config["human"] = {"source": "recorded", "path": str(recording)}
    config["simulation"]["duration"] = DURATION_S
    if channel:
        config["channel"] = {"source": "recorded"}
    path = folder / "recorded_bench.yaml"
    path.write_text(yaml.safe_dump(config))
    return path


def timed_run(config: Path, out: Path, timeout_s: float) -> tuple[float, float, int | None]:
    """(wall s, peak RSS MiB, exit status or None when killed at the timeout)."""
    argv = [sys.executable, "-m", "safesync.cli.app", "run", str(config), "--out", str(out),
            "--no-plots", "-q"]  # fmt: skip
    start = time.perf_counter()
    process = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                               start_new_session=True)  # fmt: skip
    deadline = start + timeout_s
    while True:
        pid, status, usage = os.wait4(process.pid, os.WNOHANG)
        if pid:
            break
        if time.perf_counter() > deadline:
            os.killpg(process.pid, signal.SIGKILL)
            pid, status, usage = os.wait4(process.pid, 0)
            return time.perf_counter() - start, usage.ru_maxrss / 1024, None
        time.sleep(0.2)
    wall = time.perf_counter() - start
    code = os.waitstatus_to_exitcode(status)
    if code not in (0, 1):
        sys.stderr.write(process.stderr.read().decode(errors="replace") if process.stderr else "")
    return wall, usage.ru_maxrss / 1024, code


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, nargs="*", default=[1_000_000, 10_000_000])
    parser.add_argument("--timeout", type=float, default=600.0, help="kill a run after [s]")
    parser.add_argument("--channel", action="store_true", help="channel.source: recorded too")
    args = parser.parse_args()
    folder = Path(tempfile.mkdtemp(prefix="bench_recorded_"))
    try:
        recording = folder / "hand.csv"
        write_recording(recording, 10_000)  # warm-up: fills numba's cache, 10 s of recording
        timed_run(write_config(folder, recording, args.channel), folder / "warm", 900)
        shutil.rmtree(folder / "warm", ignore_errors=True)
        for rows in args.rows:
            size = write_recording(recording, rows)
            config = write_config(folder, recording, args.channel)
            wall, rss, code = timed_run(config, folder / "run", args.timeout)
            summary = folder / "run" / "summary.json"
            kept = ""
            if summary.is_file():
                import json

                recording = json.loads(summary.read_text()).get("recording", {})
                kept = (
                    f", rows read {recording.get('rows_read')}, kept {recording.get('rows_kept')}"
                )
            status = "killed at the timeout" if code is None else f"exit {code}"
            print(
                f"{rows:>10} rows ({size / 2**20:.0f} MiB): {wall:7.1f} s, peak RSS "
                f"{rss:7.0f} MiB, {status}{kept}, load {os.getloadavg()[0]:.1f}",
                flush=True,
            )
            shutil.rmtree(folder / "run", ignore_errors=True)
            recording.unlink()
    finally:
        shutil.rmtree(folder, ignore_errors=True)


if __name__ == "__main__":
    main()
