"""``safesync export RUN --format mcap``: a run folder as ROS 2 messages, read back with the
mcap reader (mcap-ros2-support's decoder) and with rosbags' reader, every message and stamp
checked against the run's series (the refusals: tests/test_refusals_export.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from rosbag_files import POINT, hand_samples, write_bag
from safesync.cli import main
from safesync.experiment.runner import run_experiment
from safesync.results.mcap_export import TOPICS, stamp_ns
from safesync.results.series_format import load_run
from safesync.settings import load_experiment

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def exported(tmp_path_factory) -> tuple[Path, Path]:
    """A supervised run driven by a bag that ends at 0.8 s of a 1.5 s run (the stream stops:
    the supervisor holds 5 periods, then stops: a fault), exported by the command."""
    folder = tmp_path_factory.mktemp("export")
    stamps, positions = hand_samples(0.8)
    bag = write_bag(folder / "hand", "mcap", POINT, stamps, positions)
    config = yaml.safe_load((ROOT / "configs/paper_planar2dof_tuned.yaml").read_text())
    config["robot"]["file"] = str(ROOT / "robots/planar_2dof.yaml")
    config["human"] = {"source": "recorded", "path": str(bag), "topic": "/hand",
                       "axes": ["x", "y"]}  # fmt: skip
    config["simulation"]["duration"] = 1.5
    config["channel"] = {"source": "recorded", "loss": "none", "delay_s": 0.4}
    config["safety"] = {"max_hold": 5}
    path = folder / "run.yaml"
    path.write_text(yaml.safe_dump(config))
    run_experiment(load_experiment(path), folder / "run", plots=False)
    out = folder / "run.mcap"
    assert main(["export", str(folder / "run"), "--format", "mcap", "--out", str(out)]) == 0
    return folder / "run", out


def _expected(run_dir: Path) -> dict[str, list[tuple[int, dict]]]:
    """Per topic, (stamp [ns], fields) of every message, from the run folder's series."""
    run = load_run(run_dir, frame=False)
    t = run.vector("t")
    names = [c.split(".", 1)[1] for c in run.series if c.startswith("q.")]
    k_m = np.asarray(run.config["bounds"]["robot"]) - np.asarray(run.config["bounds"]["human"])

    def xyz(values):
        return [float(values[0]), float(values[1]), 0.0]  # task axes xy

    expected: dict[str, list[tuple[int, dict]]] = {topic.name: [] for topic in TOPICS}
    for row, time_s in enumerate(t.tolist()):
        ns = round(time_s * 1e9)
        expected["/safesync/joint_states"].append((ns, {
            "name": names, "position": run.vector("q")[row].tolist(),
            "velocity": run.vector("qdot")[row].tolist(),
            "effort": run.vector("tau")[row].tolist()}))  # fmt: skip
        for topic, series in (("/safesync/hand", "p_h"), ("/safesync/hand_delayed", "p_hT"),
                              ("/safesync/task_point", "p")):  # fmt: skip
            expected[topic].append((ns, {"point": xyz(run.vector(series)[row])}))
        for topic, series in (("/safesync/error", "e_p"), ("/safesync/error_delayed", "e_pT")):
            expected[topic].append((ns, {"vector": xyz(run.vector(series)[row])}))
        expected["/safesync/error_bound"].append((ns, {"vector": xyz(k_m)}))
    for fault in run.summary["faults"]:
        expected["/rosout"].append((round(fault["time_s"] * 1e9), {
            "level": 40, "msg": f"{fault['kind']}: {fault['reason']}"}))  # fmt: skip
    return expected


def _canonical(messages: list[tuple[int, dict]]) -> list[tuple[int, dict]]:
    """Floats as their repr (exact, and NaN, the series after a stop, equal to itself)."""

    def plain(value):
        if isinstance(value, list):
            return [plain(v) for v in value]
        return repr(float(value)) if isinstance(value, float) else value

    return [(ns, {k: plain(v) for k, v in fields.items()}) for ns, fields in messages]


def _fields(topic: str, message) -> dict:
    if topic == "/safesync/joint_states":
        return {"name": list(message.name), "position": list(message.position),
                "velocity": list(message.velocity), "effort": list(message.effort)}  # fmt: skip
    if topic == "/rosout":
        return {"level": message.level, "msg": message.msg}
    value = message.point if hasattr(message, "point") else message.vector
    return {"point" if hasattr(message, "point") else "vector": [value.x, value.y, value.z]}


def _stamp(topic: str, message) -> int:
    stamp = message.stamp if topic == "/rosout" else message.header.stamp
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def test_every_message_and_stamp_read_back_with_the_mcap_reader(exported):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    run_dir, out = exported
    expected = _expected(run_dir)
    assert expected["/rosout"], "the run was meant to stop on a fault"
    got: dict[str, list[tuple[int, dict]]] = {topic.name: [] for topic in TOPICS}
    with open(out, "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        assert header.profile == "ros2"
        summary = reader.get_summary()
        assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
        assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
        types = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
        assert types == {topic.name: topic.msgtype for topic in TOPICS}
        messages = reader.iter_decoded_messages(log_time_order=False)
        for _, channel, message, decoded in messages:
            assert message.log_time == message.publish_time == _stamp(channel.topic, decoded)
            got[channel.topic].append((message.log_time, _fields(channel.topic, decoded)))
    for topic in got:
        assert _canonical(got[topic]) == _canonical(expected[topic]), topic


def test_the_export_reads_back_with_rosbags_as_a_rosbag2_file(exported):
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    run_dir, out = exported
    expected = _expected(run_dir)
    typestore = get_typestore(Stores.LATEST)
    got: dict[str, list[tuple[int, dict]]] = {topic.name: [] for topic in TOPICS}
    with Reader(out) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == {
            topic.name: topic.msgtype for topic in TOPICS
        }
        qos = reader.connections[0].ext.offered_qos_profiles
        assert qos and qos[0].depth == 10
        for connection, timestamp, raw in reader.messages():
            decoded = typestore.deserialize_cdr(raw, connection.msgtype)
            assert timestamp == _stamp(connection.topic, decoded)
            got[connection.topic].append((timestamp, _fields(connection.topic, decoded)))
    for topic in got:  # rosbags orders by time; a tick's topics keep their order
        ordered = sorted(got[topic], key=lambda m: m[0])
        assert _canonical(ordered) == _canonical(expected[topic]), topic


def test_stamps_are_integer_nanoseconds_of_the_ticks():
    assert stamp_ns(0.01) == 10_000_000 and stamp_ns(1.5) == 1_500_000_000
    assert stamp_ns(2.0 / 3.0) == 666_666_667
