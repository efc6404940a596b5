"""The MuJoCo plant's own zeta_y (issue 19) and the safety layer against its saturation.

``zeta_y_true`` of a run with a payload or a mass scale is the plant's: checked against the
Pinocchio RNEA of the model with the effects applied and against MuJoCo's inverse dynamics
M(q) qddot + bias + damping of the plant itself (a second parser, a second algorithm). What W_y
has no column for is named. The supervised loop guards at the plant's torque limits and stops a
payload it cannot hold before the bound.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from safesync.experiment.runner import run_experiment
from safesync.model import load_robot
from safesync.model.mujoco_plant import MujocoPlant
from safesync.model.plant_parameters import plant_model, plant_parameters
from safesync.settings import load_experiment
from safesync.settings.plant_section import PayloadConfig, PlantConfig

EFFECTS = {  # rigid-body effects W_y can hold (the UR5's offset lies in its last link's plane)
    "planar_2dof": PlantConfig(engine="mujoco", mass_scale=1.2, payload=PayloadConfig(mass=2.0)),
    "ur5_3dof": PlantConfig(
        engine="mujoco", mass_scale=0.8, payload=PayloadConfig(mass=1.5, offset=(0.02, -0.03, 0.05))
    ),
}


def states(n: int, count: int = 5):
    rng = np.random.default_rng(7)
    for _ in range(count):
        yield rng.uniform(-2.0, 2.0, n), rng.uniform(-2.0, 2.0, n), rng.uniform(-5.0, 5.0, n)


@pytest.mark.parametrize("name", sorted(EFFECTS))
def test_plant_zeta_y_is_the_inverse_dynamics_of_rnea_and_of_mujoco(name):
    robot = load_robot(name)
    settings = EFFECTS[name]
    parameters = plant_parameters(robot, settings)
    assert parameters.unmodelled == ()
    assert np.abs(parameters.zeta_y - robot.dynamic.zeta_true).max() > 0.1  # it moved
    loaded = plant_model(robot.loaded, settings)
    model, data = loaded.model, loaded.model.createData()
    mujoco_plant = MujocoPlant(robot.loaded, robot.description, settings, 1e-3)
    for q, qdot, qddot in states(robot.dof):
        modelled = robot.dynamic.regressor(q, qdot, qdot, qddot) @ parameters.zeta_y
        rnea = pin.rnea(model, data, q, qdot, qddot) + loaded.viscous * qdot
        scale = 1.0 + np.abs(rnea).max()
        assert np.abs(modelled - rnea).max() < 1e-12 * scale
        inverse = (
            mujoco_plant.mass_matrix(q) @ qddot
            + mujoco_plant.bias_torque(q, qdot)
            + np.asarray(robot.loaded.viscous) * qdot
        )
        assert np.abs(modelled - inverse).max() < 1e-11 * scale
        urdf = robot.dynamic.regressor(q, qdot, qdot, qddot) @ robot.dynamic.zeta_true
        assert np.abs(urdf - inverse).max() > 1e-3 * scale  # the URDF's zeta_y is not the plant's


def test_what_w_y_cannot_hold_is_named_not_dropped():
    planar = load_robot("planar_2dof")
    assert plant_parameters(planar, PlantConfig()).zeta_y is planar.dynamic.zeta_true
    off_axis = PlantConfig(engine="mujoco", payload=PayloadConfig(mass=1.0, offset=(0, 0.03, 0)))
    (words,) = plant_parameters(planar, off_axis).unmodelled
    assert "no column" in words and "link2.mc_y" in words
    ur5 = load_robot("ur5_3dof")
    dry = PlantConfig(engine="mujoco", coulomb_friction=0.5, armature=0.1, torque_limits=20.0)
    unmodelled = " | ".join(plant_parameters(ur5, dry).unmodelled)
    assert "shoulder_pan_joint.armature" in unmodelled
    assert "plant.coulomb_friction: dry friction" in unmodelled
    assert "plant.torque_limits" in unmodelled


@pytest.fixture(scope="module")
def supervised_planar(tmp_path_factory):
    """Supervised MuJoCo runs of the tuned planar arm: the plant saturating at 1 N m (its start
    needs up to 1.8 N m), and a 5 kg payload (the study's) whose gravity the 50 N m URDF limits
    cannot hold."""
    base = ["plant.engine=mujoco", "safety.barrier_margin_stop=0.02", "robot.nominal.spread=0.1",
            "initial.zeta_j=nominal", "initial.zeta_y=nominal",
            "initial.zeta_y_convention=base"]  # fmt: skip
    runs = {}
    for name, extra in (
        ("saturated", ["simulation.duration=0.4", "plant.torque_limits=1.0"]),
        ("payload", ["simulation.duration=1.0", "plant.payload.mass=5.0"]),
    ):
        config = load_experiment("paper_planar2dof_tuned", [*base, *extra])
        folder = tmp_path_factory.mktemp("supervised") / name
        runs[name] = run_experiment(config, folder, plots=False)
    return runs


def test_the_guard_commands_no_more_than_the_plant_applies(supervised_planar):
    outcome = supervised_planar["saturated"]
    assert outcome.summary["torque_limits"] == [1.0, 1.0]
    assert max(outcome.summary["max_abs_tau"]) <= 1.0
    assert outcome.summary["counters"]["saturated_steps"] > 0  # the anti-windup saw it


def test_a_payload_beyond_the_actuators_is_stopped_before_the_bound(supervised_planar):
    summary = supervised_planar["payload"].summary
    assert summary["fault"]["kind"] == "BarrierMarginFault"
    assert max(summary["max_abs_ep_over_km"]) < 1.0 and summary["bounds_respected"]
    assert max(summary["max_abs_ep_over_km_after_stop"]) > 1.0  # the held arm sags past it
    assert summary["plant_unmodelled"] == []  # the point mass is in W_y's columns
    assert summary["zeta_y_true"] != load_robot("planar_2dof").dynamic.zeta_true.tolist()
