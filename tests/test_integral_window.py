"""Tests of the ICL sliding-window integrals U = p(t) - p(t - dt), Y = integral W_j."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from safesync.control.integral_window import IclSample, IntegralWindow
from safesync.exceptions import InputError

HYP = settings(max_examples=40, deadline=None, derandomize=True)
ZETA = np.array([0.85, 1.3])  # the paper's link lengths [m]


def rotation_like(t: float) -> np.ndarray:
    """A(t) with p = A(t) zeta."""
    return np.array([[math.sin(t), -math.cos(t)], [math.cos(t), math.sin(t)]])


def regressor(t: float) -> np.ndarray:
    """W = dA/dt, so pdot = W zeta exactly."""
    return np.array([[math.cos(t), math.sin(t)], [-math.sin(t), math.cos(t)]])


def run(window_steps: int, step: float, pushes: int, rate: float = 1.0) -> list[IclSample | None]:
    window = IntegralWindow(window_steps, step, rows=2, cols=2)
    return [
        window.push(rotation_like(rate * k * step) @ ZETA, rate * regressor(rate * k * step))
        for k in range(pushes)
    ]


def test_start_up_integrates_from_the_first_sample():
    step, steps = 0.01, 20
    window = IntegralWindow(steps, step, 2, 2)
    positions = [rotation_like(k * step) @ ZETA for k in range(30)]
    regressors = [regressor(k * step) for k in range(30)]
    assert window.push(positions[0], regressors[0]) is None  # no step to integrate yet
    first = window.push(positions[1], regressors[1])
    assert isinstance(first, IclSample)
    assert first.t_window_s == step
    np.testing.assert_array_equal(first.U, positions[1] - positions[0])
    np.testing.assert_allclose(first.Y, step * (regressors[0] + regressors[1]) / 2, rtol=1e-15)
    for k in range(2, 30):
        sample = window.push(positions[k], regressors[k])
        start = max(k - steps, 0)  # the paper's max(t - dt, 0)
        assert sample.t_window_s == pytest.approx((k - start) * step)
        np.testing.assert_array_equal(sample.U, positions[k] - positions[start])
        trapezoid = step * (
            sum(regressors[start : k + 1]) - 0.5 * (regressors[start] + regressors[k])
        )
        np.testing.assert_allclose(sample.Y, trapezoid, rtol=1e-13, atol=1e-16)
        assert window.is_full == (k >= steps)
    assert window.window_s == pytest.approx(0.2)


def test_u_equals_y_zeta_to_second_order():
    """Trapezoid error: |U - Y zeta| <= dt h^2 / 12 max|W'' zeta| = dt h^2 |zeta| / 12 here."""
    window_s, errors = 0.2, []
    for step in (0.02, 0.01, 0.005, 0.0025):
        steps = round(window_s / step)
        samples = run(steps, step, pushes=round(3.0 / step))
        error = max(np.abs(s.U - s.Y @ ZETA).max() for s in samples if s is not None)
        assert error <= window_s * step**2 / 12 * np.linalg.norm(ZETA) * 1.01
        errors.append(error)
    ratios = [a / b for a, b in zip(errors, errors[1:], strict=False)]
    assert all(3.9 < ratio < 4.1 for ratio in ratios), ratios


@HYP
@given(st.integers(1, 40), st.floats(1e-3, 0.05), st.floats(0.2, 3.0))
def test_running_sum_has_no_drift(window_steps, step, rate):
    """After many pushes Y equals the trapezoid recomputed from scratch (no drift)."""
    pushes = 30 * window_steps + 7
    samples = run(window_steps, step, pushes, rate)
    last = samples[-1]
    ks = range(pushes - 1 - window_steps, pushes)
    regressors = [rate * regressor(rate * k * step) for k in ks]
    trapezoid = step * (sum(regressors) - 0.5 * (regressors[0] + regressors[-1]))
    np.testing.assert_allclose(last.Y, trapezoid, rtol=0, atol=64 * np.finfo(float).eps * rate)
    assert last.t_window_s == pytest.approx(window_steps * step)


def test_results_are_fresh_arrays_and_reset_restarts():
    window = IntegralWindow(3, 0.1, 2, 2)
    window.push([0.0, 0.0], np.eye(2))
    first = window.push([1.0, 2.0], np.eye(2))
    first.U[0] = 99.0
    first.Y[0, 0] = 99.0
    second = window.push([2.0, 4.0], np.eye(2))
    np.testing.assert_array_equal(second.U, [2.0, 4.0])
    np.testing.assert_allclose(second.Y, 0.2 * np.eye(2))
    window.reset()
    assert window.push([5.0, 5.0], np.eye(2)) is None
    again = window.push([6.0, 5.0], 2 * np.eye(2))
    np.testing.assert_array_equal(again.U, [1.0, 0.0])
    np.testing.assert_allclose(again.Y, 0.15 * np.eye(2))
    assert again.t_window_s == pytest.approx(0.1)


def test_single_step_window():
    samples = run(1, 0.01, 5)
    assert samples[0] is None
    assert all(s.t_window_s == 0.01 for s in samples[1:])


@pytest.mark.parametrize(
    ("arguments", "fragment"),
    [
        (dict(window_steps=0, step_s=0.01, rows=2, cols=2), "window_steps"),
        (dict(window_steps=2.0, step_s=0.01, rows=2, cols=2), "window_steps"),
        (dict(window_steps=20, step_s=0.0, rows=2, cols=2), "step_s"),
        (dict(window_steps=20, step_s=math.nan, rows=2, cols=2), "step_s"),
        (dict(window_steps=20, step_s=0.01, rows=0, cols=2), "rows"),
        (dict(window_steps=20, step_s=0.01, rows=2, cols=True), "cols"),
    ],
)
def test_constructor_errors(arguments, fragment):
    with pytest.raises(InputError, match=fragment):
        IntegralWindow(**arguments)


def test_push_errors():
    window = IntegralWindow(5, 0.01, 2, 3)
    with pytest.raises(InputError, match=r"position must have shape \(2,\)"):
        window.push([0.0, 0.0, 0.0], np.zeros((2, 3)))
    with pytest.raises(InputError, match=r"regressor must have shape \(2, 3\)"):
        window.push([0.0, 0.0], np.zeros((3, 2)))
    with pytest.raises(InputError, match="finite"):
        window.push([0.0, math.nan], np.zeros((2, 3)))
    assert window.push([0.0, 0.0], np.zeros((2, 3))) is None  # failed pushes left no trace
