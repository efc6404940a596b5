"""The safety layer's mathematics: predicted margin, velocity brake, critically damped stop, each
against a direct simulation or a closed form (not against its own formula)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from safesync.exceptions import InputError
from safesync.results.summary import summarize
from safesync.safety.margin_prediction import predicted_relative_margin, relative_margin
from safesync.safety.stop_law_design import critically_damped_stop, stop_bandwidth
from safesync.safety.velocity_guard import brake_gains, velocity_brake


@settings(max_examples=50, deadline=None)
@given(
    e0=st.floats(-0.3, 0.3),
    rate=st.floats(-2.0, 2.0),
    periods=st.integers(1, 5),
)
def test_predicted_margin_is_exact_for_linear_motion(e0, rate, periods):
    dt, bounds = 0.01, np.array([0.4])
    e_prev, e_now = np.array([e0]), np.array([e0 + rate * dt])
    horizon = periods * dt
    expected = min(1 - abs(e_now[0]) / 0.4, 1 - abs(e0 + rate * (dt + horizon)) / 0.4)
    got = predicted_relative_margin(e_now, e_prev, bounds, dt, horizon)
    assert got == pytest.approx(expected, abs=1e-12)
    assert got <= relative_margin(e_now, bounds) + 1e-15


def test_predicted_margin_without_history_is_the_current_one():
    e = np.array([0.1, -0.3])
    bounds = np.array([0.4, 0.4])
    assert predicted_relative_margin(e, None, bounds, 0.01, 0.05) == pytest.approx(0.25)


def _zoh_joint(m, tau_fn, v0, steps, dt, substeps=20):
    """m qddot = tau(q, v) with tau held over each control period (exact sub-stepping)."""
    q, v = 0.0, v0
    trace = []
    h = dt / substeps
    for _ in range(steps):
        tau = tau_fn(q, v)
        for _ in range(substeps):
            v += h * tau / m
            q += h * v
        trace.append((q, v))
    return np.array(trace)


@settings(max_examples=20, deadline=None)
@given(m=st.floats(1e-4, 10.0), push=st.floats(0.1, 5.0))
def test_velocity_brake_settles_at_threshold_plus_push_over_gain(m, push):
    dt, vmax = 0.01, 1.0
    gains = brake_gains(np.array([m]), dt)
    push_torque = push * m / dt * 0.1  # drives the joint past its limit within ~10 periods

    def tau(q, v):
        return velocity_brake(np.array([push_torque]), np.array([v]), np.array([vmax]), gains)[0]

    trace = _zoh_joint(m, tau, 0.0, 400, dt)
    # Steady state: the push balanced by the brake, v_c + push / d; the ZOH loop converges.
    steady = 0.8 * vmax + push_torque / gains[0]
    assert abs(trace[-1, 1] - steady) < 1e-6 * max(1.0, steady)
    assert np.max(trace[:, 1]) <= steady * (1 + 1e-9)


def test_velocity_brake_leaves_slow_joints_and_unlimited_joints_alone():
    tau = np.array([1.0, 2.0, 3.0])
    out = velocity_brake(
        tau, np.array([0.5, 5.0, 50.0]), np.array([1.0, 0.0, np.inf]), np.array([10.0, 10.0, 10.0])
    )
    np.testing.assert_array_equal(out, tau)


@settings(max_examples=20, deadline=None)
@given(m=st.floats(1e-4, 10.0), v0=st.floats(-5.0, 5.0))
def test_critically_damped_stop_does_not_swing_back_and_bounds_its_excursion(m, v0):
    dt = 0.01
    omega = stop_bandwidth(dt, np.array([abs(v0) + 1e-9]))
    gains = critically_damped_stop(np.array([m]), omega)

    def tau(q, v):
        return -gains.kp[0] * q - gains.kd[0] * v

    trace = _zoh_joint(m, tau, v0, 600, dt)
    q = trace[:, 0]
    peak = np.max(np.abs(q))
    # Continuous-time closed form v0 / (e omega); the zero-order hold adds a little.
    assert peak <= abs(v0) / (np.e * omega) * 1.25 + 1e-12
    # No swing past the rest position beyond a small fraction of the excursion.
    assert np.max(-np.sign(v0) * q, initial=0.0) <= 0.05 * peak + 1e-12
    assert abs(q[-1]) < 1e-3 * max(peak, 1e-12) + 1e-12


def test_stop_bandwidth_respects_the_control_rate():
    assert stop_bandwidth(0.01, np.array([100.0])) == pytest.approx(20.0)
    assert stop_bandwidth(0.01, np.array([0.0])) == pytest.approx(2.0)


def test_summary_splits_the_controlled_part_from_the_time_after_a_stop():
    t = np.arange(6) * 0.1
    e_p = np.array([[0.1], [0.2], [0.3], [0.5], [0.7], [0.2]])
    series = {
        "t": t,
        "e_p": e_p,
        "e_pT": e_p * 0.5,
        "q": np.zeros((6, 1)),
        "qdot": np.array([[0.1], [0.2], [0.4], [3.0], [0.5], [0.0]]),
        "tau": np.zeros((6, 1)),
        "zeta_j": np.ones((6, 1)),
        "zeta_y": np.ones((6, 1)),
        "lambda_min": np.zeros(6),
        "sigma_min": np.ones(6),
        "damping_sq": np.zeros(6),
        "mode": np.array([0, 0, 0, 2, 2, 2]),
    }

    class Result:
        completed, fault, wall_s = True, None, 1.0

    Result.series = series
    s = summarize(
        Result,
        np.array([0.4]),
        np.ones(1),
        np.ones(1),
        0.5,
        {"zeta_j": ("a",), "zeta_y": ("b",)},
        velocity_limits=np.array([2.0]),
    )
    assert s["max_abs_ep_over_km"] == [pytest.approx(0.75)]
    assert s["max_abs_ep_over_km_after_stop"] == [pytest.approx(1.75)]
    assert s["min_barrier_margin"] == pytest.approx(0.4 - 0.15)
    assert s["max_joint_speed_over_limit"] == pytest.approx(1.5)
    series["mode"] = np.zeros(6, dtype=int)
    s = summarize(
        Result, np.array([0.4]), np.ones(1), np.ones(1), 0.5, {"zeta_j": ("a",), "zeta_y": ("b",)}
    )
    assert s["max_abs_ep_over_km_after_stop"] is None
    assert s["max_joint_speed_over_limit"] is None


def test_predicted_speed_extrapolates_and_never_under_reports():
    from safesync.safety.margin_prediction import predicted_speed

    # the trend over two periods (history: one, two periods old), h = 2 dt
    got = predicted_speed(np.array([1.0, -1.0]), [np.zeros(2), np.array([0.8, -1.2])], 0.01, 0.02)
    np.testing.assert_allclose(got, [1.2, -1.0])  # a decelerating joint keeps its current speed
    np.testing.assert_array_equal(predicted_speed(np.array([0.3]), [], 0.01, 0.02), [0.3])
    np.testing.assert_array_equal(predicted_speed(np.array([0.3]), [[9.0]], 0.01, 0.02), [0.3])
    # with the stop's ramp: a = 50 rad/s^2 (two periods), the last period's 60, J = 1000:
    # 60^2 / 2000 = 1.8 rad/s gained while the ramp cancels 60, 0.5 of it already in the horizon
    got = predicted_speed(np.array([1.0]), [[0.4], [0.0]], 0.01, 0.02, np.array([1000.0]))
    np.testing.assert_allclose(got, [1.0 + 1.0 + (1.8 - 0.5)])
    with pytest.raises(InputError, match="stop_jerk"):
        predicted_speed(np.array([1.0]), [], 0.01, 0.02, np.array([0.0]))


def _ramp_into_a_stop(m: float, vmax: float, command: float, jerk: float) -> float:
    """One joint m qdot' = tau (exact under the zero-order hold), a constant command through the
    real torque guard (rate limit R = 1000 N m/s at 100 Hz, so the torque ramps up), the real
    per-tick checks, and after their stop the stop's torque -20 m qdot through the same guard
    (it ramps down). Returns the largest |qdot| / v_max."""
    from safesync.safety.safety_kernel import SafetyChecks, SafetyParameters
    from safesync.safety.torque_guard import TorqueGuard

    dt = 0.01
    p = SafetyParameters(np.ones(1), np.array([vmax]), np.zeros(1), np.array([jerk]), dt, 0.0,
                         2 * dt, 0.9, 0.8)  # fmt: skip
    checks, guard = SafetyChecks(p, 1), TorqueGuard(np.array([1e6]), 1000.0, dt, np.zeros(1))
    v, stopped, peak = 0.0, False, 0.0
    for _ in range(5000):
        stopped = stopped or checks.check(np.zeros(1), np.array([v]))[1] == 0
        v += guard.apply(np.array([-20 * m * v if stopped else command])).torque[0] / m * dt
        peak = max(peak, abs(v))
        if stopped and abs(v) < 0.5 * peak:  # past the peak: the stop's torque has taken over
            break
    assert stopped
    return peak / vmax


def test_the_stop_of_a_torque_ramping_at_the_rate_limit_stays_within_the_velocity_limit():
    """A torque that ramps at the rate limit R into the stop also ramps down at R after it: the
    joint keeps gaining up to a^2 / (2 J) (J = R / m) meanwhile. With J the prediction keeps
    each of 75 cases (those whose speed after four ramp steps is below half the limit: the
    history has something to see) within the limit, some exactly on it; without it (J = inf,
    the prediction before) 22 overshoot, by up to 44 %."""
    new, old = [], []
    for m in (0.05, 0.2, 0.5, 1.0, 2.0, 4.0, 8.0):
        for vmax in (0.5, 1.0, 2.0, 3.0, 5.0, 8.0):
            for command in (10.0, 40.0, 150.0):
                ramp_speed = sum(min(command, 10.0 * j) for j in range(1, 5)) / m * 0.01
                if ramp_speed > 0.5 * vmax:
                    continue
                new.append(_ramp_into_a_stop(m, vmax, command, 1000.0 / m))
                old.append(_ramp_into_a_stop(m, vmax, command, np.inf))
    assert len(new) > 40
    assert max(new) <= 1.0 + 1e-12  # rounding: some cases end exactly on the limit
    assert sum(x > 1.0 for x in old) > len(old) / 5 and max(old) > 1.3


def test_the_stop_jerk_is_the_rate_limit_over_the_largest_nominal_inertia_on_the_path():
    """J_i = R / max_path m-hat_ii, m-hat from Pinocchio's CRBA of the model (not the record's
    own numbers); inf without a rate limit or without an inertia."""
    import pinocchio as pin

    from safesync.model import load_robot
    from safesync.safety.joint_safety import joint_safety

    robot = load_robot(Path(__file__).resolve().parents[1] / "robots" / "spatial_3dof.yaml")
    model = robot.plant.model
    pin.seed(4)
    path = np.array([pin.randomConfiguration(model) for _ in range(6)])
    record = joint_safety(
        np.full(3, 2.0), lambda q: np.diag(robot.plant.mass_matrix(q)).copy(), path, 0.01
    )
    largest = np.max([np.diag(pin.crba(model, model.createData(), q)) for q in path], axis=0)
    np.testing.assert_allclose(record.stop_jerk(800.0), 800.0 / largest, rtol=1e-12)
    assert np.all(record.stop_jerk(None) == np.inf)
    blind = joint_safety(np.full(3, 2.0), None, path, 0.01)
    assert np.all(blind.stop_jerk(800.0) == np.inf)
