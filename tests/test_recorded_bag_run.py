"""A bag of a recorded hand drives a run to the same result as the same samples from a CSV:
the ideal loop and the supervised loop whose channel sends the recording's raw rows (through
the sample gate and the supervisor), series bit for bit; the YAML keys of a bag."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from rosbag_files import POINT, TF, hand_samples, write_bag, write_csv
from safesync.exceptions import ConfigError, InputError, RosbagError
from safesync.experiment.runner import run_experiment
from safesync.settings import load_experiment

ROOT = Path(__file__).resolve().parents[1]


def _config(tmp_path: Path, name: str, human: dict, supervised: bool) -> Path:
    config = yaml.safe_load((ROOT / "configs/paper_planar2dof_tuned.yaml").read_text())
    config["robot"]["file"] = str(ROOT / "robots/planar_2dof.yaml")
    config["human"] = {"source": "recorded", **human}
    config["simulation"]["duration"] = 1.5
    if supervised:  # the recording's rows, unrepaired, through the channel and the gate
        config["channel"] = {"source": "recorded", "loss": "none", "delay_s": 0.4}
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(config))
    return path


@pytest.fixture(scope="module")
def recordings(tmp_path_factory) -> tuple[Path, Path, Path]:
    """The paper's circle at 100 Hz for 2.5 s as a CSV, an MCAP bag of PointStamped and a
    sqlite3 bag of TFMessage (the hand among other frames)."""
    folder = tmp_path_factory.mktemp("recordings")
    stamps, positions = hand_samples(2.5)
    csv = write_csv(folder / "hand.csv", stamps, positions[:, :2])
    point = write_bag(folder / "point", "mcap", POINT, stamps, positions)
    tf = write_bag(folder / "tf", "sqlite3", TF, stamps, positions, topic="/tf")
    return csv, point, tf


@pytest.mark.parametrize("supervised", [False, True], ids=["ideal", "supervised"])
def test_a_bag_drives_a_run_to_the_same_series_as_the_csv_of_its_samples(
    tmp_path: Path, recordings, supervised: bool
):
    csv, point, tf = recordings
    humans = {
        "csv": {"path": str(csv)},
        "point": {"path": str(point / "point.mcap"), "topic": "/hand", "axes": ["x", "y"]},
        "tf": {"path": str(tf), "topic": "/tf", "child_frame": "hand", "axes": ["x", "y"]},
    }
    series = {}
    for name, human in humans.items():
        config = load_experiment(_config(tmp_path, name, human, supervised))
        outcome = run_experiment(config, tmp_path / name, plots=False)
        assert outcome.summary["completed"], outcome.summary["fault"]
        series[name] = outcome.result.series
        if supervised:
            assert outcome.summary["counters"]["accepted"] > 0
    for name in ("point", "tf"):
        assert series[name].keys() == series["csv"].keys()
        for key, values in series["csv"].items():
            assert np.array_equal(series[name][key], values, equal_nan=True), (name, key)


def test_the_bag_keys_are_refused_for_a_csv_and_a_bag_folder_needs_its_metadata(
    tmp_path: Path, recordings
):
    csv, point, _ = recordings
    path = _config(tmp_path, "csv_topic", {"path": str(csv), "topic": "/hand"}, False)
    with pytest.raises(ConfigError, match=r"human.topic: only for a ROS 2 bag"):
        load_experiment(path)
    from safesync.assembly.assembly import build_human
    from safesync.settings import HumanRecorded

    with pytest.raises(InputError, match=r"human.child_frame: only for a ROS 2 bag"):
        build_human(HumanRecorded(path=str(csv), child_frame="hand"))  # the Python API
    folder = tmp_path / "not_a_bag"
    folder.mkdir()
    with pytest.raises(ConfigError, match=r"a folder without metadata.yaml: not a rosbag2"):
        load_experiment(_config(tmp_path, "folder", {"path": str(folder)}, False))
    axes = {"path": str(point), "topic": "/hand", "axes": ["x", "x"]}
    with pytest.raises(ConfigError, match=r"human.axes: must name distinct axes"):
        load_experiment(_config(tmp_path, "axes", axes, False))
    missing = load_experiment(_config(tmp_path, "nohand", {"path": str(point)}, False))
    with pytest.raises(RosbagError, match=r"no human.topic given; the bag's topics are: /hand"):
        run_experiment(missing, tmp_path / "nohand", plots=False)
    assert not (tmp_path / "nohand").exists()


@pytest.mark.parametrize("which", ["folder", "file"])
def test_a_bag_travels_in_a_sweep_bundle_and_its_digest_is_its_content(
    tmp_path: Path, recordings, which: str
):
    """A bag folder goes into the bundle file by file (a bag file keeps its suffix, which says
    it is a bag); the unpacked experiment reads the same samples; the config digest changes
    with the bag's bytes and not with its location."""
    from safesync.assembly.assembly import build_human
    from safesync.results.config_files import pack, unpack
    from safesync.results.hashing import config_digest
    from safesync.settings import experiment_from_dict

    _, point, _ = recordings
    path = point if which == "folder" else point / "point.mcap"
    human = {"path": str(path), "topic": "/hand", "axes": ["x", "y"]}
    config = load_experiment(_config(tmp_path, "bundle", human, False))
    bundle = pack(config)
    expected = {"human_bag/metadata.yaml", "human_bag/point.mcap"} if which == "folder" else {
        "human.mcap"
    }
    assert expected <= set(bundle.files)
    unpacked = experiment_from_dict(bundle.data, "run 0", base_dir=unpack(bundle, tmp_path / "c"))
    a, b = build_human(config.human), build_human(unpacked.human)
    assert np.array_equal(a.positions, b.positions) and np.array_equal(a.times, b.times)
    assert config_digest(unpacked) == config_digest(config)
    copy = tmp_path / "copy"
    shutil.copytree(point, copy / "point")
    moved = copy / "point" if which == "folder" else copy / "point" / "point.mcap"
    config_moved = load_experiment(_config(tmp_path, "moved", {**human, "path": str(moved)}, False))
    assert config_digest(config_moved) == config_digest(config)
    storage = copy / "point" / "point.mcap"
    storage.write_bytes(storage.read_bytes() + b"\0")
    assert config_digest(config_moved) != config_digest(config)
