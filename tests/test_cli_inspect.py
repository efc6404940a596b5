"""``safesync inspect``: run in-process through the dispatcher ``safesync.cli.app.main``.

The exported regressors are checked against quantities recomputed here with Pinocchio
directly (a model built from the URDF by this test, not safesync's plant): W_j[k] zeta_j must be
J(q_k) v_k and W_y[k] zeta_y must be M a_r + C v_r + G + f_v v.
"""

from __future__ import annotations

import dataclasses
import importlib
import json
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from example_robot_data import robots_loader

import safesync.model
from safesync.model import identities

cli_main = importlib.import_module("safesync.cli.app")

ROOT = Path(__file__).resolve().parents[1]
ROBOTS = ROOT / "robots"
PLANAR = str(ROBOTS / "planar_2dof.yaml")
SPATIAL = str(ROBOTS / "spatial_3dof.yaml")
UR5_FLAGS = [
    "ur5",
    "--lock",
    "wrist_1_joint,wrist_2_joint,wrist_3_joint",
    "--task-frame",
    "tool0",
    "--task-axes",
    "xyz",
]
SAMPLES = "40"

CASES = {
    "planar": [PLANAR],
    "spatial": [SPATIAL],
    "ur5": UR5_FLAGS,
}


@pytest.fixture(autouse=True)
def only_inspect(monkeypatch):
    """Registers only the inspect sub-command, so these tests do not depend on the others."""
    monkeypatch.setattr(cli_main, "COMMANDS", {"inspect": cli_main.COMMANDS["inspect"]})


def run(capsys, *argv: str) -> tuple[int, str, str]:
    status = cli_main.main(["inspect", *argv])
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def run_json(capsys, *argv: str) -> tuple[int, dict]:
    status, out, err = run(capsys, *argv, "--json")
    assert err == ""
    return status, json.loads(out)  # the whole of stdout is exactly one JSON object


# --------------------------------------------------------------------------------------------
# JSON and human output


def test_planar_json(capsys):
    status, report = run_json(capsys, PLANAR, "--samples", SAMPLES)
    assert status == 0
    for key in ("dof", "task_axes", "zeta_j", "zeta_y", "identities", "passed", "robot",
                "gravity", "reachable_extent"):
        assert key in report
    assert report["dof"] == 2
    assert report["task_axes"] == "xy"
    assert report["gravity"] == [0.0, -9.81, 0.0]
    assert report["passed"] is True
    assert report["zeta_j"]["values"] == pytest.approx([0.85, 1.3], abs=1e-12)
    assert report["zeta_j"]["names"] == ["joint2.x", "task.x"]
    assert len(report["zeta_y"]["values"]) == 7
    assert len(report["zeta_y"]["names"]) == 7
    assert set(report["identities"]) == set(identities.IDENTITY_NAMES)
    assert all(r <= identities.TOLERANCES[n] for n, r in report["identities"].items())
    assert Path(report["robot"]["robot_file"]) == Path(PLANAR).resolve()
    extent = report["reachable_extent"]
    assert set(extent["axes"]) == {"x", "y"}
    lo, hi = extent["distance_from_first_joint"]
    # links 0.85 m and 1.3 m: the tip stays within [0.45, 2.15] m of joint1
    assert 0.45 - 1e-9 <= lo <= hi <= 2.15 + 1e-9
    assert hi > 1.9
    for lo_x, hi_x in extent["axes"].values():
        assert -2.15 - 1e-9 <= lo_x < hi_x <= 2.15 + 1e-9


def test_planar_zeta_y_matches_the_paper_arm(capsys):
    _, report = run_json(capsys, PLANAR, "--samples", "5")
    m1, m2, l1, l2 = 0.558, 0.291, 0.85, 1.3
    zeta = dict(zip(report["zeta_y"]["names"], report["zeta_y"]["values"], strict=True))
    assert zeta["link2.mc_x"] == pytest.approx(m2 * l2 / 2)
    assert zeta["link1.mc_x + link2.m*joint2.x"] == pytest.approx(m1 * l1 / 2 + m2 * l1)
    assert zeta["link2.mc_x*joint2.x"] == pytest.approx(m2 * l2 / 2 * l1)
    assert zeta["joint1.viscous"] == zeta["joint2.viscous"] == pytest.approx(0.05)


def test_spatial_json(capsys):
    status, report = run_json(capsys, SPATIAL, "--samples", SAMPLES)
    assert status == 0
    assert report["passed"] is True
    assert report["dof"] == 3
    assert report["task_axes"] == "xyz"
    assert report["gravity"] == [0.0, 0.0, -9.81]
    assert len(report["zeta_j"]["values"]) == len(report["zeta_j"]["names"]) > 0
    assert len(report["zeta_y"]["values"]) == len(report["zeta_y"]["names"]) > 0
    assert report["friction"]["viscous"] == pytest.approx([0.3, 0.2, 0.1])


def test_ur5_json(capsys):
    status, report = run_json(capsys, *UR5_FLAGS, "--samples", SAMPLES)
    assert status == 0
    assert report["passed"] is True
    assert report["dof"] == 3
    assert report["joint_names"] == ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint"]
    assert report["task_frame"] == "tool0"
    assert report["task_axes"] == "xyz"
    assert report["robot"]["source_kind"] == "example_robot_data"
    locked = {"wrist_1_joint", "wrist_2_joint", "wrist_3_joint"}
    assert set(report["robot"]["locked_joints"]) == locked
    zeta_j = dict(zip(report["zeta_j"]["names"], report["zeta_j"]["values"], strict=True))
    assert zeta_j["elbow_joint.z"] == pytest.approx(0.425)  # UR5 upper-arm length


def test_estimate_all_keeps_more_parameters(capsys):
    _, lean = run_json(capsys, SPATIAL, "--samples", "5")
    status, full = run_json(capsys, SPATIAL, "--samples", "5", "--estimate-all")
    assert status == 0 and full["passed"] and full["estimate_all"] is True
    assert len(full["zeta_y"]["values"]) >= len(lean["zeta_y"]["values"])


def test_overrides_change_the_model(capsys):
    status, report = run_json(
        capsys, PLANAR, "--samples", "5", "--task-offset", "0.1,0,0", "--gravity", "0,0,0"
    )
    assert status == 0
    assert report["gravity"] == [0.0, 0.0, 0.0]
    assert report["task_offset"] == [0.1, 0.0, 0.0]
    assert report["zeta_j"]["values"] == pytest.approx([0.85, 1.4])


def test_human_output(capsys):
    status, out, err = run(capsys, PLANAR, "--samples", SAMPLES)
    assert status == 0, err
    assert err == ""
    assert "dof        2" in out
    assert "joint1, joint2" in out
    assert "axes xy" in out
    assert "[0, -9.81, 0] m/s^2" in out
    assert "joint2.x" in out and "task.x" in out
    assert "0.85" in out and "1.3" in out
    assert "reachable task-space extent" in out
    for name in identities.IDENTITY_NAMES:
        line = next(line for line in out.splitlines() if line.strip().startswith(name + " "))
        assert line.rstrip().endswith("PASS")
    assert "FAIL" not in out


def test_bare_robot_name_is_found_in_robots_folder(capsys, monkeypatch):
    monkeypatch.chdir(ROOT)
    status, report = run_json(capsys, "planar_2dof", "--samples", "3")
    assert status == 0
    assert Path(report["robot"]["robot_file"]) == Path(PLANAR).resolve()


# --------------------------------------------------------------------------------------------
# Export, checked against Pinocchio directly


def reference_model(case: str) -> tuple[pin.Model, str, list[int], np.ndarray]:
    """An independent Pinocchio model: (model, task frame, task rows, viscous coefficients)."""
    if case == "planar":
        model = pin.buildModelFromUrdf(str(ROBOTS / "planar_2dof.urdf"))
        return model, "tool", [0, 1], np.array(model.damping)
    if case == "spatial":
        model = pin.buildModelFromUrdf(str(ROBOTS / "spatial_3dof.urdf"))
        return model, "tool", [0, 1, 2], np.array(model.damping)
    full = pin.buildModelFromUrdf(robots_loader.load("ur5").urdf)
    locked = [full.getJointId(n) for n in ("wrist_1_joint", "wrist_2_joint", "wrist_3_joint")]
    model = pin.buildReducedModel(full, locked, pin.neutral(full))
    return model, "tool0", [0, 1, 2], np.zeros(model.nv)


@pytest.mark.parametrize("case", list(CASES))
def test_export_content(capsys, tmp_path, case):
    target = tmp_path / f"{case}.npz"
    status, out, err = run(capsys, *CASES[case], "--samples", SAMPLES, "--export", str(target))
    assert status == 0, err
    assert str(target) in out
    assert [p.name for p in tmp_path.iterdir()] == [target.name]  # no temporary file left behind

    model, frame, rows, viscous = reference_model(case)
    data = model.createData()
    fid = model.getFrameId(frame)
    count = int(SAMPLES)
    with np.load(target, allow_pickle=False) as f:
        arrays = {k: f[k] for k in f.files}
    n = model.nv
    m1, m2 = arrays["zeta_j"].size, arrays["zeta_y"].size
    assert arrays["q"].shape == (count, model.nq)
    for key in ("v", "vr", "ar"):
        assert arrays[key].shape == (count, n)
    assert arrays["W_j"].shape == (count, len(rows), m1)
    assert arrays["W_y"].shape == (count, n, m2)
    assert arrays["zeta_j_names"].shape == (m1,)
    assert arrays["zeta_y_names"].shape == (m2,)
    assert str(arrays["task_frame"]) == frame
    gravity = arrays["gravity"]
    assert gravity.shape == (3,)
    model.gravity = pin.Motion(gravity, np.zeros(3))

    for k in range(count):
        q, v, vr, ar = (arrays[key][k] for key in ("q", "v", "vr", "ar"))
        J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[rows]
        np.testing.assert_allclose(arrays["W_j"][k] @ arrays["zeta_j"], J @ v, rtol=0, atol=1e-12)
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        C = pin.computeCoriolisMatrix(model, data, q, v)
        G = pin.computeGeneralizedGravity(model, data, q)
        tau = M @ ar + C @ vr + G + viscous * v
        np.testing.assert_allclose(arrays["W_y"][k] @ arrays["zeta_y"], tau, rtol=0,
                                   atol=1e-10 * max(1.0, np.abs(tau).max()))


def test_export_is_reproducible_and_replaces_the_file(capsys, tmp_path):
    target = tmp_path / "states.npz"
    target.write_bytes(b"stale")
    assert run(capsys, PLANAR, "--samples", "7", "--seed", "3", "--export", str(target))[0] == 0
    with np.load(target) as f:
        first = {k: f[k] for k in f.files}
    assert run(capsys, PLANAR, "--samples", "7", "--seed", "3", "--export", str(target))[0] == 0
    with np.load(target) as f:
        for key, value in first.items():
            np.testing.assert_array_equal(f[key], value)
    assert run(capsys, PLANAR, "--samples", "7", "--seed", "4", "--export", str(target))[0] == 0
    with np.load(target) as f:
        assert not np.array_equal(f["q"], first["q"])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["states.npz"]


def test_json_with_export_prints_one_object(capsys, tmp_path):
    target = tmp_path / "x.npz"
    status, report = run_json(capsys, PLANAR, "--samples", "3", "--export", str(target))
    assert status == 0
    assert report["export"] == str(target)
    assert target.is_file()


# --------------------------------------------------------------------------------------------
# Bad input: exit status 2 and a message naming the value


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        ([PLANAR, "--task-offset", "1,2"], ["--task-offset", "'1,2'"]),
        ([PLANAR, "--gravity", "0,0,x"], ["--gravity", "'0,0,x'"]),
        ([PLANAR, "--task-frame", "nope"], ["'nope'", "frames:", "tool", "link2", "base_link"]),
        ([str(ROBOTS / "missing.urdf")], ["not found", "missing.urdf"]),
        ([PLANAR, "--task-axes", "xyz"], ["'xyz'", "2 degrees of freedom", "dimension 3"]),
        ([PLANAR, "--task-axes", "xq"], ["--task-axes", "'xq'"]),
        ([PLANAR, "--lock", "elbow"], ["'elbow'", "joint1", "joint2"]),
        ([PLANAR, "--lock", "joint1=abc"], ["--lock", "'joint1=abc'"]),
        ([PLANAR, "--samples", "0"], ["--samples", "'0'"]),
        ([PLANAR, "--seed", "-1"], ["--seed", "'-1'"]),
        ([PLANAR, "--export", "/nonexistent-folder/x.npz"], ["--export", "/nonexistent-folder"]),
        (["no_such_robot_model"], ["'no_such_robot_model'", "ur5"]),
    ],
)
def test_bad_input_exits_2(capsys, argv, expected):
    status, out, err = run(capsys, *argv)
    assert status == 2
    assert out == ""
    assert err.startswith("safesync inspect: error: ")
    assert err.count("\n") == 1  # one line, no traceback
    for text in expected:
        assert text in err


# --------------------------------------------------------------------------------------------
# A broken identity is reported


def test_wrong_zeta_y_fails_the_dynamic_identities(capsys, monkeypatch):
    real_load = safesync.model.load_robot

    def load_with_wrong_zeta_y(*args, **kwargs):
        robot = real_load(*args, **kwargs)
        wrong = dataclasses.replace(robot.dynamic, zeta_true=robot.dynamic.zeta_true * 1.1)
        return dataclasses.replace(robot, dynamic=wrong)

    monkeypatch.setattr(safesync.model, "load_robot", load_with_wrong_zeta_y)
    status, report = run_json(capsys, PLANAR, "--samples", "10")
    assert status == 1
    assert report["passed"] is False
    assert set(report["failed"]) == {"dynamic_regressor", "base_reproduces_full"}
    assert report["identities"]["dynamic_regressor"] > 1e-3

    status, out, _ = run(capsys, PLANAR, "--samples", "10")
    assert status == 1
    line = next(line for line in out.splitlines() if line.strip().startswith("dynamic_regressor"))
    assert line.rstrip().endswith("FAIL")
    assert "2 of 9 identities FAIL" in out


def test_zero_tolerance_fails(capsys, monkeypatch):
    monkeypatch.setitem(identities.TOLERANCES, "skew_Mdot_minus_2C", 0.0)
    status, out, _ = run(capsys, SPATIAL, "--samples", "5")
    assert status == 1
    line = next(line for line in out.splitlines() if line.strip().startswith("skew_Mdot"))
    assert line.rstrip().endswith("FAIL")
    kinematic = next(line for line in out.splitlines() if line.strip().startswith("kinematic_reg"))
    assert kinematic.rstrip().endswith("PASS")


# --------------------------------------------------------------------------------------------
# The library functions behind the command


def test_sample_states_shapes_and_limits(spatial):
    robot = spatial
    states = identities.sample_states(robot, 100, 5)

    assert states.q.shape == (100, 3)
    assert states.v.shape == states.vr.shape == states.ar.shape == (100, 3)
    model = robot.plant.model
    assert np.all(states.q >= model.lowerPositionLimit - 1e-12)
    assert np.all(states.q <= model.upperPositionLimit + 1e-12)
    again = identities.sample_states(robot, 100, 5)
    np.testing.assert_array_equal(states.q, again.q)
    results = identities.check_identities(robot, 20, 1, states=None)
    assert [r.name for r in results] == list(identities.IDENTITY_NAMES)
    assert all(isinstance(r, identities.IdentityResult) and r.passed for r in results)
