"""``safesync animate RUN_DIR [--format gif|mp4|html] [--out FILE] [--fps F] [--speed S]``.

Draws a finished run: the arm following the human and the delayed human, with the barrier's
bounds around the delayed reference. ``gif`` and ``mp4`` are matplotlib drawings (2-D for a
planar task, 3-D otherwise; no display needed, MP4 needs ffmpeg); ``html`` is an offline replay
with Pinocchio's MeshcatVisualizer (the URDF's meshes where it has them) that opens from the
file, without a server.

Exit status: 0 when the file was written; 2 on invalid input (a folder that is not a run, a bad
option, an output that is a folder or lies under a file, a missing optional dependency); 3 when
the file could not be written (disk full); 130, 143, 129 when interrupted by SIGINT, SIGTERM,
SIGHUP. The file is written under a temporary name and renamed when complete, so an error or an
interruption leaves nothing half-written (an older file of that name is kept as it was).
"""

from __future__ import annotations

import argparse
from pathlib import Path

FORMATS = ("gif", "mp4", "html")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Registers the flags of ``safesync animate``."""
    parser.add_argument("run_dir", type=Path, help="a run folder written by `safesync run`")
    parser.add_argument(
        "--format", choices=FORMATS, default="gif", help="output format (default gif)"
    )
    parser.add_argument(
        "--out", type=Path, default=None, help="output file (default RUN_DIR/animation.FORMAT)"
    )
    parser.add_argument(
        "--fps", type=float, default=20.0, help="playback frames per second (default 20)"
    )
    parser.add_argument(
        "--speed",
        type=float,
        default=1.0,
        help="simulated seconds per playback second (default 1; 2 plays twice as fast)",
    )
    parser.add_argument("--start", type=float, default=None, help="first time shown [s]")
    parser.add_argument("--end", type=float, default=None, help="last time shown [s]")


def _output_path(args: argparse.Namespace) -> Path:
    """The file to write: ``--out`` (its suffix set to the format's for gif and mp4), or
    ``RUN_DIR/animation.FORMAT``."""
    out = args.out if args.out is not None else args.run_dir / f"animation.{args.format}"
    return out if args.format == "html" else out.with_suffix(f".{args.format}")


def execute(args: argparse.Namespace) -> int:
    """Writes the animation and prints its path.

    The options and the output path are checked before the run is read; SIGINT, SIGTERM and
    SIGHUP stop the writing with nothing left under the output's name (exit 128 + signal).
    """
    from safesync.experiment.interruption import InterruptionGuard
    from safesync.visualization.output_file import check_output_file
    from safesync.visualization.replay import check_playback, check_run_folder, load_replay

    check_playback(args.fps, args.speed)
    check_run_folder(args.run_dir)
    out = _output_path(args)
    check_output_file(out)
    with InterruptionGuard():
        if args.format != "html":
            from safesync.visualization.video_writer import check_video_request

            check_video_request(out, args.fps)
        replay = load_replay(
            args.run_dir, frame_rate=args.fps, speed=args.speed, start_s=args.start,
            end_s=args.end,
        )  # fmt: skip
        if args.format == "html":
            from safesync.visualization.meshcat_replay import write_html

            path = write_html(replay, out)
        else:
            from safesync.cli.frame_progress import FrameProgress
            from safesync.visualization.video_writer import write_video

            progress = None if args.quiet else FrameProgress(f"animate {out.name}")
            try:
                path = write_video(replay, out, progress=progress)
            finally:
                if progress is not None:
                    progress.close()
    print(
        f"animation ({replay.frames} frames, t = {replay.time_s[0]:.2f} .. "
        f"{replay.time_s[-1]:.2f} s): {path}"
    )
    return 0
