"""Tests of the receiving sample gate: validation, monotone stamps, p_h(t - T), hold/extrapolate."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from safesync.exceptions import InputError
from safesync.human import paper_circle
from safesync.human.channel import SimulatedChannel
from safesync.human.messages import HumanMessage
from safesync.safety.sample_gate import GateReference, ReceiveReport, SampleGate
from safesync.settings import ChannelConfig

HYP = settings(max_examples=150, deadline=None, derandomize=True)
TRAJECTORY = paper_circle()


def message(stamp: float, position, velocity=None, acceleration=None) -> HumanMessage:
    as_array = lambda v: None if v is None else np.asarray(v, dtype=float)  # noqa: E731
    return HumanMessage(stamp, as_array(position), as_array(velocity), as_array(acceleration))


def truth(stamp: float) -> HumanMessage:
    sample = TRAJECTORY.sample(stamp)
    return HumanMessage(stamp, sample.position, sample.velocity, sample.acceleration)


# --------------------------------------------------------------------------- ideal stream


@pytest.mark.parametrize("delay_steps", [0, 1, 10, 37])
def test_ideal_stream_gives_the_exact_delayed_state_on_the_grid(delay_steps):
    delay = delay_steps * 0.01
    channel = SimulatedChannel(TRAJECTORY, ChannelConfig(sensor_rate_hz=100.0, delay_s=delay), 0)
    gate = SampleGate(2, delay, max_age_s=delay + 0.05)
    previous = -math.inf
    for j in range(400):
        t = j * 0.01
        gate.receive(channel.deliveries(previous, t), now_s=t)
        previous = t
        reference = gate.reference(t)
        if j < delay_steps:
            assert reference == GateReference(None, False, math.inf, None)
            assert gate.age_exceeded(reference)
            continue
        stamp = (j - delay_steps) / 100.0
        expected = TRAJECTORY.sample(stamp)
        assert reference.fresh
        assert reference.newest_stamp_s == stamp
        assert reference.age_s == pytest.approx(delay, abs=1e-12)
        assert not gate.age_exceeded(reference)
        np.testing.assert_array_equal(reference.sample.position, expected.position)
        np.testing.assert_array_equal(reference.sample.velocity, expected.velocity)
        np.testing.assert_array_equal(reference.sample.acceleration, expected.acceleration)
    assert gate.accepted == channel.delivered == 400 - delay_steps
    assert gate.rejected_stale == gate.rejected_non_finite == gate.rejected_shape == 0


def test_slow_sensor_is_interpolated_between_accepted_samples():
    # A 25 Hz sensor: t - T is bracketed by accepted samples at every 100 Hz control tick when
    # the configured delay covers the true one plus a sensor period (0.06 + 0.04 s).
    delay = 0.1
    channel = SimulatedChannel(TRAJECTORY, ChannelConfig(sensor_rate_hz=25.0, delay_s=0.06), 0)
    gate = SampleGate(2, delay, max_age_s=0.2)
    previous = -math.inf
    for j in range(1000):
        t = j * 0.01
        gate.receive(channel.deliveries(previous, t))
        previous = t
        if t < delay:
            continue
        reference = gate.reference(t)
        assert reference.fresh
        expected = TRAJECTORY.sample(t - delay)
        # Hermite error <= h^4 / 384 max|p''''| = 0.04^4 / 384 * 0.2 * 0.5^4.
        np.testing.assert_allclose(reference.sample.position, expected.position, atol=1e-9)
        np.testing.assert_allclose(reference.sample.velocity, expected.velocity, atol=1e-5)
        assert reference.age_s <= 0.1 + 1e-12


def test_a_configured_delay_equal_to_the_true_one_is_not_fresh_between_slow_samples():
    channel = SimulatedChannel(TRAJECTORY, ChannelConfig(sensor_rate_hz=25.0, delay_s=0.1), 0)
    gate = SampleGate(2, 0.1, max_age_s=0.2)
    previous = -math.inf
    fresh = []
    for j in range(10, 410):
        t = j * 0.01
        gate.receive(channel.deliveries(previous, t))
        previous = t
        fresh.append(gate.reference(t).fresh)
    assert fresh.count(True) == 100  # only the ticks at which a sample just arrived


# --------------------------------------------------------------------------- rejection


def test_non_finite_messages_are_rejected_and_counted():
    gate = SampleGate(2, 0.0, max_age_s=1.0)
    report = gate.receive(
        [
            message(0.0, [math.nan, 0.0]),
            message(0.1, [0.0, math.inf]),
            message(0.2, [0.0, 0.0], velocity=[-math.inf, 0.0]),
            message(0.3, [0.0, 0.0], velocity=[0.0, 0.0], acceleration=[math.nan, 1.0]),
            message(math.nan, [0.0, 0.0]),
            message(math.inf, [0.0, 0.0]),
            message(0.4, [1.0, 2.0]),
        ]
    )
    assert report == ReceiveReport(1, 6, 0, 0, 0, 0.4)
    assert report.rejected == 6
    assert (gate.accepted, gate.rejected_non_finite) == (1, 6)
    np.testing.assert_array_equal(gate.reference(0.4).sample.position, [1.0, 2.0])


def test_wrong_shape_and_malformed_messages_are_rejected_and_counted():
    gate = SampleGate(2, 0.0, max_age_s=1.0)
    report = gate.receive(
        [
            message(0.0, [0.0, 0.0, 0.0]),
            message(0.1, [[0.0, 0.0]]),
            message(0.2, 0.5),
            message(0.3, [0.0, 0.0], velocity=[1.0]),
            message(0.4, [0.0, 0.0], acceleration=np.zeros((2, 1))),
            HumanMessage(0.5, None),  # type: ignore[arg-type]
            HumanMessage(0.6, "ab"),  # type: ignore[arg-type]
            HumanMessage("0.7", np.zeros(2)),  # type: ignore[arg-type]
            HumanMessage(True, np.zeros(2)),  # type: ignore[arg-type]
            HumanMessage(0.8, np.array([True, False])),
            HumanMessage(0.9, np.array([1 + 1j, 0.0])),
            None,
            (0.9, np.zeros(2)),
            message(1.0, [math.nan, 0.0, 0.0]),  # shape dominates non-finite
        ]
    )
    assert report == ReceiveReport(0, 0, 14, 0, 0, None)
    assert gate.rejected_shape == 14
    assert gate.reference(1.0).sample is None


def test_integer_and_list_input_is_accepted():
    gate = SampleGate(2, 0.0, max_age_s=1.0)
    report = gate.receive([HumanMessage(1, [1, 2])])  # type: ignore[arg-type]
    assert report.accepted == 1
    sample = gate.reference(1.0).sample
    assert sample.position.dtype == np.float64
    np.testing.assert_array_equal(sample.position, [1.0, 2.0])


def test_stale_duplicate_and_reordered_messages_are_rejected():
    gate = SampleGate(2, 0.0, max_age_s=1.0)
    report = gate.receive([truth(0.1), truth(0.1), truth(0.3), truth(0.2), truth(0.3)])
    assert report == ReceiveReport(2, 0, 0, 3, 0, 0.3)
    # Within the stamp tolerance a stamp is the same stamp.
    assert gate.receive([truth(0.3 + 1e-14)]).rejected_stale == 1
    assert gate.receive([truth(0.3 + 1e-9)]).accepted == 1
    assert (gate.accepted, gate.rejected_stale) == (3, 4)
    assert gate.stale_threshold_s == 0.3 + 1e-9


def test_future_stamps_are_rejected_when_the_time_is_given():
    gate = SampleGate(2, 0.0, max_age_s=1.0)
    report = gate.receive([truth(0.1), truth(5.0), truth(0.2)], now_s=0.2)
    assert report == ReceiveReport(2, 0, 0, 0, 1, 0.2)
    assert gate.rejected_future == 1
    with pytest.raises(InputError, match="now_s"):
        gate.receive([], now_s=math.nan)


def test_a_stamp_far_ahead_without_now_never_yields_a_non_finite_or_raising_reference():
    gate = SampleGate(2, 0.5, max_age_s=1.0, capacity_s=1.0)
    gate.receive([truth(0.0), truth(0.01), truth(100.0)])  # the line drops stamp 0.0
    lost = gate.reference(0.505)  # tau = 0.005: dropped history
    assert not lost.fresh
    np.testing.assert_array_equal(lost.sample.position, TRAJECTORY.sample(0.01).position)
    np.testing.assert_array_equal(lost.sample.velocity, [0.0, 0.0])
    bracketed = gate.reference(1.0)  # tau = 0.5, between 0.01 and 100.0
    assert bracketed.fresh and bracketed.age_s == -99.0
    assert np.isfinite(bracketed.sample.position).all()


# --------------------------------------------------------------------------- fresh, hold, age


def test_fresh_and_age_semantics_and_the_hold_after_the_data_ends():
    delay = 0.2
    gate = SampleGate(2, delay, max_age_s=0.3)
    gate.receive([truth(k / 100.0) for k in range(101)])  # up to stamp 1.0
    inside = gate.reference(1.1)  # tau = 0.9
    assert inside.fresh and inside.newest_stamp_s == 1.0
    assert inside.age_s == pytest.approx(0.1)
    edge = gate.reference(1.2)  # tau = 1.0: the newest stamp itself
    assert edge.fresh and edge.sample.time == 1.0
    np.testing.assert_array_equal(edge.sample.velocity, TRAJECTORY.sample(1.0).velocity)
    late = gate.reference(1.45)  # tau = 1.25 > 1.0: a hold
    assert not late.fresh
    assert late.age_s == pytest.approx(0.45)
    assert gate.age_exceeded(late) and not gate.age_exceeded(edge)
    assert late.sample.time == pytest.approx(1.25)
    np.testing.assert_array_equal(late.sample.position, TRAJECTORY.sample(1.0).position)
    np.testing.assert_array_equal(late.sample.velocity, [0.0, 0.0])
    np.testing.assert_array_equal(late.sample.acceleration, [0.0, 0.0])


def test_before_the_first_stamp_the_delay_line_policy_applies():
    gate = SampleGate(2, 0.1, max_age_s=1.0, before_first_sample="hold")
    gate.receive([truth(1.0)])
    early = gate.reference(1.0)  # tau = 0.9 < 1.0
    assert early.fresh
    np.testing.assert_array_equal(early.sample.position, TRAJECTORY.sample(1.0).position)
    np.testing.assert_array_equal(early.sample.velocity, [0.0, 0.0])
    moving = SampleGate(2, 0.1, max_age_s=1.0, before_first_sample="first_sample")
    moving.receive([truth(1.0)])
    np.testing.assert_array_equal(
        moving.reference(1.0).sample.velocity, TRAJECTORY.sample(1.0).velocity
    )


def test_extrapolation_continues_at_constant_velocity():
    velocity = np.array([0.3, -0.2])
    stamps = [k / 50.0 for k in range(11)]  # up to 0.2
    stream = [message(s, velocity * s + [1.0, 2.0]) for s in stamps]  # positions only
    gate = SampleGate(2, 0.1, max_age_s=1.0, extrapolate=True)
    gate.receive(stream)
    reference = gate.reference(0.45)  # tau = 0.35, 0.15 s past the newest stamp
    assert not reference.fresh
    np.testing.assert_allclose(reference.sample.position, velocity * 0.35 + [1.0, 2.0])
    np.testing.assert_allclose(reference.sample.velocity, velocity)
    np.testing.assert_array_equal(reference.sample.acceleration, [0.0, 0.0])
    assert reference.sample.time == pytest.approx(0.35)
    # Inside the data the extrapolation mode changes nothing.
    hold = SampleGate(2, 0.1, max_age_s=1.0)
    hold.receive(stream)
    for t in (0.1, 0.17, 0.3):
        np.testing.assert_array_equal(
            gate.reference(t).sample.position, hold.reference(t).sample.position
        )


# --------------------------------------------------------------------------- derivative estimates


def test_missing_derivatives_are_estimated_by_backward_differences():
    gate = SampleGate(1, 0.0, max_age_s=1.0)
    stamps = [0.0, 0.1, 0.2, 0.3]
    gate.receive([message(s, [s * s]) for s in stamps])  # p = t^2, v = 2t, a = 2
    first, second, third, fourth = (gate.reference(s).sample for s in stamps)
    assert (first.velocity[0], first.acceleration[0]) == (0.0, 0.0)
    assert second.velocity[0] == pytest.approx(0.1)  # (0.01 - 0) / 0.1
    assert second.acceleration[0] == 0.0  # the first velocity was only a placeholder
    assert third.velocity[0] == pytest.approx(0.3)
    assert third.acceleration[0] == pytest.approx(2.0)
    assert fourth.acceleration[0] == pytest.approx(2.0)


def test_a_sent_velocity_feeds_the_acceleration_estimate():
    gate = SampleGate(1, 0.0, max_age_s=1.0)
    gate.receive([message(0.0, [0.0], velocity=[1.0]), message(0.5, [0.5], velocity=[2.0])])
    assert gate.reference(0.0).sample.acceleration[0] == 0.0
    assert gate.reference(0.5).sample.acceleration[0] == pytest.approx(2.0)


def test_an_overflowing_estimate_is_rejected_as_non_finite():
    gate = SampleGate(1, 0.0, max_age_s=1.0)
    report = gate.receive([message(0.0, [-1e308]), message(1e-3, [1e308])])
    assert report.accepted == 1 and report.rejected_non_finite == 1
    report = gate.receive([message(1e-3 + 1e-11, [1e300])])  # the division overflows
    assert report.accepted == 0 and report.rejected_non_finite == 1
    assert gate.reference(1.0).sample.position[0] == -1e308


# --------------------------------------------------------------------------- clear


def test_clear_prevents_the_replay_of_queued_samples():
    gate = SampleGate(2, 0.1, max_age_s=0.5)
    gate.receive([truth(k / 100.0) for k in range(101)])
    gate.clear(1.5)
    assert gate.size == 0 and gate.newest_stamp_s is None
    assert gate.reference(1.6) == GateReference(None, False, math.inf, None)
    report = gate.receive([truth(1.2), truth(1.5), truth(0.5)])
    assert report.rejected_stale == 3 and report.accepted == 0
    report = gate.receive([message(1.6, [1.0, 1.0]), message(1.7, [1.1, 1.0])])
    assert report.accepted == 2
    # A new history: the first sample after the clear gets zero estimates.
    first = gate.reference(1.7).sample
    np.testing.assert_array_equal(first.velocity, [0.0, 0.0])
    np.testing.assert_allclose(gate.reference(1.8).sample.velocity, [1.0, 0.0])
    assert gate.accepted == 103


def test_clear_never_moves_the_stale_threshold_back():
    gate = SampleGate(2, 0.0, max_age_s=0.5)
    gate.receive([truth(2.0)])
    gate.clear(1.0)
    assert gate.stale_threshold_s == 2.0
    assert gate.receive([truth(1.5)]).rejected_stale == 1


# --------------------------------------------------------------------------- input


@pytest.mark.parametrize(
    ("arguments", "match"),
    [
        ({"dimension": 0}, "dimension"),
        ({"dimension": 2.0}, "dimension"),
        ({"delay_s": -0.1}, "delay_s"),
        ({"delay_s": math.nan}, "delay_s"),
        ({"max_age_s": 0.0}, "max_age_s"),
        ({"max_age_s": math.nan}, "max_age_s"),
        ({"max_age_s": 0.05}, "max_age_s"),  # below the delay
        ({"capacity_s": 0.05}, "capacity_s"),
        ({"before_first_sample": "zero"}, "before_first_sample"),
        ({"extrapolate": "yes"}, "extrapolate"),
    ],
)
def test_invalid_construction_raises_input_error(arguments, match):
    values = {"dimension": 2, "delay_s": 0.1, "max_age_s": 0.3} | arguments
    with pytest.raises(InputError, match=match):
        SampleGate(**values)


def test_infinite_max_age_disables_the_age_check_and_bad_times_raise():
    gate = SampleGate(2, 0.1, max_age_s=math.inf)
    gate.receive([truth(0.0)])
    assert not gate.age_exceeded(gate.reference(1e6))
    with pytest.raises(InputError, match="t must be a finite real number"):
        gate.reference(math.nan)
    with pytest.raises(InputError, match="after_time_s must be a finite real number"):
        gate.clear(math.inf)


# --------------------------------------------------------------------------- property


def _value() -> st.SearchStrategy[float]:
    return st.one_of(
        st.floats(-2.0, 2.0, allow_nan=False),
        st.sampled_from([math.nan, math.inf, -math.inf]),
    )


@st.composite
def message_streams(draw: st.DrawFn) -> tuple[list[list[HumanMessage]], list[float], int]:
    """Ticks of arriving messages: gaps, duplicates, reordering, jitter, NaN/inf, bad shapes."""
    dimension = draw(st.sampled_from([1, 2, 3]))
    count = draw(st.integers(0, 40))
    # Sorted integer ticks with repeats (duplicates) and gaps; offsets test the stamp tolerance.
    ticks_sent = sorted(draw(st.lists(st.integers(0, 200), min_size=count, max_size=count)))
    messages = []
    for tick in ticks_sent:
        stamp = tick / 100.0 + draw(st.sampled_from([0.0, 0.0, 1e-14, 0.003]))
        length = draw(st.sampled_from([dimension] * 8 + [dimension + 1]))
        position = [draw(_value()) for _ in range(length)]
        vectors = st.lists(_value(), min_size=dimension, max_size=dimension)
        velocity = draw(st.one_of(st.none(), vectors))
        acceleration = draw(st.one_of(st.none(), vectors))
        messages.append(message(stamp, position, velocity, acceleration))
    if draw(st.booleans()):
        order = draw(st.permutations(range(len(messages))))  # arbitrary arrival order
    else:  # jitter: each message late by 0..5 places
        lateness = [draw(st.integers(0, 5)) for _ in messages]
        order = sorted(range(len(messages)), key=lambda i: i + lateness[i])
    arrivals: list[list[HumanMessage]] = []
    sent = 0
    while sent < len(order):
        size = draw(st.integers(0, 3))  # messages per control tick, 0 = a gap
        arrivals.append([messages[i] for i in order[sent : sent + size]])
        sent += size
    arrivals.extend([[]] * draw(st.integers(0, 5)))  # the data stops: holds
    period = draw(st.sampled_from([0.003, 0.01, 0.02]))
    times = [j * period for j in range(len(arrivals))]
    return arrivals, times, dimension


@HYP
@given(
    message_streams(),
    st.sampled_from([0.0, 0.02, 0.1]),
    st.booleans(),
    st.sampled_from(["hold", "first_sample"]),
    st.booleans(),
)
def test_reference_is_always_finite_and_the_used_stamp_never_decreases(
    stream, delay, extrapolate, policy, pass_now
):
    ticks, times, dimension = stream
    gate = SampleGate(
        dimension, delay, max_age_s=1.0, before_first_sample=policy, extrapolate=extrapolate
    )
    used = -math.inf
    for arrivals, t in zip(ticks, times, strict=True):
        report = gate.receive(arrivals, now_s=t if pass_now else None)
        assert report.accepted + report.rejected == len(arrivals)
        reference = gate.reference(t)
        if reference.newest_stamp_s is None:
            assert reference.sample is None and not reference.fresh
            assert reference.age_s == math.inf
            continue
        assert reference.newest_stamp_s >= used
        if report.accepted:
            assert reference.newest_stamp_s > used
        used = reference.newest_stamp_s
        sample = reference.sample
        for array in (sample.position, sample.velocity, sample.acceleration):
            assert array.shape == (dimension,)
            assert np.isfinite(array).all()
        assert math.isfinite(sample.time)
        assert reference.age_s == t - used
        tolerance = 1e-12 * max(1.0, abs(used))
        assert reference.fresh == (used >= t - delay - tolerance)
    counted = gate.accepted + gate.rejected_non_finite + gate.rejected_shape
    counted += gate.rejected_stale + gate.rejected_future
    assert counted == sum(len(arrivals) for arrivals in ticks)
