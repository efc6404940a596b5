"""Robot models: the true Pinocchio plant and the structural regressors W_j and W_y.

The names below are imported on first use (PEP 562): ``import safesync.model.structure`` (or
the settings, which need only it) does not compile the regressor kernels or load numba.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from safesync.model.dynamic_regressor import DynamicRegressor
    from safesync.model.kinematic_regressor import JacobianEstimate, KinematicRegressor
    from safesync.model.plant import RigidBodyPlant, TaskKinematics
    from safesync.model.robot_description import (
        RobotDescription,
        load_robot_file,
        resolve_robot,
    )
    from safesync.model.robot_model import RobotModel, build_robot_model, load_robot

_HOMES = {
    "DynamicRegressor": "dynamic_regressor",
    "JacobianEstimate": "kinematic_regressor",
    "KinematicRegressor": "kinematic_regressor",
    "RigidBodyPlant": "plant",
    "TaskKinematics": "plant",
    "RobotDescription": "robot_description",
    "load_robot_file": "robot_description",
    "resolve_robot": "robot_description",
    "RobotModel": "robot_model",
    "build_robot_model": "robot_model",
    "load_robot": "robot_model",
}

__all__ = [
    "DynamicRegressor",
    "JacobianEstimate",
    "KinematicRegressor",
    "RigidBodyPlant",
    "RobotDescription",
    "RobotModel",
    "TaskKinematics",
    "build_robot_model",
    "load_robot",
    "load_robot_file",
    "resolve_robot",
]


def __getattr__(name: str) -> object:
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module 'safesync.model' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"safesync.model.{home}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_HOMES])
