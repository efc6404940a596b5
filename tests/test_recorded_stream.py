"""A recording's raw rows as the sensor samples of the channel: every fault reaches the gate.

The expected sending times, arrivals and gate verdicts are written out by hand from the file
(the rules of safesync.human.recorded_stream), not computed by the code under test.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from safesync.exceptions import InputError
from safesync.human.channel import SimulatedChannel
from safesync.human.recorded import RecordedRepair, RecordedTrajectory
from safesync.human.recorded_stream import RecordedStream
from safesync.safety.sample_gate import SampleGate
from safesync.settings import ChannelConfig

FAULTY = """t,x,y
0.00,0.50,0.20
0.01,0.51,0.20
0.02,nan,0.20
0.03,0.53,0.20
0.03,0.99,0.99
0.05,0.55,0.20
0.04,0.54,0.20
0.06,abc,0.20
0.07,0.57
0.08,0.58,0.20
0.30,0.60,0.20
0.31,0.61,0.20
"""
# lines 2..13; faults: line 4 NaN, line 6 repeats the stamp of line 5, line 8 (0.04) comes
# after 0.05, line 9 is not a number, line 10 has 2 fields, a gap 0.08 -> 0.30.
REPAIR = RecordedRepair(drop_bad_rows=True, sort=True, drop_duplicate_stamps=True)


def _files(tmp_path: Path) -> Path:
    path = tmp_path / "faulty.csv"
    path.write_text(FAULTY)
    return path


def test_rows_are_sent_in_file_order_at_the_running_maximum_of_their_stamps(tmp_path):
    stream = RecordedStream.from_csv(_files(tmp_path))
    assert stream.rows == 12 and stream.dimension == 2
    expected_send = [0.0, 0.01, 0.02, 0.03, 0.03, 0.05, 0.05, 0.05, 0.05, 0.08, 0.30, 0.31]
    np.testing.assert_array_equal(stream.send_times, expected_send)
    assert stream.malformed.tolist() == [False] * 7 + [True, True] + [False] * 3
    assert stream.line(7) == 9
    row = stream.row(7)
    assert row.malformed and row.position.shape == (0,) and np.isnan(row.stamp_s)
    assert np.isnan(stream.row(2).position[0]) and stream.row(6).stamp_s == 0.04
    assert stream.row(0).velocity is None  # positions only, no trajectory for derivatives


def test_the_channel_delivers_each_row_at_send_plus_delay_and_the_gate_sees_every_fault(
    tmp_path,
):
    path = _files(tmp_path)
    truth = RecordedTrajectory.from_csv(path, repair=REPAIR)
    stream = RecordedStream.from_csv(path)
    delay = 0.1
    channel = SimulatedChannel(
        truth, ChannelConfig(sensor_rate_hz=100.0, delay_s=delay), 0, recording=stream
    )
    assert channel.source == "recorded"
    arrivals = []
    gate = SampleGate(2, delay_s=delay, max_age_s=1.0)
    for j in range(60):  # control ticks at 100 Hz, 0.6 s: past the last arrival (0.41 s)
        t = j / 100.0
        for delivery in channel.timed_deliveries((j - 1) / 100.0, t):
            arrivals.append((delivery.arrival_s, delivery.message.stamp_s))
            gate.receive([delivery.message], now_s=t)
    assert channel.sent == channel.delivered == 12
    send = [0.0, 0.01, 0.02, 0.03, 0.03, 0.05, 0.05, 0.05, 0.05, 0.08, 0.30, 0.31]
    np.testing.assert_allclose([a for a, _ in arrivals], np.array(send) + delay, atol=1e-12)
    stamps = [s for _, s in arrivals]
    assert stamps[:7] == [0.0, 0.01, 0.02, 0.03, 0.03, 0.05, 0.04]  # file order kept on ties
    # accepted: 0.00 0.01 0.03 0.05 0.08 0.30 0.31; NaN: line 4; malformed: lines 9 and 10;
    # stale: the repeated 0.03 (line 6) and 0.04 after 0.05 (line 8)
    assert (gate.accepted, gate.rejected_non_finite, gate.rejected_shape, gate.rejected_stale) == (
        7,
        1,
        2,
        2,
    )
    assert gate.newest_stamp_s == 0.31


def test_derivatives_the_file_lacks_come_from_the_repaired_trajectory(tmp_path):
    path = _files(tmp_path)
    truth = RecordedTrajectory.from_csv(path, repair=REPAIR)
    stream = RecordedStream.from_csv(path, derivatives_from=truth)
    row = stream.row(5)  # stamp 0.05
    sample = truth.sample(0.05)
    np.testing.assert_array_equal(row.velocity, sample.velocity)
    np.testing.assert_array_equal(row.acceleration, sample.acceleration)
    assert stream.row(7).velocity is None  # a malformed row sends nothing but itself


def test_recorded_derivative_columns_are_sent_raw(tmp_path):
    path = tmp_path / "with_v.csv"
    path.write_text("t,p0,v0\n0,1,0.5\n0.1,1.05,nan\n0.2,1.1,0.5\n0.3,1.15,0.5\n")
    stream = RecordedStream.from_csv(path)
    assert stream.row(0).velocity.tolist() == [0.5]
    assert np.isnan(stream.row(1).velocity[0]) and stream.row(1).acceleration is None


def test_a_recording_without_any_finite_stamp_or_of_another_dimension_is_refused(tmp_path):
    path = tmp_path / "no_stamps.csv"
    path.write_text("t,p0\nnan,1\nabc,2\n")
    with pytest.raises(InputError, match="no row has a finite stamp"):
        RecordedStream.from_csv(path)
    truth = RecordedTrajectory.from_csv(_files(tmp_path), repair=REPAIR)
    one_d = tmp_path / "one_d.csv"
    one_d.write_text("t,p0\n0,1\n0.1,2\n")
    with pytest.raises(InputError, match="1-D"):
        SimulatedChannel(
            truth,
            ChannelConfig(sensor_rate_hz=100.0, delay_s=0.1),
            0,
            recording=RecordedStream.from_csv(one_d),
        )


def test_network_faults_apply_on_top_of_the_recording(tmp_path):
    """Loss of every sample: nothing of the recording arrives."""
    path = _files(tmp_path)
    truth = RecordedTrajectory.from_csv(path, repair=REPAIR)
    settings = ChannelConfig(
        sensor_rate_hz=100.0, delay_s=0.1, loss="bernoulli", loss_probability=1.0
    )
    channel = SimulatedChannel(truth, settings, 0, recording=RecordedStream.from_csv(path))
    assert channel.deliveries(-1.0, 10.0) == []
    assert channel.sent == channel.lost == 12


@pytest.mark.parametrize(("positions", "velocities", "malformed", "expected"), [
    (np.zeros(3), None, np.zeros(3, bool), r"positions must have shape \(3, 'any'\)"),
    (np.zeros((2, 2)), None, np.zeros(3, bool), r"positions must have shape \(3, 'any'\)"),
    (np.zeros((3, 2)), np.zeros((3, 1)), np.zeros(3, bool), r"velocities must have shape"),
    (np.zeros((3, 2)), None, np.zeros(2, bool), "one entry per row"),
])  # fmt: skip
def test_the_stream_constructor_refuses_arrays_of_the_wrong_shapes(
    positions, velocities, malformed, expected
):
    with pytest.raises(InputError, match=expected):
        RecordedStream("src", np.zeros(3), positions, velocities, None, malformed, [1, 2, 3])
