"""The safety layer's one compiled per-tick call (safesync.safety.safety_kernel) against a plain
Python re-statement of its laws (the module docstrings' formulas, with its own history lists),
its neutral record, and its validation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from safesync.exceptions import InputError
from safesync.safety.margin_prediction import SPEED_HISTORY
from safesync.safety.safety_kernel import SafetyChecks, SafetyParameters, neutral_parameters

DT = 0.01
NO_RATE_LIMIT = np.array([np.inf])  # stop_jerk of one joint without a torque rate limit


def _alternation_closed_form(last_four):
    """[qdot_k+1] of the mode s + c lambda^k through the last three of ``last_four`` (solved
    for lambda, c lambda^k and s, then evaluated as s + c lambda^(k+1), not as the kernel's
    qdot_k + lambda d0), when the last three differences alternate and grow; else []."""
    d2, d1, d0 = np.diff(last_four)
    if not (d0 * d1 < 0 and d1 * d2 < 0 and abs(d0) > abs(d1) > abs(d2)):
        return []
    if not 0.5 <= (d0 / d1) / (d1 / d2) <= 2.0:  # the two growth estimates disagree: no mode
        return []
    lam = d0 / d1
    c_now = d0 * lam / (lam - 1)  # c lambda^k, from d0 = c lambda^(k-1) (lambda - 1)
    s = last_four[-1] - c_now
    return [s + c_now * lam]


def _ramp_excess(rate, latest, jerk, period):
    """The speed a torque falling at the rate limit adds while it cancels the acceleration,
    beyond the period's rate * dt the horizon already holds: the integral of (a_c - J t) over
    [0, a_c / J] minus |rate| dt, a_c = |latest| if it agrees with and exceeds |rate|."""
    if jerk == math.inf:
        return 0.0
    cancelled = abs(latest) if latest * rate > 0 and abs(latest) > abs(rate) else abs(rate)
    duration = cancelled / jerk
    excess = cancelled * duration - jerk * duration**2 / 2 - abs(rate) * period
    return math.copysign(excess, rate) if excess > 0 else 0.0


def _reference_tick(error, qdot, errors, speeds, p: SafetyParameters):
    """The checks of one tick written out from the formulas; errors/speeds: the past ticks."""
    margin_now = min(1.0, min(1 - abs(e) / k for e, k in zip(error, p.bounds, strict=True)))
    margin = margin_now
    if errors:
        ahead = [e + p.margin_horizon_s * (e - ep) / p.period_s
                 for e, ep in zip(error, errors[-1], strict=True)]  # fmt: skip
        margin = min(margin_now, min(1 - abs(a) / k for a, k in zip(ahead, p.bounds, strict=True)))
    predicted = list(qdot)
    h = p.speed_horizon_s
    for i, v in enumerate(qdot):
        candidates = [v]
        jerk, dt = p.stop_jerk[i], p.period_s
        if len(speeds) >= 2:
            rate = (v - speeds[-2][i]) / (2 * dt)
            latest = (v - speeds[-1][i]) / dt
            candidates.append(v + h * rate + _ramp_excess(rate, latest, jerk, dt))
        if len(speeds) >= 3:
            for following in _alternation_closed_form(
                [speeds[-3][i], speeds[-2][i], speeds[-1][i], v]
            ):
                rate = (following - v) / dt
                candidates.append(v + h * rate + _ramp_excess(rate, rate, jerk, dt))
        predicted[i] = max(candidates, key=abs)  # the first of equal magnitudes: now first
    ratios = [
        abs(s) / (p.speed_stop_fraction * v) if 0 < v < math.inf else 0.0
        for s, v in zip(predicted, p.velocity_limits, strict=True)
    ]
    joint = int(np.argmax(ratios)) if max(ratios) > 1 else -1
    brake = [
        d * (abs(v) - p.brake_fraction * vmax) * math.copysign(1.0, v)
        if 0 < vmax < math.inf and abs(v) > p.brake_fraction * vmax
        else 0.0
        for v, vmax, d in zip(qdot, p.velocity_limits, p.brake_gains, strict=True)
    ]
    errors.append(list(error))
    speeds.append(list(qdot))
    return margin, joint, predicted, brake


@settings(max_examples=40, deadline=None)
@given(
    ticks=st.lists(
        st.tuples(
            st.lists(st.floats(-0.5, 0.5), min_size=3, max_size=3),
            st.lists(st.floats(-4.0, 4.0), min_size=3, max_size=3),
        ),
        min_size=1,
        max_size=8,
    ),
    reset_at=st.integers(0, 8),
    margin_periods=st.integers(0, 3),
)
def test_the_kernel_matches_the_laws_written_out_tick_by_tick(ticks, reset_at, margin_periods):
    p = SafetyParameters(
        np.array([0.4, 0.3, 0.6]),
        np.array([2.0, np.inf, 1.5]),
        np.array([3.0, 4.0, 5.0]),
        np.array([400.0, 50.0, np.inf]),
        DT,
        margin_periods * DT,
        2 * DT,
        0.9,
        0.8,
    )
    checks = SafetyChecks(p, 3)
    errors: list = []
    speeds: list = []
    for k, (error, qdot) in enumerate(ticks):
        if k == reset_at:
            checks.reset()
            errors, speeds = [], []
        margin, joint, braking = checks.check(np.array(error), np.array(qdot))
        want_margin, want_joint, want_speed, want_brake = _reference_tick(
            error, qdot, errors, speeds, p
        )
        assert margin == pytest.approx(want_margin, abs=1e-12)
        assert joint == want_joint
        # the kernel multiplies lambda d0, the reference evaluates the mode: rounding only
        np.testing.assert_allclose(
            checks.outputs.predicted_speed, want_speed, rtol=1e-12, atol=1e-12
        )
        np.testing.assert_allclose(checks.outputs.brake, want_brake, atol=1e-12)
        assert braking == any(b != 0 for b in want_brake)


def test_constant_acceleration_speeds_are_predicted_exactly_and_stop_before_the_limit():
    """qdot = a t: two ticks of history give qdot(t + h) exactly; the stop comes while the
    joint is still below 0.9 of its limit, one horizon before the prediction reaches it."""
    a, vmax = 10.0, 3.0
    p = SafetyParameters(np.array([1.0]), np.array([vmax]), np.array([0.0]), NO_RATE_LIMIT, DT,
                         0.0, 2 * DT, 0.9, 0.8)  # fmt: skip
    checks = SafetyChecks(p, 1)
    for k in range(100):
        _, joint, _ = checks.check(np.zeros(1), np.array([a * k * DT]))
        if k >= 2:
            assert checks.outputs.predicted_speed[0] == pytest.approx(a * (k + 2) * DT)
        if joint == 0:
            break
    assert a * k * DT < 0.9 * vmax <= a * (k + 2) * DT


def test_the_neutral_record_is_the_current_margin_with_no_speed_stop_and_no_brake():
    checks = SafetyChecks(neutral_parameters(np.array([0.4, 0.5]), 2, DT), 2)
    checks.check(np.array([0.0, 0.0]), np.array([0.0, 0.0]))
    margin, joint, braking = checks.check(np.array([0.3, -0.1]), np.array([1e3, -1e3]))
    assert margin == pytest.approx(1 - 0.3 / 0.4)  # no extrapolation of the jump from 0
    assert joint == -1 and not braking
    np.testing.assert_array_equal(checks.outputs.brake, [0.0, 0.0])
    assert not checks.brake(np.array([1e3, 1e3]))


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("bounds", np.array([0.4, -1.0]), "bounds.k_m"),
        ("velocity_limits", np.array([1.0]), "velocity limits"),
        ("brake_gains", np.array([1.0, np.nan]), "brake gains"),
        ("period_s", 0.0, "period_s"),
        ("margin_horizon_s", -0.01, "margin_horizon_s"),
        ("speed_stop_fraction", math.inf, "speed_stop_fraction"),
    ],
)
def test_bad_records_are_refused_naming_the_field(field, value, match):
    p = neutral_parameters(np.array([0.4, 0.4]), 2, DT)._replace(**{field: value})
    with pytest.raises(InputError, match=match):
        SafetyChecks(p, 2)


def test_wrong_shapes_are_refused_before_the_compiled_call():
    checks = SafetyChecks(neutral_parameters(np.array([0.4, 0.4]), 2, DT), 2)
    with pytest.raises(InputError, match=r"qdot of shape \(2,\)"):
        checks.check(np.zeros(2), np.zeros(3))
    with pytest.raises(InputError, match=r"e_pT of shape \(2,\)"):
        checks.check(np.zeros(1), np.zeros(2))
    with pytest.raises(InputError, match="qdot"):
        checks.brake(np.zeros((2, 2)))


def test_the_python_wrappers_refuse_bad_vectors_naming_them():
    from safesync.safety.margin_prediction import predicted_relative_margin, predicted_speed
    from safesync.safety.velocity_guard import joint_over_speed_limit, velocity_brake

    with pytest.raises(InputError, match="qdot: expected 2 values"):
        velocity_brake(np.zeros(2), np.zeros(3), np.ones(2), np.ones(2))
    with pytest.raises(InputError, match=r"history\[0\]: expected 1 values"):
        predicted_speed(np.zeros(1), [np.zeros(2)], DT, DT)
    with pytest.raises(InputError, match="history: expected the past speeds as rows"):
        predicted_speed(np.zeros(1), np.zeros(2), DT, DT)
    with pytest.raises(InputError, match="period_s"):
        predicted_relative_margin(np.zeros(1), None, np.ones(1), 0.0, DT)
    with pytest.raises(InputError, match="speed: expected a numeric vector"):
        joint_over_speed_limit("fast", np.ones(1), 0.9)
    assert joint_over_speed_limit(np.array([0.5, -2.0]), np.array([1.0, 2.0]), 0.9) == 1
    assert joint_over_speed_limit(np.array([0.5, -2.0]), np.array([1.0, np.inf]), 0.9) is None


def test_the_kernel_runs_on_views_of_stacked_records_in_a_compiled_loop():
    """K scenarios in lockstep (a batched engine): one compiled loop over views of stacked
    records gives what K separate SafetyChecks give."""
    from numba import njit

    from safesync.safety.safety_kernel import SafetyOutputs, SafetyState, safety_check

    @njit
    def batched(errors, qdots, parameters, states, outputs, margins, joints):
        for k in range(errors.shape[0]):
            state = SafetyState(states.previous_error[k], states.qdot_history[k], states.filled[k])
            out = SafetyOutputs(outputs.brake[k], outputs.predicted_speed[k])
            margin, joint, _ = safety_check(errors[k], qdots[k], parameters, state, out)
            margins[k] = margin
            joints[k] = joint

    K, n = 3, 2
    p = SafetyParameters(np.array([0.4, 0.4]), np.array([2.0, 1.0]), np.array([3.0, 4.0]),
                         np.array([300.0, 20.0]), DT, 2 * DT, 2 * DT, 0.9, 0.8)  # fmt: skip
    singles = [SafetyChecks(p, n) for _ in range(K)]
    states = SafetyState(
        np.zeros((K, n)), np.zeros((K, SPEED_HISTORY, n)), np.zeros((K, 2), dtype=np.int64)
    )
    outputs = SafetyOutputs(np.zeros((K, n)), np.zeros((K, n)))
    rng = np.random.default_rng(5)
    for _ in range(6):
        errors, qdots = rng.uniform(-0.3, 0.3, (K, n)), rng.uniform(-1.5, 1.5, (K, n))
        margins, joints = np.zeros(K), np.zeros(K, dtype=np.int64)
        batched(errors, qdots, singles[0].parameters, states, outputs, margins, joints)
        for k, single in enumerate(singles):
            margin, joint, _ = single.check(errors[k], qdots[k])
            assert margins[k] == margin and joints[k] == joint
            np.testing.assert_array_equal(outputs.brake[k], single.outputs.brake)


@settings(max_examples=60, deadline=None)
@given(
    lam=st.floats(-4.0, -1.05),
    offset=st.floats(-0.2, 0.2),
    amplitude=st.floats(1e-5, 1e-3),
    vmax=st.floats(0.5, 5.0),
    start=st.integers(0, 1),
)
def test_a_growing_alternation_is_extrapolated_exactly_and_stopped_within_the_limit(
    lam, offset, amplitude, vmax, start
):
    """qdot_k = s + c lambda^k (lambda < -1): the discrete mode of a sampled loop past its limit.
    From the fourth tick the prediction is the largest in magnitude of qdot_k, the trend
    2 qdot_k - qdot_k-2 and qdot_k + 2 (qdot_k+1 - qdot_k), qdot_k+1 from the closed form (h = 2
    dt); the stop comes while every speed the controller produced, the stop tick's included, is
    within 0.9 v_max."""
    p = SafetyParameters(
        np.ones(1), np.array([vmax]), np.zeros(1), NO_RATE_LIMIT, DT, 0.0, 2 * DT, 0.9, 0.8
    )
    checks = SafetyChecks(p, 1)
    speed = [vmax * (offset + amplitude * lam**k) for k in range(start, start + 400)]
    for k, v in enumerate(speed):
        _, joint, _ = checks.check(np.zeros(1), np.array([v]))
        if k >= 3:
            want = max([v, 2 * v - speed[k - 2], v + 2 * (speed[k + 1] - v)], key=abs)
            assert checks.outputs.predicted_speed[0] == pytest.approx(want, rel=1e-9)
        if joint == 0:
            break
    assert joint == 0
    assert all(abs(x) <= 0.9 * vmax for x in speed[: k + 1])


def test_the_two_period_trend_alone_missed_the_measured_alternation_the_new_term_catches():
    """The defect, joint 3's speeds measured on the spatial stress run (v_max 4 rad/s) before
    the alternation term: the trend 2 qdot_k - qdot_k-2 (restated) stayed below 0.9 v_max at
    -1.579 rad/s, and the next tick reached 4.277 rad/s, beyond the limit; the kernel stops at
    -1.579 rad/s."""
    vmax = 4.0
    speed = [0.14691, 0.14926, -0.04931, 0.47591, -1.57918, 4.27667]
    p = SafetyParameters(
        np.ones(1), np.array([vmax]), np.zeros(1), NO_RATE_LIMIT, DT, 0.0, 2 * DT, 0.9, 0.8
    )
    checks = SafetyChecks(p, 1)
    joints = [checks.check(np.zeros(1), np.array([v]))[1] for v in speed[:5]]
    assert joints == [-1, -1, -1, -1, 0]
    assert abs(2 * speed[4] - speed[2]) < 0.9 * vmax < vmax < abs(speed[5])
    assert checks.outputs.predicted_speed[0] > 0.9 * vmax


def test_a_kick_after_a_dither_at_rest_is_no_growing_alternation():
    """At rest the speeds dither around 0 by rounding, alternating and possibly growing; the
    first delayed sample then kicks the joint. The differences alternate and grow, but the
    growth d0 / d1 (-2.5e6 here) disagrees with d1 / d2 (-2): no mode, no alternation term, the
    prediction is the trend's (without the agreement test: 75000 rad/s from -0.015 rad/s)."""
    speed = [1e-9, -2e-9, 4e-9, -0.015]
    p = SafetyParameters(
        np.ones(1), np.array([0.4]), np.zeros(1), NO_RATE_LIMIT, DT, 0.0, 2 * DT, 0.9, 0.8
    )
    checks = SafetyChecks(p, 1)
    joints = [checks.check(np.zeros(1), np.array([v]))[1] for v in speed]
    assert joints == [-1, -1, -1, -1]
    trend = 2 * speed[3] - speed[1]
    assert checks.outputs.predicted_speed[0] == pytest.approx(trend, rel=1e-12)


@pytest.mark.parametrize("kind", ["ripple", "kink", "ramp"])
def test_no_growing_alternation_leaves_the_prediction_of_before(kind):
    """A bounded ripple (constant and decaying amplitude, with a trend), a kink (one jump of the
    acceleration) and a ramp: the prediction is the larger of now and the trend, as before the
    alternation term existed (restated here)."""
    k = np.arange(60)
    if kind == "ripple":
        speed = 0.5 + 0.01 * k + 0.3 * (-1.0) ** k * np.where(k < 30, 1.0, 0.97 ** (k - 30))
    elif kind == "kink":
        speed = np.where(k < 30, 0.02 * k, 0.6 - 0.05 * (k - 30))
    else:
        speed = 0.03 * k
    p = SafetyParameters(
        np.ones(1), np.array([100.0]), np.zeros(1), NO_RATE_LIMIT, DT, 0.0, 2 * DT, 0.9, 0.8
    )
    checks = SafetyChecks(p, 1)
    for j, v in enumerate(speed):
        checks.check(np.zeros(1), np.array([v]))
        trend = v + (v - speed[j - 2]) if j >= 2 else v
        want = trend if abs(trend) > abs(v) else v
        assert checks.outputs.predicted_speed[0] == pytest.approx(want, rel=1e-12, abs=1e-15)
