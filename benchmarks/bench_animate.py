"""Animation benchmark: milliseconds per frame for the GIF and the HTML replay.

Usage: ``python benchmarks/bench_animate.py [--duration 5] [--fps 20] [--repeat 3]`` (from the
repository root). Runs the tuned paper scenario for ``--duration`` s once (not timed), then
times, ``--repeat`` times (medians; the machine is noisy), in this process:

* ``load``: :func:`safesync.visualization.replay.load_replay` (series by column, config,
  kinematics; imports already done by the first repeat);
* ``gif``: :func:`safesync.visualization.video_writer.write_video` to a ``.gif`` (blitted frames,
  the streamed GIF), per frame;
* ``html``: :func:`safesync.visualization.meshcat_replay.write_html`, per frame (needs meshcat).

Wall time and this process's CPU time are both reported: on a shared machine the CPU time is
the cost, the wall time what a user waits. The whole command, imports included, is measured
with ``time safesync animate RUN`` (docs/performance.md).
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "paper_planar2dof_tuned.yaml"


def _timed(work) -> tuple[float, float]:
    """(wall, CPU) seconds of ``work()``."""
    wall, cpu = time.perf_counter(), time.process_time()
    work()
    return time.perf_counter() - wall, time.process_time() - cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=5.0, help="simulated seconds")
    parser.add_argument("--fps", type=float, default=20.0, help="frames per second")
    parser.add_argument("--repeat", type=int, default=3, help="repeats (medians)")
    args = parser.parse_args()

    from safesync.experiment.runner import run_experiment
    from safesync.settings import load_experiment
    from safesync.visualization.replay import load_replay
    from safesync.visualization.video_writer import write_video

    work = Path(tempfile.mkdtemp(prefix="bench-animate-"))
    config = load_experiment(CONFIG, [f"simulation.duration={args.duration}"])
    run_experiment(config, work / "run", plots=False)
    times: dict[str, list[tuple[float, float]]] = {"load": [], "gif": [], "html": []}
    frames = 0
    for _ in range(args.repeat):
        holder: dict = {}
        load = lambda: holder.update(replay=load_replay(work / "run", frame_rate=args.fps))  # noqa: B023, E731
        times["load"].append(_timed(load))
        replay = holder["replay"]
        frames = replay.frames
        times["gif"].append(_timed(lambda: write_video(replay, work / "a.gif")))  # noqa: B023
        try:
            from safesync.visualization.meshcat_replay import write_html
        except ImportError:
            continue
        times["html"].append(_timed(lambda: write_html(replay, work / "a.html")))  # noqa: B023

    print(f"{args.duration:g} s run, {frames} frames at {args.fps:g} fps, "
          f"median of {args.repeat}\n")  # fmt: skip
    print("| step | wall | CPU | wall per frame | CPU per frame |")
    print("| --- | --- | --- | --- | --- |")
    for name, samples in times.items():
        if not samples:
            continue
        wall = statistics.median(s[0] for s in samples)
        cpu = statistics.median(s[1] for s in samples)
        per = "" if name == "load" else f"{1000 * wall / frames:.1f} ms"
        per_cpu = "" if name == "load" else f"{1000 * cpu / frames:.1f} ms"
        print(f"| {name} | {wall:.2f} s | {cpu:.2f} s | {per} | {per_cpu} |")


if __name__ == "__main__":
    main()
