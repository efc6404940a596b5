"""Tests of the simulated measurement channel (loss, jitter, duplication, reordering, faults)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from safesync.exceptions import InputError
from safesync.human import paper_circle
from safesync.human.channel import Delivery, SimulatedChannel
from safesync.human.messages import HumanMessage
from safesync.settings import ChannelConfig

TRAJECTORY = paper_circle()
CONTROL_PERIOD = 0.01


def run(
    settings: ChannelConfig,
    duration_s: float,
    seed: int = 7,
    period_s: float = CONTROL_PERIOD,
) -> tuple[SimulatedChannel, list[list[Delivery]]]:
    """Polls the channel at the control ticks t_j = j * period; window j is (t_j-1, t_j]."""
    channel = SimulatedChannel(TRAJECTORY, settings, seed)
    ticks = round(duration_s / period_s)
    windows = [channel.timed_deliveries((j - 1) * period_s, j * period_s) for j in range(ticks)]
    return channel, windows


def flat(windows: list[list[Delivery]]) -> list[Delivery]:
    return [delivery for window in windows for delivery in window]


def within_binomial(count: int, trials: int, probability: float, sigmas: float = 4.5) -> bool:
    mean = trials * probability
    return abs(count - mean) <= sigmas * math.sqrt(trials * probability * (1.0 - probability))


def extra_delays(deliveries: list[Delivery], delay_s: float) -> np.ndarray:
    return np.array([d.arrival_s - d.message.stamp_s - delay_s for d in deliveries])


# --------------------------------------------------------------------------- ideal channel


def test_ideal_channel_delivers_every_sample_once_at_stamp_plus_delay_in_order():
    delay = 0.05
    channel, windows = run(ChannelConfig(sensor_rate_hz=100.0, delay_s=delay), 5.0)
    deliveries = flat(windows)
    stamps = [d.message.stamp_s for d in deliveries]
    assert stamps == [k / 100.0 for k in range(len(stamps))]
    assert len(stamps) == channel.sent == channel.delivered
    assert (channel.lost, channel.duplicated, channel.reordered, channel.corrupted) == (0, 0, 0, 0)
    # One message per tick once the delay has elapsed, arriving exactly at stamp + delay.
    assert all(len(window) == 0 for window in windows[:5])
    assert all(len(window) == 1 for window in windows[5:])
    for j, window in enumerate(windows):
        for delivery in window:
            assert delivery.arrival_s == delivery.message.stamp_s + delay
            assert abs(delivery.arrival_s - j * CONTROL_PERIOD) < 1e-12
    for delivery in deliveries:
        message = delivery.message
        truth = TRAJECTORY.sample(message.stamp_s)
        np.testing.assert_array_equal(message.position, truth.position)
        np.testing.assert_array_equal(message.velocity, truth.velocity)
        np.testing.assert_array_equal(message.acceleration, truth.acceleration)
        assert not message.position.flags.writeable


def test_positions_only_messages_carry_no_derivatives():
    _, windows = run(
        ChannelConfig(sensor_rate_hz=100.0, delay_s=0.0, include_derivatives=False), 0.5
    )
    messages = [d.message for d in flat(windows)]
    assert messages
    assert all(isinstance(m, HumanMessage) for m in messages)
    assert all(m.velocity is None and m.acceleration is None for m in messages)


def test_deliveries_returns_the_messages_of_timed_deliveries():
    settings = ChannelConfig(
        sensor_rate_hz=100.0, delay_s=0.02, jitter="uniform", jitter_high_s=0.03
    )
    first = SimulatedChannel(TRAJECTORY, settings, 3)
    second = SimulatedChannel(TRAJECTORY, settings, 3)
    for j in range(1, 200):
        plain = first.deliveries((j - 1) * 0.01, j * 0.01)
        timed = second.timed_deliveries((j - 1) * 0.01, j * 0.01)
        assert [m.stamp_s for m in plain] == [d.message.stamp_s for d in timed]


def test_sensor_slower_than_control_leaves_some_ticks_without_a_message():
    channel, windows = run(ChannelConfig(sensor_rate_hz=30.0, delay_s=0.1), 10.0)
    counts = [len(window) for window in windows]
    assert max(counts) == 1
    assert counts.count(0) > 0.6 * len(counts)
    stamps = [d.message.stamp_s for d in flat(windows)]
    assert stamps == [k / 30.0 for k in range(len(stamps))]
    assert len(stamps) == pytest.approx(30.0 * (10.0 - 0.1), abs=2)


# --------------------------------------------------------------------------- loss


def test_bernoulli_loss_rate_is_within_a_binomial_interval():
    probability = 0.2
    channel, windows = run(
        ChannelConfig(sensor_rate_hz=100.0, delay_s=0.0, loss="bernoulli", loss_probability=0.2),
        200.0,
    )
    assert channel.sent > 19_000
    assert within_binomial(channel.lost, channel.sent, probability)
    assert len(flat(windows)) == channel.sent - channel.lost


def loss_bursts(deliveries: list[Delivery], rate_hz: float) -> list[int]:
    """Lengths of the runs of missing sample indices between delivered ones."""
    ticks = [round(d.message.stamp_s * rate_hz) for d in deliveries]
    return [b - a - 1 for a, b in zip(ticks, ticks[1:], strict=False) if b - a > 1]


def test_gilbert_elliott_loss_comes_in_bursts_of_mean_length_one_over_p_bad_to_good():
    p_good_to_bad, p_bad_to_good = 0.02, 0.25
    settings = ChannelConfig(
        sensor_rate_hz=100.0,
        delay_s=0.0,
        loss="gilbert_elliott",
        ge_p_good_to_bad=p_good_to_bad,
        ge_p_bad_to_good=p_bad_to_good,
    )
    channel, windows = run(settings, 500.0)
    bursts = loss_bursts(flat(windows), 100.0)
    assert sum(bursts) == channel.lost
    assert len(bursts) > 700
    # Geometric sojourns: mean 1/p = 4, standard error sqrt(1 - p)/p/sqrt(n) ~ 0.12.
    assert np.mean(bursts) == pytest.approx(1.0 / p_bad_to_good, abs=0.5)
    stationary_bad = p_good_to_bad / (p_good_to_bad + p_bad_to_good)
    assert channel.lost / channel.sent == pytest.approx(stationary_bad, rel=0.2)
    # Bernoulli loss at the same rate has bursts of mean length ~1 / (1 - rate) ~ 1.08.
    bernoulli = dataclasses.replace(settings, loss="bernoulli", loss_probability=stationary_bad)
    _, bernoulli_windows = run(bernoulli, 500.0)
    assert np.mean(loss_bursts(flat(bernoulli_windows), 100.0)) < 1.3


def test_gilbert_elliott_loses_with_the_probability_of_its_state():
    settings = ChannelConfig(
        sensor_rate_hz=100.0,
        delay_s=0.0,
        loss="gilbert_elliott",
        ge_p_good_to_bad=0.0,
        ge_loss_good=0.1,
    )
    channel, _ = run(settings, 100.0)
    assert within_binomial(channel.lost, channel.sent, 0.1)


# --------------------------------------------------------------------------- jitter


def test_uniform_jitter_stays_within_its_bounds_and_fills_them():
    delay, low, high = 0.05, 0.005, 0.02
    settings = ChannelConfig(
        sensor_rate_hz=100.0, delay_s=delay, jitter="uniform", jitter_low_s=low, jitter_high_s=high
    )
    channel, windows = run(settings, 100.0)
    extra = extra_delays(flat(windows), delay)
    assert len(extra) == channel.sent - channel.pending
    assert extra.min() >= low - 1e-12
    assert extra.max() <= high + 1e-12
    assert extra.min() < low + 0.01 * (high - low)
    assert extra.max() > high - 0.01 * (high - low)
    standard_error = (high - low) / math.sqrt(12.0 * len(extra))
    assert abs(extra.mean() - 0.5 * (low + high)) < 5.0 * standard_error
    # Every message is delivered in the window of its arrival.
    for j, window in enumerate(windows):
        for delivery in window:
            assert (j - 1) * CONTROL_PERIOD < delivery.arrival_s <= j * CONTROL_PERIOD + 1e-12


def test_shifted_gamma_jitter_has_mean_shift_plus_shape_times_scale():
    delay, shape, scale, shift = 0.02, 2.0, 0.004, 0.003
    settings = ChannelConfig(
        sensor_rate_hz=100.0,
        delay_s=delay,
        jitter="gamma",
        jitter_shape=shape,
        jitter_scale_s=scale,
        jitter_shift_s=shift,
    )
    _, windows = run(settings, 200.0)
    extra = extra_delays(flat(windows), delay)
    assert extra.min() >= shift - 1e-12
    standard_error = math.sqrt(shape) * scale / math.sqrt(len(extra))
    assert abs(extra.mean() - (shift + shape * scale)) < 5.0 * standard_error
    assert extra.var() == pytest.approx(shape * scale**2, rel=0.1)


def test_arrivals_are_in_order_with_ties_broken_by_stamp():
    settings = ChannelConfig(
        sensor_rate_hz=100.0, delay_s=0.0, jitter="uniform", jitter_high_s=0.05
    )
    _, windows = run(settings, 20.0)
    deliveries = flat(windows)
    keys = [(d.arrival_s, d.message.stamp_s) for d in deliveries]
    assert keys == sorted(keys)
    stamps = [d.message.stamp_s for d in deliveries]
    assert stamps != sorted(stamps)  # the jitter exceeds the sample period: overtaking happens


# ----------------------------------------------------------------- duplication and reordering


def test_duplicates_repeat_a_message_with_its_content():
    probability = 0.1
    settings = ChannelConfig(
        sensor_rate_hz=100.0, delay_s=0.01, duplicate_probability=probability, noise_std_m=0.01
    )
    channel, windows = run(settings, 100.0)
    deliveries = flat(windows)
    assert within_binomial(channel.duplicated, channel.sent, probability)
    assert len(deliveries) == channel.sent + channel.duplicated - channel.pending
    by_stamp: dict[float, list[HumanMessage]] = {}
    for delivery in deliveries:
        by_stamp.setdefault(delivery.message.stamp_s, []).append(delivery.message)
    copies = [messages for messages in by_stamp.values() if len(messages) > 1]
    assert max(len(messages) for messages in by_stamp.values()) == 2
    assert len(copies) == channel.duplicated - channel.pending
    for original, duplicate in copies:
        np.testing.assert_array_equal(original.position, duplicate.position)


def test_reordered_messages_are_overtaken_by_later_ones():
    probability, extra = 0.05, 0.035
    settings = ChannelConfig(
        sensor_rate_hz=100.0,
        delay_s=0.02,
        reorder_probability=probability,
        reorder_extra_delay_s=extra,
    )
    channel, windows = run(settings, 100.0)
    deliveries = flat(windows)
    assert within_binomial(channel.reordered, channel.sent, probability)
    overtaken = 0
    newest = -math.inf
    for delivery in deliveries:
        stamp = delivery.message.stamp_s
        if stamp < newest:
            overtaken += 1
            assert delivery.arrival_s - stamp - 0.02 == pytest.approx(extra)
        newest = max(newest, stamp)
    assert 0.9 * channel.reordered <= overtaken <= channel.reordered
    assert sorted(d.message.stamp_s for d in deliveries) == [
        k / 100.0 for k in range(len(deliveries))
    ]


# --------------------------------------------------------------------------- content faults


def test_position_noise_has_the_configured_standard_deviation():
    std = 0.01
    _, windows = run(ChannelConfig(sensor_rate_hz=100.0, delay_s=0.0, noise_std_m=std), 100.0)
    residuals = np.array(
        [d.message.position - TRAJECTORY.sample(d.message.stamp_s).position for d in flat(windows)]
    )
    assert residuals.size > 19_000
    assert residuals.std() == pytest.approx(std, rel=0.03)
    assert abs(residuals.mean()) < 5.0 * std / math.sqrt(residuals.size)
    # Derivatives are sent exact.
    message = flat(windows)[10].message
    np.testing.assert_array_equal(message.velocity, TRAJECTORY.sample(message.stamp_s).velocity)


def test_corruption_puts_nan_or_inf_into_one_position_component():
    probability = 0.05
    channel, windows = run(
        ChannelConfig(sensor_rate_hz=100.0, delay_s=0.0, corrupt_probability=probability), 100.0
    )
    messages = [d.message for d in flat(windows)]
    bad = [m for m in messages if not np.isfinite(m.position).all()]
    assert len(bad) == channel.corrupted
    assert within_binomial(channel.corrupted, channel.sent, probability)
    values = {repr(float(v)) for m in bad for v in m.position if not math.isfinite(v)}
    assert values == {"nan", "inf", "-inf"}
    assert all(int((~np.isfinite(m.position)).sum()) == 1 for m in bad)
    assert all(np.isfinite(m.velocity).all() and np.isfinite(m.acceleration).all() for m in bad)


def test_outage_delivers_nothing_inside_its_window():
    settings = ChannelConfig(
        sensor_rate_hz=100.0, delay_s=0.05, outage_start_s=2.0, outage_end_s=3.0
    )
    channel, windows = run(settings, 5.0)
    for j, window in enumerate(windows):
        for delivery in window:
            assert not 2.0 <= delivery.arrival_s < 3.0
        if (j - 1) * CONTROL_PERIOD > 2.0 and j * CONTROL_PERIOD < 3.0:
            assert window == []
    assert channel.outage_dropped == 100
    arrivals = [d.arrival_s for d in flat(windows)]
    assert any(a > 3.0 for a in arrivals)
    assert len(arrivals) == channel.sent - channel.outage_dropped - channel.pending


# --------------------------------------------------------------------------- reproducibility


FAULTY = ChannelConfig(
    sensor_rate_hz=60.0,
    delay_s=0.04,
    jitter="gamma",
    jitter_scale_s=0.006,
    jitter_shift_s=0.001,
    loss="gilbert_elliott",
    ge_p_good_to_bad=0.05,
    ge_p_bad_to_good=0.3,
    duplicate_probability=0.05,
    reorder_probability=0.05,
    reorder_extra_delay_s=0.05,
    noise_std_m=0.002,
    corrupt_probability=0.02,
)


def signature(deliveries: list[Delivery]) -> list[tuple]:
    return [(d.arrival_s, d.message.stamp_s, d.message.position.tobytes()) for d in deliveries]


def test_same_seed_gives_identical_deliveries_and_different_seeds_differ():
    first = signature(flat(run(FAULTY, 20.0, seed=11)[1]))
    again = signature(flat(run(FAULTY, 20.0, seed=11)[1]))
    other = signature(flat(run(FAULTY, 20.0, seed=12)[1]))
    assert first == again
    assert first != other


def test_deliveries_do_not_depend_on_how_time_is_cut_into_windows():
    coarse = signature(flat(run(FAULTY, 20.0, period_s=0.01)[1]))
    fine = signature(flat(run(FAULTY, 20.0, period_s=0.002)[1]))
    assert fine[: len(coarse) - 5] == coarse[: len(coarse) - 5]


def test_one_fault_model_does_not_change_the_draws_of_another():
    noisy = ChannelConfig(sensor_rate_hz=100.0, delay_s=0.0, noise_std_m=0.01)
    noisy_and_lossy = dataclasses.replace(noisy, loss="bernoulli", loss_probability=0.3)
    reference = {d.message.stamp_s: d.message.position.tobytes() for d in flat(run(noisy, 5.0)[1])}
    for delivery in flat(run(noisy_and_lossy, 5.0)[1]):
        assert reference[delivery.message.stamp_s] == delivery.message.position.tobytes()


def test_pending_buffer_stays_bounded():
    channel = SimulatedChannel(TRAJECTORY, FAULTY, 5)
    largest = 0
    for j in range(1, 20_000):
        channel.deliveries((j - 1) * 0.01, j * 0.01)
        largest = max(largest, channel.pending)
    # In flight: about rate * (shift + a few gamma scales + reorder extra) messages.
    assert largest < 40


# --------------------------------------------------------------------------- windows and input


def test_a_window_that_skips_time_counts_the_skipped_messages_as_missed():
    channel = SimulatedChannel(TRAJECTORY, ChannelConfig(sensor_rate_hz=100.0, delay_s=0.0), 0)
    assert len(channel.deliveries(-1.0, 0.1)) == 11  # stamps 0.00 .. 0.10
    skipped = channel.deliveries(0.5, 0.6)  # 0.11 .. 0.50 arrived before the window
    assert [round(m.stamp_s * 100) for m in skipped] == list(range(51, 61))
    assert channel.missed == 40 and channel.delivered == 21
    assert channel.deliveries(0.6, 0.6) == []
    assert [m.stamp_s for m in channel.deliveries(0.6, 0.62)] == [0.61, 0.62]


def test_the_first_window_may_start_at_minus_infinity():
    channel = SimulatedChannel(TRAJECTORY, ChannelConfig(sensor_rate_hz=100.0, delay_s=0.0), 0)
    assert [m.stamp_s for m in channel.deliveries(-math.inf, 0.0)] == [0.0]


def test_windows_must_advance():
    channel = SimulatedChannel(TRAJECTORY, ChannelConfig(sensor_rate_hz=100.0, delay_s=0.0), 0)
    channel.deliveries(0.0, 1.0)
    with pytest.raises(InputError, match="advance"):
        channel.deliveries(0.5, 0.9)
    with pytest.raises(InputError, match="t_to"):
        channel.deliveries(1.2, 1.1)
    with pytest.raises(InputError, match="t_to"):
        channel.deliveries(1.0, math.nan)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("sensor_rate_hz", 0.0),
        ("sensor_rate_hz", math.inf),
        ("delay_s", -0.1),
        ("delay_s", "0.1"),
        ("delay_s", True),
        ("jitter", "normal"),
        ("jitter_low_s", -1.0),
        ("jitter_high_s", math.nan),
        ("jitter_shape", 0.0),
        ("jitter_scale_s", -1.0),
        ("jitter_shift_s", -1.0),
        ("loss", "burst"),
        ("loss_probability", 1.5),
        ("ge_p_good_to_bad", -0.1),
        ("ge_p_bad_to_good", 2.0),
        ("ge_loss_good", math.nan),
        ("ge_loss_bad", 1.1),
        ("duplicate_probability", -0.5),
        ("reorder_probability", 1.01),
        ("reorder_extra_delay_s", -0.01),
        ("noise_std_m", -0.01),
        ("include_derivatives", 1),
        ("corrupt_probability", 2.0),
        ("outage_start_s", 1.0),
    ],
)
def test_invalid_settings_raise_input_error_naming_the_field(field, value):
    arguments = {"sensor_rate_hz": 100.0, "delay_s": 0.1, field: value}
    with pytest.raises(InputError, match=field):
        ChannelConfig(**arguments)


def test_inconsistent_settings_raise_input_error():
    with pytest.raises(InputError, match="jitter_high_s"):
        ChannelConfig(sensor_rate_hz=100.0, delay_s=0.1, jitter_low_s=0.02, jitter_high_s=0.01)
    with pytest.raises(InputError, match="outage_end_s"):
        ChannelConfig(sensor_rate_hz=100.0, delay_s=0.1, outage_start_s=2.0, outage_end_s=1.0)
    with pytest.raises(InputError, match="outage_start_s"):
        ChannelConfig(sensor_rate_hz=100.0, delay_s=0.1, outage_end_s=1.0)
    with pytest.raises(InputError, match="seed"):
        SimulatedChannel(TRAJECTORY, ChannelConfig(sensor_rate_hz=100.0, delay_s=0.1), -1)
    with pytest.raises(InputError, match="settings"):
        SimulatedChannel(TRAJECTORY, {"sensor_rate_hz": 100.0}, 0)
    with pytest.raises(InputError, match="trajectory"):
        SimulatedChannel(None, ChannelConfig(sensor_rate_hz=100.0, delay_s=0.1), 0)


def test_settings_are_normalized_to_floats_and_frozen():
    settings = ChannelConfig(sensor_rate_hz=100, delay_s=0, jitter="uniform", jitter_high_s=1)
    assert isinstance(settings.sensor_rate_hz, float) and isinstance(settings.delay_s, float)
    assert settings.min_extra_delay_s == 0.0
    with pytest.raises(dataclasses.FrozenInstanceError, match="delay_s"):
        settings.delay_s = 1.0  # type: ignore[misc]


def test_the_channel_takes_the_section_the_yaml_loads_and_needs_its_rate_and_delay():
    """One class for the YAML's ``channel`` section and the channel's settings: a section
    without a delay (the experiment fills it from delay.T) or, unless a recording sets the
    stamps, without a rate is refused by name."""
    with pytest.raises(InputError, match="channel.delay_s: the channel's delay"):
        SimulatedChannel(TRAJECTORY, ChannelConfig(sensor_rate_hz=100.0), 0)
    with pytest.raises(InputError, match="channel.sensor_rate_hz: the sensor rate"):
        SimulatedChannel(TRAJECTORY, ChannelConfig(delay_s=0.1), 0)
    with pytest.raises(InputError, match="channel.jitter: must be one of none, uniform, gamma"):
        ChannelConfig(sensor_rate_hz=100.0, delay_s=0.1, jitter="gaussian")
