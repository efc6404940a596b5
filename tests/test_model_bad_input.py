"""Bad robot input is rejected with the right :class:`RobotModelError` subclass and a clear message.

Each file of ``tests/data/bad_urdfs/`` (several of which Pinocchio loads *silently*, see the
README there), bad task definitions, bad locks and unknown model names must raise a specific
safesync error (all ``ValueError`` subclasses) naming the offending file or listing the valid
choices, never a raw Pinocchio/XML error, a crash or a model full of NaNs. Extra malformed URDFs
are generated into ``tmp_path``.
"""

from __future__ import annotations

import re
from pathlib import Path

import example_robot_data
import numpy as np
import pinocchio as pin
import pytest
from example_robot_data.robots_loader import ROBOTS

from safesync.exceptions import (
    ConfigError,
    InputError,
    InvalidInertiaError,
    RobotModelError,
    TaskDimensionError,
    UnknownFrameError,
    UnknownJointError,
    UnsupportedJointError,
    UrdfNotFoundError,
    UrdfParseError,
)
from safesync.model import load_robot

ROOT = Path(__file__).resolve().parents[1]
ROBOTS_DIR = ROOT / "robots"
BAD = ROOT / "tests" / "data" / "bad_urdfs"
PLANAR = ROBOTS_DIR / "planar_2dof.yaml"
SPATIAL = ROBOTS_DIR / "spatial_3dof.yaml"


def test_error_hierarchy() -> None:
    for cls in (
        UrdfNotFoundError,
        UrdfParseError,
        InvalidInertiaError,
        UnknownFrameError,
        UnknownJointError,
        TaskDimensionError,
        UnsupportedJointError,
    ):
        assert issubclass(cls, RobotModelError)
    assert issubclass(RobotModelError, ValueError)
    assert issubclass(ConfigError, InputError) and issubclass(ConfigError, ValueError)


BAD_FILES = [
    ("does_not_exist.urdf", UrdfNotFoundError),
    ("not_xml.urdf", UrdfParseError),
    ("negative_mass.urdf", InvalidInertiaError),
    ("zero_mass.urdf", InvalidInertiaError),
    ("non_pd_inertia.urdf", InvalidInertiaError),
    ("missing_joint_parent.urdf", UrdfParseError),
]


def test_every_bad_urdf_is_covered() -> None:
    on_disk = {p.name for p in BAD.glob("*.urdf")}
    assert on_disk == {name for name, _ in BAD_FILES} - {"does_not_exist.urdf"}


@pytest.mark.parametrize(("file", "error"), BAD_FILES, ids=[f for f, _ in BAD_FILES])
def test_bad_urdf_raises_specific_error(file: str, error: type) -> None:
    path = BAD / file
    with pytest.raises(error, match=re.escape(file)) as info:
        load_robot(path, task_axes="x")
    assert type(info.value) is error
    assert isinstance(info.value, ValueError)
    assert file in str(info.value)


@pytest.mark.parametrize(("file", "error"), BAD_FILES, ids=[f for f, _ in BAD_FILES])
def test_bad_urdf_through_robot_file(file: str, error: type, tmp_path: Path) -> None:
    """The same errors when the URDF is named by a robot file (path relative to that file)."""
    robot_file = tmp_path / "robot.yaml"
    robot_file.write_text(
        f"urdf: {BAD / file}\ngravity: [0, 0, -9.81]\ntask: {{frame: link1, axes: x}}\n"
    )
    with pytest.raises(error, match=re.escape(file)) as info:
        load_robot(robot_file)
    assert file in str(info.value)


def test_messages_explain_the_inertia_problem() -> None:
    with pytest.raises(InvalidInertiaError, match=r"-1"):
        load_robot(BAD / "negative_mass.urdf", task_axes="x")
    with pytest.raises(InvalidInertiaError, match=r"not positive semi-definite"):
        load_robot(BAD / "non_pd_inertia.urdf", task_axes="x")
    with pytest.raises(InvalidInertiaError, match=r"mass"):
        load_robot(BAD / "zero_mass.urdf", task_axes="x")


def test_missing_robot_file() -> None:
    with pytest.raises(UrdfNotFoundError, match="no_such_robot.yaml"):
        load_robot(ROBOTS_DIR / "no_such_robot.yaml")


def test_robot_file_pointing_to_missing_urdf(tmp_path: Path) -> None:
    robot_file = tmp_path / "robot.yaml"
    robot_file.write_text("urdf: gone.urdf\ntask: {frame: tool, axes: xy}\n")
    with pytest.raises(UrdfNotFoundError, match="gone.urdf"):
        load_robot(robot_file)


# --------------------------------------------------------------------------------------
# Extra malformed URDFs (generated)
# --------------------------------------------------------------------------------------

ARM = """<?xml version="1.0"?>
<robot name="gen">
  <link name="base_link"/>
  <link name="link1">
    <inertial>
      <origin xyz="0.25 0 0" rpy="0 0 0"/>
      {mass}
      {inertia}
    </inertial>
  </link>
  <link name="tool"/>
  <joint name="joint1" type="{jtype}">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="10" velocity="5" lower="-3" upper="3"/>
    {dynamics}
  </joint>
  <joint name="tool_joint" type="fixed">
    <parent link="link1"/>
    <child link="tool"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
  </joint>
</robot>
"""
GOOD = {
    "mass": '<mass value="1.0"/>',
    "inertia": '<inertia ixx="0.001" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/>',
    "jtype": "revolute",
    "dynamics": '<dynamics damping="0.1" friction="0.0"/>',
}
GENERATED = [
    ("nan_mass", {"mass": '<mass value="nan"/>'}, InvalidInertiaError),
    ("inf_mass", {"mass": '<mass value="inf"/>'}, InvalidInertiaError),
    ("text_mass", {"mass": '<mass value="heavy"/>'}, UrdfParseError),
    (
        "nan_inertia",
        {"inertia": '<inertia ixx="nan" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/>'},
        InvalidInertiaError,
    ),
    (
        "text_inertia",
        {"inertia": '<inertia ixx="big" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/>'},
        UrdfParseError,
    ),
    ("no_inertia_tensor", {"inertia": ""}, InvalidInertiaError),
    (
        "zero_mass_nonzero_inertia",
        {"mass": '<mass value="0"/>'},
        InvalidInertiaError,
    ),
    (
        "triangle_violating_inertia",
        {"inertia": '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.05"/>'},
        InvalidInertiaError,
    ),
    ("text_damping", {"dynamics": '<dynamics damping="lots"/>'}, UrdfParseError),
    ("prismatic", {"jtype": "prismatic"}, UnsupportedJointError),
]


@pytest.mark.parametrize(("stem", "change", "error"), GENERATED, ids=[g[0] for g in GENERATED])
def test_generated_bad_urdf(stem: str, change: dict, error: type, tmp_path: Path) -> None:
    path = tmp_path / f"{stem}.urdf"
    path.write_text(ARM.format(**(GOOD | change)))
    named = "prismatic" if error is UnsupportedJointError else re.escape(path.name)
    with pytest.raises(error, match=named) as info:

        load_robot(path, task_axes="x", task_frame="tool")
    if error is not UnsupportedJointError:  # that one names the joint rather than the file
        assert path.name in str(info.value)
    else:
        assert "joint1" in str(info.value)


def test_generated_good_urdf_loads(tmp_path: Path) -> None:
    """The template itself is valid (so the failures above are due to the one change)."""
    path = tmp_path / "good.urdf"
    path.write_text(ARM.format(**GOOD))
    r = load_robot(path, task_axes="x", task_frame="tool", gravity=(0.0, -9.81, 0.0))
    q, v, a = np.array([0.4]), np.array([0.3]), np.array([-1.2])
    # m l_c^2 + I_zz about the COM, viscous damping, gravity along -y
    expected = (0.02 + 0.25**2) * a + 0.1 * v + 9.81 * 0.25 * np.cos(q)
    np.testing.assert_allclose(r.plant.inverse_dynamics(q, v, a), expected, rtol=1e-12)
    np.testing.assert_allclose(
        r.dynamic.regressor(q, v, v, a) @ r.dynamic.zeta_true, expected, rtol=1e-12
    )


def test_root_element_not_robot(tmp_path: Path) -> None:
    path = tmp_path / "wrong_root.urdf"
    path.write_text('<?xml version="1.0"?><model name="x"><link name="a"/></model>')
    with pytest.raises(UrdfParseError, match="wrong_root.urdf"):
        load_robot(path, task_axes="x")


def test_empty_file(tmp_path: Path) -> None:
    path = tmp_path / "empty.urdf"
    path.write_text("")
    with pytest.raises(UrdfParseError, match="empty.urdf"):
        load_robot(path, task_axes="x")


# --------------------------------------------------------------------------------------
# Task definition, locks, names
# --------------------------------------------------------------------------------------


def test_unknown_task_frame_lists_frames() -> None:
    with pytest.raises(UnknownFrameError, match="no_such_frame") as info:
        load_robot(PLANAR, task_frame="no_such_frame")
    message = str(info.value)
    assert "no_such_frame" in message
    assert "planar_2dof.urdf" in message
    for frame in ("base_link", "link1", "link2", "tool"):
        assert frame in message


def test_task_frame_not_moved_by_every_joint() -> None:
    """A task point on link1 of the planar arm is not moved by joint2: rejected, not singular."""
    with pytest.raises(TaskDimensionError, match="joint"):
        load_robot(PLANAR, task_frame="link1")


def test_fewer_joints_than_task_axes_is_refused() -> None:
    with pytest.raises(TaskDimensionError, match=re.escape(PLANAR.stem + ".urdf")) as info:
        load_robot(PLANAR, task_axes="xyz")
    message = str(info.value)
    assert "'xyz'" in message and "at least as many joints as task axes" in message


@pytest.mark.parametrize(("robot", "axes"), [(SPATIAL, "xy"), (SPATIAL, "x"), (PLANAR, "z")])
def test_more_joints_than_task_axes_is_a_redundant_arm(robot: Path, axes: str) -> None:
    model = load_robot(robot, task_axes=axes)
    assert model.task_dimension == len(axes) < model.dof and model.redundant


@pytest.mark.parametrize("axes", ["xx", "zy", "", "xw", "xyzx", "XY", " x"])
def test_bad_task_axes_override(axes: str) -> None:
    with pytest.raises(RobotModelError, match=re.escape(repr(axes))) as info:
        load_robot(PLANAR, task_axes=axes)
    assert not isinstance(info.value, TaskDimensionError)
    assert repr(axes) in str(info.value)


@pytest.mark.parametrize("axes", ["xx", "zy", "''"])
def test_bad_task_axes_in_robot_file(axes: str, tmp_path: Path) -> None:
    robot_file = tmp_path / "bad_axes.yaml"
    robot_file.write_text(
        f"urdf: {ROBOTS_DIR / 'planar_2dof.urdf'}\ntask: {{frame: tool, axes: {axes}}}\n"
    )
    with pytest.raises(ConfigError, match=r"bad_axes\.yaml") as info:
        load_robot(robot_file)
    assert "bad_axes.yaml" in str(info.value)
    assert isinstance(info.value, ValueError)


def test_lock_unknown_joint_lists_joints() -> None:
    with pytest.raises(UnknownJointError, match="no_such_joint") as info:
        load_robot(SPATIAL, lock={"no_such_joint": 0.1})
    message = str(info.value)
    assert "no_such_joint" in message
    for joint in ("joint1", "joint2", "joint3"):
        assert joint in message
    assert "universe" not in message
    with pytest.raises(UnknownJointError, match="cannot lock joint 'universe'"):
        load_robot(SPATIAL, lock=["universe"])


def test_unknown_example_robot_data_name() -> None:
    with pytest.raises(UrdfNotFoundError, match="no_such_robot_zz") as info:
        load_robot("no_such_robot_zz", search_dirs=(ROBOTS_DIR,))
    message = str(info.value)
    assert "no_such_robot_zz" in message
    listed = set(re.findall(r"[A-Za-z0-9_]+", message))
    assert {"ur5", "panda"} <= listed
    assert len(listed & set(ROBOTS)) >= 10


def test_bare_name_found_in_search_dirs() -> None:
    r = load_robot("planar_2dof", search_dirs=(ROBOTS_DIR,))
    np.testing.assert_array_equal(r.kinematic.zeta_true, [0.85, 1.3])


# --------------------------------------------------------------------------------------
# Locking UR5 joints at given values
# --------------------------------------------------------------------------------------

LOCK = {"wrist_1_joint": 0.3, "wrist_2_joint": -0.7, "wrist_3_joint": 1.1}


@pytest.fixture(scope="module")
def ur5_locked():
    return load_robot("ur5", lock=LOCK, task_axes="xyz", task_frame="tool0")


def test_ur5_locked_at_values(ur5_locked) -> None:
    r = ur5_locked
    assert r.dof == 3
    assert r.structure.joint_names == ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint")
    full = pin.buildModelFromUrdf(example_robot_data.load("ur5").urdf)
    data = full.createData()
    fid = full.getFrameId("tool0")
    rng = np.random.default_rng(43)
    for _ in range(10):
        q3 = rng.uniform(-3, 3, 3)
        q6 = np.concatenate(
            [q3, [LOCK["wrist_1_joint"], LOCK["wrist_2_joint"], LOCK["wrist_3_joint"]]]
        )
        pin.framesForwardKinematics(full, data, q6)
        position = r.plant.task_position(q3)
        assert np.all(np.isfinite(position))
        np.testing.assert_allclose(position, data.oMf[fid].translation, rtol=0, atol=1e-12)
        J6 = pin.computeFrameJacobian(full, data, q6, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        v = rng.uniform(-2, 2, 3)
        np.testing.assert_allclose(
            r.kinematic.regressor(q3, v) @ r.kinematic.zeta_true, J6[:3, :3] @ v, rtol=0, atol=1e-12
        )
        # dynamics of the locked arm = rows/columns 0..2 of the full arm with wrist at rest
        a = rng.uniform(-2, 2, 3)
        full.gravity = pin.Motion(np.array([0.0, 0.0, -9.81]), np.zeros(3))
        tau6 = pin.rnea(full, data, q6, np.append(v, np.zeros(3)), np.append(a, np.zeros(3)))
        tau = r.dynamic.regressor(q3, v, v, a) @ r.dynamic.zeta_true
        np.testing.assert_allclose(tau, tau6[:3], rtol=0, atol=1e-10 * (1 + np.abs(tau6).max()))


def test_ur5_lock_values_change_the_model(ur5_locked) -> None:
    neutral = load_robot(ROBOTS_DIR / "ur5_3dof.yaml")
    q = np.array([0.2, -0.4, 0.9])
    assert np.abs(neutral.plant.task_position(q) - ur5_locked.plant.task_position(q)).max() > 1e-3
    assert not np.allclose(neutral.kinematic.zeta_true, ur5_locked.kinematic.zeta_true)


def test_lock_list_means_neutral() -> None:
    as_list = load_robot("ur5", lock=list(LOCK), task_axes="xyz", task_frame="tool0")
    as_file = load_robot(ROBOTS_DIR / "ur5_3dof.yaml")
    q = np.array([0.2, -0.4, 0.9])
    np.testing.assert_array_equal(as_list.plant.task_position(q), as_file.plant.task_position(q))
    np.testing.assert_array_equal(as_list.dynamic.zeta_true, as_file.dynamic.zeta_true)


def test_ur5_unlocked_is_a_redundant_arm_of_six_joints() -> None:
    robot = load_robot("ur5", task_axes="xyz", task_frame="tool0")
    assert (robot.dof, robot.task_dimension) == (6, 3)


# --------------------------------------------------------------------------------------
# Input that was once not rejected cleanly (regressions)
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("value", [float("nan"), float("inf")])
def test_lock_at_non_finite_value_is_rejected(value: float) -> None:
    lock = {"wrist_1_joint": value, "wrist_2_joint": 0.0, "wrist_3_joint": 0.0}
    with pytest.raises(InputError, match="wrist_1_joint"):
        load_robot("ur5", lock=lock, task_axes="xyz", task_frame="tool0")


def test_negative_urdf_damping_is_rejected(tmp_path: Path) -> None:
    path = tmp_path / "negative_damping.urdf"
    path.write_text(ARM.format(**(GOOD | {"dynamics": '<dynamics damping="-0.05"/>'})))
    with pytest.raises(RobotModelError, match="negative_damping.urdf"):
        load_robot(path, task_axes="x", task_frame="tool")


def test_nan_com_is_rejected(tmp_path: Path) -> None:
    """urdfdom drops an <inertial> whose origin does not parse: the body then has no mass."""
    path = tmp_path / "nan_com.urdf"
    text = ARM.format(**GOOD).replace('<origin xyz="0.25 0 0"', '<origin xyz="nan 0 0"')
    path.write_text(text)
    with pytest.raises(InvalidInertiaError, match="nan_com.urdf"):
        load_robot(path, task_axes="x", task_frame="tool")
