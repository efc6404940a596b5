"""A ROS 2 bag's topic as a recorded human: bags written here with rosbags (sqlite3 and MCAP,
every supported message type) read back through ``human.recorded``, equal to the same samples
from a CSV; bad bags refused with what they hold; the loader's memory bounded by its window."""

from __future__ import annotations

import sys
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from rosbag_files import (
    MESSAGE_TYPES,
    POINT,
    POSE,
    TF,
    TRANSFORM,
    TYPESTORE,
    hand_samples,
    message,
    write_bag,
    write_csv,
    write_raw,
)
from safesync.exceptions import InputError, MissingExtraError, RosbagError
from safesync.human import recorded_bag
from safesync.human.recorded import BagTopic, RecordedRepair, RecordedTrajectory
from safesync.human.recorded_stream import RecordedStream
from safesync.human.recorded_window import RecordingWindow, scan_recording

XY = ("x", "y")


def _storage_file(folder: Path) -> Path:
    return next(p for p in folder.iterdir() if p.suffix in (".mcap", ".db3"))


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
@pytest.mark.parametrize("msgtype", MESSAGE_TYPES)
def test_each_type_in_each_storage_reads_as_the_same_samples_from_a_csv(
    tmp_path: Path, storage: str, msgtype: str
):
    stamps, positions = hand_samples(1.0)
    bag = write_bag(tmp_path / "bag", storage, msgtype, stamps, positions)
    csv = write_csv(tmp_path / "hand.csv", stamps, positions[:, :2])
    expected = RecordedTrajectory.from_csv(csv)
    child = "hand" if msgtype in (TRANSFORM, TF) else None
    for path in (bag, _storage_file(bag)):  # the bag folder and the storage file alone
        got = RecordedTrajectory.from_file(path, bag=BagTopic("/hand", child, XY))
        assert got.source == f"{path}, topic /hand"
        for name in ("times", "positions", "velocities", "accelerations"):
            assert np.array_equal(getattr(got, name), getattr(expected, name)), name
        assert got.repair_report == expected.repair_report
    three = RecordedTrajectory.from_file(bag, bag=BagTopic("/hand", child))
    assert np.array_equal(three.positions, positions) and three.dimension == 3
    swapped = RecordedTrajectory.from_file(bag, bag=BagTopic("/hand", child, ("z", "x")))
    assert np.array_equal(swapped.positions, positions[:, [2, 0]])


def test_the_stamp_is_the_header_not_the_receive_time_and_nanoseconds_are_exact(tmp_path):
    """Stamps of 1 s + k * 10 ms received 1 ms later; t = (sec 1e9 + nanosec) / 1e9, correctly
    rounded (the float a CSV line of the decimal parses to); ``first`` starts at 0."""
    stamps, positions = hand_samples(0.5)
    stamps = stamps + 1_000_000_007
    bag = write_bag(tmp_path / "bag", "mcap", POINT, stamps, positions)
    got = RecordedTrajectory.from_file(bag, bag=BagTopic("/hand", axes=XY))
    assert got.times.tolist() == [float(f"{s // 10**9}.{s % 10**9:09d}") for s in stamps.tolist()]
    shifted = RecordedTrajectory.from_file(bag, bag=BagTopic("/hand", None, XY, "first"))
    assert shifted.times.tolist() == ((stamps - stamps[0]) / 1e9).tolist()
    assert shifted.times[0] == 0.0


def test_transforms_of_other_frames_are_left_out_and_a_missing_frame_lists_the_present(tmp_path):
    stamps, positions = hand_samples(0.2)
    bag = write_bag(tmp_path / "tf", "sqlite3", TF, stamps, positions)
    with pytest.raises(RosbagError, match=r"set human.child_frame .* base \(21\), hand \(21\), "
                       r"head \(21\)"):
        RecordedTrajectory.from_file(bag, bag=BagTopic("/hand"))
    with pytest.raises(RosbagError, match=r"no transform of child frame 'wrist'; the frames "
                       r"present are: base \(21\), hand \(21\), head \(21\)"):
        RecordedTrajectory.from_file(bag, bag=BagTopic("/hand", "wrist"))
    head = RecordedTrajectory.from_file(bag, bag=BagTopic("/hand", "head"))
    assert (head.positions == 9.0).all()
    one = write_bag(tmp_path / "one", "mcap", TRANSFORM, stamps, positions)
    with pytest.raises(RosbagError, match=r"frames present are: hand \(21\)"):
        RecordedTrajectory.from_file(one, bag=BagTopic("/hand", "wrist"))


def test_a_missing_topic_lists_the_topics_and_a_wrong_type_lists_the_supported(tmp_path):
    stamps, positions = hand_samples(0.2)
    others = {"/joint_states": "sensor_msgs/msg/JointState"}
    bag = write_bag(tmp_path / "bag", "mcap", POINT, stamps, positions, others=others)
    topics = (r"the bag's topics are: /hand \(geometry_msgs/PointStamped, 21 messages\), "
              r"/joint_states \(sensor_msgs/JointState, 0 messages\) \(set human.topic\)")
    with pytest.raises(RosbagError, match=rf"bag: no topic '/hnd'; {topics}"):
        RecordedTrajectory.from_file(bag, bag=BagTopic("/hnd"))
    with pytest.raises(RosbagError, match=rf"no human.topic given; {topics}"):
        RecordedTrajectory.from_file(bag, bag=None)
    with pytest.raises(RosbagError, match=r"'/joint_states' has message type "
                       r"sensor_msgs/JointState; a recorded human reads "
                       r"geometry_msgs/PointStamped, geometry_msgs/PoseStamped, "
                       r"geometry_msgs/TransformStamped, tf2_msgs/TFMessage"):
        RecordedTrajectory.from_file(bag, bag=BagTopic("/joint_states"))
    empty = write_bag(tmp_path / "empty", "sqlite3", POINT, stamps[:0], positions[:0])
    with pytest.raises(RosbagError, match=r"empty: topic '/hand' has no messages"):
        RecordedTrajectory.from_file(empty, bag=BagTopic("/hand"))


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_a_corrupt_or_foreign_file_is_refused_naming_it(tmp_path: Path, storage: str):
    stamps, positions = hand_samples(0.5)
    bag = write_bag(tmp_path / "bag", storage, POINT, stamps, positions)
    storage_file = _storage_file(bag)
    data = storage_file.read_bytes()
    storage_file.write_bytes(data[: len(data) // 2])  # cut short: the index/summary lost
    with pytest.raises(RosbagError, match=rf"{storage_file.name}|bag: cannot read"):
        RecordedTrajectory.from_file(storage_file, bag=BagTopic("/hand", axes=XY))
    junk = tmp_path / f"junk{storage_file.suffix}"
    junk.write_bytes(b"not a bag at all\n" * 64)
    with pytest.raises(RosbagError, match=rf"junk{storage_file.suffix}: cannot be read as a "
                       "rosbag2 bag"):
        RecordedTrajectory.from_file(junk, bag=BagTopic("/hand"))
    with pytest.raises(RosbagError, match=r"nothing.mcap' does not exist"):
        RecordedTrajectory.from_file(tmp_path / "nothing.mcap", bag=BagTopic("/hand"))


def test_a_message_that_does_not_decode_or_holds_nan_is_a_bad_row_the_repair_drops(tmp_path):
    stamps, positions = hand_samples(0.5)
    items = [
        (int(s) + 1, bytes(TYPESTORE.serialize_cdr(message(POINT, s, p), POINT)))
        for s, p in zip(stamps.tolist(), positions.tolist(), strict=True)
    ]
    items[5] = (items[5][0], items[5][1][:10])  # message 6: cut short
    nan = positions[12].copy()
    nan[1] = np.nan
    data = TYPESTORE.serialize_cdr(message(POINT, stamps[12], nan), POINT)
    items[12] = (items[12][0], bytes(data))
    bag = write_raw(tmp_path / "bad", "mcap", POINT, items)
    with pytest.raises(InputError, match="2 problems in the recording") as raised:
        RecordedTrajectory.from_file(bag, bag=BagTopic("/hand", axes=XY))
    text = str(raised.value)
    assert "bad, topic /hand, message 6: cannot be decoded as geometry_msgs/PointStamped" in text
    assert "bad, topic /hand, message 13, column 'y': nan is not a finite number" in text
    repaired = RecordedTrajectory.from_file(
        bag, bag=BagTopic("/hand", axes=XY), repair=RecordedRepair(drop_bad_rows=True)
    )
    keep = np.delete(np.arange(stamps.size), [5, 12])
    assert np.array_equal(repaired.times, stamps[keep] / 1e9)
    assert repaired.repair_report.removed == {"bad_rows": 2}


def test_stamps_out_of_order_are_refused_by_message_or_sorted_by_the_repair(tmp_path: Path):
    stamps, positions = hand_samples(0.5)
    order = np.arange(stamps.size)
    order[[20, 21]] = [21, 20]  # received in this order: header stamps 0.21 s before 0.20 s
    bag = write_bag(tmp_path / "swapped", "sqlite3", POINT, stamps[order], positions[order])
    with pytest.raises(InputError, match=r"message 22, column 't': time 0.2 s does not exceed "
                       r"the previous time 0.21 s \(message 21\)"):
        RecordedTrajectory.from_file(bag, bag=BagTopic("/hand", axes=XY))
    fixed = RecordedTrajectory.from_file(
        bag, bag=BagTopic("/hand", axes=XY), repair=RecordedRepair(sort=True)
    )
    assert np.array_equal(fixed.times, stamps / 1e9)
    assert np.array_equal(fixed.positions, positions[:, :2])


def test_the_raw_stream_of_a_bag_equals_the_csvs(tmp_path: Path):
    stamps, positions = hand_samples(3.0)
    bag = write_bag(tmp_path / "bag", "mcap", POSE, stamps, positions)
    csv = write_csv(tmp_path / "hand.csv", stamps, positions[:, :2])
    window = RecordingWindow(-0.45, 0.5)
    a = RecordedStream.from_file(bag, None, window, BagTopic("/hand", axes=XY))
    b = RecordedStream.from_csv(csv, None, window)
    assert a.rows == b.rows < stamps.size
    for index in range(a.rows):
        assert a.row(index).stamp_s == b.row(index).stamp_s
        assert np.array_equal(a.row(index).position, b.row(index).position)
        assert a.line(index) == index + 1 and b.line(index) == index + 2  # message; file line


def test_a_csv_with_a_topic_and_a_missing_rosbags_are_typed_errors(tmp_path, monkeypatch):
    stamps, positions = hand_samples(0.2)
    csv = write_csv(tmp_path / "hand.csv", stamps, positions[:, :2])
    with pytest.raises(InputError, match=r"hand.csv: a topic \('/hand'\) is given, but the file "
                       "is read as a CSV"):
        RecordedTrajectory.from_file(csv, bag=BagTopic("/hand"))
    bag = write_bag(tmp_path / "bag", "mcap", POINT, stamps, positions)
    monkeypatch.setitem(sys.modules, "rosbags.rosbag2", None)  # import fails as if absent
    monkeypatch.setattr(recorded_bag, "_rosbags", recorded_bag._rosbags.__wrapped__)  # uncached
    with pytest.raises(MissingExtraError, match=r"pip install 'safesync\[ros\]'"):
        RecordedTrajectory.from_file(bag, bag=BagTopic("/hand"))


def test_a_window_keeps_the_rows_the_csv_loader_keeps_and_the_same_trajectory(tmp_path: Path):
    """The CSV loader's window (its rows and margins, equal to the whole file inside it:
    tests/test_recorded_chunks.py) is the bag's: the same rows kept, bit for bit."""
    stamps, positions = hand_samples(20.0)
    bag = write_bag(tmp_path / "bag", "mcap", POINT, stamps, positions)
    csv = write_csv(tmp_path / "hand.csv", stamps, positions[:, :2])
    window = RecordingWindow(-0.45, 2.0)
    part = RecordedTrajectory.from_file(bag, bag=BagTopic("/hand", axes=XY), window=window)
    expected = RecordedTrajectory.from_csv(csv, window=window)
    report = part.repair_report
    assert report == expected.repair_report
    assert report.rows_read == stamps.size and report.rows_kept < 450
    assert report.rows_kept + report.rows_outside_window == stamps.size
    for name in ("times", "positions", "velocities", "accelerations"):
        assert np.array_equal(getattr(part, name), getattr(expected, name)), name


def _peak_read_bytes(bag: Path, selection: BagTopic, window: RecordingWindow) -> int:
    """The peak of the loader's scan (the kept rows; the spline of the trajectory built from
    them is the CSV's, counted by the memory estimate)."""
    tracemalloc.start()
    try:
        kept = scan_recording(bag, window=window, lam=1e-4, bag=selection)
        assert kept.report.rows_read == kept.report.rows_kept + kept.report.rows_outside_window
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def test_the_loaders_memory_is_bounded_by_its_blocks_and_window_not_the_bag(
    tmp_path: Path, monkeypatch
):
    """Blocks of 256 messages; a bag 8 times longer (1 001 -> 8 001 messages, sqlite3: read a
    row at a time) raises the peak of reading a 2 s window by far less than the table of the
    extra rows (7 000 rows x (3 columns + the message number) x 8 B = 224 kB); a whole read of
    the long bag does hold them (8 001 rows: 256 kB). (MCAP storage is read a chunk at a time,
    as rosbags does: one chunk's messages more, 1 MiB by rosbags' writer, 768 KiB by ros2
    bag's.)"""
    monkeypatch.setattr(recorded_bag, "BLOCK_ROWS", 256)
    selection = BagTopic("/hand", axes=XY)
    window = RecordingWindow(-0.45, 2.0)
    bags = []
    for seconds in (10.0, 80.0):
        stamps, positions = hand_samples(seconds)
        bags.append(write_bag(tmp_path / f"b{seconds:g}", "sqlite3", POINT, stamps, positions))
    _peak_read_bytes(bags[0], selection, window)  # imports and the typestore's decoders
    peaks = [_peak_read_bytes(bag, selection, window) for bag in bags]
    whole = _peak_read_bytes(bags[1], selection, RecordingWindow(-0.45, 90.0))
    assert peaks[1] - peaks[0] < 60_000, peaks
    assert whole > peaks[1] + 200_000, (whole, peaks)  # its kept table: 256 kB
