"""The supervisor's own-loop form (issue 18, item 1): ``SafetySupervisor.step_into`` writes a
tick into a :class:`SupervisedBuffer` the caller owns, ``SampleGate.reference_into`` the
delayed human into a :class:`HumanSampleBuffer`.

Checked here, never by timing: ``step`` (a wrapper that copies the buffer out) and
``step_into`` give the same ticks bit for bit, running, holding and stopped; a warm running
tick of ``step_into`` allocates no NumPy array outside the compiled calls (tracemalloc); a
foreign buffer is refused by name with the state unchanged.
"""

from __future__ import annotations

import re
import sys
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

import safesync.human.delay_line as delay_line
import safesync.safety.supervisor as supervisor_module
import safesync.safety.supervisor_records as supervisor_records
import safesync.safety.tick_values as tick_values
from safesync.assembly.assembly import assemble, build_control_loop
from safesync.control.synchronization_controller import CommitReport, Measurement
from safesync.exceptions import InputError
from safesync.human.delay_line import HumanSampleBuffer
from safesync.human.trajectory import HumanSample
from safesync.safety.sample_gate import GateReference
from safesync.safety.supervised_buffer import SupervisedBuffer
from safesync.safety.supervisor import Mode
from safesync.safety.tick_values import TickInputs
from safesync.settings import load_experiment
from safesync.simulation.integrators import PlantState, rk4_hold

ROOT = Path(__file__).resolve().parents[1]
CHANNEL = ROOT / "configs" / "paper_planar2dof_tuned_channel.yaml"
TICKS = 200
"""Recorded ticks: the first human sample arrives after 43 start-up ticks, one hold on the way."""


def _fresh(config):
    parts = assemble(config)
    return build_control_loop(config, parts)


@pytest.fixture(scope="module")
def recorded():
    """The config, and the inputs of a 2 s closed-loop run of the supervisor (t, q, qdot, p,
    messages per tick), recorded once through the allocating ``step``."""
    config = load_experiment(CHANNEL, ["simulation.duration=2"])
    parts = assemble(config)
    loop = build_control_loop(config, parts)
    supervisor, plant = loop.supervisor, parts.robot.plant
    dt, h = supervisor.period_s, parts.simulation.plant_dt
    state = PlantState(np.array(parts.initial_state.q), np.array(parts.initial_state.v))
    ticks = []
    for k in range(TICKS):
        t = k * dt
        p = np.ascontiguousarray(plant.task_position(state.q), dtype=np.float64)
        messages = list(loop.channel.deliveries(t - dt, t))
        out = supervisor.step(t, state.q, state.v, p, messages)
        ticks.append((t, state.q.copy(), state.v.copy(), p, messages))
        state = rk4_hold(plant, state, out.torque, h, parts.simulation.substeps)
    counters = supervisor.counters
    assert counters.running_steps == TICKS - 1 and counters.holding_steps == 1
    assert counters.accepted > 50 and counters.startup_steps > 0
    return config, ticks


def _same(a, b, name):
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        assert type(a) is type(b), name
        np.testing.assert_array_equal(a, b, err_msg=name)
        assert a.dtype == b.dtype, name
    elif isinstance(a, tuple) and hasattr(a, "_fields"):
        assert type(a) is type(b), name
        for field in a._fields:
            _same(getattr(a, field), getattr(b, field), f"{name}.{field}")
    else:
        assert a == b or (a != a and b != b), name  # NaN == NaN


def test_step_into_gives_steps_ticks_bit_for_bit(recorded):
    """Running, holding, a non-finite state's stop and stopped ticks: the buffer's tick copied
    out equals ``step``'s, field by field, and the controllers end in the same state."""
    config, ticks = recorded
    allocating, fast = _fresh(config).supervisor, _fresh(config).supervisor
    out = fast.new_buffer()
    inputs = list(ticks)
    t, q, qdot, p, _ = ticks[-1]
    inputs += [(t + 0.01, q * np.nan, qdot, p, []), (t + 0.02, q, qdot, p, [])]  # a stop
    inputs += [(t + 0.01 * k, q, qdot, p, []) for k in range(3, 8)]  # stopped ticks
    for t, q, qdot, p, messages in inputs:
        expected = allocating.step(t, q, qdot, p, messages)
        assert fast.step_into(t, q, qdot, p, messages, out) is out
        got = out.output()
        for field in expected._fields:
            _same(getattr(got, field), getattr(expected, field), field)
        assert got.counters.as_dict() == expected.counters.as_dict()
        np.testing.assert_array_equal(out.torque, expected.torque)
    assert expected.mode is Mode.STOPPED and expected.diagnostics is None
    assert fast.counters.as_dict() == allocating.counters.as_dict()
    for a, b in zip(fast.controller.state, allocating.controller.state, strict=True):
        np.testing.assert_array_equal(a, b)


def test_the_steady_tick_gives_the_python_paths_ticks_bit_for_bit(recorded):
    """The recorded closed loop (start-up, a hold, running ticks with and without messages)
    through a supervisor with the compiled steady tick and one without (``steady = None``):
    every tick equal field by field, the controllers' and checks' states equal at the end; the
    steady tick did most running ticks (so the comparison is of the two paths)."""
    config, ticks = recorded
    fast, python = _fresh(config).supervisor, _fresh(config).supervisor
    python.steady = None
    steady = fast.steady
    assert steady is not None
    for t, q, qdot, p, messages in ticks:
        expected = python.step(t, q, qdot, p, messages)
        got = fast.step(t, q, qdot, p, messages)
        for field in expected._fields:
            _same(getattr(got, field), getattr(expected, field), field)
    assert steady.steady_ticks > TICKS // 2
    assert fast.counters.as_dict() == python.counters.as_dict()
    for a, b in zip(fast.controller.state, python.controller.state, strict=True):
        np.testing.assert_array_equal(a, b)
    for a, b in zip(fast.checks.state, python.checks.state, strict=True):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(fast.guard.previous, python.guard.previous)


def test_reference_into_answers_references_sample_bit_for_bit(recorded):
    config, ticks = recorded
    loop = _fresh(config)
    gate = loop.supervisor.gate
    buffer = gate.new_buffer()
    for t, *_, messages in ticks:
        gate.receive(messages, now_s=t)
        expected, got = gate.reference(t), gate.reference_into(t, buffer)
        assert (got.fresh, got.age_s, got.newest_stamp_s) == expected[1:]
        if expected.sample is None:
            assert got.sample is None
            continue
        assert got.sample.position is buffer.position  # the buffer's arrays
        assert expected.sample.position is not gate.reference(t).sample.position  # copies
        _same(got.sample, expected.sample, "sample")


def test_step_into_refuses_a_foreign_buffer_by_name(recorded):
    config, ticks = recorded
    supervisor, other = _fresh(config).supervisor, _fresh(
        load_experiment(ROOT / "configs/ur5_3dof.yaml", ["safety.max_hold=20"])
    ).supervisor
    t, q, qdot, p, messages = ticks[0]
    for foreign in (other.new_buffer(), supervisor.controller.new_buffer(), None):
        with pytest.raises(InputError, match=re.escape("out: expected a SupervisedBuffer of")):
            supervisor.step_into(t, q, qdot, p, messages, foreign)  # type: ignore[arg-type]
    assert supervisor.counters.steps == 0 and supervisor.status.last_step_time_s is None
    with pytest.raises(InputError, match=re.escape("buffer: expected a HumanSampleBuffer of")):
        supervisor.gate.reference_into(0.0, HumanSampleBuffer(3))


class _Outside:
    """The tracemalloc peak outside the compiled calls of a tick (as in
    tests/test_own_loop_api.py): each compiled entry wrapped so that the peak before it is
    kept and the peak is reset after it (numba's scratch inside the compiled code is traced
    too, through the raw allocator, and is not the Python loop's)."""

    def __init__(self):
        self.peak = 0

    def wrap(self, real):
        def wrapped(*args):
            before = tracemalloc.get_traced_memory()[1]
            if before > self.peak:
                self.peak = before
            result = real(*args)
            tracemalloc.reset_peak()
            return result

        return wrapped

    def measure(self, run, ticks, counted):
        """The median over the ``counted`` ones of ``ticks`` (each ``run(k)`` in order) of a
        tick's peak above its start [bytes]."""
        peaks = []
        tracemalloc.start()
        try:
            for k in ticks:
                self.peak = 0
                tracemalloc.reset_peak()
                start = tracemalloc.get_traced_memory()[0]
                run(k)
                if k in counted:
                    peaks.append(max(self.peak, tracemalloc.get_traced_memory()[1]) - start)
        finally:
            tracemalloc.stop()
        return float(np.median(peaks))


ARRAY_OBJECT_BYTES = sys.getsizeof(np.empty(0))
"""The smallest NumPy array object (an empty array's header): any array, view or copy."""


class _Records:
    """The calibration tick: the Python records a supervised tick is made of (its checked
    inputs, the gate's reference and its sample, the reference choice, the checks' verdict,
    the controller's measurement, its pending step and commit report, the transitions; named
    tuples of references and floats),
    made as ``step_into`` makes them, around one no-op compiled call."""

    def __init__(self, probe):
        self.probe = probe
        self.taken = []

    def step_into(self, t, q, qdot, position, messages, out):
        inputs = TickInputs(t + 0.0, q, qdot, position, messages, True)
        self.taken.clear()
        self.taken.append(None)
        sample = HumanSample(t - 0.5, position, position, position)
        reference = GateReference(sample, True, t - 0.25, t - 0.125)
        choice = supervisor_module._Choice(sample, False)
        checked = supervisor_module._Checked(False)
        measurement = Measurement(t, q, qdot, position, sample)
        pending = (t + 0.0, position, out)  # the controller's step between compute and commit
        report = CommitReport(True, False, False)
        self.probe(inputs, reference, choice, checked, measurement, pending, report)
        out.transitions = tuple(self.taken)


def _wrap_compiled(supervisor, outside, monkeypatch):
    """Every compiled call of a supervised tick through ``outside``'s wrapper."""
    controller = supervisor.controller
    for owner, name in (
        (controller, "_checked_compute"), (controller, "_commit_step"),
        (supervisor.guard, "_guard_into"), (supervisor.checks, "_check"),
        (supervisor.steady, "_call"),
    ):  # fmt: skip
        monkeypatch.setattr(owner, name, outside.wrap(getattr(owner, name)))
    delay_line._query_packed()
    monkeypatch.setattr(delay_line, "_QUERY_PACKED", [outside.wrap(delay_line._QUERY_PACKED[0])])
    for module, name in (
        (tick_values, "all_finite3"), (supervisor_records, "any_each"), (delay_line, "ring_push")
    ):
        monkeypatch.setattr(module, name, outside.wrap(getattr(module, name)))


def test_a_warm_running_tick_allocates_no_numpy_array(recorded, monkeypatch):
    """step_into over the warm running ticks without a message (the gate's receive stores an
    accepted sample's copies): the traced peak outside the compiled calls is within one array
    object of a calibration tick that makes the Python records a tick is made of (its inputs,
    the gate's reference and its sample, the reference choice, the checks' verdict, the
    measurement, the transitions and the time values), alive at once; the allocating ``step``,
    measured the same way, rises by many arrays above it (the measure sees them)."""
    config, ticks = recorded
    warm = range(60, TICKS)
    quiet = {k for k in warm if not ticks[k][4]}
    assert len(quiet) > 50
    fast, allocating = _fresh(config).supervisor, _fresh(config).supervisor
    for supervisor in (fast, allocating):
        for k in range(warm[0]):
            supervisor.step(*ticks[k])
    out = fast.new_buffer()
    outside = _Outside()
    _wrap_compiled(fast, outside, monkeypatch)
    t, q, qdot, p, messages = ticks[warm[0]]
    records = _Records(outside.wrap(lambda *args: None))

    def calibration_tick(k):
        records.step_into(*ticks[k], out)

    def fast_tick(k):
        fast.step_into(*ticks[k], out)

    def slow_tick(k):
        allocating.step(*ticks[k])

    floor = outside.measure(calibration_tick, warm, quiet)
    fast_peak = outside.measure(fast_tick, warm, quiet)
    print(f"floor {floor} fast {fast_peak}")
    assert fast_peak - floor < ARRAY_OBJECT_BYTES
    assert out.mode is Mode.RUNNING and out.controlled and fast.counters.stops == 0
    _wrap_compiled(allocating, outside, monkeypatch)
    assert outside.measure(slow_tick, warm, quiet) - floor > 10 * ARRAY_OBJECT_BYTES


def test_the_buffer_is_overwritten_in_place(recorded):
    config, ticks = recorded
    supervisor = _fresh(config).supervisor
    out = supervisor.new_buffer()
    arrays = (out.torque, out.unguarded_torque, out.sample.position, out.control.eta)
    for tick in ticks[:60]:
        supervisor.step_into(*tick, out)
    assert (out.torque, out.unguarded_torque, out.sample.position, out.control.eta) == arrays
    assert isinstance(out, SupervisedBuffer) and out.reference is not None
    assert out.counters is supervisor.counters  # live, not a copy
