"""``safesync stream SOURCE --to HOST:PORT [--from HOST:PORT] [--rate HZ] [--duration S]
[--lead-in S] [--delay S] [--jitter S] [--loss FRACTION] [--duplicate FRACTION]
[--reorder FRACTION] [--seed N]``.

Sends the human of an experiment (a YAML file or a shipped name; an analytic path or a
recording) as version-1 datagrams (docs/live.md) to a ``safesync live`` receiver, at its rate,
with optional added delay, jitter, loss, duplication and reordering. Exit status: 0 when the
stream ended, 2 on invalid input, 128 + the signal number when interrupted (SIGINT, SIGTERM,
SIGHUP end the stream at once: the receiver sees a lost stream).
"""

from __future__ import annotations

import argparse

from safesync.cli.shared_arguments import add_overrides


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Registers the flags of ``safesync stream``."""
    parser.add_argument("source", help="experiment YAML file or shipped name whose human to send")
    parser.add_argument("--to", required=True, metavar="HOST:PORT", help="the receiver")
    parser.add_argument(
        "--from",
        dest="source_address",
        default=None,
        metavar="HOST:PORT",
        help="send from this address (pin it in the receiver's live.senders)",
    )
    parser.add_argument("--rate", type=float, default=None, help="samples per second [Hz]")
    parser.add_argument(
        "--duration", type=float, default=None, help="seconds to send (default: the run's)"
    )
    parser.add_argument(
        "--lead-in", type=float, default=0.0, help="seconds the hand holds its start first"
    )
    parser.add_argument("--delay", type=float, default=0.0, help="added delay [s]")
    parser.add_argument("--jitter", type=float, default=0.0, help="largest added jitter [s]")
    parser.add_argument("--loss", type=float, default=0.0, help="fraction of samples lost")
    parser.add_argument(
        "--duplicate", type=float, default=0.0, help="fraction of samples sent twice"
    )
    parser.add_argument("--reorder", type=float, default=0.0, help="fraction held back two periods")
    parser.add_argument("--seed", type=int, default=None, help="seed of the impairments")
    add_overrides(parser)


def execute(args: argparse.Namespace) -> int:
    """Streams until the duration ends or a signal arrives."""
    from safesync.exceptions import InputError
    from safesync.experiment.human_stream import stream_experiment_human
    from safesync.experiment.interruption import InterruptionGuard, RunInterrupted
    from safesync.live.receiver import parse_port
    from safesync.live.streaming import Impairments
    from safesync.settings import load_experiment

    def address(text: str, flag: str) -> tuple[str, int]:
        host, sep, port_text = str(text).rpartition(":")
        if not sep or not host:
            raise InputError(f"{flag} must be HOST:PORT (e.g. 127.0.0.1:9870), got {text!r}")
        return host, parse_port(port_text, flag)

    target = address(args.to, "--to")
    host = target[0]
    bind = None if args.source_address is None else address(args.source_address, "--from")
    impairments = Impairments(
        args.delay, args.jitter, args.loss, args.duplicate, args.reorder, args.seed
    )
    with InterruptionGuard():
        config = load_experiment(args.source, args.overrides)
    try:
        with InterruptionGuard():
            if not args.quiet:
                print(f"streaming {config.name}'s human to udp://{host}:{target[1]}", flush=True)
            report = stream_experiment_human(
                config, target, impairments, args.rate, args.duration, args.lead_in, bind=bind
            )
    except RunInterrupted as exc:
        print(f"stream stopped: {exc}", flush=True)
        return exc.exit_status
    print(
        f"sent {report.sent} datagrams of {report.samples} samples "
        f"(lost {report.lost}, duplicated {report.duplicated}, reordered {report.reordered})"
    )
    return 0
