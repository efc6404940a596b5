"""What a run folder holds: named columns with units (Parquet, CSV), provenance, a resolved config
that loads back to the same experiment, load_run, and null metrics over unreached windows."""

from __future__ import annotations

import datetime
import json
import re
import shutil
from pathlib import Path

import numpy as np
import pyarrow.csv as pc
import pyarrow.parquet as pq
import pytest
import yaml

import safesync
from safesync.experiment.runner import run_experiment
from safesync.model import load_robot
from safesync.results.hashing import config_digest, config_hash
from safesync.results.series_format import (
    ColumnNames,
    load_run,
    parameter_unit,
    series_table,
)
from safesync.settings import experiment_from_dict, load_experiment

ROOT = Path(__file__).resolve().parents[1]
SHORT = ["simulation.duration=1.5"]


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "short"
    before = datetime.datetime.now(datetime.UTC).replace(microsecond=0)
    outcome = run_experiment(load_experiment("paper_planar2dof_tuned", SHORT), out, plots=False)
    after = datetime.datetime.now(datetime.UTC)
    return outcome, before, after


# --------------------------------------------------------------------------- names and units


def test_parquet_columns_are_named_after_joints_axes_and_parameters(short_run):
    outcome, _, _ = short_run
    table = pq.read_table(outcome.folder / "timeseries.parquet")
    names = table.column_names
    for column in ("t", "q.joint1", "q.joint2", "qdot.joint2", "tau.joint1", "e_pT.x", "e_pT.y",
                   "p_hT.y", "zeta_j.joint2.x", "zeta_j.task.x", "lambda_min"):
        assert column in names
    assert not any("[" in name for name in names)
    units = {f.name: f.metadata[b"unit"].decode() for f in table.schema}
    assert units["t"] == "s" and units["q.joint1"] == "rad" and units["qdot.joint1"] == "rad/s"
    assert units["tau.joint2"] == "N m" and units["e_pT.x"] == "m" and units["sigma_min"] == "m/rad"
    assert units["zeta_y.link2.Izz"] == "kg m^2" and units["zeta_y.joint1.viscous"] == "N m s/rad"
    assert json.loads(table.schema.metadata[b"safesync.units"]) == units
    assert outcome.summary["series"]["units"] == units


def test_ur5_columns_carry_its_joint_names():
    robot = load_robot("ur5_3dof")
    names = ColumnNames(robot.structure.joint_names, robot.task_axes, robot.kinematic.names,
                        robot.dynamic.names)
    steps = 4
    series = {"t": np.arange(steps, dtype=float), "q": np.zeros((steps, 3)),
              "zeta_j": np.zeros((steps, robot.kinematic.size)), "extra": np.zeros((steps, 2))}
    table = series_table(series, names)
    assert table.names[:4] == [
        "t", "q.shoulder_pan_joint", "q.shoulder_lift_joint", "q.elbow_joint"]
    assert [n for n in table.names if n.startswith("zeta_j.")] == [
        f"zeta_j.{name}" for name in robot.kinematic.names]
    assert table.names[-2:] == ["extra.0", "extra.1"] and table.units["extra.0"] == ""


@pytest.mark.parametrize("name, unit", [
    ("link1.Izz + link2.m*joint2.x^2", "kg m^2"),
    ("link1.mc_x + link2.m*joint2.x", "kg m"),
    ("link2.m", "kg"),
    ("link2.mc_x*joint2.x", "kg m^2"),
    ("joint1.viscous", "N m s/rad"),
    ("joint3.coulomb", "N m"),
    ("joint2.x", "m"),
    ("2*link3.mc_y*joint2.y - link2.Ixy", "kg m^2"),
    ("something.else", ""),
])
def test_parameter_units_follow_from_the_names(name, unit):
    assert parameter_unit(name) == unit


@pytest.mark.parametrize("robot", ["planar_2dof", "spatial_3dof", "ur5_3dof"])
def test_every_term_of_a_base_parameter_has_the_same_unit(robot):
    """A base parameter is a sum of terms of one physical quantity: the unit read from each term
    separately must agree, and be known, for every parameter of the shipped robots."""
    for name in load_robot(robot).dynamic.names:
        units = {parameter_unit(term) for term in re.split(r"\s[+-]\s", name)}
        assert len(units) == 1 and "" not in units, (name, units)


def test_csv_has_the_same_columns_and_round_trips_the_values(short_run):
    outcome, _, _ = short_run
    folder = outcome.folder
    parquet = pq.read_table(folder / "timeseries.parquet")
    csv = pc.read_csv(folder / "timeseries.csv")
    assert csv.column_names == parquet.column_names
    npz = np.load(folder / "timeseries.npz")
    np.testing.assert_array_equal(csv.column("q.joint2").to_numpy(), npz["q"][:, 1])
    np.testing.assert_array_equal(parquet.column("e_pT.y").to_numpy(), npz["e_pT"][:, 1])
    for name in npz.files:
        assert npz[name].shape[0] == csv.num_rows


# --------------------------------------------------------------------------- provenance


def test_summary_carries_provenance(short_run):
    outcome, before, after = short_run
    prov = json.loads((outcome.folder / "summary.json").read_text())["provenance"]
    import pinocchio

    assert prov["safesync"] == safesync.__version__
    assert prov["pinocchio"] == pinocchio.__version__
    assert prov["numpy"] == np.__version__
    assert re.fullmatch(r"3\.\d+\.\d+", prov["python"])
    started = datetime.datetime.fromisoformat(prov["started_utc"])
    assert started.utcoffset() == datetime.timedelta(0)
    assert before <= started <= after
    assert isinstance(prov["command_line"], list)
    assert re.fullmatch(r"[0-9a-f]{64}", prov["config_sha256"])
    # run from this checkout: the commit is known
    assert re.fullmatch(r"[0-9a-f]{40}", prov["git"]["commit"])


def test_resolved_config_loads_back_to_the_same_experiment_and_hash(short_run):
    outcome, _, _ = short_run
    resolved_path = outcome.folder / "config.resolved.yaml"
    document = yaml.safe_load(resolved_path.read_text())
    assert document["output"]["dir"] == str(outcome.folder.resolve())
    reloaded = load_experiment(resolved_path)
    original = load_experiment("paper_planar2dof_tuned", SHORT)
    assert reloaded.robot.file_path == original.robot.file_path
    digest = outcome.summary["provenance"]["config_sha256"]
    assert config_digest(reloaded) == digest == config_digest(original)
    assert config_hash(original) == digest[:16]  # the run's key in a sweep: one hash rule


def test_resolved_config_paths_are_relative_to_the_run_folder(tmp_path):
    robots = tmp_path / "robots"
    robots.mkdir()
    for name in ("planar_2dof.yaml", "planar_2dof.urdf"):
        shutil.copy(ROOT / "robots" / name, robots / name)
    data = yaml.safe_load((ROOT / "configs" / "paper_planar2dof_tuned.yaml").read_text())
    data["robot"]["file"] = "robots/planar_2dof.yaml"
    config = experiment_from_dict(data, base_dir=tmp_path, overrides=["simulation.duration=0.2"])
    out = tmp_path / "runs" / "here"
    run_experiment(config, out, plots=False)
    document = yaml.safe_load((out / "config.resolved.yaml").read_text())
    assert document["robot"]["file"] == "../../robots/planar_2dof.yaml"
    again = load_experiment(out / "config.resolved.yaml")
    assert again.robot.file_path == (robots / "planar_2dof.yaml").resolve()


# --------------------------------------------------------------------------- load_run


def test_load_run_round_trip_as_arrays_and_as_a_data_frame(short_run):
    outcome, _, _ = short_run
    npz = np.load(outcome.folder / "timeseries.npz")
    arrays = load_run(outcome.folder, frame=False)
    assert isinstance(arrays.series, dict)
    np.testing.assert_array_equal(arrays.vector("q"), npz["q"])
    np.testing.assert_array_equal(arrays.vector("t"), npz["t"])
    assert arrays.summary == outcome.summary | {"series": arrays.summary["series"]}
    assert arrays.config["name"] == "paper_planar2dof_tuned"
    assert arrays.units["tau.joint1"] == "N m"
    frame = safesync.load_run(outcome.folder / "summary.json")  # a file in the folder works too
    import pandas as pd

    assert isinstance(frame.series, pd.DataFrame)
    np.testing.assert_array_equal(frame.series["zeta_j.task.x"].to_numpy(), npz["zeta_j"][:, 1])
    assert frame.series.attrs["units"]["e_p.x"] == "m"


def test_load_run_reads_a_csv_only_folder_with_units_from_the_summary(short_run, tmp_path):
    outcome, _, _ = short_run
    for name in ("summary.json", "timeseries.csv"):
        shutil.copy(outcome.folder / name, tmp_path / name)
    run = load_run(tmp_path, frame=False)
    assert run.units["qdot.joint1"] == "rad/s"
    np.testing.assert_array_equal(run.vector("e_pT"), np.load(outcome.folder /
                                                              "timeseries.npz")["e_pT"])


def test_load_run_refuses_a_folder_that_is_not_a_run(tmp_path):
    with pytest.raises(safesync.exceptions.InputError, match="summary.json"):
        load_run(tmp_path)


def test_a_damaged_run_folder_is_a_typed_error_or_falls_back_to_a_good_series_file(
    short_run, tmp_path
):
    """A copy cut short (or a run killed while writing): before, load_run (and animate) raised
    pyarrow's ArrowInvalid or a JSONDecodeError traceback."""
    outcome, _, _ = short_run
    folder = tmp_path / "damaged"
    shutil.copytree(outcome.folder, folder)
    parquet = folder / "timeseries.parquet"
    parquet.write_bytes(parquet.read_bytes()[:300])
    run = load_run(folder, frame=False)  # the CSV, the next format, is read instead
    np.testing.assert_array_equal(run.vector("q"), np.load(outcome.folder / "timeseries.npz")["q"])
    (folder / "timeseries.csv").write_text("t,q.joint1\n0,1,2,3\n")
    (folder / "timeseries.npz").write_bytes(b"PK\x03\x04 cut")
    named = "no series file could be read"
    with pytest.raises(safesync.exceptions.InputError, match=named) as info:

        load_run(folder)
    text = str(info.value)
    assert "no series file could be read" in text
    assert all(name in text for name in ("timeseries.parquet", "timeseries.csv", "timeseries.npz"))
    (folder / "summary.json").write_text("{cut")
    with pytest.raises(safesync.exceptions.InputError, match="summary.json: cannot be read"):
        load_run(folder)


# --------------------------------------------------------------------------- null metrics


def test_window_metrics_of_a_run_that_stopped_early_are_null(tmp_path):
    outcome = run_experiment(load_experiment("paper_planar2dof"), tmp_path / "fault", plots=False)
    summary = json.loads((tmp_path / "fault" / "summary.json").read_text())
    assert summary["fault"]["kind"] == "BarrierViolation"
    assert summary["simulated_s"] < summary["duration_s"] - 10
    assert summary["rms_ep_last10s"] is None and summary["rms_epT_last10s"] is None
    assert outcome.summary["rms_ep_last10s"] is None


def test_window_metrics_of_a_completed_run_match_the_series(short_run):
    outcome, _, _ = short_run
    run = load_run(outcome.folder, frame=False)
    e_p = run.vector("e_p")  # 1.5 s run: the whole run is the window
    assert outcome.summary["rms_ep_last10s"] == pytest.approx(
        np.sqrt(np.mean(np.sum(e_p**2, axis=1))), rel=1e-12)
