"""The wall-clock loop with real parts: UDP sockets on the loopback, senders in other processes
and threads, a receiver thread feeding the gate while the control thread steps.

No wall-clock number is asserted (two shared, noisy cores): the timing is measured and kept in
the summary; the tests assert counts and safety properties. Each live run lasts 1 to 2 s."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from safesync.experiment import live_runner
from safesync.experiment.live_runner import run_live
from safesync.live.datagram_filter import DROP_REASONS
from safesync.live.streaming import stream_positions
from safesync.results.series_format import load_run
from safesync.safety.supervisor_states import Mode
from safesync.settings import load_experiment

pytestmark = pytest.mark.wallclock  # alone, after the parallel run (README's test command)

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"
ENV = {**os.environ, "PYTHONPATH": str(SRC)}
HAND = (0.75, 0.25)  # p_h(0) of the paper's circle: the hand holds it during a lead-in
FORGED = (-0.6, -0.4)  # inside the workspace |x| <= 0.75, |y| <= 0.45, far from the hand


def config(duration: float, *overrides: str):
    return load_experiment(
        "paper_planar2dof_tuned",
        [f"simulation.duration={duration}", "output.plots=false", *overrides],
    )


class HandSender:
    """The hand at rest at HAND, sent at 100 Hz from a thread of this process."""

    def __init__(self) -> None:
        self.stop = threading.Event()
        self.thread: threading.Thread | None = None

    def start(self, address: tuple[str, int]) -> None:
        def send() -> None:
            stream_positions(lambda tau: HAND, address, 100.0, 60.0, should_stop=self.stop.is_set)

        self.thread = threading.Thread(target=send, daemon=True)
        self.thread.start()

    def close(self) -> None:
        self.stop.set()
        if self.thread is not None:
            self.thread.join(5.0)


def summary_counts_add_up(summary: dict) -> None:
    dropped = sum(summary[f"datagrams_dropped_{reason}"] for reason in DROP_REASONS)
    assert summary["datagrams_received"] == summary["datagrams_accepted"] + dropped


def load_series(folder: Path) -> dict[str, np.ndarray]:
    with np.load(folder / "timeseries.npz") as data:
        return {name: data[name] for name in data.files}


FLOODER = textwrap.dedent(
    """
    import json, os, random, socket, sys, time
    from safesync.live.datagram import encode
    port, seconds, hand, forged = int(sys.argv[1]), float(sys.argv[2]), (0.75, 0.25), (-0.6, -0.4)
    local = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    stranger = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    stranger.bind(("127.0.0.2", 0))
    target = ("127.0.0.1", port)
    rng = random.Random(1)

    def batch(now):  # 8 kinds x 25 datagrams, stamped now (made again every 50 ms)
        good = encode(2**63, now, forged)
        kinds = {
            "random": [(os.urandom(rng.randrange(0, 80)), local) for _ in range(25)],
            "version": [(good[:4] + bytes([2]) + good[5:], local)] * 25,
            "nan": [(encode(2**63, now, (float("nan"), 0.0)), local)] * 25,
            "outside": [(encode(2**63, now, (0.9, 0.0)), local)] * 25,
            # the hand, with sequence numbers long gone
            "replay": [(encode(rng.randrange(1000), now, hand), local) for _ in range(25)],
            # numbers far ahead, a position the hand cannot reach from where it is
            "forged_high": [(encode(2**63 + k, now, forged), local) for k in range(25)],
            "old": [(encode(2**63, now - 5.0, forged), local)] * 25,
            "stranger": [(good, stranger)] * 25,
        }
        return [(kind, data, sock) for kind, items in kinds.items() for data, sock in items]

    sent = {}
    end = time.time() + seconds
    while time.time() < end:
        items = batch(time.time())
        refresh = time.time() + 0.05
        while time.time() < refresh:
            for kind, data, sock in items:
                try:
                    sock.sendto(data, target)
                    sent[kind] = sent.get(kind, 0) + 1
                except OSError:
                    pass
    print(json.dumps(sent))
    """
)


class WarmUpWatch:
    """Records the receivers a live run builds (its own first, then the warm-up's), the
    warm-up's passes and, when the run is ready, the run receiver's counts."""

    def __init__(self, patch: pytest.MonkeyPatch) -> None:
        self.receivers: list = []
        self.passes: list = []
        self.counts_at_ready: dict | None = None
        build, warm = live_runner.build_receiver, live_runner.warm_up

        def built(*args, **kwargs):
            receiver = build(*args, **kwargs)
            self.receivers.append(receiver)
            return receiver

        def warmed(*args, **kwargs):
            self.passes = warm(*args, **kwargs)
            return self.passes

        patch.setattr(live_runner, "build_receiver", built)
        patch.setattr(live_runner, "warm_up", warmed)

    def ready(self) -> None:
        self.counts_at_ready = self.receivers[0].checks.counts.summary()


@pytest.fixture(scope="module")
def flooded(tmp_path_factory):
    """A 2 s live run with the hand from a thread and a flood from another process (and what
    its warm-up did)."""
    out = tmp_path_factory.mktemp("flood") / "run"
    hand = HandSender()
    flood: dict[str, subprocess.Popen] = {}

    with pytest.MonkeyPatch.context() as patch:
        watch = WarmUpWatch(patch)

        def ready(address: tuple[str, int]) -> None:
            watch.ready()
            hand.start(address)
            flood["process"] = subprocess.Popen(
                [sys.executable, "-c", FLOODER, str(address[1]), "1.6"],
                env=ENV, stdout=subprocess.PIPE, text=True,
            )  # fmt: skip

        try:
            outcome = run_live(config(2.0), "udp://127.0.0.1:0", out, on_ready=ready)
        finally:
            hand.close()
    stdout, _ = flood["process"].communicate(timeout=30)
    return outcome, json.loads(stdout), watch


def test_a_flood_is_dropped_by_reason_without_a_traceback(flooded):
    outcome, sent, _ = flooded
    s = outcome.summary
    assert s["receiver_error"] is None and not (outcome.folder / "error.txt").exists()
    summary_counts_add_up(s)
    flood = sum(sent.values())
    measured = {k: s[k] for k in s if k.startswith(("datagrams", "tick_", "late", "missed"))}
    print(f"flood: {flood} datagrams sent in 1.6 s; summary: {json.dumps(measured)}")
    assert s["datagrams_received"] > 0.01 * flood
    for reason in ("malformed", "version", "non_finite", "sender", "workspace", "reordered"):
        assert s[f"datagrams_dropped_{reason}"] > 0, reason
    assert s["datagrams_dropped_jump"] + s["datagrams_dropped_stale"] > 0
    assert s["datagrams_accepted"] > 0


def test_the_robot_is_never_commanded_towards_a_dropped_sample(flooded):
    outcome, _, _ = flooded
    series = load_series(outcome.folder)
    p_h, p_hT = series["p_h"], series["p_hT"]
    known = np.all(np.isfinite(p_h), axis=1)
    assert known.any()
    np.testing.assert_array_equal(p_h[known], np.tile(HAND, (known.sum(), 1)))
    start = series["p"][0]
    used = p_hT[np.all(np.isfinite(p_hT), axis=1)]
    at_hand = np.all(np.abs(used - HAND) < 1e-9, axis=1)
    at_start = np.all(np.abs(used - start) < 1e-9, axis=1)
    # the reference is the start pose (before the first sample) or between it and the hand
    # (the delay line's hold); never anywhere near the forged point
    assert np.all(at_hand | at_start | (np.linalg.norm(used - HAND, axis=1) < 0.05))
    assert np.min(np.linalg.norm(used - FORGED, axis=1)) > 1.0
    assert np.isfinite(series["tau"]).all()


def test_the_flooded_run_folder_is_a_usual_one(flooded):
    outcome, _, _ = flooded
    s = outcome.summary
    for key in ("tick_latency_p50_s", "tick_latency_p99_s", "tick_latency_max_s"):
        assert s[key] is not None and s[key] > 0
    assert s["ticks"] == s["series"]["rows"] == load_series(outcome.folder)["t"].size
    assert s["late_ticks"] >= s["missed_deadlines"] >= 0
    assert s["ticks"] + s["skipped_ticks"] == 201  # every release was run or skipped
    assert {"config.resolved.yaml", "summary.json", "timeseries.npz", "manifest.json"} <= {
        p.name for p in outcome.folder.iterdir()
    }
    run = load_run(outcome.folder, frame=False)  # what animate and report read
    assert run.units["tick_latency"] == "s"
    np.testing.assert_array_equal(
        run.series["tick_latency"], load_series(outcome.folder)["tick_latency"]
    )


def test_killing_the_sender_process_stops_the_robot_and_keeps_every_series(tmp_path):
    """``safesync stream`` in its own process; killed 0.8 s into the loop."""
    stream = subprocess.Popen(
        [sys.executable, "-m", "safesync.cli.app", "stream", "paper_planar2dof_tuned",
         "--to", "127.0.0.1:47391", "--lead-in", "60", "--duration", "90", "--loss", "0.05",
         "--jitter", "0.01", "--seed", "3"],
        env=ENV, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
        start_new_session=True,
    )  # fmt: skip
    try:
        assert stream.stdout is not None
        assert "streaming" in stream.stdout.readline()  # the sender is sending
        killed: list[float] = []

        def ready(address: tuple[str, int]) -> None:
            def kill() -> None:
                stream.kill()
                killed.append(time.monotonic())

            threading.Timer(0.8, kill).start()

        outcome = run_live(config(2.0), "udp://127.0.0.1:47391", tmp_path / "run", on_ready=ready)
    finally:
        stream.kill()
        stream.wait(10)
    s = outcome.summary
    assert killed and s["datagrams_accepted"] > 0
    assert s["completed"] is False
    assert s["fault"]["kind"] in ("SampleTimeout", "StaleSample")  # the lost-stream stops
    assert s["final_mode"] == "stopped" and s["reached_duration"] is True
    series = load_series(outcome.folder)
    assert series["t"].size == s["ticks"] and series["t"][-1] >= 2.0 - 0.011 - 1e-9
    for name, values in series.items():  # every series, to the end of the run
        assert values.shape[0] == series["t"].size, name
    mode = series["mode"]
    stop = int(np.argmax(mode == int(Mode.STOPPED)))
    assert stop > 0 and np.all(mode[stop:] == int(Mode.STOPPED))
    assert np.isfinite(series["tau"]).all() and np.isfinite(series["q"]).all()
    summary_counts_add_up(s)


@pytest.mark.parametrize(("signal_number", "status"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_signal_stops_the_robot_first_then_keeps_the_data(tmp_path, signal_number, status):
    out = tmp_path / "run"
    live = subprocess.Popen(
        [sys.executable, "-m", "safesync.cli.app", "live", "paper_planar2dof_tuned",
         "--human", "udp://127.0.0.1:0", "--duration", "20", "--out", str(out), "--no-plots"],
        env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True,
    )  # fmt: skip
    hand = HandSender()
    try:
        assert live.stdout is not None
        line = live.stdout.readline()
        assert line.startswith("receiving the human on udp://127.0.0.1:"), line
        hand.start(("127.0.0.1", int(line.rsplit(":", 1)[1])))
        time.sleep(1.0)
        live.send_signal(signal_number)
        stdout, stderr = live.communicate(timeout=60)
    finally:
        hand.close()
        if live.poll() is None:
            live.kill()
    assert live.returncode == status, stderr
    assert "Traceback" not in stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["interruption"]["signal_number"] == signal_number
    assert s["interruption"]["during"] == "live loop"
    assert s["fault"]["kind"] == "OperatorStop" and s["final_mode"] == "stopped"
    assert s["settled_after_stop"] is True
    series = load_series(out)
    assert series["t"].size == s["ticks"] == s["series"]["rows"]
    assert series["mode"][-1] == int(Mode.STOPPED)
    assert np.all(np.abs(series["qdot"][-1]) < 0.05)  # at rest when the loop ended
    assert s["datagrams_accepted"] > 0


def test_the_warm_up_sends_datagrams_through_a_receiver_of_its_own(flooded):
    """The warm-up runs the real receiver thread, filter and queue on real datagrams, and the
    steady tick, a hold and a stop, before the clock starts (with a cold compile cache the
    first fresh sample stalled the loop 4 s, then 0.5-1.5 s: the second sample's push compiled
    in the loop); the run's own receiver has counted nothing when the loop starts, so the
    summary's counts are the run's datagrams only."""
    outcome, _, watch = flooded
    run_receiver, *warm_up_receivers = watch.receivers
    assert watch.counts_at_ready == dict.fromkeys(watch.counts_at_ready, 0)
    assert watch.passes and len(warm_up_receivers) == len(watch.passes)
    last = watch.passes[-1]
    assert last.steady_ticks > 0 and last.holds > 0 and last.stops == 1
    assert last.missed_deadlines == 0 or len(watch.passes) == live_runner.WARM_UP_PASSES
    for receiver, done in zip(warm_up_receivers, watch.passes, strict=True):
        counts = receiver.checks.counts
        assert counts.accepted == done.accepted > 0  # through the filter and the queue
        assert counts.received == counts.accepted + sum(counts.dropped.values())
        assert receiver.checks.endpoints and not receiver.checks.hosts  # its sender only
    s = outcome.summary
    assert s["datagrams_received"] == run_receiver.checks.counts.received
