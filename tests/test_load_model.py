"""load_robot accepts a pinocchio.Model built in code (for Pinocchio users)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from safesync.exceptions import RobotModelError
from safesync.model import load_robot

ROOT = Path(__file__).resolve().parents[1]


def two_link(l1: float, l2: float, m1: float, m2: float) -> pin.Model:
    """A planar 2-link arm about z, thin rods, a 'tool' frame at the tip, built in code."""
    model = pin.Model()
    model.name = "two_link"
    placement = pin.SE3.Identity()
    parent = frame = 0
    for k, (length, mass, offset) in enumerate(((l1, m1, 0.0), (l2, m2, l1)), start=1):
        placement = pin.SE3(np.eye(3), np.array([offset, 0.0, 0.0]))
        joint = model.addJoint(parent, pin.JointModelRZ(), placement, f"joint{k}")
        inertia = pin.Inertia(mass, np.array([length / 2, 0, 0]),
                              np.diag([1e-5, mass * length**2 / 12, mass * length**2 / 12]))
        model.appendBodyToJoint(joint, inertia, pin.SE3.Identity())
        joint_frame = model.addJointFrame(joint, frame if k > 1 else 0)
        frame = model.addBodyFrame(f"link{k}", joint, pin.SE3.Identity(), joint_frame)
        parent = joint
    model.addFrame(pin.Frame("tool", parent, frame, pin.SE3(np.eye(3), np.array([l2, 0, 0])),
                             pin.FrameType.OP_FRAME))
    model.damping[:] = [0.05, 0.07]
    return model


def test_a_model_built_in_code_gives_the_closed_form_kinematic_parameters():
    model = two_link(0.5, 0.7, 1.0, 0.6)
    robot = load_robot(model, task_frame="tool", task_axes="xy", gravity=(0, -9.81, 0))
    assert robot.dof == 2
    np.testing.assert_allclose(robot.kinematic.zeta_true, [0.5, 0.7], atol=1e-12)
    np.testing.assert_allclose(robot.plant.friction.viscous, [0.05, 0.07])
    assert model.nframes == two_link(0.5, 0.7, 1.0, 0.6).nframes  # the caller's model unchanged


def test_a_model_from_the_urdf_equals_loading_the_urdf():
    urdf = ROOT / "robots" / "planar_2dof.urdf"
    from_file = load_robot(urdf, task_frame="tool", task_axes="xy", gravity=(0, -9.81, 0))
    model = pin.buildModelFromUrdf(str(urdf))
    model.damping[:] = from_file.plant.friction.viscous  # URDF <dynamics> read by safesync
    from_model = load_robot(model, task_frame="tool", task_axes="xy", gravity=(0, -9.81, 0))
    np.testing.assert_allclose(from_model.kinematic.zeta_true, from_file.kinematic.zeta_true)
    np.testing.assert_allclose(from_model.dynamic.zeta_true, from_file.dynamic.zeta_true,
                               atol=1e-12)
    assert from_model.dynamic.names == from_file.dynamic.names


def test_a_model_with_the_wrong_task_dimension_is_refused_clearly():
    with pytest.raises(RobotModelError, match="pinocchio.Model two_link"):
        load_robot(two_link(0.5, 0.7, 1.0, 0.6), task_frame="tool", task_axes="xyz")
