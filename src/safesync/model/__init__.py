"""Robot models: the true Pinocchio plant and the structural regressors W_j and W_y."""

from safesync.model.dynamic_regressor import DynamicRegressor
from safesync.model.kinematic_regressor import JacobianEstimate, KinematicRegressor
from safesync.model.plant import RigidBodyPlant, TaskKinematics
from safesync.model.robot_description import RobotDescription, load_robot_file, resolve_robot
from safesync.model.robot_model import RobotModel, build_robot_model, load_robot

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
