"""``safesync live CONFIG --human udp://HOST:PORT [--duration S] [--wait S] [--out DIR]
[--set k=v ...] [--overwrite] [--no-plots]``.

Runs the experiment's supervised controller against the clock: the simulated robot advanced in
real time, the human received over UDP (docs/live.md; send it with ``safesync stream``). HOST is
the address bound: 127.0.0.1 (the loopback) unless told otherwise. After its warm-up ``live``
prints ``receiving the human on udp://HOST:PORT`` and waits up to ``--wait`` seconds for the
first datagram before its clock starts, so the stream may be started before or after it. The
run folder is a run's usual one, with the loop's timing and the receiver's counts in the
summary. Exit status: 0 when the run completed, 1 when it stopped on a fault (a lost stream
included: the summary says why), 2 on invalid input (nothing is written), 3 when a file could
not be written, and 128 + the signal number after SIGINT/SIGTERM/SIGHUP (the robot is stopped
and settled first, then the data are written).
"""

from __future__ import annotations

import argparse
import json
import math
import sys

from safesync.cli.shared_arguments import add_overrides, add_run_folder


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Registers the flags of ``safesync live``."""
    parser.add_argument(
        "config", help="experiment YAML file, or the name of a shipped one (safesync list)"
    )
    parser.add_argument(
        "--human", required=True, metavar="udp://HOST:PORT", help="where to receive the human"
    )
    parser.add_argument(
        "--duration", type=float, default=None, help="seconds to run (simulation.duration)"
    )
    parser.add_argument(
        "--wait",
        type=float,
        default=WAIT_S,
        metavar="S",
        help="after the warm-up, wait up to S seconds for the first datagram before the "
        f"clock starts (default {WAIT_S:g}; 0: start at once)",
    )
    add_run_folder(parser)
    add_overrides(parser)


WAIT_S = 600.0
"""How long ``live`` waits by default for the first datagram after its warm-up [s]: the stream
may be started before or after ``live`` (a cold compile cache makes the start take minutes)."""

SUMMARY_KEYS = (
    "completed",
    "fault",
    "max_abs_ep_over_km",
    "tick_latency_p50_s",
    "tick_latency_p99_s",
    "tick_latency_max_s",
    "late_ticks",
    "missed_deadlines",
    "datagrams_received",
    "datagrams_accepted",
    "datagrams_lost",
)


def execute(args: argparse.Namespace) -> int:
    """Runs the live loop; prints the run folder and the key numbers of the summary."""
    from safesync.exceptions import InputError
    from safesync.experiment.interruption import InterruptionGuard
    from safesync.experiment.live_runner import run_live
    from safesync.settings import load_experiment

    overrides = list(args.overrides)
    if args.duration is not None:
        overrides.append(f"simulation.duration={args.duration!r}")
    with InterruptionGuard():
        config = load_experiment(args.config, overrides)

    if not (math.isfinite(args.wait) and args.wait >= 0.0):
        raise InputError(f"--wait must be a finite number of seconds >= 0, got {args.wait!r}")

    def ready(address: tuple[str, int]) -> None:
        if not args.quiet:
            print(f"receiving the human on udp://{address[0]}:{address[1]}", flush=True)
            if args.wait > 0:
                print(
                    f"safesync live: ready; the clock starts at the first datagram (waiting at "
                    f"most {args.wait:g} s)",
                    file=sys.stderr,
                    flush=True,
                )

    if not args.quiet:
        print(
            "safesync live: assembling and warming up (the first run after an install or an "
            "upgrade compiles for about 2 minutes)",
            file=sys.stderr,
            flush=True,
        )
    outcome = run_live(
        config, args.human, args.out, overwrite=args.overwrite, plots=args.plots,
        on_ready=ready, wait_for_human_s=args.wait,
    )  # fmt: skip
    s = outcome.summary
    print(f"run folder: {outcome.folder}")
    dropped = {k: v for k, v in s.items() if k.startswith("datagrams_dropped_") and v}
    print(json.dumps({**{k: s.get(k) for k in SUMMARY_KEYS}, **dropped}, indent=2))
    interruption = s.get("interruption")
    if interruption is not None:
        return int(interruption["exit_status"])
    return 0 if s["completed"] else 1
