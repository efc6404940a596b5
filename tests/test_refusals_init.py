"""Issue 16, ``init`` (and every other door that locks joints): a bad ``--lock`` is one clear line.

Locking one of two joints gave an ``IndexError`` traceback (Pinocchio returns a 1-DoF model's
(6, 1) Jacobian as a vector); a lock angle outside the joint's limits, a joint locked twice and
an empty name were accepted. Each is now a :class:`~safesync.exceptions.JointLockError` (exit
status 2) naming ``--lock``, the joint and the valid options (the joints, the limits). The
checks live where every door goes through: the list -> mapping conversion
(:func:`safesync.model.joint_locks.lock_mapping`) and the loader
(:func:`safesync.model.pinocchio_loading.locked_joint_reference`), so ``init``, ``inspect
--lock``, ``load_robot(lock=)`` and a robot file's ``lock:`` refuse the same things.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from safesync.cli import app
from safesync.exceptions import JointLockError
from safesync.model import load_robot
from safesync.model.joint_locks import lock_mapping

PLANAR_JOINTS = "joint1, joint2"
PLANAR_LIMITS = re.escape("[-3.14159, 3.14159] rad")


def _cli(capsys, *argv: str) -> tuple[int, str]:
    """Runs ``safesync ARGV`` in this process; returns the status and stderr."""
    capsys.readouterr()
    status = app.main(list(argv))
    return status, capsys.readouterr().err


def _one_line_refusal(capsys, command: str, *argv: str) -> str:
    """Status 2 and one line ``safesync COMMAND: error: --lock...``; returns the line."""
    status, err = _cli(capsys, command, *argv)
    assert status == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith(f"safesync {command}: error: --lock"), lines[0]
    return lines[0]


@pytest.mark.parametrize("axes", [[], ["--task-axes", "x"]])
def test_init_locking_one_of_two_joints_names_lock_and_the_joints(capsys, tmp_path, axes):
    out = tmp_path / "x.yaml"
    line = _one_line_refusal(capsys, "init", "planar_2dof", "--lock", "joint2", *axes,
                             "--out", str(out))  # fmt: skip
    assert re.search(r"locking joint2 leaves 1 joint \(joint1\); .*2 or 3", line), line
    assert "joint1" in line and "joint2" in line
    assert not out.exists()


def test_init_locking_every_joint_says_none_is_left(capsys, tmp_path):
    line = _one_line_refusal(capsys, "init", "planar_2dof", "--lock", "joint1,joint2",
                             "--out", str(tmp_path / "x.yaml"))  # fmt: skip
    assert "leaves no joint" in line, line


@pytest.mark.parametrize("command", ["init", "inspect"])
def test_a_lock_angle_outside_the_joint_limits_is_refused_with_the_limits(
    capsys, tmp_path, command
):
    extra = ["--out", str(tmp_path / "x.yaml")] if command == "init" else ["--task-axes", "xz"]
    line = _one_line_refusal(capsys, command, "spatial_3dof", "--lock", "joint2=2.5", *extra)
    assert "joint 'joint2' at 2.5 rad" in line, line
    assert "[-2, 2] rad" in line, line


@pytest.mark.parametrize("command", ["init", "inspect"])
@pytest.mark.parametrize("lock", ["joint2,joint2", "joint2=0.1,joint2=0.2", "joint2, joint2=0"])
def test_a_joint_locked_twice_is_refused(capsys, tmp_path, command, lock):
    extra = ["--out", str(tmp_path / "x.yaml")] if command == "init" else ["--task-axes", "xz"]
    line = _one_line_refusal(capsys, command, "spatial_3dof", "--lock", lock, *extra)
    assert "joint 'joint2' is locked twice" in line, line


@pytest.mark.parametrize("command", ["init", "inspect"])
@pytest.mark.parametrize("lock", ["", " ", ",", "joint2,,joint3"])
def test_an_empty_joint_name_is_refused_with_the_joints(capsys, tmp_path, command, lock):
    out = tmp_path / "x.yaml"
    extra = ["--out", str(out)] if command == "init" else []
    line = _one_line_refusal(capsys, command, "planar_2dof", f"--lock={lock}", *extra)
    assert f"empty name; name one of the joints: {PLANAR_JOINTS}" in line, line
    assert not out.exists()


def test_an_unknown_joint_lists_the_joints(capsys, tmp_path):
    line = _one_line_refusal(capsys, "init", "planar_2dof", "--lock", "elbow",
                             "--out", str(tmp_path / "x.yaml"))  # fmt: skip
    assert f"cannot lock joint 'elbow': no such joint; joints: {PLANAR_JOINTS}" in line, line


def test_load_robot_refuses_the_same_locks_as_the_flag():
    with pytest.raises(JointLockError, match=r"'joint2' at 9 rad: outside its position limits "
                       + PLANAR_LIMITS):  # fmt: skip
        load_robot("planar_2dof", lock={"joint2": 9.0}, task_axes="x")
    with pytest.raises(JointLockError, match=r"lock: joint 'joint1' is locked twice"):
        load_robot("planar_2dof", lock=["joint1", "joint1"], task_axes="x")
    empty = f"empty name; name one of the joints: {PLANAR_JOINTS}"
    with pytest.raises(JointLockError, match=empty):
        load_robot("planar_2dof", lock=[""], task_axes="x")


def test_a_robot_files_lock_list_goes_through_the_same_check(tmp_path):
    from safesync.shipped import shipped_robot_path

    urdf = shipped_robot_path("planar_2dof").with_suffix(".urdf")
    robot_file = tmp_path / "arm.yaml"
    robot_file.write_text(
        f"urdf: {urdf}\ngravity: [0.0, -9.81, 0.0]\ntask: {{frame: tool, axes: x}}\n"
        "lock: {joint2: -4.0}\n"
    )
    with pytest.raises(JointLockError, match=r"'joint2' at -4 rad: outside its position limits "
                       + PLANAR_LIMITS):  # fmt: skip
        load_robot(str(robot_file))


def test_locks_inside_the_limits_and_at_neutral_still_load():
    """The checks refuse only what they should: a lock at a limit, inside it, or at neutral."""
    for lock in ({"joint2": 3.14159}, {"joint2": -1.0}, {"joint2": None}, ["joint2"]):
        robot = load_robot("planar_2dof", lock=lock, task_axes="x")
        assert robot.dof == 1
        assert robot.plant.task_kinematics(np.zeros(1)).jacobian.shape == (1, 1)


def test_lock_mapping_keeps_the_order_and_the_angles():
    pairs = [("b", 0.5), ("a", None)]
    assert list(lock_mapping(pairs).items()) == pairs
    assert lock_mapping(["a", " b "]) == {"a": None, "b": None}
    assert lock_mapping({"a": 1.0}) == {"a": 1.0}


def test_init_locks_the_joints_that_do_not_move_the_task_point():
    """The Talos arm's URDF has its gripper joint on another branch than the task frame: `load`
    refuses it (TaskDimensionError.off_task names it), and `init` locks it at neutral (as it
    does a gripper's prismatic fingers) instead of answering "it has no joint"."""
    from safesync.preflight.experiment_generator import _load

    lock: dict[str, float | None] = {}
    model = _load("talos_arm", None, None, None, lock)
    assert lock == {"gripper_left_joint": None}
    assert model.dof == 6 and model.redundant


def test_init_locks_the_joints_that_move_no_mass():
    """The Bravo 7 gripper's URDF gives its two finger links no mass: `load` refuses it
    (InvalidInertiaError.massless_subtree: nothing the joint moves has mass), and `init` locks
    both fingers at neutral and controls the six arm joints."""
    from safesync.preflight.experiment_generator import _load

    lock: dict[str, float | None] = {}
    model = _load("bravo7_gripper", None, None, None, lock)
    assert lock == {"bravo_finger1_joint": None, "bravo_finger2_joint": None}
    assert model.dof == 6


def test_init_leaves_the_path_room_below_the_gravity_share():
    """The Bravo 7 gripper's best-ranked working configuration needed 0.497 of its shoulder's
    effort for gravity alone (the cap along the path is 0.5): init kept it and shrank the path
    to 1/16 of the amplitude (4 mm, k_m 2 mm: e_p reached 0.999 k_m, zeta_j-hat 2.29 % off).
    A working configuration now takes at most 0.45: the next one (0.305) takes the first
    halving, 32 mm."""
    from safesync.preflight.experiment_generator import (
        AMPLITUDE_FRACTION,
        WORKING_GRAVITY_FRACTION,
        generate_experiment,
    )

    assert WORKING_GRAVITY_FRACTION < 0.497
    spec = generate_experiment("bravo7_gripper", duration_s=10.0)
    assert spec.amplitude[0] == pytest.approx(0.5 * AMPLITUDE_FRACTION * spec.reach_m)
    assert min(spec.bounds) > 0.03
