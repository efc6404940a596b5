"""Any robot, first try: ``safesync init`` then ``run`` on arms nobody tuned for, the preflight
on both sides (the failing first tries are flagged, the shipped configs and init's pass), and
a start within the joint limits."""

from __future__ import annotations

import importlib
import json
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from safesync.exceptions import InputError
from safesync.experiment.runner import run_experiment
from safesync.model import load_robot
from safesync.settings import GAIN_KEYS, load_experiment
from safesync.simulation.initial_conditions import (
    joint_limits,
    limit_excess,
    solve_initial_configuration,
    wrap_into_limits,
)

ROOT = Path(__file__).resolve().parents[1]
FIRST_TRY = ROOT / "tests" / "data" / "first_try"
SHIPPED = sorted((ROOT / "configs").glob("*.yaml"))

# (id, ROBOT, extra init flags): the shipped robots and example-robot-data arms of different
# scale: a small 2-DoF (no effort or velocity limits in its URDF), a small 3-DoF with its wrist
# locked, a large industrial arm.
ARMS = [
    ("planar_2dof", str(ROOT / "robots" / "planar_2dof.yaml"), []),
    ("spatial_3dof", str(ROOT / "robots" / "spatial_3dof.yaml"), []),
    (
        "ur5_locked_wrist",
        "ur5",
        ["--lock", "wrist_1_joint,wrist_2_joint,wrist_3_joint", "--task-frame", "tool0"],
    ),
    ("double_pendulum", "double_pendulum", []),
    (
        "small_wrist_locked",
        str(FIRST_TRY / "small_wrist_4dof.urdf"),
        ["--lock", "wrist_joint", "--task-frame", "tool"],
    ),
    (
        "ur10_locked_wrist",
        "ur10",
        ["--lock", "wrist_1_joint,wrist_2_joint,wrist_3_joint", "--task-frame", "tool0"],
    ),
    # Its URDF names a link and a joint alike ("gripper"): Pinocchio's reduction needs help.
    (
        "so100_locked_wrist_and_gripper",
        "so100",
        ["--lock", "wrist_flex,wrist_roll,gripper", "--task-frame", "gripper"],
    ),
]


def cli(argv: list[str]) -> int:
    return importlib.import_module("safesync.cli.app").main(argv)


def check_json(config: Path, capsys, *extra: str) -> tuple[int, dict]:
    capsys.readouterr()
    status = cli(["check", str(config), "--json", *extra])
    return status, json.loads(capsys.readouterr().out)


@pytest.mark.parametrize(("name", "robot", "flags"), ARMS, ids=[a[0] for a in ARMS])
def test_init_then_run_keeps_the_bounds_and_learns_zeta_j(tmp_path, capsys, name, robot, flags):
    config_path = tmp_path / f"{name}.yaml"
    assert cli(["init", robot, *flags, "--duration", "10", "--out", str(config_path)]) == 0
    status, report = check_json(config_path, capsys, "--rate", "10")
    assert status == 0 and not report["diverges"], report["warnings"]
    config = load_experiment(config_path)
    assert config.controller.auto_gains  # gains: auto
    outcome = run_experiment(config, tmp_path / "run", plots=False)
    s = outcome.summary
    assert s["completed"], s["fault"]
    assert max(s["max_abs_ep_over_km"]) < 1.0
    assert s["zeta_j_max_rel_err"] < 0.01
    assert set(s["designed_gains"]) >= set(GAIN_KEYS)


def test_init_writes_limits_where_the_urdf_has_none(tmp_path):
    out = tmp_path / "dp.yaml"
    assert cli(["init", "double_pendulum", "--duration", "5", "--out", str(out)]) == 0
    text = out.read_text()
    assert "zero or missing" in text
    config = load_experiment(out)
    effort, velocity = config.robot.limits.effort, config.robot.limits.velocity
    assert len(effort) == 2 and all(e > 0 for e in effort)
    assert len(velocity) == 2 and all(v > 0 for v in velocity)
    assert load_robot("double_pendulum", task_axes="yz").loaded.model.effortLimit.tolist() == [
        0.0,
        0.0,
    ]


def test_init_refuses_a_robot_with_fewer_joints_than_task_axes(tmp_path, capsys):
    out = tmp_path / "x.yaml"
    argv = ["init", str(ROOT / "robots" / "planar_2dof.yaml"), "--task-axes", "xyz"]
    assert cli([*argv, "--out", str(out)]) == 2
    assert "at least as many" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize(
    ("config", "keys"),
    [
        ("small_planar_2dof_first_try.yaml", {"controller.k_r", "initial.zeta_y"}),
        ("small_wrist_first_try.yaml", {"controller.k_r"}),
    ],
)
def test_preflight_flags_the_failing_first_tries(tmp_path, capsys, config, keys):
    """Both first tries of the issue: check exits 1 naming the keys, and the run does fail."""
    path = FIRST_TRY / config
    status, report = check_json(path, capsys, "--rate", "10")
    assert status == 1 and report["diverges"]
    diverging = [f for f in report["findings"] if f["severity"] == "diverges"]
    assert keys <= {f["key"] for f in diverging}
    velocity = next(f for f in diverging if f["check"] == "velocity_loop")
    passing = float(velocity["suggestion"].split()[0])
    # The suggested k_r passes the velocity-loop check.
    _, fixed = check_json(path, capsys, "--rate", "10", "--set", f"controller.k_r={passing}")
    assert not any(f["check"] == "velocity_loop" for f in fixed["findings"])
    outcome = run_experiment(load_experiment(path), tmp_path / "run", plots=False)
    assert not outcome.summary["completed"]
    assert outcome.summary["simulated_s"] < 1.0


@pytest.mark.parametrize("config", SHIPPED, ids=[c.stem for c in SHIPPED])
def test_shipped_configs_pass_the_preflight(capsys, config):
    status, report = check_json(config, capsys, "--rate", "5")
    assert status == 0
    assert not report["diverges"], [f for f in report["findings"] if f["severity"] == "diverges"]


def test_wrap_into_limits_keeps_the_configuration_and_prefers_the_limits():
    robot = load_robot(ROOT / "robots" / "spatial_3dof.yaml")
    model = robot.plant.model
    q = np.array([3 * np.pi - 0.2, 1.0 + 2 * np.pi, -2.5])
    wrapped = wrap_into_limits(model, q)
    assert np.all(limit_excess(model, wrapped) == 0)
    np.testing.assert_allclose(
        robot.plant.task_position(wrapped), robot.plant.task_position(q), atol=1e-12
    )
    assert -np.pi < wrapped[0] <= np.pi
    np.testing.assert_allclose(wrapped[1], 1.0)
    np.testing.assert_allclose(wrap_into_limits(model, np.array([np.pi, 0.0, 0.0]))[0], np.pi)


def test_initial_ik_respects_the_joint_limits():
    robot = load_robot(ROOT / "robots" / "spatial_3dof.yaml")
    plant, model = robot.plant, robot.plant.model
    limits = joint_limits(model)
    rng = np.random.default_rng(3)
    for _ in range(5):
        angles = rng.uniform(0.8 * limits.lower, 0.8 * limits.upper)
        target = plant.task_position(pin.integrate(model, pin.neutral(model), angles))
        for branch in ("elbow_up", "elbow_down"):
            q = solve_initial_configuration(plant, target, branch)
            assert np.all(limit_excess(model, q) == 0)
            np.testing.assert_allclose(plant.task_position(q), target, atol=1e-9)


def test_initial_ik_says_when_only_solutions_outside_the_limits_exist():
    robot = load_robot(ROOT / "robots" / "spatial_3dof.yaml")
    plant = robot.plant
    # joint3 at 2.9 rad is outside its limits [-2.6, 2.6]; the elbow folded back that far has
    # no in-limit twin reaching the same point.
    target = plant.task_position(np.array([0.0, 0.3, 2.9]))
    with pytest.raises(InputError, match="only outside the joint limits.*joint3"):
        solve_initial_configuration(plant, target, "elbow_up")


# --- a URDF that gives a link and a joint one name (the SO-100's "gripper") --------------------


def _so100_full_model() -> tuple[pin.Model, str]:
    import example_robot_data

    path = Path(example_robot_data.getModelPath("so_arm_description/urdf/so100.urdf")) / (
        "so_arm_description/urdf/so100.urdf"
    )
    return pin.buildModelFromUrdf(str(path)), str(path)


def test_the_so100_urdf_names_a_link_and_a_joint_alike_and_pinocchio_cannot_reduce_it_as_is():
    """The cause the loader works around (if Pinocchio fixes it, the workaround can go)."""
    model, _ = _so100_full_model()
    kinds = sorted(f.type.name for f in model.frames if f.name == "gripper")
    assert kinds == ["BODY", "JOINT"]
    with pytest.raises(ValueError, match="Several frames match"):
        pin.buildReducedModel(model, [model.getJointId("gripper")], pin.neutral(model))


@pytest.mark.parametrize("frame", ["gripper", "jaw"])
def test_so100_with_its_gripper_locked_matches_the_full_urdf_model(frame):
    """Locked at given angles, the reduced robot's task point is where Pinocchio's full model
    puts that link's frame (an independent FK of the unreduced URDF), at random configurations;
    the task frame "gripper" is the link, not the joint of the same name."""
    locked = {"wrist_flex": -0.4, "wrist_roll": 0.2, "gripper": 0.3}
    robot = load_robot("so100", lock=locked, task_frame=frame, task_axes="xyz")
    assert list(robot.plant.model.names[1:]) == ["shoulder_pan", "shoulder_lift", "elbow_flex"]
    full, _ = _so100_full_model()
    data = full.createData()
    (link,) = [i for i, f in enumerate(full.frames) if f.name == frame and f.type.name == "BODY"]
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = rng.uniform(-1.5, 1.5, 3)
        q_full = pin.neutral(full)
        q_full[:3] = q
        for name, angle in locked.items():
            q_full[full.joints[full.getJointId(name)].idx_q] = angle
        pin.framesForwardKinematics(full, data, q_full)
        np.testing.assert_allclose(
            robot.plant.task_kinematics(q).position, data.oMf[link].translation, atol=1e-12
        )


def test_so100_with_only_its_gripper_locked_is_a_redundant_arm_of_five_joints():
    robot = load_robot("so100", lock=["gripper"], task_axes="xyz")
    assert robot.dof == 5 and robot.task_dimension == 3 and robot.redundant
    assert "wrist_roll" in robot.structure.joint_names


def test_init_locks_joints_at_given_angles_as_inspect_does(tmp_path, capsys):
    out = tmp_path / "so100.yaml"
    flags = ["--lock", "wrist_flex=-0.4,wrist_roll=0.2,gripper", "--task-frame", "gripper"]
    assert cli(["init", "so100", *flags, "--out", str(out)]) == 0
    config = load_experiment(out)
    assert config.robot.lock == {"wrist_flex": -0.4, "wrist_roll": 0.2, "gripper": None}
    capsys.readouterr()
    assert cli(["init", "so100", "--lock", "gripper=open", "--out", str(tmp_path / "x.yaml")]) == 2
    assert "--lock: joint 'gripper': expected NAME or NAME=ANGLE" in capsys.readouterr().err
    assert not (tmp_path / "x.yaml").exists()


def test_a_frame_name_shared_by_no_link_or_by_none_is_a_typed_error_listing_the_frames():
    from safesync.exceptions import UnknownFrameError
    from safesync.model.pinocchio_loading import frame_index

    model, path = _so100_full_model()
    assert model.frames[frame_index(model, "gripper", path)].type == pin.FrameType.BODY
    jaw = model.frames[frame_index(model, "jaw", path)]
    for kind in (pin.FrameType.OP_FRAME, pin.FrameType.SENSOR):  # one name, neither a link
        model.addFrame(pin.Frame("marker", jaw.parentJoint, pin.SE3.Identity(), kind))
    with pytest.raises(UnknownFrameError, match=r"'marker' is ambiguous.*marker \(SENSOR\)"):
        frame_index(model, "marker", path)
    with pytest.raises(UnknownFrameError, match=r"'nowhere' does not exist; frames: .*jaw \("):
        frame_index(model, "nowhere", path)
