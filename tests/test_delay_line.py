"""Tests of the delay line p_h(t - T) and of the DelayedSource that feeds it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from safesync.exceptions import InputError, RuntimeFault
from safesync.human import (
    BEFORE_FIRST_SAMPLE_POLICIES,
    DelayedSource,
    DelayLine,
    HumanSample,
    LissajousTrajectory,
    interpolate_between_samples,
    paper_circle,
    same_stamp,
)
from safesync.human.delay_line import HumanSampleBuffer, query_packed
from safesync.human.trajectory import stamp_tolerance

HYP = settings(max_examples=60, deadline=None, derandomize=True)
EPS = np.finfo(float).eps
PERIODS = [0.001, 0.002, 0.01, 1.0 / 60.0, 0.02, 1.0 / 30.0]


def assert_same_sample(actual: HumanSample, expected: HumanSample) -> None:
    """Bitwise equality of every field."""
    assert actual.time == expected.time
    for got, want in zip(actual[1:], expected[1:], strict=True):
        assert got.dtype == np.float64
        np.testing.assert_array_equal(got, want, strict=True)


@st.composite
def lissajous(draw: st.DrawFn) -> LissajousTrajectory:
    n = draw(st.sampled_from([2, 3]))
    values = st.floats(-1.0, 1.0, allow_nan=False)
    return LissajousTrajectory(
        [draw(values) for _ in range(n)],
        [draw(st.floats(0.0, 0.5)) for _ in range(n)],
        [draw(st.floats(-6.0, 6.0)) for _ in range(n)],
        [draw(st.floats(-math.pi, math.pi)) for _ in range(n)],
    )


# --------------------------------------------------------------------------- exactness


@HYP
@given(
    lissajous(),
    st.sampled_from(PERIODS),
    st.integers(0, 120),
    st.lists(st.integers(0, 800), min_size=1, max_size=8),
)
def test_delayed_source_is_exact_on_the_grid(trajectory, period, delay_steps, ticks):
    """For T = d h and t - T = k h, delayed(t) is the trajectory's sample at k h, bit for bit."""
    delay = delay_steps * period
    source = DelayedSource(trajectory, delay, period, capacity_s=delay + 900 * period)
    for tick in sorted(ticks):
        t = (tick + delay_steps) * period
        assert_same_sample(source.delayed(t), trajectory.sample(tick * period))


@HYP
@given(
    lissajous(),
    st.lists(st.floats(0.001, 0.05), min_size=2, max_size=40),
    st.floats(0.0, 0.3),
    st.data(),
)
def test_delay_line_returns_stored_samples_at_stamps(trajectory, steps, delay, data):
    line = DelayLine(delay, trajectory.dimension, capacity_s=delay + 5.0)
    stamps = np.cumsum(steps)
    samples = [trajectory.sample(float(t)) for t in stamps]
    for sample in samples:
        line.push(sample)
    for index in data.draw(st.lists(st.integers(0, len(samples) - 1), max_size=10)):
        assert_same_sample(line.delayed(samples[index].time + delay), samples[index])


# --------------------------------------------------------------------------- accuracy


@HYP
@given(
    lissajous(),
    st.sampled_from([0.001, 0.005, 0.01, 0.02, 0.05]),
    st.integers(0, 50),
    st.integers(0, 300),
    st.floats(0.0, 1.0),
)
def test_interpolation_error_is_below_the_hermite_bounds(trajectory, period, d, k, fraction):
    """Hermite position error <= h^4/384 max|p''''|; linear v, a errors <= h^2/8 max|f''|.

    For p_i = c_i + a_i cos(w_i t + phi_i) (per axis): |d^4 p/dt^4| <= |a_i| w_i^4,
    |d^2 v/dt^2| <= |a_i| w_i^3 and |d^2 pddot/dt^2| <= |a_i| w_i^4; plus a few ulps of rounding,
    plus the documented stamp snap: a time within ``stamp_tolerance`` of a stored stamp *is* that
    stamp (``same_stamp``), so the answer may be the state up to that tolerance away in time
    (|p'| <= a w, |v'| <= a w^2, |a'| <= a w^3 per axis).
    """
    delay = d * period
    source = DelayedSource(trajectory, delay, period, capacity_s=delay + 400 * period)
    t = (k + fraction) * period + delay
    got = source.delayed(t)
    truth = trajectory.sample(t - delay)
    a = np.abs(trajectory.amplitude)
    w = np.abs(trajectory.angular_frequency)
    rounding = 16 * EPS * (np.abs(trajectory.center) + a + 1.0)
    snap = stamp_tolerance(t - delay)
    assert np.all(
        np.abs(got.position - truth.position)
        <= period**4 / 384 * a * w**4 + rounding + a * w * snap
    )
    assert np.all(
        np.abs(got.velocity - truth.velocity)
        <= period**2 / 8 * a * w**3 + rounding * (1 + w) + a * w**2 * snap
    )
    assert np.all(
        np.abs(got.acceleration - truth.acceleration)
        <= period**2 / 8 * a * w**4 + rounding * (1 + w * w) + a * w**3 * snap
    )


def test_hermite_position_error_converges_at_fourth_order():
    trajectory = paper_circle()
    errors = []
    for period in (0.2, 0.1, 0.05):
        source = DelayedSource(trajectory, 0.45, period, capacity_s=100.0)
        queries = np.arange(0.0, 20.0, 0.0137) + 0.45 + 0.5 * period
        errors.append(
            max(
                np.abs(source.delayed(t).position - trajectory.sample(t - 0.45).position).max()
                for t in queries
            )
        )
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    assert all(14.0 < ratio < 18.0 for ratio in ratios), (errors, ratios)


def test_paper_setting_delay_045_s_at_100_hz():
    trajectory = paper_circle()
    source = DelayedSource(trajectory, 0.45, 0.01)
    for step in range(0, 5001, 7):  # the paper's 50 s at 100 Hz, every 7th step
        t = step * 0.01
        got = source.delayed(t)
        if t < 0.45 - 1e-12:
            np.testing.assert_array_equal(got.position, [0.75, 0.25])
            np.testing.assert_array_equal(got.velocity, [0.0, 0.0])
        else:
            truth = trajectory.sample(round(t / 0.01 - 45) * 0.01)
            assert_same_sample(got, truth)
    assert len(source.delay_line) <= (0.45 + 4 * 0.01) / 0.01 + 2


# --------------------------------------------------------------------------- pre-delay policy


def first_samples() -> list[HumanSample]:
    return [
        HumanSample(1.0, np.array([0.5, 0.2]), np.array([0.1, -0.2]), np.array([1.0, 2.0])),
        HumanSample(1.1, np.array([0.6, 0.3]), np.array([0.0, 0.0]), np.array([0.0, 0.0])),
    ]


def test_before_first_sample_hold_is_a_human_at_rest():
    line = DelayLine(0.5, 2, 1.0)
    for sample in first_samples():
        line.push(sample)
    got = line.delayed(1.2)  # t - T = 0.7 < 1.0
    assert got.time == pytest.approx(0.7)
    np.testing.assert_array_equal(got.position, [0.5, 0.2])
    np.testing.assert_array_equal(got.velocity, [0.0, 0.0])
    np.testing.assert_array_equal(got.acceleration, [0.0, 0.0])
    assert_same_sample(line.delayed(1.5), first_samples()[0])  # exactly at the first stamp


def test_before_first_sample_first_sample_policy_returns_it_as_stored():
    line = DelayLine(0.5, 2, 1.0, before_first_sample="first_sample")
    for sample in first_samples():
        line.push(sample)
    assert_same_sample(line.delayed(0.0), first_samples()[0])
    assert line.before_first_sample == "first_sample"


def test_delayed_source_policy_before_the_delay_has_elapsed():
    trajectory = paper_circle()
    hold = DelayedSource(trajectory, 0.45, 0.01)
    moving = DelayedSource(trajectory, 0.45, 0.01, before_first_sample="first_sample")
    for t in (0.0, 0.2, 0.44):
        got = hold.delayed(t)
        np.testing.assert_array_equal(got.position, trajectory.sample(0.0).position)
        np.testing.assert_array_equal(got.velocity, [0.0, 0.0])
        assert_same_sample(moving.delayed(t), trajectory.sample(0.0))


def test_after_the_newest_sample_holds_it_at_rest():
    line = DelayLine(0.0, 2, 1.0)
    for sample in first_samples():
        line.push(sample)
    got = line.delayed(3.0)
    np.testing.assert_array_equal(got.position, [0.6, 0.3])
    np.testing.assert_array_equal(got.velocity, [0.0, 0.0])
    assert line.newest_time == 1.1


# --------------------------------------------------------------------------- storage


def test_capacity_trimming_keeps_old_enough_samples():
    period, capacity = 0.001, 0.5
    trajectory = paper_circle()
    line = DelayLine(0.3, 2, capacity)
    samples = [trajectory.sample(k * period) for k in range(5000)]
    for sample in samples:
        line.push(sample)
    newest = samples[-1].time
    # Only what is needed is retained: the last sample at or before newest - capacity (4.499 s,
    # or 4.498 s if rounding puts stamp 4499 an ulp after the horizon), then the rest.
    assert line.size in (round(capacity / period) + 1, round(capacity / period) + 2)
    assert line.oldest_time <= newest - capacity < line.oldest_time + period
    # Every time in [newest - capacity, newest] is served, exactly at stamps.
    for k in range(4499, 5000, 13):
        assert_same_sample(line.at(samples[k].time), samples[k])
    assert_same_sample(line.at(newest - capacity), samples[4499])
    line.at(newest - capacity + 0.3e-3)  # between stamps: fine
    with pytest.raises(InputError, match="older than the retained history"):
        line.at(newest - capacity - 2 * period)
    # The first sample is kept aside: the pre-delay policy still works.
    np.testing.assert_array_equal(line.at(-1.0).position, samples[0].position)
    assert_same_sample(line.at(0.0), samples[0])
    assert line.first_time == 0.0


@HYP
@given(
    st.floats(0.01, 0.5),
    st.lists(st.floats(0.001, 0.1), min_size=1, max_size=300),
    st.lists(st.floats(0.0, 1.0), max_size=20),
)
def test_ring_buffer_agrees_with_a_naive_history(capacity, steps, fractions):
    """Wrapped, grown and trimmed storage answers like an unbounded list of samples."""
    rng = np.random.default_rng(len(steps))
    line = DelayLine(0.0, 3, capacity)
    history = []
    for time in np.cumsum(steps):
        sample = HumanSample(float(time), *rng.normal(size=(3, 3)))
        line.push(sample)
        history.append(sample)
    newest = history[-1].time
    stamps = np.array([s.time for s in history])
    for fraction in fractions:
        tau = newest - fraction * capacity
        if tau < history[0].time or tau > newest:
            continue
        right = int(np.searchsorted(stamps, tau, side="right"))
        left = right - 1
        hits = [s for s in history if same_stamp(tau, s.time)]
        if hits:
            expected = hits[0]
        else:
            a, b = history[left], history[right]
            expected = interpolate_between_samples(
                tau, a.time, b.time, a.position, a.velocity, a.acceleration,
                b.position, b.velocity, b.acceleration,
            )  # fmt: skip
        assert_same_sample(line.at(tau), expected)
    assert line.size <= len(history)


def test_push_rejects_out_of_order_and_bad_samples():
    line = DelayLine(0.1, 2, 1.0)
    line.push(first_samples()[1])
    with pytest.raises(InputError, match="greater than the newest"):
        line.push(first_samples()[0])
    with pytest.raises(InputError, match="greater than the newest"):
        line.push(first_samples()[1])  # duplicate stamp
    bad = HumanSample(2.0, np.array([0.0, math.nan]), np.zeros(2), np.zeros(2))
    with pytest.raises(InputError, match=r"sample.position\[1\]"):
        line.push(bad)
    with pytest.raises(InputError, match=r"shape \(2,\)"):
        line.push(HumanSample(2.0, np.zeros(3), np.zeros(2), np.zeros(2)))
    with pytest.raises(InputError, match="sample.time"):
        line.push(HumanSample(math.inf, np.zeros(2), np.zeros(2), np.zeros(2)))
    assert line.size == 1


def test_pushed_arrays_are_copied_and_results_are_fresh():
    line = DelayLine(0.0, 2, 1.0)
    sample = first_samples()[0]
    line.push(sample)
    sample.position[0] = 99.0
    got = line.at(1.0)
    assert got.position[0] == 0.5
    got.position[0] = 42.0
    assert line.at(1.0).position[0] == 0.5


def test_empty_line_and_reset():
    line = DelayLine(0.1, 2, 1.0)
    with pytest.raises(RuntimeFault, match="empty"):
        line.delayed(1.0)
    line.push(first_samples()[0])
    line.reset()
    assert line.size == 0 and line.first_time is None and line.newest_time is None
    with pytest.raises(RuntimeFault, match="the delay line is empty"):
        line.delayed(1.0)
    line.push(first_samples()[1])
    assert line.first_time == 1.1


@pytest.mark.parametrize(
    ("arguments", "fragment"),
    [
        (dict(delay_s=-0.1, dimension=2, capacity_s=1.0), "delay_s"),
        (dict(delay_s=math.nan, dimension=2, capacity_s=1.0), "delay_s"),
        (dict(delay_s=0.5, dimension=2, capacity_s=0.4), "capacity_s"),
        (dict(delay_s=0.0, dimension=2, capacity_s=0.0), "capacity_s"),
        (dict(delay_s=0.1, dimension=0, capacity_s=1.0), "dimension"),
        (dict(delay_s=0.1, dimension=2.0, capacity_s=1.0), "dimension"),
        (dict(delay_s=0.1, dimension=2, capacity_s=1.0, before_first_sample="zero"), "hold"),
    ],
)
def test_delay_line_input_errors(arguments, fragment):
    with pytest.raises(InputError, match=fragment):
        DelayLine(**arguments)


def test_policy_error_lists_the_options():
    with pytest.raises(InputError, match="before_first_sample must be one of") as raised:
        DelayLine(0.1, 2, 1.0, before_first_sample="extrapolate")
    for option in BEFORE_FIRST_SAMPLE_POLICIES:
        assert option in str(raised.value)
    assert "extrapolate" in str(raised.value)


def test_delayed_source_grid_and_errors():
    trajectory = paper_circle()
    source = DelayedSource(trajectory, 0.05, 0.1, start_time_s=0.3)
    assert source.tick_time(3) == 3 * 0.1
    source.delayed(0.0)
    assert source.delay_line.first_time == 3 * 0.1  # first tick: ceil(0.3 / 0.1) = 3
    with pytest.raises(InputError, match="sample_period_s"):
        DelayedSource(trajectory, 0.1, 0.0)
    with pytest.raises(InputError, match="trajectory"):
        DelayedSource("circle", 0.1, 0.01)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="t must be"):
        source.delayed(math.nan)


def test_query_arguments_are_one_tuple_until_an_array_of_them_is_replaced():
    """``query_arguments`` (what the supervisor's steady tick holds and compares by identity)
    is the same tuple until the ring grows or a reset line takes a first sample again; through
    every push it reads, with ``query_packed`` (the steady tick's own read), what ``delayed``
    answers: the tuple never holds a replaced array."""
    delay = 0.05
    line = DelayLine(delay_s=delay, dimension=2, capacity_s=100.0)
    assert line.query_arguments() is None
    tuples = []
    buffer = HumanSampleBuffer(2)
    for round_number in range(2):
        for k in range(150):  # past the initial 64 slots: the ring grows twice
            t = 0.01 * k
            line.push(HumanSample(t, np.array([t, -2 * t]), np.array([1.0, -2.0]), np.zeros(2)))
            arguments = line.query_arguments()
            assert arguments is not None and line.query_arguments() is arguments
            if not tuples or tuples[-1] is not arguments:
                tuples.append(arguments)
            query_packed(*arguments, t + 0.005 - delay, buffer.packed)
            expected = line.delayed(t + 0.005)
            for got, want in zip(buffer.arrays, expected[1:], strict=True):
                np.testing.assert_array_equal(got, want)
        if round_number == 0:
            line.reset()
            assert line.query_arguments() is None
    # per round: the first sample's tuple, and one per growth (64 -> 128 -> 256 slots)
    assert len(tuples) == 4 and len({id(a) for a in tuples}) == 4
