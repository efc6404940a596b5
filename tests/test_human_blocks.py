"""The block forms of the human sources equal their per-tick forms, bit for bit.

``HumanTrajectory.samples`` (analytic and recorded), ``DelayedSource.delayed_samples`` and the
simulator's block-precomputed reference are the per-tick functions evaluated on a vector of
times; the compiled between-samples rule is checked against a closed form (a cubic is
reproduced exactly by the Hermite rule).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from safesync.assembly.assembly import assemble, build_control_loop
from safesync.human import DelayedSource, HumanSample, LissajousTrajectory, RecordedTrajectory
from safesync.human.sample_rule import interpolate_between_samples
from safesync.settings import SimulationConfig, load_experiment
from safesync.simulation.closed_loop import run_closed_loop
from safesync.simulation.control_loops import IdealDelayLoop

HYP = settings(max_examples=40, deadline=None, derandomize=True)
PERIODS = [0.001, 0.01, 1.0 / 60.0, 0.02, 1.0 / 30.0, 0.1]


def assert_rows_equal(block, rows: list[HumanSample]) -> None:
    """Row k of the block equals rows[k] bit for bit (time included)."""
    assert block.time.shape == (len(rows),)
    for k, expected in enumerate(rows):
        got = block.row(k)
        assert got.time == expected.time, k
        for field_got, field_expected in zip(got[1:], expected[1:], strict=True):
            np.testing.assert_array_equal(field_got, field_expected, strict=True)


@st.composite
def lissajous(draw: st.DrawFn) -> LissajousTrajectory:
    n = draw(st.sampled_from([2, 3]))
    return LissajousTrajectory(
        [draw(st.floats(-1.0, 1.0)) for _ in range(n)],
        [draw(st.floats(0.0, 0.5)) for _ in range(n)],
        [draw(st.floats(-6.0, 6.0)) for _ in range(n)],
        [draw(st.floats(-math.pi, math.pi)) for _ in range(n)],
    )


@HYP
@given(lissajous(), st.lists(st.floats(-50.0, 200.0), min_size=1, max_size=30))
def test_lissajous_block_equals_single_samples(trajectory, times):
    assert_rows_equal(trajectory.samples(np.array(times)), [trajectory.sample(t) for t in times])


@HYP
@given(
    lissajous(),
    st.sampled_from(PERIODS),
    st.floats(0.0, 0.6),
    st.sampled_from(["hold", "first_sample"]),
    st.floats(0.0, 0.5),
    st.integers(1, 300),
    st.sampled_from([0.01, 0.005, 1.0 / 60.0, 0.0137]),
)
def test_delayed_block_equals_the_fed_delay_line(
    trajectory, period, delay, policy, start, ticks, step
):
    """delayed_samples(times) row k == delayed(times[k]) of a source fed tick by tick, for
    grid and off-grid times, before and after the delay has elapsed."""
    times = np.arange(ticks) * step
    fed = DelayedSource(trajectory, delay, period, policy, start_time_s=start)
    block = DelayedSource(trajectory, delay, period, policy, start_time_s=start)
    assert_rows_equal(block.delayed_samples(times), [fed.delayed(float(t)) for t in times])


def test_delayed_blocks_may_come_in_any_order():
    trajectory = LissajousTrajectory([0.5, 0.2], [0.2, 0.1], [0.5, 1.3], [0.0, 0.4])
    source = DelayedSource(trajectory, 0.45, 0.01)
    times = np.arange(0, 2000) / 100.0
    whole = source.delayed_samples(times)
    later = source.delayed_samples(times[1024:])
    earlier = source.delayed_samples(times[:1024])
    for a, b in zip(
        whole, (np.concatenate(x) for x in zip(earlier, later, strict=True)), strict=True
    ):
        np.testing.assert_array_equal(a, b)


def test_delayed_block_is_the_trajectory_t_seconds_late_on_the_grid():
    """Independent of the delay line: with T and t on the grid, row k is p_h(t_k - T) itself,
    and before the delay has elapsed the first sample at rest (the hold policy)."""
    trajectory = LissajousTrajectory([0.55, 0.25], 0.2, 0.5, [0.0, -0.5 * math.pi])
    source = DelayedSource(trajectory, 0.45, 0.01)
    ticks = np.arange(0, 600)
    block = source.delayed_samples(ticks / 100.0)
    late = ticks >= 45
    truth = trajectory.samples((ticks[late] - 45) * 0.01)
    np.testing.assert_array_equal(block.position[late], truth.position)
    np.testing.assert_array_equal(block.velocity[late], truth.velocity)
    np.testing.assert_array_equal(
        block.position[~late], np.tile(trajectory.sample(0.0).position, (45, 1))
    )
    assert not block.velocity[~late].any() and not block.acceleration[~late].any()


def test_recorded_block_equals_single_samples():
    times = np.linspace(0.0, 2.0, 41)
    positions = np.column_stack([np.sin(times), np.cos(2 * times)])
    recorded = RecordedTrajectory(times, positions)
    queries = np.concatenate([[-1.0, 0.0, 1e-13], np.linspace(-0.1, 2.2, 97), [2.0, 3.0]])
    assert_rows_equal(recorded.samples(queries), [recorded.sample(float(t)) for t in queries])


@given(
    st.lists(st.floats(-2.0, 2.0), min_size=4, max_size=4),
    st.floats(-3.0, 3.0),
    st.floats(0.01, 2.0),
    st.floats(0.0, 1.0),
)
@HYP
def test_interpolation_reproduces_a_cubic(coefficients, left_time, step, fraction):
    """The Hermite position through (t0, p0, v0), (t1, p1, v1) of a cubic p(t) is p(t) itself,
    and the linear velocity of a linear v(t) is v(t) (closed forms, not the code's)."""
    c0, c1, c2, c3 = coefficients
    right_time = left_time + step
    time = left_time + fraction * step

    def cubic(t):
        return c0 + c1 * t + c2 * t * t + c3 * t**3

    def slope(t):
        return c1 + 2 * c2 * t + 3 * c3 * t * t

    got = interpolate_between_samples(
        time, left_time, right_time, np.array([cubic(left_time)]), np.array([slope(left_time)]),
        np.array([c1]), np.array([cubic(right_time)]), np.array([slope(right_time)]),
        np.array([c1 + c2 * step]),
    )  # fmt: skip
    scale = 1.0 + sum(abs(c) for c in coefficients) * (1 + abs(time)) ** 3
    assert got.position[0] == pytest.approx(cubic(time), abs=1e-12 * scale)
    assert got.acceleration[0] == pytest.approx(c1 + c2 * fraction * step, abs=1e-12 * scale)


def test_tick_times_are_the_integer_tick_base():
    settings_ = SimulationConfig(duration=10.0, plant_rate=600.0, control_rate=60.0)
    np.testing.assert_array_equal(
        settings_.tick_times(3, 700), np.array([k / 60.0 for k in range(3, 700)])
    )


class UnannouncedLoop(IdealDelayLoop):
    """The ideal loop that ignores the simulator's blocks: every tick asks the delay line."""

    def prepare(self, first_row, times):
        pass


def test_block_reference_gives_the_same_run_as_the_per_tick_delay_line():
    config = load_experiment("configs/paper_planar2dof_tuned.yaml", ("simulation.duration=12",))
    runs = []
    for announced in (True, False):
        parts = assemble(config)
        loop = build_control_loop(config, parts)
        if not announced:
            loop = UnannouncedLoop(loop.controller, loop.delayed_human, adapt=loop.adapt,
                                   torque_limits=loop.torque_limits)  # fmt: skip
        runs.append(
            run_closed_loop(
                parts.robot.plant, loop, parts.human, parts.initial_state, parts.simulation
            )
        )
    assert runs[0].completed and runs[1].completed
    assert runs[0].series.keys() == runs[1].series.keys()
    for name, series in runs[0].series.items():
        np.testing.assert_array_equal(series, runs[1].series[name], err_msg=name)
