"""Independent checks of the robot data in ``robots/``.

These tests deliberately use only pinocchio, yourdfpy and example-robot-data, never
safesync's own API, so they validate the robot files (and the two libraries' URDF
parsers against each other) independently of the project's loader:

* forward kinematics: for every ``robots/*.urdf``, the UR5 of example-robot-data and a
  continuous-joint double pendulum, the world placement of every link computed by
  pinocchio equals the one computed by yourdfpy (joint values mapped by joint name);
* the planar arm matches the paper (closed-form tip position, masses, COMs, inertias,
  limits) and the spatial arm has the properties it is meant to exercise;
* every robot file (``robots/*.yaml``) refers to an existing model, task frame and joints.
"""

from __future__ import annotations

import functools
import math
import os
from pathlib import Path

import example_robot_data
import numpy as np
import pinocchio as pin
import pytest
import yaml
import yourdfpy
from example_robot_data import robots_loader
from hypothesis import given, settings
from hypothesis import strategies as st

ROBOTS_DIR = Path(__file__).resolve().parents[1] / "robots"
LOCAL_URDFS = sorted(ROBOTS_DIR.glob("*.urdf"))
ROBOT_FILES = sorted(ROBOTS_DIR.glob("*.yaml"))

FK_TOL = 1e-10
HYP = settings(max_examples=50, deadline=None, derandomize=True)


def erd_urdf_path(loader_cls: type) -> str:
    """URDF path of an example-robot-data model, from its loader class, without building it.

    Same recipe as ``RobotLoader.__init__`` uses for ``robot.urdf``.
    """
    root = robots_loader.getModelPath(loader_cls.path)
    return os.path.join(root, loader_cls.path, loader_cls.urdf_subpath, loader_cls.urdf_filename)


UR5_URDF = erd_urdf_path(robots_loader.UR5Loader)
# Not one of the project's robots: only here so the continuous-joint (nq = 2) path is tested.
PENDULUM_URDF = erd_urdf_path(robots_loader.DoublePendulumContinuousLoader)

FK_CASES = [pytest.param(str(p), id=p.stem) for p in LOCAL_URDFS] + [
    pytest.param(UR5_URDF, id="ur5"),
    pytest.param(PENDULUM_URDF, id="double_pendulum_continuous"),
]


@functools.cache
def pin_model(path: str) -> pin.Model:
    return pin.buildModelFromUrdf(path)


@functools.cache
def ydf_model(path: str) -> yourdfpy.URDF:
    # Meshes (package:// URIs) are irrelevant for kinematics: do not load them.
    return yourdfpy.URDF.load(
        path,
        build_scene_graph=True,
        load_meshes=False,
        build_collision_scene_graph=False,
        load_collision_meshes=False,
    )


def _joint_angle_strategy(model: pin.Model, joint_id: int) -> st.SearchStrategy[float]:
    jm = model.joints[joint_id]
    lo = float(model.lowerPositionLimit[jm.idx_q])
    hi = float(model.upperPositionLimit[jm.idx_q])
    if jm.nq == 2 or not (math.isfinite(lo) and math.isfinite(hi)) or hi - lo > 4 * math.pi:
        lo, hi = -2 * math.pi, 2 * math.pi
    # yourdfpy's update_cfg ignores a change smaller than its EQUALITY_TOLERANCE (1e-8) from the
    # current value, so an angle of 1e-8 stays 0 there: keep drawn angles away from (0, 1e-6).
    return st.one_of(
        st.just(0.0),
        st.floats(lo, hi, allow_nan=False, allow_infinity=False).filter(lambda x: abs(x) > 1e-6),
    )


def _configs(model: pin.Model, values: dict[str, float], ydf: yourdfpy.URDF):
    """Pinocchio q and yourdfpy cfg for joint values given by joint name."""
    q = pin.neutral(model)
    for jid in range(1, model.njoints):
        jm = model.joints[jid]
        angle = values[model.names[jid]]
        if jm.nq == 1:
            q[jm.idx_q] = angle
        elif jm.nq == 2 and jm.nv == 1:  # continuous joint: (cos, sin)
            q[jm.idx_q : jm.idx_q + 2] = (math.cos(angle), math.sin(angle))
        else:  # pragma: no cover - no such joint in the tested robots
            pytest.fail(f"unsupported joint {model.names[jid]!r} ({jm.shortname()})")
    cfg = np.array([values[name] for name in ydf.actuated_joint_names])
    return q, cfg


# --------------------------------------------------------------------------------------
# Pinocchio vs yourdfpy forward kinematics
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("path", FK_CASES)
def test_same_links_and_joints(path: str) -> None:
    model, ydf = pin_model(path), ydf_model(path)
    body_frames = {f.name for f in model.frames if f.type == pin.FrameType.BODY}
    assert body_frames == set(ydf.link_map)  # fixed-joint links are pinocchio BODY frames too
    assert set(model.names[1:]) == set(ydf.actuated_joint_names)
    assert not any(j.mimic for j in ydf.robot.joints)
    assert model.nv == len(ydf.actuated_joint_names)


@pytest.mark.parametrize("path", FK_CASES)
@HYP
@given(data=st.data())
def test_link_placements_match_yourdfpy(path: str, data: st.DataObject) -> None:
    model, ydf = pin_model(path), ydf_model(path)
    values = {
        model.names[jid]: data.draw(_joint_angle_strategy(model, jid), label=model.names[jid])
        for jid in range(1, model.njoints)
    }
    q, cfg = _configs(model, values, ydf)

    pdata = model.createData()
    pin.forwardKinematics(model, pdata, q)
    pin.updateFramePlacements(model, pdata)
    ydf.update_cfg(cfg)

    root = ydf.base_link
    for fid, frame in enumerate(model.frames):
        if frame.type != pin.FrameType.BODY:
            continue
        T_pin = pdata.oMf[fid].homogeneous
        T_ydf = ydf.get_transform(frame.name, root)
        np.testing.assert_allclose(
            T_pin[:3, :3], T_ydf[:3, :3], rtol=0, atol=FK_TOL, err_msg=f"rotation of {frame.name}"
        )
        np.testing.assert_allclose(
            T_pin[:3, 3], T_ydf[:3, 3], rtol=0, atol=FK_TOL, err_msg=f"translation of {frame.name}"
        )


def test_ur5_path_recipe_matches_loaded_robot() -> None:
    robot = example_robot_data.load("ur5")
    assert os.path.realpath(robot.urdf) == os.path.realpath(UR5_URDF)
    assert robot.model.existFrame("tool0")
    assert list(robot.model.names) == list(pin_model(UR5_URDF).names)


# --------------------------------------------------------------------------------------
# The paper's planar arm
# --------------------------------------------------------------------------------------

PLANAR = str(ROBOTS_DIR / "planar_2dof.urdf")
L1, L2 = 0.85, 1.3
M1, M2 = 0.558, 0.291
ROD_R = 0.01


@HYP
@given(
    q1=st.floats(-math.pi, math.pi, allow_nan=False),
    q2=st.floats(-math.pi, math.pi, allow_nan=False),
)
def test_planar_tip_closed_form(q1: float, q2: float) -> None:
    model = pin_model(PLANAR)
    data = model.createData()
    q = np.zeros(model.nq)
    q[model.joints[model.getJointId("joint1")].idx_q] = q1
    q[model.joints[model.getJointId("joint2")].idx_q] = q2
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    tool = data.oMf[model.getFrameId("tool", pin.FrameType.BODY)]
    expected = [
        L1 * math.cos(q1) + L2 * math.cos(q1 + q2),
        L1 * math.sin(q1) + L2 * math.sin(q1 + q2),
        0.0,
    ]
    np.testing.assert_allclose(tool.translation, expected, rtol=0, atol=1e-12)
    c, s = math.cos(q1 + q2), math.sin(q1 + q2)
    np.testing.assert_allclose(
        tool.rotation, [[c, -s, 0], [s, c, 0], [0, 0, 1]], rtol=0, atol=1e-12
    )


def test_planar_structure() -> None:
    model = pin_model(PLANAR)
    assert model.nq == model.nv == 2
    assert list(model.names) == ["universe", "joint1", "joint2"]
    tool_id = model.getFrameId("tool", pin.FrameType.BODY)
    assert tool_id < len(model.frames)
    tool = model.frames[tool_id]
    assert model.names[tool.parentJoint] == "joint2"
    np.testing.assert_array_equal(tool.placement.translation, [L2, 0, 0])
    np.testing.assert_array_equal(
        model.jointPlacements[model.getJointId("joint2")].translation, [L1, 0, 0]
    )
    np.testing.assert_array_equal(model.effortLimit, [50, 50])
    np.testing.assert_array_equal(model.velocityLimit, [10, 10])
    np.testing.assert_array_equal(model.lowerPositionLimit, [-3.14159, -3.14159])
    np.testing.assert_array_equal(model.upperPositionLimit, [3.14159, 3.14159])
    np.testing.assert_array_equal(model.damping, [0.05, 0.05])
    np.testing.assert_array_equal(model.friction, [0.0, 0.0])


@pytest.mark.parametrize(("joint", "mass", "length"), [("joint1", M1, L1), ("joint2", M2, L2)])
def test_planar_inertias_are_thin_rods(joint: str, mass: float, length: float) -> None:
    model = pin_model(PLANAR)
    inertia = model.inertias[model.getJointId(joint)]
    assert inertia.mass == pytest.approx(mass, abs=1e-15)
    np.testing.assert_allclose(inertia.lever, [length / 2, 0, 0], rtol=0, atol=1e-15)
    rod = mass * length**2 / 12
    np.testing.assert_allclose(
        inertia.inertia, np.diag([mass * ROD_R**2 / 2, rod, rod]), rtol=0, atol=1e-15
    )
    assert np.all(np.linalg.eigvalsh(inertia.inertia) > 0)


def test_planar_massless_links_have_no_inertial() -> None:
    ydf = ydf_model(PLANAR)
    assert ydf.link_map["tool"].inertial is None
    assert ydf.link_map["base_link"].inertial is None
    for name in ("link1", "link2"):
        assert ydf.link_map[name].inertial.mass > 0


# --------------------------------------------------------------------------------------
# The spatial arm
# --------------------------------------------------------------------------------------

SPATIAL = str(ROBOTS_DIR / "spatial_3dof.urdf")


@pytest.mark.parametrize("joint", ["joint1", "joint2", "joint3"])
def test_spatial_inertia_is_physical(joint: str) -> None:
    inertia = pin_model(SPATIAL).inertias[pin_model(SPATIAL).getJointId(joint)]
    assert inertia.mass > 0
    eig = np.sort(np.linalg.eigvalsh(inertia.inertia))
    assert eig[0] > 0, "rotational inertia about the COM must be positive definite"
    assert eig[0] + eig[1] >= eig[2], "principal moments must satisfy the triangle inequality"
    off_diag = inertia.inertia[np.triu_indices(3, k=1)]
    assert np.all(np.abs(off_diag) > 1e-6), "full inertia tensor expected"
    assert np.all(np.abs(inertia.lever) > 1e-6), "COM must be off every link axis"


def test_spatial_structure() -> None:
    model = pin_model(SPATIAL)
    assert model.nq == model.nv == 3
    assert list(model.names) == ["universe", "joint1", "joint2", "joint3"]
    np.testing.assert_array_equal(model.effortLimit, [80, 60, 30])
    np.testing.assert_array_equal(model.damping, [0.3, 0.2, 0.1])
    np.testing.assert_array_equal(model.friction, [0, 0, 0])
    assert sum(i.mass for i in model.inertias) == pytest.approx(2.5 + 1.8 + 1.1)
    # joint3 has a non-identity rpy in its origin
    assert not np.allclose(model.jointPlacements[model.getJointId("joint3")].rotation, np.eye(3))
    assert ydf_model(SPATIAL).link_map["tool"].inertial is None


@HYP
@given(q=st.lists(st.floats(-2.0, 2.0, allow_nan=False), min_size=3, max_size=3))
def test_spatial_pitch_axes_stay_parallel(q: list[float]) -> None:
    """joint3's rpy is about y, so the elbow axis stays parallel to the shoulder axis."""
    model = pin_model(SPATIAL)
    data = model.createData()
    pin.forwardKinematics(model, data, np.array(q))
    j1, j2, j3 = (model.getJointId(n) for n in ("joint1", "joint2", "joint3"))
    axis2 = data.oMi[j2].rotation[:, 1]
    axis3 = data.oMi[j3].rotation[:, 1]
    np.testing.assert_allclose(axis2, axis3, rtol=0, atol=1e-12)
    # ... and both are horizontal (perpendicular to the yaw axis)
    assert abs(axis2 @ data.oMi[j1].rotation[:, 2]) < 1e-12


# --------------------------------------------------------------------------------------
# Robot files
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("robot_file", ROBOT_FILES, ids=lambda p: p.stem)
def test_robot_file_is_consistent(robot_file: Path) -> None:
    spec = yaml.safe_load(robot_file.read_text())
    assert ("urdf" in spec) != ("example_robot_data" in spec)
    if "urdf" in spec:
        path = robot_file.parent / spec["urdf"]
        assert path.is_file()
        model = pin_model(str(path))
    else:
        model = example_robot_data.load(spec["example_robot_data"]).model
    assert len(spec["gravity"]) == 3
    assert model.existFrame(spec["task"]["frame"])
    assert len(spec["task"]["offset"]) == 3
    axes = spec["task"]["axes"]
    assert set(axes) <= set("xyz") and len(set(axes)) == len(axes)
    lock = spec.get("lock") or {}
    for name, value in lock.items():
        assert model.existJointName(name)
        assert value is None or isinstance(value, float | int)
    # fully actuated, as many free joints as task axes or more (a redundant arm, n > m)
    assert model.nv - len(lock) >= len(axes), "fewer free joints than task axes"
