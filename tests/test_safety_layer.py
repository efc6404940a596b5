"""The safety layer in closed loop: stress scenarios built to leave the workspace end with a
stop whose margin is still positive and whose joint speeds stay within the URDF limits; the
ideal loop applies the effort limits unless told not to."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from safesync.exceptions import InputError
from safesync.experiment.runner import run_experiment
from safesync.settings import load_experiment

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"
# Hand paths that leave the workspace on the far side of their cycle (the start is reachable).
LEAVING = {
    "ur5_3dof": [
        "human.amplitude=[0.5, 0.1, 0.08]",
        "human.phase=[3.14159, -1.5708, 0.0]",
        "initial.p=[-0.04, 0.3, 0.28]",
    ],
    "spatial_3dof_lissajous": [
        "human.amplitude=[0.35, 0.12, 0.08]",
        "human.phase=[3.14159, -1.5708, 0.0]",
        "initial.p=[0.16, 0.15, 0.48]",
    ],
}


# The stress runs, each a config `safesync check` accepts. The spatial arm's own k_r = 5 is
# 4 times its sampled-data limit (check exits 1): it chattered at the Nyquist rate from 0.31 s
# and its stop time was chaotic (1e-8 m on initial.p moved it from 3.5 s to 0.8 s); k_r: auto
# with a +-10 % nominal model is inside the limit and its run is not chaotic.
STRESS = {
    "ur5_3dof": [*LEAVING["ur5_3dof"], "simulation.duration=8.0"],
    "spatial_3dof_lissajous": [
        *LEAVING["spatial_3dof_lissajous"],
        "robot.nominal={spread: 0.1, seed: 1}",
        "controller.k_r=auto",
        "simulation.duration=5.0",
    ],
}


def _stress(tmp_path: Path, name: str, *extra: str) -> dict:
    overrides = [*STRESS[name], "safety={}", *extra]
    config = load_experiment(CONFIGS / f"{name}.yaml", overrides)
    return run_experiment(config, tmp_path / name, plots=False).summary


def _assert_stopped_inside_the_bound_and_the_velocity_limits(s: dict) -> None:
    assert not s["completed"] and s["fault"]["kind"] in ("JointSpeedFault", "BarrierMarginFault")
    assert s["min_barrier_margin"] > 0.0
    assert max(s["max_abs_ep_over_km"]) < 1.0
    assert s["max_joint_speed_over_limit"] <= 1.0


@pytest.mark.parametrize("name", sorted(STRESS))
def test_the_stress_runs_are_configs_the_preflight_accepts(capsys, name):
    from safesync.cli.app import main

    capsys.readouterr()
    status = main(["check", str(CONFIGS / f"{name}.yaml"), "--json", "--rate", "5",
                   *(f"--set={o}" for o in [*STRESS[name], "safety={}"])])  # fmt: skip
    report = json.loads(capsys.readouterr().out)
    assert status == 0 and not report["diverges"], report["findings"]


@pytest.mark.parametrize("name", sorted(STRESS))
def test_a_run_leaving_the_workspace_stops_inside_the_bound_and_the_velocity_limits(tmp_path, name):
    _assert_stopped_inside_the_bound_and_the_velocity_limits(_stress(tmp_path, name))


START = {"ur5_3dof": [-0.04, 0.3, 0.28], "spatial_3dof_lissajous": [0.16, 0.15, 0.48]}


@pytest.mark.parametrize("name", sorted(STRESS))
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_the_stress_verdict_holds_for_tiny_changes_of_the_start(tmp_path, name, seed):
    """Not one bit pattern: the start moved by up to 1 um per axis (seeded) stops the same way.
    The spatial arm stops on joint 3's growing alternation after the near-singular arc, at the
    same tick. The UR5 takes one of two branches (stop at 6.05 s or 6.33 s; seeds 2 and 3 take
    the second, where the elbow ran into the stop at 107 rad/s^2 and, before the stop's ramp
    was predicted, reached 1.35 of its limit)."""
    start = np.array(START[name]) + np.random.default_rng(seed).uniform(-1e-6, 1e-6, 3)
    s = _stress(tmp_path, name, f"initial.p={start.tolist()}")
    _assert_stopped_inside_the_bound_and_the_velocity_limits(s)
    assert s["fault"]["kind"] == "JointSpeedFault"
    if name == "spatial_3dof_lissajous":
        assert "'joint3'" in s["fault"]["reason"]
        assert s["fault"]["time_s"] == pytest.approx(4.04)


def test_the_fixed_stop_of_before_exceeds_the_velocity_limits_on_the_same_run(tmp_path):
    """The comparison the layer is for: the fixed stop (stop_kp 50, stop_kd 3, current margin,
    no brake) lets the UR5 reach several times its velocity limits on the same scenario."""
    s = _stress(tmp_path, "ur5_3dof", "safety.stop_law=fixed")
    assert s["max_joint_speed_over_limit"] > 2.0


def test_ideal_loop_applies_the_effort_limits_unless_turned_off(tmp_path):
    base = ["simulation.duration=1.0", "robot.limits={effort: [2.0, 2.0]}"]
    limited = run_experiment(
        load_experiment(CONFIGS / "planar_2dof_ellipse.yaml", base), tmp_path / "a", plots=False
    )
    assert np.max(np.abs(limited.result.series["tau"])) <= 2.0 + 1e-12
    free = run_experiment(
        load_experiment(
            CONFIGS / "planar_2dof_ellipse.yaml", [*base, "simulation.torque_limits=none"]
        ),
        tmp_path / "b",
        plots=False,
    )
    assert np.max(np.abs(free.result.series["tau"])) > 2.0


def test_zero_effort_limits_are_an_error_that_names_the_way_out(tmp_path):
    config = load_experiment(
        CONFIGS / "planar_2dof_ellipse.yaml",
        [
            "simulation.duration=0.5",
            "robot.file=double_pendulum",
            "robot.task_axes=yz",
            "robot.task_offset=[0, 0, 0.2]",
            "human.center=[0.0, 0.15]",
            "human.semi_axes=[0.02, 0.02]",
            "initial.p=[0.02, 0.15]",
            "bounds.k_m=[0.1, 0.1]",
            "initial.zeta_j=0.1",
            "initial.zeta_y=0",
            "initial.zeta_y_convention=base",
        ],
    )
    with pytest.raises(InputError, match=r"simulation.torque_limits.*robot.limits.effort"):
        run_experiment(config, tmp_path / "dp", plots=False)


def test_a_stop_from_speed_with_a_nominal_model_acts_before_the_limits_with_the_nominal_gains():
    """UR5 leaving its workspace, with a +-10 % nominal model: the supervisor stops on the
    elbow's predicted speed. Checked from the recorded series and Pinocchio's CRBA on the
    nominal and the true model, not from the supervisor's own numbers:

    * the prediction qdot + h a + sign(a) max(0, a_c^2 / (2 J) - |a| dt), a = (qdot - qdot_2)
      / (2 dt), h = 2 dt, a_c the larger of a and the last period's rate (the rate-limited
      stop's ramp), restated here, crosses 0.9 v_max first at the stop tick, where the measured
      speed is still below 0.9 v_max; J = R / m_i, m_i (the largest along the path) no smaller
      than the nominal CRBA diagonal at the start;
    * no joint ever exceeds its velocity limit, the stop included;
    * at the stop the margin k_m - |e_pT| is positive and the true error is inside its bounds;
    * the stop's gains are omega^2 and 2 omega times the *nominal* inertia's diagonal at q_stop
      (not the plant's), omega the stated bandwidth;
    * the elbow comes to rest without swinging back past q_stop, within the designed excursion.
    """
    import pinocchio as pin

    from safesync.assembly.assembly import assemble, build_supervised_loop
    from safesync.safety.stop_law_design import STOP_EXCURSION_RAD
    from safesync.simulation.closed_loop import run_closed_loop

    overrides = [*LEAVING["ur5_3dof"], "safety={}", "simulation.duration=8.0",
                 "robot.nominal={spread: 0.1, seed: 3}"]  # fmt: skip
    config = load_experiment(CONFIGS / "ur5_3dof.yaml", overrides)
    parts = assemble(config)
    loop = build_supervised_loop(config, parts)
    result = run_closed_loop(
        parts.robot.plant, loop, parts.human, parts.initial_state, parts.simulation
    )
    supervisor = loop.supervisor
    (fault,) = supervisor.faults
    assert fault.kind == "JointSpeedFault" and "'elbow_joint'" in fault.reason
    s = result.series
    t, qdot, mode = s["t"], s["qdot"], s["mode"]
    stop = int(np.argmax(mode == 2))
    assert t[stop] == pytest.approx(fault.time_s) and np.all(mode[:stop] == 0)
    vmax = np.asarray(parts.robot.plant.model.velocityLimit)
    dt = config.simulation.control_dt

    jerk = supervisor.checks.parameters.stop_jerk

    def predicted_over(row):
        now = qdot[row]
        rate = (now - qdot[row - 2]) / (2 * dt) if row >= 2 else 0.0 * now
        latest = (now - qdot[row - 1]) / dt if row >= 2 else 0.0 * now
        cancelled = np.where((latest * rate > 0) & (np.abs(latest) > np.abs(rate)), latest, rate)
        ramp = np.maximum(0.0, cancelled**2 / (2 * jerk) - np.abs(rate) * dt)
        ahead = now + 2 * dt * rate + np.sign(rate) * ramp
        return np.abs(np.where(np.abs(ahead) > np.abs(now), ahead, now)) / (0.9 * vmax)

    assert all(np.all(predicted_over(k) <= 1.0) for k in range(stop))
    assert predicted_over(stop)[2] > 1.0
    assert np.all(np.abs(qdot[stop]) < 0.9 * vmax)
    assert np.max(np.abs(qdot) / vmax) <= 1.0

    bounds = np.asarray(config.bounds.k_m)
    margin = np.min(bounds - np.abs(s["e_pT"][:stop]))
    assert margin > 0.1  # m: measured 0.159
    assert np.max(np.abs(s["e_p"][:stop]) / bounds) < 1.0

    q_stop = supervisor.q_stop
    omega = min(0.2 / dt, max(2.0, np.max(vmax) / (np.e * STOP_EXCURSION_RAD)))
    nominal = parts.nominal.plant.model
    m_nominal = np.diag(pin.crba(nominal, nominal.createData(), q_stop))
    true = parts.robot.plant.model
    m_true = np.diag(pin.crba(true, true.createData(), q_stop))
    np.testing.assert_allclose(supervisor.stop_kp, omega**2 * m_nominal, rtol=1e-9)
    np.testing.assert_allclose(supervisor.stop_kd, 2 * omega * m_nominal, rtol=1e-9)
    assert np.all(np.abs(m_nominal / m_true - 1) > 0.01)  # the nominal model, not the plant
    m_start = np.diag(pin.crba(nominal, nominal.createData(), parts.initial_state.q))
    assert np.all(1000.0 / jerk >= m_start * (1 - 1e-12))

    elbow = s["q"][stop:, 2] - q_stop[2]
    assert np.min(np.sign(qdot[stop, 2]) * elbow) >= 0.0
    assert np.max(np.abs(elbow)) < STOP_EXCURSION_RAD
    assert np.all(np.abs(qdot[-1]) < 0.01)


def test_a_stop_without_a_gravity_estimate_holds_on_the_nominal_gravity():
    """UR5 with zeta_y(0) = 0 (no gravity estimate) and 0.4 rad/s velocity limits: it falls at
    the start and stops at 0.02 s on the shoulder's predicted speed. The stop's feed-forward is
    the nominal gravity (here the URDF's): once the rate-limited torque has reached it, every
    joint is within its limit and the arm holds near q_stop; with the controller's estimate
    instead (the stop before), the brake and the stop's damping give way to the unmodelled
    gravity and the arm slides on at about 1.5 times its limit. (The fall before the torque
    reaches gravity, 1.45 v_max at 0.05 s, is not prevented: docs/reliability.md.)"""
    import dataclasses

    from safesync.assembly.assembly import assemble, build_supervised_loop
    from safesync.simulation.closed_loop import run_closed_loop

    overrides = ["safety={}", "simulation.duration=1.5", "robot.limits={velocity: [0.4, 0.4, 0.4]}"]
    outcomes = {}
    for feed_forward in ("nominal", "estimate"):
        config = load_experiment(CONFIGS / "ur5_3dof.yaml", overrides)
        parts = assemble(config)
        loop = build_supervised_loop(config, parts)
        supervisor = loop.supervisor
        if feed_forward == "estimate":
            supervisor.joint_safety = dataclasses.replace(
                supervisor.joint_safety, gravity_torque=None
            )
        s = run_closed_loop(
            parts.robot.plant, loop, parts.human, parts.initial_state, parts.simulation
        ).series
        (fault,) = supervisor.faults
        assert fault.kind == "JointSpeedFault" and fault.time_s == pytest.approx(0.02)
        held = s["t"] > 0.15  # the torque has come to the gravity torque by then
        outcomes[feed_forward] = (
            np.max(np.abs(s["qdot"][held])) / 0.4,
            np.max(np.abs(s["q"][-1] - supervisor.q_stop)),
        )
    speed, excursion = outcomes["nominal"]
    assert speed <= 1.0 and excursion < 0.1  # measured 0.55 v_max, 0.05 rad
    speed, excursion = outcomes["estimate"]
    assert speed > 1.3 and excursion > 0.5  # measured 1.49 v_max, 0.79 rad
