"""The supervisor as an explicit state machine (safesync.safety.supervisor_states): every row of
the transition table taken by a real supervisor through its guard, every (state, event) pair
outside the table refused, the guards at their boundaries, and the refusals of bad step and
re-arm inputs with the state unchanged. The docs print the table; a test keeps them equal."""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from safesync.assembly.assembly import assemble, build_controller
from safesync.exceptions import BarrierViolation, InputError
from safesync.human.messages import HumanMessage
from safesync.safety.joint_safety import joint_safety
from safesync.safety.sample_gate import GateReference, SampleGate
from safesync.safety.steady_tick import (
    LEFT_CONTROLLER,
    LEFT_GUARD,
    LEFT_JOINT_SPEED,
    LEFT_MARGIN,
    LEFT_NON_FINITE_STATE,
    LEFT_NOT_FRESH,
    LEFT_RING_FULL,
)
from safesync.safety.supervisor import (
    SafetySupervisor,
    SupervisedOutput,
    resolve_torque_limits,
)
from safesync.safety.supervisor_states import (
    CONTROLLED_STATES,
    SUPERVISOR_TABLE,
    TRANSITIONS,
    Action,
    Event,
    IllegalTransition,
    Mode,
    State,
    Transition,
    TransitionTable,
    state_table_markdown,
    transition_table_markdown,
)
from safesync.settings import SafetyConfig, load_experiment

ROOT = Path(__file__).resolve().parents[1]
TUNED = ROOT / "configs" / "paper_planar2dof_tuned.yaml"
RELIABILITY = ROOT / "docs" / "reliability.md"
DT = 0.01
DELAY = 0.05
MAX_AGE = DELAY + 0.2  # the default max_age_s = T + 0.2 s
START = 1.0  # the first tick's time [s] (so that every stamp t - T is positive)


@pytest.fixture(scope="module")
def planar():
    config = load_experiment(TUNED, ["simulation.duration=1"])
    return config, assemble(config)


class ScriptedGate:
    """A real SampleGate whose reference can be overridden field by field (``override``): the
    supervisor takes any gate with this interface, and a gate that calls old data fresh is what
    the STALE_SAMPLE row of RUNNING guards against."""

    def __init__(self, gate: SampleGate) -> None:
        self.inner = gate
        self.override: dict[str, object] = {}

    def __getattr__(self, name: str) -> object:
        return getattr(self.inner, name)

    def reference(self, t: float) -> GateReference:
        return self.inner.reference(t)._replace(**self.override)


class Driver:
    """A supervisor of the planar arm at rest at q0, driven tick by tick: the robot state is
    given, not simulated (the supervisor only reads it), so each guard is met exactly."""

    def __init__(
        self, planar, with_joint_safety: bool = False, real_gate: bool = False, **safety: object
    ) -> None:
        config, parts = planar
        settings = SafetyConfig(**safety)
        gate = SampleGate(2, DELAY, settings.resolved_max_age_s(DELAY))
        self.gate = gate if real_gate else ScriptedGate(gate)
        """``real_gate``: the SampleGate itself, so that the supervisor's compiled steady tick
        (safety/steady_tick.py) runs; else a ScriptedGate (the Python path only)."""
        limits = resolve_torque_limits(settings, parts.robot.plant.model.effortLimit)
        self.q0 = np.array(parts.initial_state.q, dtype=float)
        self.p0 = np.array(parts.robot.plant.task_position(self.q0), dtype=float)
        safety_record = None
        if with_joint_safety:  # 1 rad/s on both joints, no nominal model (no brake)
            safety_record = joint_safety(np.ones(2), None, self.q0[None, :], DT)
        self.supervisor = SafetySupervisor(
            build_controller(config, parts.robot), self.gate, settings, limits, safety_record
        )
        self.t: float | None = None

    def fresh(self, t: float, offset: np.ndarray | None = None) -> list[HumanMessage]:
        """A message stamped t - T (the data the tick at t needs), at p0 (+ offset)."""
        position = self.p0 if offset is None else self.p0 + offset
        return [HumanMessage(t - DELAY, position, np.zeros(2), np.zeros(2))]

    def tick(
        self,
        after: float = DT,
        messages: Callable[[float], list[HumanMessage]] | None = None,
        q: np.ndarray | None = None,
        qdot: np.ndarray | None = None,
        position: np.ndarray | None = None,
    ) -> SupervisedOutput:
        t = START if self.t is None else self.t + after
        self.t = t
        return self.supervisor.step(
            t,
            self.q0 if q is None else q,
            np.zeros(2) if qdot is None else qdot,
            self.p0 if position is None else position,
            [] if messages is None else messages(t),
        )

    def rearm(self) -> Transition:
        assert self.t is not None
        return self.supervisor.rearm(self.t)


NAN_Q = np.array([math.nan, 0.0])
FAST = np.array([5.0, 0.0])  # rad/s, five times the 1 rad/s limit of with_joint_safety
NEAR_BOUND = np.array([0.399, 0.0])  # k_m = [0.4, 1.4]: margin 1 - 0.399/0.4 < 0.02
INJECTED = "injected by the test"


def to_starting(d: Driver) -> None:
    """STARTING after a first tick on the start pose (AWAITING_FIRST_SAMPLE)."""
    d.tick()


def to_running(d: Driver) -> None:
    d.tick(messages=d.fresh)


def to_holding(d: Driver) -> None:
    to_running(d)
    d.tick()  # no new message: the data ends before t - T


def to_stopped(d: Driver) -> None:
    to_running(d)
    d.tick(q=NAN_Q)


def to_armed(d: Driver) -> None:
    to_stopped(d)
    d.tick()  # a finite tick while stopped
    d.rearm()


REACH: dict[State, Callable[[Driver], None]] = {
    State.STARTING: lambda d: None,  # built, no tick yet
    State.RUNNING: to_running,
    State.HOLDING: to_holding,
    State.STOPPED: to_stopped,
    State.ARMED: to_armed,
}


def inject_controller_fault(d: Driver) -> None:
    def compute_into(measurement: object, buffer: object) -> None:
        raise BarrierViolation(INJECTED)

    # a controller that faults (the supervisor computes into its own buffer)
    d.supervisor.controller.compute_into = compute_into
    # and whose compiled step refuses every measurement (a last step at t = inf), so that the
    # compiled steady tick, which calls the compiled step itself, meets the fault too
    d.supervisor.controller.state.last_time[0] = math.inf


# What takes each row from its source state: (settings, action on the driver, fault kind).
Trigger = Callable[[Driver], SupervisedOutput | Transition]
Case = tuple[dict[str, object], Trigger, str | None]


def _controller_fault(d: Driver, messages: bool) -> SupervisedOutput:
    inject_controller_fault(d)
    return d.tick(messages=d.fresh if messages else None)


def _sample_lost(d: Driver) -> SupervisedOutput:
    assert d.t is not None
    getattr(d.gate, "inner", d.gate).clear(d.t)  # the gate forgets its data (as a re-arm does)
    return d.tick()


def _stale_while_fresh(d: Driver) -> SupervisedOutput:
    d.gate.override = {"fresh": True}  # a gate that calls 0.3 s old data fresh
    return d.tick(after=0.3)


CASES: dict[tuple[State, Event], Case] = {
    **{
        (s, Event.NON_FINITE_STATE): ({}, lambda d: d.tick(q=NAN_Q), "NonFiniteState")
        for s in (State.RUNNING, State.HOLDING)
    },
    (State.STARTING, Event.NON_FINITE_STATE): (  # after a finite first tick: q0 to hold
        {},
        lambda d: (d.tick(), d.tick(q=NAN_Q))[1],
        "NonFiniteState",
    ),
    (State.STOPPED, Event.REARM): ({}, lambda d: (d.tick(), d.rearm())[1], None),
    (State.ARMED, Event.REARM): ({}, Driver.rearm, None),
    (State.STARTING, Event.OPERATOR_STOP): (  # after a first tick: q0 to hold
        {},
        lambda d: (d.tick(), d.supervisor.stop(d.t or START, INJECTED))[1],
        "OperatorStop",
    ),
    **{
        (s, Event.OPERATOR_STOP): ({}, lambda d: d.supervisor.stop(d.t, INJECTED), "OperatorStop")
        for s in (State.RUNNING, State.HOLDING)
    },
    (State.ARMED, Event.RESUME): ({}, lambda d: d.tick(after=0.1, messages=d.fresh), None),
    (State.ARMED, Event.REARM_TIMEOUT): ({}, lambda d: d.tick(after=0.26), "SampleTimeout"),
    (State.RUNNING, Event.SAMPLE_LOST): ({}, _sample_lost, "SampleTimeout"),
    (State.HOLDING, Event.SAMPLE_LOST): ({}, _sample_lost, "SampleTimeout"),
    (State.STARTING, Event.STARTUP_TIMEOUT): (
        {},
        lambda d: (d.tick(), d.tick(after=0.26))[1],
        "SampleTimeout",
    ),
    (State.STARTING, Event.AWAITING_FIRST_SAMPLE): ({}, Driver.tick, None),
    **{
        (s, Event.FRESH_SAMPLE): ({}, lambda d: d.tick(messages=d.fresh), None)
        for s in CONTROLLED_STATES
    },
    (State.STARTING, Event.HOLD_TIMEOUT): (
        {"max_hold": 0},
        lambda d: d.tick(messages=lambda t: d.fresh(t - 0.05)),  # data 0.05 s short of t - T
        "SampleTimeout",
    ),
    (State.RUNNING, Event.HOLD_TIMEOUT): ({"max_hold": 0}, Driver.tick, "SampleTimeout"),
    (State.HOLDING, Event.HOLD_TIMEOUT): ({"max_hold": 1}, Driver.tick, "SampleTimeout"),
    (State.STARTING, Event.NO_FRESH_SAMPLE): (
        {},
        lambda d: d.tick(messages=lambda t: d.fresh(t - 0.05)),
        None,
    ),
    (State.RUNNING, Event.NO_FRESH_SAMPLE): ({}, Driver.tick, None),
    (State.HOLDING, Event.NO_FRESH_SAMPLE): ({}, Driver.tick, None),
    (State.RUNNING, Event.STALE_SAMPLE): ({"max_hold": 100}, _stale_while_fresh, "StaleSample"),
    (State.HOLDING, Event.STALE_SAMPLE): (
        {"max_hold": 100},
        lambda d: d.tick(after=0.3),
        "StaleSample",
    ),
    (State.STARTING, Event.JOINT_SPEED): (
        {"with_joint_safety": True},
        lambda d: d.tick(qdot=FAST),
        "JointSpeedFault",
    ),
    (State.RUNNING, Event.JOINT_SPEED): (
        {"with_joint_safety": True},
        lambda d: d.tick(messages=d.fresh, qdot=FAST),
        "JointSpeedFault",
    ),
    (State.HOLDING, Event.JOINT_SPEED): (
        {"with_joint_safety": True},
        lambda d: d.tick(qdot=FAST),
        "JointSpeedFault",
    ),
    (State.STARTING, Event.BARRIER_MARGIN): (
        {},
        lambda d: (d.tick(), d.tick(position=d.p0 + NEAR_BOUND))[1],  # the start pose is p0
        "BarrierMarginFault",
    ),
    (State.RUNNING, Event.BARRIER_MARGIN): (
        {},
        lambda d: d.tick(messages=lambda t: d.fresh(t, NEAR_BOUND)),
        "BarrierMarginFault",
    ),
    (State.HOLDING, Event.BARRIER_MARGIN): (
        {},
        lambda d: d.tick(position=d.p0 + NEAR_BOUND),  # the held sample is at p0
        "BarrierMarginFault",
    ),
    (State.STARTING, Event.CONTROLLER_FAULT): (
        {},
        lambda d: _controller_fault(d, False),
        "BarrierViolation",
    ),
    (State.RUNNING, Event.CONTROLLER_FAULT): (
        {},
        lambda d: _controller_fault(d, True),
        "BarrierViolation",
    ),
    (State.HOLDING, Event.CONTROLLER_FAULT): (
        {},
        lambda d: _controller_fault(d, False),
        "BarrierViolation",
    ),
}


def test_every_row_has_a_case_and_every_case_a_row():
    assert set(CASES) == {(row.source, row.event) for row in TRANSITIONS}
    assert len(TRANSITIONS) == len(CASES) == 34


def _driver(planar, options: dict[str, object], real_gate: bool = False) -> Driver:
    options = dict(options)
    with_joint_safety = bool(options.pop("with_joint_safety", False))
    return Driver(planar, with_joint_safety, real_gate, **options)


SCRIPTED_ONLY = {(State.RUNNING, Event.STALE_SAMPLE)}
"""Rows only a scripted gate reaches: a real gate's fresh sample is at most T old (its newest
stamp covers t - T), so it is never stale while fresh (the Python path keeps the guard)."""


@pytest.mark.parametrize("real_gate", [False, True], ids=["scripted_gate", "sample_gate"])
@pytest.mark.parametrize("row", TRANSITIONS, ids=lambda r: f"{r.source.name}-{r.event.name}")
def test_every_transition_is_taken_through_its_guard(planar, row: Transition, real_gate: bool):
    """Every row, with the Python path alone (a scripted gate) and with the compiled steady
    tick on (the real SampleGate): the steady tick hides no row."""
    if real_gate and (row.source, row.event) in SCRIPTED_ONLY:
        pytest.skip("a real gate is never stale while fresh")
    options, trigger, fault_kind = CASES[(row.source, row.event)]
    d = _driver(planar, options, real_gate)
    steady = d.supervisor.steady
    assert (steady is not None) is real_gate
    REACH[row.source](d)
    supervisor = d.supervisor
    assert supervisor.state is row.source
    faults_before = len(supervisor.faults)
    result = trigger(d)
    if isinstance(result, Transition):  # rearm returns its row
        taken: tuple[Transition, ...] = (result,)
    else:
        taken = result.transitions
        assert result.state is supervisor.state and result.mode is result.state.mode
        assert (result.fault is not None) == row.target.stopped
    assert taken[0].source is row.source and supervisor.state is taken[-1].target
    if row.event is Event.RESUME:  # the resumed tick goes on to choose its fresh reference
        assert taken == (row, Transition(State.RUNNING, Event.FRESH_SAMPLE, State.RUNNING,
                                         Action.RUN))  # fmt: skip
    else:
        assert taken[-1] == row
    for before, after in zip(taken[:-1], taken[1:], strict=True):  # a tick's rows chain
        assert after.source is before.target
    if row.action is Action.STOP:
        assert len(supervisor.faults) == faults_before + 1
        assert supervisor.fault is not None and supervisor.fault.kind == fault_kind
        assert supervisor.q_stop is not None  # the last finite q is held
        np.testing.assert_array_equal(supervisor.q_stop, d.q0)
    else:
        assert fault_kind is None and len(supervisor.faults) == faults_before
    if steady is not None and row == (State.RUNNING, Event.FRESH_SAMPLE, State.RUNNING, Action.RUN):
        assert steady.steady_ticks == 1  # this row, taken by the compiled steady tick


NOT_IN_TABLE = [
    (state, event)
    for state in State
    for event in Event
    if (state, event) not in {(row.source, row.event) for row in TRANSITIONS}
]


def test_the_pairs_outside_the_table_are_the_expected_ones():
    assert len(NOT_IN_TABLE) == len(State) * len(Event) - len(TRANSITIONS) == 41
    assert all((s, Event.NON_FINITE_STATE) in NOT_IN_TABLE for s in (State.STOPPED, State.ARMED))
    assert (State.RUNNING, Event.REARM) in NOT_IN_TABLE  # only a stopped supervisor re-arms


@pytest.mark.parametrize(
    ("state", "event"), NOT_IN_TABLE, ids=lambda x: x.name if hasattr(x, "name") else str(x)
)
def test_every_pair_outside_the_table_is_refused_and_the_state_is_kept(planar, state, event):
    with pytest.raises(IllegalTransition, match=f"no transition from {state.name} on {event.name}"):
        SUPERVISOR_TABLE.take(state, event)
    d = Driver(planar)
    REACH[state](d)
    supervisor = d.supervisor
    counters = supervisor.counters.as_dict()
    with pytest.raises(IllegalTransition, match=f"from {state.name} on {event.name}"):
        supervisor._take(event, 5.0, BarrierViolation(INJECTED))
    assert supervisor.state is state and supervisor.counters.as_dict() == counters


def test_the_table_has_one_row_per_pair_and_stops_only_into_stopped():
    second = Transition(State.RUNNING, Event.FRESH_SAMPLE, State.HOLDING, Action.HOLD)
    with pytest.raises(IllegalTransition, match="two rows from RUNNING on FRESH_SAMPLE"):
        TransitionTable([*TRANSITIONS, second])
    assert TransitionTable(TRANSITIONS).rows == TRANSITIONS
    for row in TRANSITIONS:
        assert (row.action is Action.STOP) == (row.target is State.STOPPED)
        assert (row.source in CONTROLLED_STATES) or row.source.stopped
    assert {row.event for row in TRANSITIONS} == set(Event)
    assert {row.target for row in TRANSITIONS} | {State.STARTING} == set(State)
    assert [s.mode for s in State] == [Mode.RUNNING, Mode.RUNNING, Mode.HOLDING, Mode.STOPPED,
                                       Mode.STOPPED]  # fmt: skip


def test_a_stop_without_its_fault_is_refused(planar):
    d = Driver(planar)
    to_running(d)
    with pytest.raises(IllegalTransition, match="a stop needs its fault"):
        d.supervisor._take(Event.BARRIER_MARGIN, 2.0)


# --------------------------------------------------------------------------- guards


@pytest.mark.parametrize(("after", "state"), [(MAX_AGE, State.STARTING), (0.26, State.STOPPED)])
def test_startup_waits_max_age_s_and_not_longer(planar, after, state):
    d = Driver(planar)
    d.tick()
    out = d.tick(after=after)  # t - t_start = 0.25 exactly (1.25 - 1.0), or beyond
    assert out.state is state
    assert out.transitions[-1].event is (
        Event.AWAITING_FIRST_SAMPLE if state is State.STARTING else Event.STARTUP_TIMEOUT
    )
    assert d.supervisor.counters.startup_steps == (2 if state is State.STARTING else 1)


@pytest.mark.parametrize("max_hold", [0, 1, 3])
def test_max_hold_periods_are_bridged_and_the_next_one_stops(planar, max_hold):
    d = Driver(planar, max_hold=max_hold)
    to_running(d)
    for holds in range(1, max_hold + 1):
        out = d.tick()
        assert out.state is State.HOLDING and out.counters.max_consecutive_holds == holds
        assert not out.adapted  # adaptation frozen while holding
    out = d.tick()
    assert out.state is State.STOPPED and out.transitions[-1].event is Event.HOLD_TIMEOUT
    assert f"for {max_hold + 1} control periods" in out.fault.reason


def test_a_fresh_sample_ends_a_run_of_holds(planar):
    d = Driver(planar, max_hold=2)
    to_running(d)
    d.tick()
    d.tick()
    assert d.tick(messages=d.fresh).state is State.RUNNING
    d.tick()
    assert d.tick().state is State.HOLDING  # the count started again
    assert d.supervisor.counters.max_consecutive_holds == 2


@pytest.mark.parametrize(("after", "state"), [(0.2, State.HOLDING), (0.21, State.STOPPED)])
def test_a_sample_older_than_max_age_s_stops(planar, after, state):
    d = Driver(planar, max_hold=100)
    to_running(d)  # newest stamp t - T: its age is T + after
    out = d.tick(after=after)
    assert out.state is state
    if state is State.STOPPED:
        assert out.fault.kind == "StaleSample" and "max_age_s = 0.25" in out.fault.reason


@pytest.mark.parametrize(
    ("after", "state"), [(MAX_AGE - 1e-6, State.ARMED), (MAX_AGE + 1e-6, State.STOPPED)]
)
def test_a_rearm_waits_max_age_s_for_fresh_data(planar, after, state):
    d = Driver(planar)
    to_armed(d)
    out = d.tick(after=after)
    assert out.state is state and out.mode is Mode.STOPPED
    assert out.transitions == (() if state is State.ARMED else (
        Transition(State.ARMED, Event.REARM_TIMEOUT, State.STOPPED, Action.STOP),
    ))  # fmt: skip


def test_resume_needs_a_sample_stamped_after_the_rearm_and_a_finite_state(planar):
    d = Driver(planar)
    to_armed(d)
    assert d.t is not None
    armed_at = d.t
    out = d.tick(messages=lambda t: [HumanMessage(armed_at, d.p0, np.zeros(2), np.zeros(2))])
    assert out.state is State.ARMED and out.counters.rejected_stale == 1  # no replay
    out = d.tick(after=0.1, q=NAN_Q, messages=d.fresh)  # stamped 0.06 s after the re-arm
    assert out.counters.accepted == 2 and d.supervisor.gate.reference(d.t).fresh
    assert out.state is State.ARMED and out.transitions == ()  # no resume on a NaN state
    out = d.tick(messages=d.fresh)
    assert out.state is State.RUNNING and out.transitions[0].event is Event.RESUME
    assert d.supervisor.q_stop is None and d.supervisor.fault is None


@pytest.mark.parametrize(("offset", "state"), [(0.16, State.RUNNING), (0.399, State.STOPPED)])
def test_the_barrier_margin_stops_below_barrier_margin_stop(planar, offset, state):
    d = Driver(planar, barrier_margin_stop=0.5)  # 1 - 0.16/0.4 = 0.6, 1 - 0.399/0.4 < 0.01
    out = d.tick(messages=lambda t: d.fresh(t, np.array([offset, 0.0])))
    assert out.state is state
    if state is State.STOPPED:
        assert "barrier margin 0.0025 < barrier_margin_stop = 0.5" in out.fault.reason
        assert out.diagnostics is None  # the controller was not asked


def test_a_non_finite_state_while_stopped_is_no_new_fault(planar):
    d = Driver(planar)
    to_stopped(d)
    out = d.tick(q=NAN_Q)
    assert out.state is State.STOPPED and out.transitions == () and len(d.supervisor.faults) == 1
    assert np.all(np.isfinite(out.torque))


# --------------------------------------------------------------------------- refusals


def _reference(supervisor: SafetySupervisor, t: float) -> tuple[object, ...]:
    reference = supervisor.gate.reference(t)
    sample = reference.sample
    position = None if sample is None else sample.position.tolist()
    return position, reference.fresh, reference.age_s, reference.newest_stamp_s


def _snapshot(supervisor: SafetySupervisor) -> tuple[object, ...]:
    status = supervisor.status
    return (
        supervisor.state,
        supervisor.counters.as_dict(),
        len(supervisor.faults),
        status.last_step_time_s,
        status.holds,
        status.armed_at_s,
        status.last_used_stamp_s,
        None if status.q_stop is None else status.q_stop.tolist(),
        None if status.last_finite_q is None else status.last_finite_q.tolist(),
        supervisor.gate.accepted,
        supervisor.gate.rejected_stale,
        _reference(supervisor, status.last_step_time_s or START),
        supervisor.controller.state.zeta_j.tolist(),
        supervisor.controller.state.zeta_y.tolist(),
    )


BAD_STEPS = [
    ("q", np.array([1 + 1j, 0.5]), "q: expected a numeric vector of real numbers", "complex"),
    ("q", np.array([True, False]), "q: expected a numeric vector of real numbers", "bool"),
    ("q", [True, False], "q: expected a numeric vector of real numbers", "bool"),
    ("qdot", np.array([0j, 0j]), "qdot: expected a numeric vector of real numbers", "complex"),
    ("qdot", [False, False], "qdot: expected a numeric vector of real numbers", "bool"),
    ("position", np.array([0.5 + 0j, 0.2]), "position: expected a numeric vector", "complex"),
    ("t", True, "t must be a real number", "True"),
    ("t", 1.0 + 0j, "t must be a real number", r"\(1\+0j\)"),
    ("t", math.nan, "t must be a real number", "nan"),
    ("t", START, "t must increase from step to step", r"after the step at t = 1.0[12]"),
    ("t", START - 1.0, "t must increase from step to step", "got t = 0.0 s"),
]


@pytest.mark.parametrize("state", [State.RUNNING, State.HOLDING, State.STOPPED, State.ARMED])
@pytest.mark.parametrize(("field", "value", "message", "shown"), BAD_STEPS)
def test_a_bad_step_is_refused_with_the_state_unchanged(
    planar, state, field, value, message, shown
):
    d = Driver(planar)
    REACH[state](d)
    if state is State.RUNNING:
        d.tick(messages=d.fresh)  # every state at t >= 1.01 (t = START is then in the past)
    supervisor = d.supervisor
    assert supervisor.state is state
    before = _snapshot(supervisor)
    q, p = d.q0, d.p0
    good = {"t": d.t + DT, "q": q, "qdot": np.zeros(2), "position": p, "messages": d.fresh(d.t)}
    with pytest.raises(InputError, match=f"SafetySupervisor.step: {message}.*{shown}"):
        supervisor.step(**{**good, field: value})
    assert _snapshot(supervisor) == before


@pytest.mark.parametrize(
    ("value", "message"),
    [
        (START, "is before the last step at t = 1.02 s; re-arm at the current time"),
        (math.nan, "t must be a real number"),
        (False, "t must be a real number"),
        (2j, "t must be a real number"),
    ],
)
def test_a_rearm_in_the_past_or_not_a_time_is_refused_with_the_state_unchanged(
    planar, value, message
):
    d = Driver(planar)
    to_stopped(d)  # last step at t = 1.01
    d.tick()  # and at 1.02, stopped
    supervisor = d.supervisor
    before = _snapshot(supervisor)
    with pytest.raises(InputError, match="SafetySupervisor.rearm: .*" + re.escape(message)):
        supervisor.rearm(value)
    assert _snapshot(supervisor) == before and supervisor.state is State.STOPPED
    assert supervisor.rearm(1.02).target is State.ARMED  # the last step's time is the present
    armed = _snapshot(supervisor)
    with pytest.raises(InputError, match="is before the last step"):
        supervisor.rearm(1.015)  # nor while armed
    assert _snapshot(supervisor) == armed


def test_rearm_is_refused_unless_stopped_and_with_something_to_hold(planar):
    d = Driver(planar)
    with pytest.raises(InputError, match="the supervisor is STARTING .mode RUNNING., not STOP"):
        d.supervisor.rearm(0.0)
    to_running(d)
    d.tick()
    with pytest.raises(InputError, match="the supervisor is HOLDING"):
        d.supervisor.rearm(d.t)
    nan_first = Driver(planar)
    nan_first.tick(q=NAN_Q)  # stopped on the first tick: no finite q to hold
    before = _snapshot(nan_first.supervisor)
    with pytest.raises(InputError, match="no finite robot state to resume from"):
        nan_first.rearm()
    assert _snapshot(nan_first.supervisor) == before


# --------------------------------------------------------------------------- docs

BEGIN, END = "<!-- supervisor-tables:begin", "<!-- supervisor-tables:end -->"


def test_the_docs_print_the_tables_the_code_has():
    text = RELIABILITY.read_text(encoding="utf-8")
    start = text.index(BEGIN)
    body = text[text.index("\n", start) + 1 : text.index(END)]
    assert body == state_table_markdown() + "\n" + transition_table_markdown()
    for row in TRANSITIONS:  # and the Markdown rows name what the rows hold
        assert f"| {row.source.name} | {row.event.name} | {row.event.guard} |" in body


def _same(a: object, b: object, name: str) -> None:
    """a and b equal bit for bit (arrays, named tuples field by field, NaN == NaN)."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        assert type(a) is type(b), name
        np.testing.assert_array_equal(a, b, err_msg=name)
    elif isinstance(a, tuple) and hasattr(a, "_fields"):
        assert type(a) is type(b), name
        for field in a._fields:
            _same(getattr(a, field), getattr(b, field), f"{name}.{field}")
    else:
        assert a == b or (a != a and b != b), name


def _refused_from_now(d: Driver) -> None:
    """The compiled controller step refuses every measurement from now (a last step at
    t = inf): a genuine controller fault, met by both paths."""
    d.supervisor.controller.state.last_time[0] = math.inf


GUARDS = {
    "hold": ({}, None, Driver.tick, LEFT_NOT_FRESH, State.HOLDING),
    "barrier_margin": (
        {}, None, lambda d: d.tick(messages=lambda t: d.fresh(t, NEAR_BOUND)), LEFT_MARGIN,
        State.STOPPED,
    ),
    "joint_speed": (
        {"with_joint_safety": True}, None, lambda d: d.tick(messages=d.fresh, qdot=FAST),
        LEFT_JOINT_SPEED, State.STOPPED,
    ),
    "controller": (
        {}, _refused_from_now, lambda d: d.tick(messages=d.fresh), LEFT_CONTROLLER,
        State.STOPPED,
    ),
    "torque_guard": (  # a command far from the last one: the rate limit clips it
        {"torque_rate_limit": 1.0}, None,
        lambda d: d.tick(messages=lambda t: d.fresh(t, np.array([0.2, 0.0]))), LEFT_GUARD,
        State.RUNNING,
    ),
    "non_finite_state": (  # the steady tick's own first test (the Python path's all_finite3)
        {}, None, lambda d: d.tick(q=NAN_Q), LEFT_NON_FINITE_STATE, State.STOPPED,
    ),
}  # fmt: skip
"""What makes a RUNNING tick leave the steady tick: (settings, a preparation, the tick, the
reason it reports, or None when it is not even tried, and the state after)."""


def _steady_and_python_drivers(planar, options: dict):
    """Two drivers of one setting: one with the steady tick, one on the Python path alone,
    and the first one's steady tick."""
    fast, python = _driver(planar, options, True), _driver(planar, options, True)
    python.supervisor.steady = None  # the Python path alone
    steady = fast.supervisor.steady
    assert steady is not None
    return fast, python, steady


@pytest.mark.parametrize("guard", list(GUARDS))
def test_the_steady_tick_runs_steady_ticks_and_leaves_on_each_guard(planar, guard):
    """Three fresh RUNNING ticks are done by the compiled steady tick; the guard's tick is left
    to the Python path (its reason counted) and takes its row there, and the tick after it is
    not tried (stopped, holding, or after a tick the torque guard limited); every tick is bit
    for bit the tick of the same supervisor without the steady tick."""
    options, prepare, trigger, reason, after = GUARDS[guard]
    fast, python, steady = _steady_and_python_drivers(planar, options)
    outputs: list[list[SupervisedOutput]] = [[], []]
    for k, d in enumerate((fast, python)):
        to_running(d)
        for _ in range(3):
            outputs[k].append(d.tick(messages=d.fresh))
        if d is fast:
            assert steady.steady_ticks == 3 and sum(steady.left.values()) == 0
        if prepare is not None:
            prepare(d)
        outputs[k].append(trigger(d))
        outputs[k].append(trigger(d))  # stopped, holding, or (the guard) not tried again
    assert steady.steady_ticks == 3
    assert {k: v for k, v in steady.left.items() if v} == ({} if reason is None else {reason: 1})
    assert fast.supervisor.state is python.supervisor.state is after
    for i, (a, b) in enumerate(zip(*outputs, strict=True)):
        _same(a, b, f"tick {i}")
    _same(fast.supervisor.counters.snapshot(), python.supervisor.counters.snapshot(), "counters")
    for name in ("zeta_j", "zeta_y", "previous_qdot_r", "last_time"):
        a, b = (getattr(d.supervisor.controller.state, name) for d in (fast, python))
        np.testing.assert_array_equal(a, b, err_msg=name)


def test_the_steady_tick_follows_a_replaced_controller_state_and_buffer(planar):
    """The steady tick holds the controller's state record and the tick buffer on the
    compiled side (``held_records``): after ``controller.reset()`` (a new state record) and
    with another buffer it steps the new ones, tick for tick the Python path's."""
    fast, python, steady = _steady_and_python_drivers(planar, {})
    outputs: list[list[SupervisedOutput]] = [[], []]
    for k, d in enumerate((fast, python)):
        to_running(d)
        for _ in range(3):
            outputs[k].append(d.tick(messages=d.fresh))
        old_state = d.supervisor.controller.state
        d.supervisor.controller.reset()
        assert d.supervisor.controller.state is not old_state
        for _ in range(3):
            outputs[k].append(d.tick(messages=d.fresh))
        d.supervisor._own_buffer = None  # step's next tick: a new buffer
        for _ in range(2):
            outputs[k].append(d.tick(messages=d.fresh))
        assert d.supervisor.controller.state.steps[0] > 0  # the new record was stepped
    assert steady.steady_ticks == 8 and sum(steady.left.values()) == 0
    for i, (a, b) in enumerate(zip(*outputs, strict=True)):
        _same(a, b, f"tick {i}")
    for name in ("zeta_j", "zeta_y", "previous_qdot_r", "last_time", "steps"):
        a, b = (getattr(d.supervisor.controller.state, name) for d in (fast, python))
        np.testing.assert_array_equal(a, b, err_msg=name)


def _message_kinds(d: Driver, kind: str) -> Callable[[float], list[HumanMessage]]:
    """The messages of one tick at t: ``fresh`` (one of the step's types), ``duplicate`` (the
    last fresh stamp again: stale), ``future`` (stamped 1 s after t), ``nan`` (a NaN position),
    ``two`` (two fresh messages, the gate's Python receive), ``int_stamp`` (an int stamp: not
    of the step's types)."""

    def messages(t: float) -> list[HumanMessage]:
        (fresh,) = d.fresh(t)
        if kind == "duplicate":
            return [fresh._replace(stamp_s=t - DT - DELAY)]
        if kind == "future":
            return [fresh._replace(stamp_s=t + 1.0)]
        if kind == "nan":
            return [fresh._replace(position=np.array([math.nan, 0.0]))]
        if kind == "two":
            return [fresh._replace(stamp_s=t - DELAY - DT / 2), fresh]
        if kind == "int_stamp":
            return [fresh._replace(stamp_s=round(t - DELAY))]
        return [fresh]

    return messages


def test_the_steady_tick_receives_its_message_as_the_gate_would(planar):
    """A RUNNING tick with one message of the step's types receives it inside the compiled
    call (``steady_tick_receiving``: the gate's own ``receive_checked``, every verdict), any
    other list through ``SampleGate.receive`` first, and a message that must grow the ring
    leaves it (``LEFT_RING_FULL``) for the gate's Python path: tick for tick, counter for
    counter, the supervisor without the steady tick, the gates' counts and retained samples
    equal."""
    fast, python, steady = _steady_and_python_drivers(planar, {})
    calls = []
    receiving = steady._call_receiving

    def spy(*arguments):
        calls.append(arguments[4])  # the message's stamp
        return receiving(*arguments)

    steady._call_receiving = spy
    pattern = ("fresh",) * 3 + ("duplicate", "fresh", "fresh", "future", "fresh", "fresh", "nan")
    pattern += ("fresh", "fresh", "two", "fresh", "int_stamp", "fresh")
    kinds = [pattern[i % len(pattern)] for i in range(260)]  # (past the ring's 64 and 128 slots)
    outputs: list[list[SupervisedOutput]] = [[], []]
    received_inside: set[str] = set()  # the kinds whose tick passed its message to the call
    for k, d in enumerate((fast, python)):
        to_running(d)
        for kind in kinds:
            before = len(calls)
            outputs[k].append(d.tick(messages=_message_kinds(d, kind)))
            if len(calls) > before:
                received_inside.add(kind)
    assert received_inside == {"fresh", "duplicate", "future", "nan"}
    for i, (a, b) in enumerate(zip(*outputs, strict=True)):
        _same(a, b, f"tick {i} ({kinds[i]})")
    _same(fast.supervisor.counters.snapshot(), python.supervisor.counters.snapshot(), "counters")
    gates = [d.supervisor.gate for d in (fast, python)]
    assert isinstance(gates[0], SampleGate) and isinstance(gates[1], SampleGate)
    np.testing.assert_array_equal(gates[0].memory.counts, gates[1].memory.counts)
    np.testing.assert_array_equal(gates[0].memory.last_position, gates[1].memory.last_position)
    assert gates[0].size == gates[1].size and gates[0].newest_stamp_s == gates[1].newest_stamp_s
    counts = fast.supervisor.counters
    assert counts.rejected_stale > 0 and counts.rejected_future > 0
    assert counts.rejected_non_finite > 0
    assert steady.left[LEFT_RING_FULL] >= 1  # the ring grew: the gate's Python path took it
    assert steady.steady_ticks > 100
