"""The true plant a run integrates, from ``plant:``: Pinocchio (the default, integrated by
``plant.integrator``) or MuJoCo (:class:`~safesync.model.mujoco_plant.MujocoPlant`,
integrated by :class:`~safesync.simulation.integrators.MujocoHold`), and how the summary and
the provenance name it (``plant_engine``, ``plant_engine_version``, ``plant_effects``)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from safesync.model.mujoco_plant import MujocoPlant, mujoco_version
from safesync.model.robot_model import RobotModel
from safesync.settings import ExperimentConfig
from safesync.settings.plant_section import PlantConfig
from safesync.simulation.integrators import MujocoHold, PlantHold, ScipyHold


def build_mujoco_plant(config: ExperimentConfig, robot: RobotModel) -> MujocoPlant:
    """MuJoCo's model of the run's robot with the config's ``plant:`` effects and plant step.

    Raises:
        MissingExtraError: MuJoCo is not installed.
    """
    return MujocoPlant(robot.loaded, robot.description, config.plant, config.simulation.plant_dt)


def build_plant_hold(config: ExperimentConfig, robot: RobotModel) -> PlantHold | None:
    """What advances the plant one control period: MuJoCo's hold for ``plant.engine:
    mujoco``, ``solve_ivp`` on ``robot.plant`` for ``plant.integrator: scipy``, None for RK4
    (the closed loop then integrates ``robot.plant`` itself at ``simulation.plant_rate``).

    Raises:
        InputError: ``scipy`` on a model with continuous joints.
    """
    s = config.simulation
    if config.plant.engine == "mujoco":
        return MujocoHold(build_mujoco_plant(config, robot), s.substeps)
    if config.plant.integrator == "scipy":
        return ScipyHold(robot.plant, s.control_dt, s.rtol, s.atol)
    return None


def plant_identity(settings: PlantConfig, robot: RobotModel | None = None) -> dict[str, object]:
    """The summary's (and the provenance's) ``plant_engine`` and ``plant_engine_version``, and
    the summary's ``plant_effects``: the plant-only effects switched on, by name, and with the
    MuJoCo plant ``robot_coulomb_friction`` first when the robot has Coulomb friction of its
    own (``robot.friction.coulomb`` or the URDF's, which MuJoCo renders as dry
    ``frictionloss``, not the regressor's smooth model); ``robot`` None: no such entry."""
    version = mujoco_version() if settings.engine == "mujoco" else str(pin.__version__)
    own = (
        settings.engine == "mujoco"
        and robot is not None
        and bool(np.any(np.asarray(robot.loaded.coulomb, dtype=float) != 0.0))
    )
    return {
        "plant_engine": settings.engine,
        "plant_engine_version": version,
        "plant_effects": [*(("robot_coulomb_friction",) if own else ()), *settings.effects],
    }
