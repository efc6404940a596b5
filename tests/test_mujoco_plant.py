"""The MuJoCo plant (``plant.engine: mujoco``, issue 19) against the Pinocchio plant.

With every effect off, MuJoCo's model of the same URDF (its own parser) must have Pinocchio's
M(q), bias C(q, qdot) qdot + G(q), forward dynamics, task point and RK4 period, and the closed
loop must follow the same states; each effect must change the dynamics by what its closed form
says (armature on M's diagonal, mass scale on M and G, a payload's gravity J^T m g, viscous
damping -b qdot, saturation by clipping).
"""

from __future__ import annotations

import dataclasses
import sys

import numpy as np
import pinocchio as pin
import pytest

from safesync.exceptions import ConfigError, InputError, MissingExtraError
from safesync.experiment.runner import prepare_run, run_experiment
from safesync.model import load_robot
from safesync.model.mujoco_plant import MujocoPlant, import_mujoco
from safesync.settings import load_experiment
from safesync.settings.plant_section import PayloadConfig, PlantConfig, TableConfig
from safesync.simulation.closed_loop import run_closed_loop
from safesync.simulation.integrators import MujocoHold, PlantState, Rk4Hold

ROBOTS = ("planar_2dof", "spatial_3dof", "ur5_3dof", "ur5_6dof", "panda_7dof")
SCENARIOS = {  # a shipped scenario per shipped robot (the 6/7-joint arms with every joint)
    "planar_2dof": "paper_planar2dof_tuned",
    "spatial_3dof": "spatial_3dof_lissajous",
    "ur5_3dof": "ur5_3dof",
    "ur5_6dof": "ur5_6dof",
    "panda_7dof": "panda_7dof",
}
MUJOCO = PlantConfig(engine="mujoco")
STEP_S = 1e-3


@pytest.fixture(scope="module", params=ROBOTS)
def pair(request):
    """(robot, its MuJoCo plant with every effect off)."""
    robot = load_robot(request.param)
    return robot, MujocoPlant(robot.loaded, robot.description, MUJOCO, STEP_S)


def states(n: int, count: int = 6, seed: int = 0):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        yield rng.uniform(-2.0, 2.0, n), rng.uniform(-2.0, 2.0, n), rng.uniform(-8.0, 8.0, n)


def test_dynamics_agree_with_pinocchio(pair):
    robot, mujoco_plant = pair
    plant = robot.plant
    for q, qdot, tau in states(plant.nv):
        scale = 1.0 + np.abs(plant.mass_matrix(q)).max()
        assert np.abs(mujoco_plant.mass_matrix(q) - plant.mass_matrix(q)).max() < 1e-12 * scale
        bias = pin.rnea(plant.model, plant.data, q, qdot, np.zeros(plant.nv))
        tolerance = 1e-11 * (1 + abs(bias).max())
        assert np.abs(mujoco_plant.bias_torque(q, qdot) - bias).max() < tolerance
        # forward dynamics with the robot's own viscous damping (URDF <dynamics>) on both sides
        qddot = plant.forward_dynamics(q, qdot, tau)
        got = mujoco_plant.forward_dynamics(q, qdot, tau)
        assert np.abs(got - qddot).max() < 1e-10 * (1 + np.abs(qddot).max())
        assert np.abs(mujoco_plant.task_position(q) - plant.task_position(q)).max() < 1e-13


def test_rk4_period_agrees_with_safesyncs(pair):
    robot, mujoco_plant = pair
    plant = robot.plant
    hold, mujoco_hold = Rk4Hold(plant, STEP_S, 10), MujocoHold(mujoco_plant, 10)
    for q, qdot, tau in states(plant.nv, count=3, seed=1):
        expected = hold(PlantState(q, qdot), tau)
        got = mujoco_hold(PlantState(q, qdot), tau)
        assert np.abs(got.q - expected.q).max() < 1e-12
        assert np.abs(got.v - expected.v).max() < 1e-11


@pytest.mark.parametrize("robot_name", ROBOTS)
def test_closed_loop_states_agree(robot_name):
    """A shipped scenario of each robot, 1 s: the MuJoCo run's q, qdot within 1e-9 of
    Pinocchio's, and its torques too (the controller saw the same states)."""
    runs = {}
    for engine in ("pinocchio", "mujoco"):
        config = load_experiment(
            SCENARIOS[robot_name], ["simulation.duration=1.0", f"plant.engine={engine}"]
        )
        _, parts, loop = prepare_run(config, plots=False)
        assert (parts.plant_hold is None) == (engine == "pinocchio")
        runs[engine] = run_closed_loop(
            parts.robot.plant, loop, parts.human, parts.initial_state, parts.simulation,
            plant_hold=parts.plant_hold,
        ).series  # fmt: skip
    a, b = runs["pinocchio"], runs["mujoco"]
    ticks = round(1.0 * config.simulation.control_rate) + 1  # 1 s at the control rate
    assert a["q"].shape == b["q"].shape and a["q"].shape[0] == ticks
    assert np.abs(a["q"] - b["q"]).max() < 1e-9
    assert np.abs(a["qdot"] - b["qdot"]).max() < 1e-9
    assert np.abs(a["tau"] - b["tau"]).max() < 1e-6 * (1 + np.abs(a["tau"]).max())


def test_locked_joint_at_an_angle_is_fixed_there():
    """The UR5 with wrist_1 locked at 0.4 rad, not at neutral: MuJoCo's fixed joint carries the
    rotation (the wrist's mass moves, so M and G change with the lock angle)."""
    lock = {"wrist_1_joint": 0.4, "wrist_2_joint": -0.3, "wrist_3_joint": None}
    robot = load_robot("ur5", task_frame="tool0", task_axes="xyz", lock=lock,
                       gravity=(0.0, 0.0, -9.81))  # fmt: skip
    mujoco_plant = MujocoPlant(robot.loaded, robot.description, MUJOCO, STEP_S)
    neutral = load_robot("ur5_3dof")
    for q, _, _ in states(3, count=3):
        assert np.abs(mujoco_plant.task_position(q) - robot.plant.task_position(q)).max() < 1e-13
        assert np.abs(mujoco_plant.mass_matrix(q) - robot.plant.mass_matrix(q)).max() < 1e-12
        gravity = robot.plant.gravity_torque(q)
        assert np.abs(mujoco_plant.bias_torque(q, np.zeros(3)) - gravity).max() < 1e-11
        assert np.abs(gravity - neutral.plant.gravity_torque(q)).max() > 1e-3  # the lock counts


# ----------------------------------------------------------------------------- effects


def effect_plant(robot, **changes) -> MujocoPlant:
    return MujocoPlant(robot.loaded, robot.description, PlantConfig(engine="mujoco", **changes),
                       STEP_S)  # fmt: skip


@pytest.fixture(scope="module")
def ur5():
    robot = load_robot("ur5_3dof")
    return robot, MujocoPlant(robot.loaded, robot.description, MUJOCO, STEP_S)


def test_armature_adds_to_the_diagonal_of_m(ur5):
    robot, plain = ur5
    plant = effect_plant(robot, armature=(0.1, 0.2, 0.3))
    for q, _, _ in states(3, count=3):
        added = plant.mass_matrix(q) - plain.mass_matrix(q)
        assert np.abs(added - np.diag([0.1, 0.2, 0.3])).max() < 1e-12


def test_mass_scale_scales_m_and_gravity(ur5):
    robot, plain = ur5
    plant = effect_plant(robot, mass_scale=1.1)
    for q, qdot, _ in states(3, count=3):
        assert np.abs(plant.mass_matrix(q) - 1.1 * plain.mass_matrix(q)).max() < 1e-12
        expected = 1.1 * plain.bias_torque(q, qdot)
        assert np.abs(plant.bias_torque(q, qdot) - expected).max() < 1e-11


def test_payload_adds_its_gravity_and_inertia(ur5):
    """A point mass m at the task point: G gains -J_p^T m g and M gains m J_p^T J_p."""
    robot, plain = ur5
    mass = 2.0
    plant = effect_plant(robot, payload=PayloadConfig(mass=mass))
    g = robot.gravity
    for q, _, _ in states(3, count=3):
        jacobian = robot.plant.task_kinematics(q).jacobian  # xyz: the full linear Jacobian
        gravity = plant.bias_torque(q, np.zeros(3)) - plain.bias_torque(q, np.zeros(3))
        assert np.abs(gravity - (-jacobian.T @ (mass * g))).max() < 1e-11
        inertia = plant.mass_matrix(q) - plain.mass_matrix(q)
        assert np.abs(inertia - mass * jacobian.T @ jacobian).max() < 1e-11


def test_joint_damping_is_viscous(ur5):
    robot, plain = ur5
    damping = np.array([0.5, 1.0, 2.0])
    plant = effect_plant(robot, joint_damping=tuple(damping))
    for q, qdot, tau in states(3, count=3):
        # M qddot = tau - b qdot - bias: the same as the plain plant with tau - b qdot
        expected = plain.forward_dynamics(q, qdot, tau - damping * qdot)
        assert np.abs(plant.forward_dynamics(q, qdot, tau) - expected).max() < 1e-10


def test_torque_limits_clip_the_applied_torque(ur5):
    robot, plain = ur5
    plant = effect_plant(robot, torque_limits=5.0)
    clipped = 0
    for q, qdot, tau in states(3, count=6):
        expected = plain.forward_dynamics(q, qdot, np.clip(tau, -5.0, 5.0))
        assert np.abs(plant.forward_dynamics(q, qdot, tau) - expected).max() < 1e-12
        clipped += int(np.sum(np.abs(tau) > 5.0))
    assert clipped >= 3  # the clip was exercised


def test_dry_friction_resists_at_rest_where_smooth_friction_does_not(ur5):
    """At rest with gravity compensated and 0.3 N m more on each joint: frictionloss 0.5 N m
    resists (smooth friction f_c tanh(0 / epsilon) is 0 at rest, the free plant's motion). MuJoCo's
    dry friction is a soft constraint (default solimp 0.9-0.95): it leaves a residual
    acceleration of about a fifth of the free one, not zero."""
    robot, plain = ur5
    plant = effect_plant(robot, coulomb_friction=0.5)
    q = np.array([0.3, -1.0, 1.2])
    tau = robot.plant.gravity_torque(q) + 0.3
    free = plain.forward_dynamics(q, np.zeros(3), tau)
    held = plant.forward_dynamics(q, np.zeros(3), tau)
    assert np.linalg.norm(free) > 0.3
    assert np.linalg.norm(held) < 0.3 * np.linalg.norm(free)


def test_table_stops_the_task_point():
    """The planar arm falling under gravity (gravity -y) from horizontal: with a table at
    y = -0.5 m the task point's sphere stops on it and rests there (MuJoCo's contact is soft: the
    impact at about 4 m/s sinks it 2 cm into the plane for a moment), without one the tool swings
    through."""
    robot = load_robot("planar_2dof")
    radius = 0.01
    heights = {}
    for table in (None, TableConfig(height=-0.5, radius=radius)):  # normal +y: plane y = -0.5
        plant = effect_plant(robot, table=table)
        q, qdot = np.array([0.0, 0.0]), np.zeros(2)
        path = []
        for _ in range(100):  # 1 s in 10 ms periods, no torque
            q, qdot = plant.step(q, qdot, np.zeros(2), 10)
            path.append(float(plant.task_position(q)[1]))
        heights[table is None] = (min(path), path[-1])
    assert heights[True][0] < -1.5  # no table: down to y = -(l1 + l2) = -2 m
    lowest, final = heights[False]
    assert lowest > -0.5 - 0.03
    assert -0.5 < final < -0.5 + radius + 0.002  # resting on the plane


# ----------------------------------------------------------------------------- refusals


def test_effects_need_the_mujoco_engine():
    with pytest.raises(ConfigError, match=r"plant\.armature.*needs plant\.engine: mujoco"):
        load_experiment("ur5_3dof", ["plant.armature=0.1"])
    with pytest.raises(ConfigError, match=r"plant\.integrator.*'euler' integrates the mujoco"):
        load_experiment("ur5_3dof", ["plant.integrator=euler"])
    with pytest.raises(ConfigError, match=r"plant\.integrator.*'scipy' integrates the pinocchio"):
        load_experiment("ur5_3dof", ["plant.engine=mujoco", "plant.integrator=scipy"])
    with pytest.raises(ConfigError, match=r"engine=bullet: must be one of pinocchio, mujoco"):
        load_experiment("ur5_3dof", ["plant.engine=bullet"])


def test_per_joint_effect_of_the_wrong_length_is_refused(ur5):
    robot, _ = ur5
    with pytest.raises(InputError, match=r"plant\.armature: expected one number or 3 .*got 2"):
        effect_plant(robot, armature=(0.1, 0.2))


def test_missing_mujoco_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", None)  # `import mujoco` raises ImportError
    with pytest.raises(MissingExtraError, match=r"pip install 'safesync\[mujoco\]'"):
        import_mujoco()


def test_effects_are_named_in_order():
    plant = PlantConfig(engine="mujoco", coulomb_friction=0.5, payload=PayloadConfig(mass=1.0),
                        mass_scale=1.0, torque_limits=None)  # fmt: skip
    assert plant.effects == ("coulomb_friction", "payload")
    assert dataclasses.replace(plant, mass_scale=0.9).effects == (
        "coulomb_friction", "payload", "mass_scale"
    )
    assert MUJOCO.effects == ()


# ----------------------------------------------------------------------------- runs


@pytest.fixture(scope="module")
def ur5_runs(tmp_path_factory):
    """The done-when runs of issue 19 (30 s each): the UR5 on the MuJoCo plant friction-free,
    and with robot.friction.coulomb 0.5 N m per joint (dry frictionloss in the plant, smooth
    Coulomb columns in the controller), both from robot.nominal's estimates."""
    nominal = ["robot.nominal.spread=0.1", "initial.zeta_j=nominal", "initial.zeta_y=nominal",
               "plant.engine=mujoco"]  # fmt: skip
    runs = {}
    for name, extra in (("free", []), ("coulomb", ["robot.friction.coulomb=[0.5, 0.5, 0.5]"])):
        config = load_experiment("ur5_3dof", [*nominal, *extra])
        folder = tmp_path_factory.mktemp("runs") / name
        runs[name] = run_experiment(config, folder, overwrite=False, plots=False).summary
        runs[f"{name}_folder"] = folder
    return runs


def test_ur5_with_dry_friction_keeps_its_bounds_and_tracks(ur5_runs):
    free, coulomb = ur5_runs["free"], ur5_runs["coulomb"]
    for summary in (free, coulomb):
        assert summary["completed"] and summary["bounds_respected"]
        assert max(summary["max_abs_ep_over_km"]) < 1.0
    assert coulomb["rms_epT_last10s"] < 2.0 * free["rms_epT_last10s"]
    assert coulomb["rms_epT_last10s"] != free["rms_epT_last10s"]  # the friction did act


def test_summary_and_provenance_name_the_engine(ur5_runs):
    import mujoco

    summary = ur5_runs["free"]
    assert summary["plant_engine"] == "mujoco"
    assert summary["plant_engine_version"] == mujoco.__version__
    assert summary["plant_effects"] == []
    provenance = summary["provenance"]
    assert (provenance["plant_engine"], provenance["plant_engine_version"]) == (
        "mujoco", mujoco.__version__
    )


def test_the_robots_own_dry_friction_is_named_in_the_summary(ur5_runs):
    free, coulomb = ur5_runs["free"], ur5_runs["coulomb"]
    assert (free["plant_effects"], free["plant_unmodelled"]) == ([], [])
    assert coulomb["plant_effects"] == ["robot_coulomb_friction"]
    (words,) = coulomb["plant_unmodelled"]
    assert "robot.friction.coulomb is dry friction in the plant" in words


def test_the_animation_caption_names_the_plant_engine(ur5_runs):
    from safesync.visualization.figure_animation import build_figure
    from safesync.visualization.replay import load_replay

    replay = load_replay(ur5_runs["free_folder"], frame_rate=2.0, end_s=1.0)
    assert replay.plant_engine == "mujoco"
    assert build_figure(replay).caption.text_of(0).startswith("ur5_3dof (mujoco plant)   T = ")


def test_a_sweep_over_plant_effects_runs_on_the_process_pool_and_dask(tmp_path):
    """A grid over plant.coulomb_friction and plant.payload.mass: never batched (MuJoCo steps run
    by run), so the default engine with two workers makes every run on its process pool, and
    its rows equal the serial engine's; the Dask engine (a LocalCluster of one worker, as
    ``tests/test_sweep_dask.py`` starts it) gives the same rows."""
    import pandas as pd

    from safesync.sweep import SweepSpec, run_sweep
    from safesync.sweep.batching import batch_key

    grid = {"grid": {"plant.coulomb_friction": [0.0, 0.5], "plant.payload.mass": [0.0, 1.0]}}
    spec = SweepSpec.from_file(
        "paper_planar2dof_tuned", ["simulation.duration=0.3", "plant.engine=mujoco"], grid
    )
    assert all(batch_key(point.config) is None for point in spec.points)
    serial = run_sweep(spec, tmp_path / "serial", engine="serial", figures=False)
    pooled = run_sweep(spec, tmp_path / "pool", workers=2, figures=False, series=False)
    columns = [c for c in serial.table.columns if c not in {"wall_s", "realtime_factor",
                                                            "run_wall_s"}]  # fmt: skip
    pd.testing.assert_frame_equal(pooled.table[columns], serial.table[columns])
    assert pooled.failed == 0 and len(pooled.table) == 4
    assert set(pooled.table["plant_engine"]) == {"mujoco"}
    assert pooled.table["rms_epT_last10s"].nunique() == 4  # four different plants
    dasked = run_sweep(spec, tmp_path / "dask", scheduler="local", workers=1, figures=False,
                       series=False)  # fmt: skip
    pd.testing.assert_frame_equal(dasked.table[columns], pooled.table[columns])
    assert dasked.failed == 0


def test_check_warns_of_plant_effects_the_design_does_not_see(capsys):
    """``safesync check``: dry friction above the torque margin over gravity, a torque limit
    below gravity plus friction, and dry friction the regressor has no column for; none of them
    for the MuJoCo plant with every effect off."""
    from safesync.cli.app import main

    base = ["check", "ur5_3dof", "--set", "plant.engine=mujoco"]
    main(base)
    assert "plant" not in "".join(
        line for line in capsys.readouterr().out.splitlines() if "WARN" in line
    )
    main([*base, "--set", "plant.coulomb_friction=[0.5, 60, 0.5]",
          "--set", "plant.torque_limits=20"])  # fmt: skip
    warnings = [line for line in capsys.readouterr().out.splitlines() if "WARN" in line]
    assert any("exceeds the torque margin over gravity" in w and "shoulder_lift_joint" in w
               and "set plant.coulomb_friction" in w for w in warnings)  # fmt: skip
    assert any("below gravity plus dry friction" in w and "set plant.torque_limits" in w
               for w in warnings)  # fmt: skip
    assert any("no column for" in w and "robot.friction.coulomb" in w for w in warnings)
