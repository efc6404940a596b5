"""The own-loop API's fast forms (issue 18, item 1): ``SynchronizationController.step_into`` /
``compute_into`` and ``DelayedSource.delayed_into`` write into buffers the caller owns.

Checked here, never by timing: they command the allocating forms' torques bit for bit (one
compiled function behind both), they allocate no NumPy array per tick once warm (tracemalloc),
and every refusal is a typed error that leaves the controller's and the source's state as it
was.
"""

from __future__ import annotations

import math
import re
import sys
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from safesync.assembly.assembly import assemble, build_controller
from safesync.control.synchronization_controller import ControlBuffer, Measurement
from safesync.exceptions import InputError, MeasurementError, SafesyncError
from safesync.human import HumanSample
from safesync.settings import load_experiment

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def ur5():
    config = load_experiment(ROOT / "configs/ur5_3dof.yaml", ["simulation.duration=0.5"])
    parts = assemble(config)
    q = np.array(parts.initial_state.q, dtype=float)
    return config, parts, q, parts.robot.plant.task_position(q)


def _ticks(parts, count):
    period = parts.simulation.control_dt
    return [float(k) * period for k in range(count)]


def _measurements(parts, q, p, count):
    """A run of measurements at rest at q (the delayed human from the allocating source)."""
    source = parts.delayed_human.fresh()
    qdot = np.zeros(parts.robot.dof)
    return [Measurement(t, q, qdot, p, source.delayed(t)) for t in _ticks(parts, count)]


def test_the_fast_forms_give_the_allocating_forms_results_bit_for_bit(ur5):
    config, parts, q, p = ur5
    allocating, fast = build_controller(config, parts.robot), build_controller(config, parts.robot)
    slow_source, fast_source = parts.delayed_human.fresh(), parts.delayed_human.fresh()
    buffer, reference = fast.new_buffer(), fast_source.new_buffer()
    qdot = np.zeros(parts.robot.dof)
    for t in _ticks(parts, 60):
        human = slow_source.delayed(t)
        human_fast = fast_source.delayed_into(t, reference)
        assert human_fast.time == human.time
        for a, b in zip(human_fast[1:], human[1:], strict=True):
            np.testing.assert_array_equal(a, b)
        expected = allocating.step(Measurement(t, q, qdot, p, human))
        fast.step_into(Measurement(t, q, qdot, p, human_fast), buffer)
        got = buffer.output()
        np.testing.assert_array_equal(got.torque, expected.torque)
        for name, value in expected.diagnostics._asdict().items():
            np.testing.assert_array_equal(getattr(got.diagnostics, name), value, err_msg=name)
    for a, b in zip(fast.state, allocating.state, strict=True):
        np.testing.assert_array_equal(a, b)


def test_compute_into_and_commit_equal_step_into(ur5):
    config, parts, q, p = ur5
    one, two = build_controller(config, parts.robot), build_controller(config, parts.robot)
    first, second = one.new_buffer(), two.new_buffer()
    for measurement in _measurements(parts, q, p, 30):
        one.step_into(measurement, first)
        two.compute_into(measurement, second)
        two.commit(True)
        np.testing.assert_array_equal(first.torque, second.torque)
    for a, b in zip(one.state, two.state, strict=True):
        np.testing.assert_array_equal(a, b)


def test_the_buffer_is_overwritten_in_place(ur5):
    """The caller's buffer holds the same arrays every tick (what the docs promise)."""
    config, parts, q, p = ur5
    controller = build_controller(config, parts.robot)
    buffer = controller.new_buffer()
    torque = buffer.torque
    measurements = _measurements(parts, q, p, 3)
    assert controller.step_into(measurements[0], buffer) is buffer
    before = torque.copy()
    controller.step_into(measurements[2], buffer)
    assert buffer.torque is torque and not np.array_equal(before, torque)
    assert buffer.stack_size == controller.state.stack_size[0]


class _Outside:
    """The tracemalloc peak above a baseline outside the compiled calls of a tick: each entry
    point wrapped so that the peak before it is kept and the peak is reset after it (numba's
    own scratch inside the compiled step, the same as in the compiled loop, is not counted)."""

    def __init__(self, *owners_and_names):
        self.peak = 0
        for owner, name in owners_and_names:
            real = getattr(owner, name)
            setattr(owner, name, self._wrap(real))

    def _wrap(self, real):
        def wrapped(*args):
            before = tracemalloc.get_traced_memory()[1]
            if before > self.peak:
                self.peak = before
            result = real(*args)
            tracemalloc.reset_peak()
            return result

        return wrapped

    def measure(self, run, ticks):
        """Peak above the start over ``ticks`` calls of ``run(k)`` [bytes]."""
        run(0)
        run(1)
        tracemalloc.start()
        try:
            run(2)
            self.peak = 0
            tracemalloc.reset_peak()
            start = tracemalloc.get_traced_memory()[0]
            for k in range(3, ticks):
                run(k)
            end_peak = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
        return max(self.peak, end_peak) - start


ARRAY_OBJECT_BYTES = sys.getsizeof(np.empty(0))
"""The smallest NumPy array object (an empty array's header, no data): an allocation of any
array, view or copy, raises the peak by at least this much."""


class _NoOp:
    """Stand-ins of the compiled entry points for the calibration tick."""

    @staticmethod
    def _checked_step(*args):
        return (0, -1)

    @staticmethod
    def _feed_and_query(*args):
        return -1


def test_no_numpy_array_is_allocated_per_tick_once_warm(ur5):
    """step_into and delayed_into over 200 warm ticks: the traced peak outside the compiled
    calls rises by less than one array object more than a calibration tick's (the same calls
    into no-ops and the HumanSample tuple delayed_into returns: the measure's own Python
    objects); the allocating forms, measured the same way, rise by many arrays (the measure
    sees them)."""
    config, parts, q, p = ur5
    controller, source = build_controller(config, parts.robot), parts.delayed_human.fresh()
    buffer, reference = controller.new_buffer(), source.new_buffer()
    ticks = _ticks(parts, 200)
    human = source.delayed_into(ticks[0], reference)
    measurements = [
        Measurement(t, q, np.zeros(parts.robot.dof), p, human._replace(time=ticks[max(k - 45, 0)]))
        for k, t in enumerate(ticks)
    ]  # built before the count: the caller's objects, arrays reused every tick
    null = _NoOp()
    calibration = _Outside((null, "_checked_step"), (null, "_feed_and_query"))

    def nothing(k):
        null._feed_and_query(ticks[k])
        tuple.__new__(HumanSample, (ticks[k], human[1], human[2], human[3]))
        null._checked_step(measurements[k])

    outside = _Outside((controller, "_checked_step"), (source, "_feed_and_query"))

    def fast(k):
        source.delayed_into(ticks[k], reference)
        controller.step_into(measurements[k], buffer)

    floor = calibration.measure(nothing, len(ticks))
    assert outside.measure(fast, len(ticks)) - floor < ARRAY_OBJECT_BYTES
    assert controller.state.steps[0] == len(ticks)  # every tick stepped

    allocating, slow_source = build_controller(config, parts.robot), parts.delayed_human.fresh()
    outside_slow = _Outside((allocating, "_checked_step"), (slow_source, "_feed_and_query"))

    def slow(k):
        slow_source.delayed(ticks[k])
        allocating.step(measurements[k])

    assert outside_slow.measure(slow, len(ticks)) - floor > 10 * ARRAY_OBJECT_BYTES


def _state(controller):
    return tuple(np.array(field) for field in controller.state)


def _same_state(before, controller):
    for a, b in zip(before, controller.state, strict=True):
        np.testing.assert_array_equal(a, b)


def test_step_into_refuses_a_foreign_buffer_by_name(ur5):
    config, parts, q, p = ur5
    controller = build_controller(config, parts.robot)
    measurement = _measurements(parts, q, p, 1)[0]
    before = _state(controller)
    with pytest.raises(InputError, match=re.escape("buffer: expected a ControlBuffer of this")):
        controller.step_into(measurement, ControlBuffer(2, 2, 2, 7))
    with pytest.raises(InputError, match="buffer: expected a ControlBuffer"):
        controller.compute_into(measurement, buffer=np.zeros(3))
    _same_state(before, controller)
    source = parts.delayed_human.fresh()
    with pytest.raises(InputError, match=re.escape("buffer: expected a HumanSampleBuffer of")):
        source.delayed_into(0.0, controller.new_buffer())


def test_delayed_into_refuses_bad_times_and_keeps_its_line(ur5):
    _, parts, _, _ = ur5
    source = parts.delayed_human.fresh()
    reference = source.new_buffer()
    source.delayed_into(1.0, reference)
    size, newest = source.delay_line.size, source.delay_line.newest_time
    dropped = source.delay_s + 0.2  # t - T after the first sample, before the retained history
    for bad, text in ((math.nan, "t must be a finite"), ("1.0", "t must be a finite"),
                      (dropped, "older than the retained history")):  # fmt: skip
        with pytest.raises(InputError, match=text):
            source.delayed_into(bad, reference)
        assert (source.delay_line.size, source.delay_line.newest_time) == (size, newest)
    expected = parts.delayed_human.fresh().delayed(1.2)
    got = source.delayed_into(1.2, reference)
    np.testing.assert_array_equal(got.position, expected.position)


arrays = st.one_of(
    st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64), min_size=0, max_size=4)
    .map(np.array),
    st.lists(st.floats(-2.0, 2.0), min_size=3, max_size=3).map(np.array),
    st.lists(st.floats(-2.0, 2.0), min_size=3, max_size=3).map(lambda v: np.array(v)[::-1]),
    st.lists(st.floats(-2.0, 2.0), min_size=6, max_size=6).map(lambda v: np.array(v)[::2]),
    st.lists(st.integers(-3, 3), min_size=3, max_size=3).map(np.array),
    st.lists(st.floats(-2.0, 2.0), min_size=3, max_size=3).map(
        lambda v: np.array(v, dtype=np.float32)
    ),
    st.integers(0, 3).map(lambda n: np.zeros((n, 3))),
    st.sampled_from([None, "x", 1.0, [[1.0, 2.0]], np.array([1 + 2j, 0j, 0j])]),
)
times = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(10**400), 10**400),
    st.sampled_from([None, "t", True, np.float64(2.0)]),
)


@settings(max_examples=150, deadline=None, derandomize=True)
@given(t=times, stamp=times, q=arrays, qdot=arrays, p=arrays, ph=arrays, vh=arrays, ah=arrays,
       commit=st.booleans())  # fmt: skip
def test_any_measurement_into_a_buffer_is_a_typed_error_or_a_finite_torque(
    ur5, t, stamp, q, qdot, p, ph, vh, ah, commit
):
    """Random types, shapes, strides and values for every field of step_into/compute_into:
    never a crash, the state unchanged on every refusal (and after compute_into), a finite
    torque otherwise."""
    config, parts, q0, p0 = ur5
    controller = build_controller(config, parts.robot)
    buffer = controller.new_buffer()
    controller.step_into(_measurements(parts, q0, p0, 1)[0], buffer)
    before = _state(controller)
    measurement = Measurement(t, q, qdot, p, HumanSample(stamp, ph, vh, ah))
    try:
        if commit:
            controller.step_into(measurement, buffer)
        else:
            controller.compute_into(measurement, buffer)
    except MeasurementError as error:
        assert re.search(r"measurement( [a-z_.]+)?:", str(error)), str(error)
        _same_state(before, controller)
    except SafesyncError:
        _same_state(before, controller)
    else:
        assert np.isfinite(buffer.torque).all()
        if not commit:
            _same_state(before, controller)
