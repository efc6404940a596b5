"""The Python API refuses what the YAML refuses (issue 16): a controller given the dynamic
regressor of another robot (was built, and stepped with the wrong sizes), and robot limits that
are not finite numbers > 0 passed to ``load_robot`` (were written into the plant as given)."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from safesync.control.synchronization_controller import (
    ControllerSettings,
    SynchronizationController,
)
from safesync.exceptions import InputError, RobotModelError
from safesync.model import load_robot
from safesync.model.structure import structure_difference
from safesync.settings import ControllerConfig, IclConfig

ROOT = Path(__file__).resolve().parents[1]
PLANAR = ROOT / "robots" / "planar_2dof.yaml"
UR5 = ROOT / "robots" / "ur5_3dof.yaml"


@pytest.fixture(scope="module")
def planar():
    return load_robot(PLANAR)


@pytest.fixture(scope="module")
def ur5():
    return load_robot(UR5)


def settings_for(kinematic_size: int, dynamic_size: int) -> ControllerSettings:
    controller = ControllerConfig(
        k_r=0.7, k_phi=1.3, k1=0.8, k_icl=100.0, gamma_kinematic=np.ones(kinematic_size),
        gamma_dynamic=np.ones(dynamic_size), sigma=0.05,
    )  # fmt: skip
    return ControllerSettings(
        controller=controller, icl=IclConfig(stack_size=25, window=0.2),
        bounds=np.array([0.4, 1.4]), control_period_s=0.01,
    )  # fmt: skip


# --------------------------------------------------------------------------- controller


def test_a_dynamic_regressor_of_another_robot_is_refused_naming_both(planar, ur5):
    """Every size given to match the UR5's dynamic regressor, so only the robots differ."""
    settings = settings_for(planar.kinematic.size, ur5.dynamic.size)
    with pytest.raises(
        InputError,
        match=r"dynamic: a regressor of another robot than the kinematic one \(joints "
        r"\['joint1', 'joint2'\] against \['shoulder_pan_joint', 'shoulder_lift_joint', "
        r"'elbow_joint'\]\): the kinematic regressor is of 2 joints \(joint1, joint2\) with 2 "
        r"parameters, the dynamic one of 3 joints \(shoulder_pan_joint, shoulder_lift_joint, "
        r"elbow_joint\) with 14 base parameters",
    ):
        SynchronizationController(
            planar.kinematic, ur5.dynamic, settings, planar.kinematic.zeta_true,
            ur5.dynamic.zeta_true,
        )  # fmt: skip


def test_the_same_joint_names_on_other_axes_are_another_robot(planar):
    tilted = dataclasses.replace(
        planar.structure, axis=np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])
    )
    other = dataclasses.replace(planar.dynamic, structure=tilted)
    assert structure_difference(planar.structure, tilted) == (
        "the same joints but different joint axes"
    )
    settings = settings_for(planar.kinematic.size, planar.dynamic.size)
    with pytest.raises(InputError, match=r"\(the same joints but different joint axes\)"):
        SynchronizationController(
            planar.kinematic, other, settings, planar.kinematic.zeta_true,
            planar.dynamic.zeta_true,
        )  # fmt: skip


def test_regressors_of_the_same_robot_loaded_twice_are_accepted(planar):
    again = load_robot(PLANAR)
    assert again.structure is not planar.structure
    assert structure_difference(planar.structure, again.structure) is None
    settings = settings_for(planar.kinematic.size, planar.dynamic.size)
    controller = SynchronizationController(
        planar.kinematic, again.dynamic, settings, planar.kinematic.zeta_true,
        again.dynamic.zeta_true,
    )  # fmt: skip
    assert controller.dynamic is again.dynamic


# --------------------------------------------------------------------------- robot limits


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ({"effort_limits": [-1.0, 5.0]},
         "robot.limits.effort: joint 'joint1': must be a finite number > 0, got -1.0"),
        ({"velocity_limits": [3.0, math.nan]},
         "robot.limits.velocity: joint 'joint2': must be a finite number > 0, got nan"),
        ({"velocity_limits": [math.inf, 3.0]},
         "robot.limits.velocity: joint 'joint1': must be a finite number > 0, got inf"),
        ({"effort_limits": [0.0, 5.0]},
         "robot.limits.effort: joint 'joint1': must be a finite number > 0, got 0.0"),
        ({"effort_limits": [True, 5.0]},
         "robot.limits.effort: joint 'joint1': must be a finite number > 0, got True"),
        ({"effort_limits": [1.0, 2.0, 3.0]},
         "robot.limits.effort: expected 2 values (one per joint: joint1, joint2), got 3"),
    ],
    ids=["negative effort", "nan velocity", "inf velocity", "zero effort", "bool effort",
         "three for two"],
)  # fmt: skip
def test_robot_limit_overrides_that_are_not_finite_and_positive(override, message):
    with pytest.raises(RobotModelError) as info:
        load_robot(PLANAR, **override)
    assert str(info.value) == message


def test_valid_limit_overrides_reach_the_plant():
    robot = load_robot(PLANAR, effort_limits=[12.0, 7.5], velocity_limits=np.array([2.0, 3]))
    np.testing.assert_array_equal(robot.plant.model.effortLimit, [12.0, 7.5])
    np.testing.assert_array_equal(robot.plant.model.velocityLimit, [2.0, 3.0])


def test_a_limit_override_counts_only_the_joints_left_unlocked():
    lock = {"wrist_1_joint": None, "wrist_2_joint": None, "wrist_3_joint": None,
            "elbow_joint": 0.3}  # fmt: skip
    two = {"lock": lock, "task_axes": "xy"}
    robot = load_robot(UR5, **two, effort_limits=[50.0, 40.0])
    assert robot.structure.joint_names == ("shoulder_pan_joint", "shoulder_lift_joint")
    np.testing.assert_array_equal(robot.plant.model.effortLimit, [50.0, 40.0])
    with pytest.raises(RobotModelError, match=r"joint 'shoulder_lift_joint': must be a finite "
                                              r"number > 0, got -2.0"):
        load_robot(UR5, **two, velocity_limits=[1.0, -2.0])
