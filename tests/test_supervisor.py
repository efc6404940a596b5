"""The torque guard, the estimate projection and the safety supervisor, unit by unit, plus
hypothesis properties: for arbitrary human sample streams (NaN, inf, wrong shapes, gaps,
duplicates, reordering, jitter, stamps from the future) and operator re-arms at arbitrary
times, the torque is always finite, inside the limits and the rate limit, and the timestamps
the controller uses never decrease."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from safesync.assembly.assembly import assemble, build_control_loop, build_controller
from safesync.control.projection import EstimateProjection, ParameterBox
from safesync.exceptions import InputError
from safesync.experiment.runner import run_experiment
from safesync.human.messages import HumanMessage
from safesync.safety.sample_gate import SampleGate
from safesync.safety.supervisor import (
    Mode,
    SafetySupervisor,
    resolve_torque_limits,
)
from safesync.safety.torque_guard import TorqueGuard, effort_limits
from safesync.settings import (
    ProjectionBoxConfig,
    ProjectionConfig,
    SafetyConfig,
    load_experiment,
)
from safesync.simulation.integrators import PlantState, rk4_hold

ROOT = Path(__file__).resolve().parents[1]
TUNED = ROOT / "configs" / "paper_planar2dof_tuned.yaml"
DT = 0.01

# --------------------------------------------------------------------------- torque guard


def test_guard_clips_to_the_limits_and_reports_the_joints():
    guard = TorqueGuard(np.array([5.0, 2.0]), None, DT)
    out = guard.apply(np.array([7.0, -1.0]))
    np.testing.assert_array_equal(out.torque, [5.0, -1.0])
    np.testing.assert_array_equal(out.saturated, [True, False])
    assert out.limited and not out.rate_limited.any()


def test_guard_limits_the_rate_per_period():
    guard = TorqueGuard(np.array([50.0, 50.0]), 1000.0, DT)  # 10 N m per period
    np.testing.assert_array_equal(guard.apply(np.array([30.0, 0.0])).torque, [30.0, 0.0])  # first
    out = guard.apply(np.array([-30.0, 4.0]))
    np.testing.assert_array_equal(out.torque, [20.0, 4.0])
    np.testing.assert_array_equal(out.rate_limited, [True, False])
    np.testing.assert_array_equal(guard.apply(np.array([-30.0, 4.0])).torque, [10.0, 4.0])
    guard.reset(np.array([0.0, 0.0]))  # a known previous torque rate-limits the next one
    np.testing.assert_array_equal(guard.apply(np.array([30.0, -30.0])).torque, [10.0, -10.0])


def test_guard_never_emits_non_finite_values():
    guard = TorqueGuard(np.array([5.0, 5.0]), 1000.0, DT)
    out = guard.apply(np.array([np.nan, np.inf]))  # no previous: 0
    np.testing.assert_array_equal(out.torque, [0.0, 0.0])
    np.testing.assert_array_equal(out.non_finite, [True, True])
    guard.apply(np.array([3.0, -3.0]))
    out = guard.apply(np.array([-np.inf, 1.0]))  # the previous torque of that joint is held
    np.testing.assert_array_equal(out.torque, [3.0, 1.0])


@pytest.mark.parametrize(
    ("limits", "rate", "period", "named"),
    [
        ([1.0, 0.0], None, DT, r"safety\.torque_limits: .* got \[1\.0, 0\.0\]"),
        ([1.0, np.nan], None, DT, r"safety\.torque_limits: .* got \[1\.0, nan\]"),
        ([1.0], -1.0, DT, r"safety\.torque_rate_limit: must be > 0 or null, got -1\.0"),
        ([1.0], 1.0, 0.0, r"control period must be > 0, got 0\.0"),
    ],
)
def test_guard_rejects_bad_settings(limits, rate, period, named):
    with pytest.raises(InputError, match=named):

        TorqueGuard(np.array(limits), rate, period)


def test_effort_limits_come_from_the_urdf_and_must_exist():
    class Model:
        effortLimit = np.array([50.0, 0.0])  # noqa: N815 (pinocchio's name)

    with pytest.raises(InputError, match="safety.torque_limits"):
        effort_limits(Model())
    Model.effortLimit = np.array([50.0, 30.0])
    np.testing.assert_array_equal(effort_limits(Model()), [50.0, 30.0])
    np.testing.assert_array_equal(
        resolve_torque_limits(SafetyConfig(torque_limits=7.0), Model.effortLimit), [7.0, 7.0]
    )
    with pytest.raises(InputError, match=r"safety\.torque_limits: expected 2"):
        resolve_torque_limits(SafetyConfig(torque_limits=(1.0, 2.0, 3.0)), Model.effortLimit)


finite_or_not = st.floats(allow_nan=True, allow_infinity=True, width=64)


@settings(max_examples=300, deadline=None)
@given(
    commands=st.lists(st.lists(finite_or_not, min_size=3, max_size=3), min_size=1, max_size=30),
    limits=st.lists(st.floats(1e-3, 1e4), min_size=3, max_size=3),
    rate=st.none() | st.floats(1e-2, 1e6),
)
def test_guard_output_is_always_finite_inside_the_limits_and_the_rate(commands, limits, rate):
    limits = np.array(limits)
    guard = TorqueGuard(limits, rate, DT)
    previous = None
    for command in commands:
        out = guard.apply(np.array(command)).torque
        assert np.all(np.isfinite(out)) and np.all(np.abs(out) <= limits)
        if previous is not None and rate is not None:
            assert np.all(np.abs(out - previous) <= rate * DT * (1 + 1e-12) + 1e-12)
        previous = out


# --------------------------------------------------------------------------- projection


def test_box_projection_clips_in_place_and_counts():
    box = ParameterBox.from_lists([0.1, None], [1.0, 2.0], 2, "safety.projection.zeta_j")
    projection = EstimateProjection(box, None)
    values = np.array([1.5, -7.0])
    assert projection.apply(values, np.zeros(3)) and projection.projections == 1
    np.testing.assert_array_equal(values, [1.0, -7.0])  # None = unbounded below
    assert not projection.apply(values, np.zeros(3)) and projection.projections == 1


@pytest.mark.parametrize(
    ("lower", "upper", "message"),
    [([1.0, 0.0], [0.5, 1.0], "lower must be <= upper"), ([1.0], [2.0], "expected 2 numbers")],
)
def test_box_errors(lower, upper, message):
    with pytest.raises(InputError, match=message):
        ParameterBox.from_lists(lower, upper, 2, "box")


# --------------------------------------------------------------------------- supervisor units


@pytest.fixture(scope="module")
def planar():
    cfg = load_experiment(TUNED, ["simulation.duration=1"])
    return cfg, assemble(cfg)


def make_supervisor(planar, delay=0.05, **safety):
    cfg, parts = planar
    controller = build_controller(cfg, parts.robot)
    settings = SafetyConfig(**safety)
    gate = SampleGate(
        2, delay, settings.resolved_max_age_s(delay), extrapolate=settings.extrapolate
    )
    limits = resolve_torque_limits(settings, parts.robot.plant.model.effortLimit)
    return SafetySupervisor(controller, gate, settings, limits)


@pytest.mark.parametrize(
    ("field", "value"),
    [("max_hold", -1), ("max_hold", 2.5), ("max_age_s", 0.0), ("barrier_margin_stop", 1.0)],
)
def test_safety_settings_are_validated(field, value):
    with pytest.raises(InputError, match=field):
        SafetyConfig(**{field: value})


def test_supervisor_refuses_inconsistent_settings(planar):
    with pytest.raises(InputError, match="max_age_s"):
        make_supervisor(planar, delay=0.3, max_age_s=0.2)
    with pytest.raises(InputError, match="stop_kp"):
        make_supervisor(planar, stop_kp=(1.0, 2.0, 3.0))
    box = ProjectionBoxConfig(lower=(0.6, 0.0), upper=(1.0, 2.0))  # zeta_j(0) = [0.5, 0.25]
    with pytest.raises(InputError, match=r"safety\.projection\.zeta_j: .* not inside the box"):
        make_supervisor(planar, projection=ProjectionConfig(zeta_j=box))
    wrong_size = ProjectionBoxConfig(lower=(0.0, 0.0, 0.0))
    expected = r"safety\.projection\.zeta_y\.lower: expected \d+ numbers"
    with pytest.raises(InputError, match=expected):
        make_supervisor(planar, projection=ProjectionConfig(zeta_y=wrong_size))


def test_rearm_is_refused_unless_stopped(planar):
    supervisor = make_supervisor(planar)
    with pytest.raises(InputError, match="RUNNING"):
        supervisor.rearm(0.0)


def test_projection_keeps_the_estimates_in_their_box(tmp_path):
    cfg = load_experiment(
        TUNED,
        [
            "simulation.duration=4",
            "safety.projection.zeta_j.lower=[0.4, 0.2]",
            "safety.projection.zeta_j.upper=[0.8, 1.2]",
        ],
    )
    outcome = run_experiment(cfg, tmp_path / "box", plots=False)
    zeta_j = outcome.result.series["zeta_j"]
    assert np.all(zeta_j <= [0.8, 1.2]) and np.all(zeta_j >= [0.4, 0.2])
    np.testing.assert_allclose(zeta_j[-1], [0.8, 1.2])  # the truth [0.85, 1.3] is outside
    assert outcome.summary["counters"]["projections"] > 10


def test_assembly_refuses_limits_and_boxes_that_do_not_fit_the_robot(tmp_path):
    for override, message in (
        ("safety.torque_limits=[1, 2, 3]", "torque_limits"),
        ("safety.projection.zeta_y.lower=[0, 0]", "safety.projection.zeta_y.lower"),
    ):
        cfg = load_experiment(TUNED, ["simulation.duration=1", override])
        with pytest.raises(InputError, match=message):
            build_control_loop(cfg, assemble(cfg))
        folder = tmp_path / "never"
        with pytest.raises(InputError, match=message):
            run_experiment(cfg, folder, plots=False)
        assert not folder.exists()


# --------------------------------------------------------------------------- properties

NASTY = [math.nan, math.inf, -math.inf]

message_spec = st.fixed_dictionaries(
    {
        # stamp = t - T + offset: jitter, reordering (negative), early (positive), or junk
        "offset": st.floats(-0.12, 0.06) | st.sampled_from([*NASTY, 1e6, -1e6]),
        "position": st.sampled_from(["ok"] * 6 + ["nan", "inf", "long", "string", "matrix"]),
        "velocity": st.sampled_from(["none", "ok", "ok", "nan", "short"]),
        "duplicate": st.booleans(),
    }
)
tick_spec = st.fixed_dictionaries(
    {
        "messages": st.lists(message_spec, max_size=3),  # empty lists are gaps
        "rearm": st.integers(0, 15).map(lambda x: x == 0),
    }
)


def make_message(spec, t, delay, human):
    stamp = t - delay + spec["offset"]
    truth = human.sample(stamp if math.isfinite(stamp) and abs(stamp) < 1e5 else 0.0)
    position = {
        "ok": truth.position,
        "nan": np.array([math.nan, 0.3]),
        "inf": np.array([0.5, math.inf]),
        "long": np.zeros(3),
        "string": "p",
        "matrix": np.zeros((2, 2)),
    }[spec["position"]]
    velocity = {
        "none": None,
        "ok": truth.velocity,
        "nan": np.array([math.nan, math.nan]),
        "short": np.zeros(1),
    }[spec["velocity"]]
    acceleration = truth.acceleration if velocity is not None else None
    return HumanMessage(stamp, position, velocity, acceleration)


@settings(
    max_examples=80,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(
    ticks=st.lists(tick_spec, min_size=30, max_size=120),
    extrapolate=st.booleans(),
    max_hold=st.integers(0, 25),
)
def test_any_sample_stream_gives_finite_bounded_torques_and_monotone_stamps(
    planar, ticks, extrapolate, max_hold
):
    cfg, parts = planar
    delay = 0.05
    supervisor = make_supervisor(planar, delay, extrapolate=extrapolate, max_hold=max_hold)
    plant = parts.robot.plant
    limits = supervisor.guard.limits
    rate_step = supervisor.guard.rate_limit * DT
    state = PlantState(parts.initial_state.q.copy(), parts.initial_state.v.copy())
    previous_torque = None
    used = -math.inf
    last_message = None
    holds = 0
    for k, tick in enumerate(ticks):
        t = k * DT
        messages = []
        for spec in tick["messages"]:
            message = make_message(spec, t, delay, parts.human)
            messages.append(message)
            if spec["duplicate"] and last_message is not None:
                messages.append(last_message)
            last_message = message
        if tick["rearm"] and supervisor.mode == Mode.STOPPED and not supervisor.armed:
            supervisor.rearm(t)
        zeta_j = supervisor.controller.state.zeta_j.copy()
        zeta_y = supervisor.controller.state.zeta_y.copy()
        out = supervisor.step(t, state.q, state.v, plant.task_position(state.q), messages)
        torque = out.torque
        assert np.all(np.isfinite(torque)) and np.all(np.abs(torque) <= limits)
        if previous_torque is not None:
            assert np.all(np.abs(torque - previous_torque) <= rate_step * (1 + 1e-12) + 1e-12)
        if out.used_stamp_s is not None:
            assert out.used_stamp_s >= used
            used = out.used_stamp_s
        if out.reference is not None:
            assert np.all(np.isfinite(out.reference.position))
        if not out.adapted:
            np.testing.assert_array_equal(supervisor.controller.state.zeta_j, zeta_j)
            np.testing.assert_array_equal(supervisor.controller.state.zeta_y, zeta_y)
        holds = holds + 1 if out.mode == Mode.HOLDING else 0
        assert holds <= max_hold
        assert (out.mode == Mode.STOPPED) == (out.fault is not None)
        previous_torque = torque
        state = rk4_hold(plant, state, torque, 1e-3, 10)
        assert np.all(np.isfinite(state.q)) and np.all(np.isfinite(state.v))
    c = supervisor.counters
    assert c.steps == len(ticks) == c.running_steps + c.holding_steps + c.stopped_steps
    assert c.stops == len(supervisor.faults)
