"""The datagram format, the filter in front of the controller and the UDP receiver thread.

Independent checks: the layout is checked against ``struct`` offsets written out here, every
datagram a fuzzer sends is counted exactly once, and the receiver is a real socket on the
loopback fed by a second socket (a foreign sender bound to 127.0.0.2)."""

from __future__ import annotations

import math
import socket
import struct
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from safesync.exceptions import InputError
from safesync.live.datagram import MAX_DATAGRAM_BYTES, DecodeFailure, decode, encode
from safesync.live.datagram_filter import CLOCK_TOLERANCE_S, DROP_REASONS, DatagramFilter
from safesync.live.receiver import LatestQueue, UdpReceiver, parse_udp_url

LOCAL = ("127.0.0.1", 40000)
GOOD = encode(0, 0.0, (0.0, 0.0))
NOW = 1.7e9


def make_filter(**kw) -> DatagramFilter:
    options = dict(
        dimension=2, senders=("127.0.0.1",), epoch_wall_s=NOW - 10.0, max_age_s=1.0,
        max_speed_m_s=3.0, workspace=(0.75, 0.45),
    )  # fmt: skip
    options.update(kw)
    return DatagramFilter(**options)


def test_the_layout_is_the_documented_one():
    data = encode(7, 123.5, (0.25, -0.5))
    assert len(data) == 24 + 8 * 2
    assert data[:4] == b"SSHS" and data[4] == 1 and data[5] == 2
    assert struct.unpack_from("<H", data, 6) == (0,)
    assert struct.unpack_from("<Q", data, 8) == (7,)
    assert struct.unpack_from("<d", data, 16) == (123.5,)
    assert struct.unpack_from("<2d", data, 24) == (0.25, -0.5)
    assert decode(data, 2) == (7, 123.5, (0.25, -0.5))


@given(
    st.integers(0, 2**64 - 1),
    st.floats(allow_nan=False),
    st.lists(st.floats(allow_nan=False), min_size=1, max_size=6),
)
@settings(max_examples=200, deadline=None)
def test_encode_decode_round_trip(sequence, stamp, position):
    decoded = decode(encode(sequence, stamp, position), len(position))
    assert decoded == (sequence, stamp, tuple(position))


def test_encode_refuses_what_the_format_cannot_carry():
    with pytest.raises(InputError, match="1 to 6 position components, got 7"):
        encode(0, 0.0, [0.0] * 7)
    with pytest.raises(InputError, match=r"sequence must be in \[0, 2\*\*64\)"):
        encode(-1, 0.0, [0.0])


@pytest.mark.parametrize(
    ("data", "reason", "detail"),
    [
        (b"", "malformed", "shorter than"),
        (b"XXXX" + encode(0, 0.0, (0.0, 0.0))[4:], "malformed", "magic"),
        (encode(0, 0.0, (0.0, 0.0))[:-1], "malformed", "39 bytes"),
        (encode(0, 0.0, (0.0, 0.0)) + b"\0", "malformed", "41 bytes"),
        (encode(0, 0.0, (0.0, 0.0, 0.0)), "malformed", "dimension 3, expected 2"),
        (GOOD[:4] + b"\x02" + GOOD[5:], "version", "version 2"),
        (GOOD[:6] + b"\x01\x00" + GOOD[8:], "malformed", "flags"),
    ],
)  # fmt: skip
def test_decode_names_why(data, reason, detail):
    failure = decode(data, 2)
    assert isinstance(failure, DecodeFailure)
    assert failure.reason == reason and detail in failure.detail


def test_each_reason_is_counted_by_its_own_counter():
    checks = make_filter()
    now = NOW
    good = encode(10, now - 0.1, (0.1, 0.1))
    cases = [
        ("sender", good, ("10.0.0.5", 40000)),
        ("malformed", b"\x00" * 5, LOCAL),
        ("version", good[:4] + b"\x09" + good[5:], LOCAL),
        ("non_finite", encode(10, now - 0.1, (math.nan, 0.0)), LOCAL),
        ("non_finite", encode(10, math.inf, (0.0, 0.0)), LOCAL),
        ("workspace", encode(10, now - 0.1, (0.0, 0.46)), LOCAL),
        ("stale", encode(10, now - 1.5, (0.1, 0.1)), LOCAL),
        ("stale", encode(10, now + 2 * CLOCK_TOLERANCE_S, (0.1, 0.1)), LOCAL),
    ]
    for reason, data, source in cases:
        before = dict(checks.counts.dropped)
        assert checks.check(data, source, now) is None, reason
        after = checks.counts.dropped
        assert {k: after[k] - before[k] for k in DROP_REASONS if after[k] != before[k]} == {
            reason: 1
        }
    message = checks.check(good, LOCAL, now)
    assert message is not None
    assert message.stamp_s == pytest.approx(10.0 - 0.1)  # on the loop's time base
    np.testing.assert_array_equal(message.position, [0.1, 0.1])
    more = [
        ("reordered", encode(10, now - 0.05, (0.1, 0.1))),  # the same sequence number
        ("reordered", encode(9, now - 0.05, (0.1, 0.1))),
        ("stale", encode(11, now - 0.1, (0.1, 0.1))),  # a newer number, not a newer stamp
        ("jump", encode(12, now - 0.09, (0.1, 0.2))),  # 0.1 m in 10 ms: 10 m/s > 3 m/s
    ]
    for reason, data in more:
        before = checks.counts.dropped[reason]
        assert checks.check(data, LOCAL, now) is None
        assert checks.counts.dropped[reason] == before + 1, reason
    # a number far ahead (more than 1 + 1e6 per second of stamps): forged
    assert checks.check(encode(10 + 10**5, now - 0.08, (0.1, 0.1)), LOCAL, now) is None
    assert checks.counts.dropped["jump"] == 2
    assert checks.check(encode(15, now - 0.09, (0.11, 0.1)), LOCAL, now) is not None
    counts = checks.counts
    assert counts.accepted == 2 and counts.lost == 15 - 10 - 1
    assert counts.received == counts.accepted + sum(counts.dropped.values())


def test_senders_by_host_or_by_host_and_port():
    checks = make_filter(senders=("127.0.0.1:9000", "10.1.2.3"))
    assert checks.allowed(("127.0.0.1", 9000)) and not checks.allowed(("127.0.0.1", 9001))
    assert checks.allowed(("10.1.2.3", 1234)) and not checks.allowed(("10.1.2.4", 1234))


sources = st.sampled_from([LOCAL, ("127.0.0.2", 5), ("10.0.0.1", 6)])
forged = st.builds(
    encode,
    st.integers(0, 2**64 - 1),
    st.one_of(st.floats(), st.floats(NOW - 2.0, NOW + 0.1)),
    st.lists(st.one_of(st.floats(), st.floats(-1.0, 1.0)), min_size=2, max_size=2),
)
datagrams = st.one_of(st.binary(max_size=MAX_DATAGRAM_BYTES + 1), forged)


@given(st.lists(st.tuples(datagrams, sources, st.floats(0.0, 0.01)), max_size=60))
@settings(max_examples=300, deadline=None)
def test_fuzzed_datagrams_never_raise_and_each_is_counted_once(stream):
    checks = make_filter()
    now = NOW
    accepted = []
    for data, source, step in stream:
        now += step
        message = checks.check(data, source, now)
        if message is not None:
            accepted.append((message, now))
    counts = checks.counts
    assert counts.received == len(stream)
    assert counts.received == counts.accepted + sum(counts.dropped.values())
    assert counts.accepted == len(accepted)
    stamps = [m.stamp_s for m, _ in accepted]
    assert stamps == sorted(stamps) and len(set(stamps)) == len(stamps)
    for (message, arrival), previous in zip(accepted, [None, *accepted], strict=False):
        p = message.position
        assert np.isfinite(p).all() and np.all(np.abs(p) <= (0.75, 0.45))
        wall_stamp = message.stamp_s + checks.epoch_wall_s
        assert arrival - 1.0 - 1e-6 <= wall_stamp <= arrival + CLOCK_TOLERANCE_S + 1e-6
        if previous is not None:
            gap = message.stamp_s - previous[0].stamp_s
            assert np.linalg.norm(p - previous[0].position) <= 3.0 * gap * (1 + 1e-9) + 1e-12


def test_the_queue_keeps_the_newest_and_counts_the_evicted():
    evicted = []
    queue = LatestQueue(3, lambda: evicted.append(1))
    from safesync.human.messages import HumanMessage

    for k in range(5):
        queue.put(HumanMessage(float(k), np.zeros(2)))
    assert [m.stamp_s for m in queue.take_all()] == [2.0, 3.0, 4.0]
    assert len(evicted) == 2 and queue.take_all() == []
    with pytest.raises(InputError, match="capacity >= 1, got 0"):
        LatestQueue(0, lambda: None)


@pytest.mark.parametrize(
    ("url", "message"),
    [("tcp://127.0.0.1:1", "udp://HOST:PORT"), ("udp://127.0.0.1", "udp://HOST:PORT"),
     ("udp://127.0.0.1:70000", "0..65535, got '70000'"), ("udp://h:x", "got 'x'")],
)  # fmt: skip
def test_bad_urls_are_refused(url, message):
    with pytest.raises(InputError, match=message):
        parse_udp_url(url)


def test_a_port_in_use_is_an_input_error():
    holder = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    holder.bind(("127.0.0.1", 0))
    try:
        with pytest.raises(InputError, match="cannot receive on udp://127.0.0.1:"):
            UdpReceiver("127.0.0.1", holder.getsockname()[1], make_filter(), 4)
    finally:
        holder.close()


def wait_for(condition, timeout_s=5.0):
    end = time.monotonic() + timeout_s
    while not condition() and time.monotonic() < end:
        time.sleep(0.005)
    return condition()


def test_a_real_socket_drops_a_foreign_sender_and_queues_the_newest():
    epoch = time.time()
    checks = make_filter(epoch_wall_s=epoch)
    with UdpReceiver("127.0.0.1", 0, checks, queue_size=4) as receiver:
        target = receiver.address
        friend = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        stranger = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        stranger.bind(("127.0.0.2", 0))  # the whole 127/8 is the loopback on Linux
        try:
            for k in range(10):
                friend.sendto(encode(k, time.time(), (0.1, 0.1 + 1e-4 * k)), target)
                stranger.sendto(encode(100 + k, time.time(), (0.3, 0.3)), target)
                time.sleep(0.002)
            friend.sendto(b"garbage", target)
            assert wait_for(lambda: checks.counts.received == 21)
        finally:
            friend.close()
            stranger.close()
        messages = receiver.deliveries(0.0, 1.0)
    counts = checks.counts
    assert counts.dropped["sender"] == 10 and counts.dropped["malformed"] == 1
    assert len(messages) == 4 and counts.dropped["stale"] == 6  # 6 replaced in the full queue
    assert counts.accepted == 4 and counts.received == 4 + 6 + 10 + 1
    np.testing.assert_allclose(messages[-1].position, [0.1, 0.1 + 9e-4])
    assert all(np.allclose(m.position[0], 0.1) for m in messages)  # none of the stranger's
    assert receiver.error is None


@pytest.fixture(scope="module")
def listening():
    """A receiver thread on a real loopback socket and a sender socket (127.0.0.1)."""
    checks = make_filter(epoch_wall_s=time.time() - 10.0)
    receiver = UdpReceiver("127.0.0.1", 0, checks, queue_size=8)
    receiver.start()
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    yield receiver, sender
    sender.close()
    receiver.close()


live_forged = st.builds(
    lambda sequence, age, position: encode(sequence, time.time() - age, position),
    st.integers(0, 2**64 - 1),
    st.one_of(st.floats(-0.1, 2.0), st.just(math.nan)),
    st.lists(st.one_of(st.floats(), st.floats(-1.0, 1.0)), min_size=2, max_size=2),
)


@given(st.lists(st.one_of(st.binary(max_size=MAX_DATAGRAM_BYTES + 1), live_forged), max_size=30))
@settings(max_examples=40, deadline=None)
def test_fuzzed_datagrams_through_the_receiver_thread_are_each_counted_once(listening, stream):
    receiver, sender = listening
    counts = receiver.checks.counts
    before = counts.received
    for data in stream:
        sender.sendto(data, receiver.address)
    assert wait_for(lambda: counts.received == before + len(stream))
    assert counts.received == counts.accepted + sum(counts.dropped.values())
    for message in receiver.deliveries(0.0, 0.0):
        assert np.isfinite(message.position).all()
        assert np.all(np.abs(message.position) <= (0.75, 0.45))
    assert receiver.error is None
