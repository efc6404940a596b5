"""The controller API validates what it is given: settings with the YAML's own rules, and
every measurement (type, shape, dtype, finiteness, time order) before anything compiled runs,
leaving the state unchanged on a refusal."""

from __future__ import annotations

import copy
import math
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from safesync.control.synchronization_controller import (
    ControllerSettings,
    ControllerState,
    Measurement,
    SynchronizationController,
)
from safesync.exceptions import (
    ConfigError,
    InputError,
    MeasurementError,
    RuntimeFault,
    SafesyncError,
)
from safesync.human import HumanSample
from safesync.settings import (
    ChannelConfig,
    ControllerConfig,
    IclConfig,
    InverseConfig,
    SafetyConfig,
    SimulationConfig,
    load_experiment,
    setting_rules,
)

ROOT = Path(__file__).resolve().parents[1]
TUNED = ROOT / "configs" / "paper_planar2dof_tuned.yaml"
DT = 0.01
Q = np.array([0.4, 1.1])
QDOT = np.array([0.3, -0.5])



ICL = IclConfig(stack_size=25, window=0.2)


def gains(**change):
    """The ``controller`` section, built by hand: the object the YAML loads."""
    values = dict(k_r=0.7, k_phi=1.3, k1=0.8, k_icl=100.0, gamma_kinematic=np.ones(2),
                  gamma_dynamic=np.ones(7), sigma=0.05)
    return ControllerConfig(**(values | change))


def make_controller(planar):
    s = ControllerSettings(controller=gains(), icl=ICL, bounds=np.array([0.4, 1.4]),
                           control_period_s=DT)
    return SynchronizationController(planar.kinematic, planar.dynamic, s, np.array([0.5, 0.25]),
                                     0.6 * planar.dynamic.zeta_true)


def good_measurement(planar, t=0.0):
    p = planar.plant.task_position(Q)
    human = HumanSample(t, p + np.array([0.05, -0.03]), np.array([0.1, 0.0]), np.zeros(2))
    return Measurement(t, Q.copy(), QDOT.copy(), p, human)


def state_snapshot(controller):
    return tuple(controller.state.copy())  # every array of the explicit state, copied


def assert_same_state(before, after):
    for a, b in zip(before, after, strict=True):
        np.testing.assert_array_equal(a, b)


# --------------------------------------------------------------------------- settings


@pytest.mark.parametrize(
    ("change", "field", "rule", "yaml_key", "yaml_value"),
    [
        ({"k_r": -1.0}, "k_r", setting_rules.K_R, "controller.k_r", "-1"),
        ({"k_phi": math.nan}, "k_phi", setting_rules.K_PHI, "controller.k_phi", ".nan"),
        ({"k1": 0.0}, "k1", setting_rules.K1, "controller.k1", "0"),
        ({"sigma": -0.1}, "sigma", setting_rules.SIGMA, "controller.sigma", "-0.1"),
        ({"k_icl": math.inf}, "k_icl", setting_rules.K_ICL, "controller.k_icl", ".inf"),
    ],
)
def test_gains_are_refused_by_the_api_with_the_rule_the_yaml_states(
    change, field, rule, yaml_key, yaml_value
):
    """The same rule object decides, so both messages carry the same key and rule text."""
    api_message = f"controller.{field}: must be {rule.describe()}"
    with pytest.raises(InputError, match=re.escape(api_message)) as api:
        gains(**change)
    assert f"controller.{field}: must be {rule.describe()}" in str(api.value)
    yaml_message = f"{yaml_key}={yaml_value}: must be {rule.describe()}"
    with pytest.raises(ConfigError, match=re.escape(yaml_message)) as yaml_error:
        load_experiment(TUNED, [f"{yaml_key}={yaml_value}"])
    assert f"{yaml_key}={yaml_value}: must be {rule.describe()}" in str(yaml_error.value)


def test_settings_objects_enforce_their_rules():
    with pytest.raises(InputError, match=r"gamma_kinematic\[1\]: must be a finite number > 0"):
        gains(gamma_kinematic=np.array([1.0, -2.0]))
    with pytest.raises(InputError, match="ControllerSettings.bounds"):
        ControllerSettings(controller=gains(), icl=ICL, bounds=np.array([0.4, 0.0]),
                           control_period_s=DT)
    with pytest.raises(InputError, match="icl.stack_size: must be an integer >= 1 and <= 10000"):
        IclConfig(stack_size=10**9, window=0.2)
    with pytest.raises(InputError, match="icl.window: must be a finite number > 0 and <= 60"):
        IclConfig(stack_size=25, window=1e9)
    with pytest.raises(InputError, match="icl.window: the ICL window of 60 s spans 600000"):
        ControllerSettings(controller=gains(), icl=IclConfig(stack_size=25, window=60.0),
                           bounds=np.ones(2), control_period_s=1e-4)
    with pytest.raises(InputError, match="control_period_s"):
        ControllerSettings(controller=gains(), icl=ICL, bounds=np.ones(2),
                           control_period_s=math.nan)
    with pytest.raises(InputError, match="controller.qddot_r: must be one of"):
        gains(qddot_r="guess")
    with pytest.raises(InputError, match="controller.inverse.damping"):
        InverseConfig(method="damped", damping=-0.1, threshold=0.05)
    with pytest.raises(InputError, match="missing required key 'k_r' in controller"):
        ControllerConfig(k_phi=1.0)
    with pytest.raises(InputError, match="safety.stop_kp"):
        SafetyConfig(stop_kp=(40.0, -1.0))
    with pytest.raises(InputError, match="safety.torque_rate_limit"):
        SafetyConfig(torque_rate_limit=math.nan)
    with pytest.raises(InputError, match="safety.max_hold"):
        SafetyConfig(max_hold=True)


# --------------------------------------------------------------------------- measurements


def bad_measurements(planar):
    """(description, measurement, field named in the message)."""
    good = good_measurement(planar, t=1.0)
    h = good.human
    return [
        ("1-element qdot", good._replace(qdot=np.array([0.3])), "qdot"),
        ("1-element q", good._replace(q=np.array([0.4])), "q"),
        ("short p", good._replace(position=np.array([0.5])), "position"),
        ("2x2 q", good._replace(q=np.eye(2)), "q"),
        ("complex qdot", good._replace(qdot=QDOT.astype(complex)), "qdot"),
        ("string q", good._replace(q="0.4, 1.1"), "q"),
        ("object q", good._replace(q=np.array([0.4, None], dtype=object)), "q"),
        ("NaN q", good._replace(q=np.array([np.nan, 1.1])), "q"),
        ("inf qdot", good._replace(qdot=np.array([0.0, np.inf])), "qdot"),
        ("NaN human velocity", good._replace(human=h._replace(velocity=np.array([np.nan, 0]))),
         "human.velocity"),
        ("short human acceleration", good._replace(human=h._replace(acceleration=np.zeros(1))),
         "human.acceleration"),
        ("NaN time", good._replace(time=math.nan), "time"),
        ("string time", good._replace(time="1.0"), "time"),
        ("time not after the last step", good._replace(time=0.0), "time"),
        ("time equal to the last step", good._replace(time=0.5), "time"),
        ("human stamp in the future", good._replace(human=h._replace(time=1.5)), "human.time"),
        ("NaN human stamp", good._replace(human=h._replace(time=math.nan)), "human.time"),
        ("not a measurement", (1.0, Q, QDOT), "measurement"),
        ("human not a sample", good._replace(human=np.zeros(2)), "measurement"),
    ]


def test_every_bad_measurement_is_a_typed_error_naming_the_field_and_changes_nothing(planar):
    controller = make_controller(planar)
    controller.step(good_measurement(planar, t=0.0))
    controller.step(good_measurement(planar, t=0.5))
    for description, measurement, field in bad_measurements(planar):
        before = state_snapshot(controller)
        named = "measurement" if field == "measurement" else f"measurement {field}"
        with pytest.raises(MeasurementError, match=re.escape(named)) as info:

            controller.step(measurement)
        assert isinstance(info.value, RuntimeFault) and isinstance(info.value, ValueError)
        assert f"measurement {field}" in str(info.value) or field == "measurement", description
        assert "np.float64" not in str(info.value)
        assert_same_state(before, state_snapshot(controller))
    # The controller still works afterwards, and gives the torque a fresh copy gives.
    fresh = make_controller(planar)
    fresh.step(good_measurement(planar, t=0.0))
    fresh.step(good_measurement(planar, t=0.5))
    np.testing.assert_array_equal(controller.step(good_measurement(planar, t=1.0)).torque,
                                  fresh.step(good_measurement(planar, t=1.0)).torque)


def test_lists_and_integer_arrays_are_accepted_as_numbers(planar):
    as_float = make_controller(planar).step(good_measurement(planar)).torque
    m = good_measurement(planar)
    as_list = make_controller(planar).step(m._replace(q=Q.tolist(), qdot=QDOT.tolist())).torque
    np.testing.assert_array_equal(as_float, as_list)
    zero = make_controller(planar).step(m._replace(qdot=np.zeros(2, dtype=np.int64))).torque
    assert np.isfinite(zero).all()


def test_reset_forgets_the_last_time(planar):
    controller = make_controller(planar)
    controller.step(good_measurement(planar, t=2.0))
    controller.reset()
    controller.step(good_measurement(planar, t=0.0))  # allowed again after a reset


arrays = st.one_of(
    st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64), min_size=0, max_size=4)
    .map(np.array),
    st.lists(st.floats(-2.0, 2.0), min_size=2, max_size=2).map(np.array),
    st.integers(0, 3).map(lambda n: np.zeros((n, 2))),
    st.sampled_from([None, "x", 1.0, [[1.0, 2.0]], np.array([1 + 2j, 0j])]),
)
times = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([None, "t"]))


@settings(max_examples=150, deadline=None, derandomize=True)
@given(t=times, stamp=times, q=arrays, qdot=arrays, p=arrays, ph=arrays, vh=arrays, ah=arrays)
def test_any_measurement_gives_a_typed_error_or_a_finite_torque(planar, t, stamp, q, qdot, p,
                                                                 ph, vh, ah):
    """Random shapes, dtypes and values for every field: never a crash, never a non-finite
    torque, and the state unchanged whenever the step is refused."""
    controller = make_controller(planar)
    controller.step(good_measurement(planar, t=0.0))
    before = state_snapshot(controller)
    measurement = Measurement(t, q, qdot, p, HumanSample(stamp, ph, vh, ah))
    try:
        out = controller.step(measurement)
    except SafesyncError:
        assert_same_state(before, state_snapshot(controller))
    else:
        assert np.isfinite(out.torque).all() and out.torque.shape == (2,)


def test_a_supervisor_stops_on_a_bad_measurement_instead_of_crashing(planar):
    """MeasurementError is a RuntimeFault: code that catches controller faults (like the
    supervisor) handles it as one."""
    controller = make_controller(planar)
    bad = good_measurement(planar)._replace(qdot=np.array([1.0]))
    with pytest.raises(RuntimeFault, match="measurement qdot"):
        controller.step(bad)
    assert isinstance(controller.state, ControllerState)
    copy.deepcopy(controller.state)  # the state is intact and usable


@pytest.mark.parametrize(("build", "field", "rule", "yaml_key", "value"), [
    (lambda v: ChannelConfig(sensor_rate_hz=v, delay_s=0.1), "channel.sensor_rate_hz",
     "SAMPLE_RATE",
     "channel.sensor_rate_hz", 1e8),
    (lambda v: ChannelConfig(sensor_rate_hz=100.0, delay_s=v), "channel.delay_s", "DELAY",
     "channel.delay_s",
     1e308),
    (lambda v: SimulationConfig(duration=1.0, plant_rate=v), "simulation.plant_rate",
     "PLANT_RATE", "simulation.plant_rate", 1e9),
    (lambda v: SimulationConfig(duration=v), "simulation.duration", "DURATION",
     "simulation.duration", 1e308),
])  # fmt: skip
def test_channel_and_simulation_settings_refuse_what_the_yaml_refuses(
    build, field, rule, yaml_key, value
):
    """Before, ChannelSettings(1e8, ...) and SimulationSettings(1e308) were accepted by the API
    (a hang, an OverflowError) while the YAML refused them; now the API takes the sections the
    YAML loads (``ChannelConfig``, ``SimulationConfig``), one rule object for both."""
    text = getattr(setting_rules, rule).describe()
    with pytest.raises(InputError, match=re.escape(f"{field}: must be {text}")) as api:
        build(value)
    assert f"{field}: must be {text}" in str(api.value)
    with pytest.raises(ConfigError, match=re.escape(f"must be {text}")) as yaml_error:
        load_experiment(TUNED, [f"{yaml_key}={value!r}"])
    assert f"must be {text}" in str(yaml_error.value)


def test_the_time_base_refuses_what_the_loader_refuses():
    """The simulator's time base is the ``simulation`` section: its cross checks (the step
    bound, plant_rate a multiple of control_rate) hold for an object built in Python too."""
    with pytest.raises(ConfigError, match=r"simulation\.duration: .*plant steps"):
        SimulationConfig(duration=2e5, plant_rate=1e4)
    with pytest.raises(ConfigError, match=r"simulation\.plant_rate: must be an integer multiple"):
        SimulationConfig(duration=1.0, plant_rate=150.0, control_rate=100.0)


@pytest.fixture(scope="module")
def supervised_parts():
    from safesync.assembly.assembly import assemble

    config = load_experiment(TUNED, ["channel.loss=bernoulli", "simulation.duration=1"])
    return config, assemble(config)


@pytest.mark.parametrize(("change", "expected"), [
    ({"qdot": np.zeros(1)}, "qdot: expected 2 values, got shape (1,)"),
    ({"q": np.zeros(3)}, "q: expected 2 values, got shape (3,)"),  # before: Pinocchio's C++ error
    ({"q": "ab"}, "q: expected a numeric vector"),  # before: a bare ValueError
    ({"position": np.zeros(1)}, "position: expected 2 values"),  # before: named e_pT
    ({"messages": None}, "messages must be a sequence"),  # before: a TypeError
    ({"t": "0.0"}, "t must be a real number"),
])  # fmt: skip
def test_the_supervisor_refuses_bad_inputs_with_a_typed_error_and_keeps_its_state(
    supervised_parts, change, expected
):
    """SafetySupervisor.step (the safety layer in one's own loop) checks what it is given
    before the gate, the controller or Pinocchio see it; NaN stays a NonFiniteState stop."""
    from safesync.assembly.assembly import build_control_loop

    config, parts = supervised_parts
    supervisor = build_control_loop(config, parts).supervisor
    q = parts.initial_state.q
    good = {"t": 0.0, "q": q, "qdot": np.zeros(2),
            "position": parts.robot.plant.task_position(q), "messages": []}  # fmt: skip
    before = (supervisor.mode, supervisor.counters.as_dict(), supervisor.gate.accepted)
    with pytest.raises(InputError, match="SafetySupervisor.step: " + re.escape(expected)):
        supervisor.step(**{**good, **change})
    assert (supervisor.mode, supervisor.counters.as_dict(), supervisor.gate.accepted) == before
    supervisor.step(**good)  # and it still runs
