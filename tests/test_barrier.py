"""Tests of the barrier Lyapunov function (paper eqs. (phi) and (BLF))."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from safesync.control.barrier import (
    BarrierEvaluation,
    barrier_gain,
    barrier_lyapunov,
    barrier_margin,
    barrier_term,
    barrier_term_jacobian_diagonal,
    evaluate_barrier,
)
from safesync.exceptions import BarrierViolation, InputError, RuntimeFault

HYP = settings(max_examples=100, deadline=None, derandomize=True)
EPS = np.finfo(float).eps

bounds = st.floats(1e-3, 1e3)
# Relative errors r = e/k: zero, tiny (down to 1e-150, above the underflow of r^2) and up to
# the last float below 1.
magnitudes = st.one_of(
    st.just(0.0),
    st.floats(1e-150, 1e-6),
    st.floats(1e-6, 0.5),
    st.floats(0.5, 1.0, exclude_max=True),
)
ratios = st.builds(lambda m, negative: -m if negative else m, magnitudes, st.booleans())


@st.composite
def inside(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray]:
    """(error, bound) with |e_i| < k_i."""
    n = draw(st.integers(1, 4))
    k = np.array([draw(bounds) for _ in range(n)])
    e = np.array([draw(ratios) for _ in range(n)]) * k
    assume(bool((np.abs(e) < k).all()))
    return e, k


def exact_gain(e: float, k: float) -> float:
    return float(1 / (Fraction(k) ** 2 - Fraction(e) ** 2))


def exact_lyapunov(error: np.ndarray, bound: np.ndarray) -> float:
    """1/2 sum log(k^2/(k^2 - e^2)) with q = e^2/k^2 formed exactly (rationals)."""
    total = 0.0
    for e, k in zip(error.tolist(), bound.tolist(), strict=True):
        q = Fraction(e) ** 2 / Fraction(k) ** 2
        total += -0.5 * (math.log1p(-float(q)) if q <= Fraction(1, 4) else math.log(float(1 - q)))
    return total


@HYP
@given(inside())
def test_gain_and_lyapunov_match_the_closed_form(case):
    e, k = case
    expected_gain = [exact_gain(a, b) for a, b in zip(e.tolist(), k.tolist(), strict=True)]
    np.testing.assert_allclose(barrier_gain(e, k), expected_gain, rtol=8 * EPS, atol=0)
    np.testing.assert_allclose(barrier_lyapunov(e, k), exact_lyapunov(e, k), rtol=64 * EPS)
    np.testing.assert_allclose(barrier_term(e, k), e * np.array(expected_gain), rtol=8 * EPS)


@HYP
@given(inside())
def test_lyapunov_is_nonnegative_and_zero_only_at_zero(case):
    e, k = case
    value = barrier_lyapunov(e, k)
    assert value >= 0.0
    assert (value == 0.0) == bool((e == 0.0).all())
    assert barrier_lyapunov(np.zeros_like(e), k) == 0.0
    assert 0.0 < barrier_margin(e, k) <= 1.0


def test_lyapunov_grows_without_bound_near_the_bound():
    k = np.array([0.4, 1.4])  # the paper's k_m
    values = [barrier_lyapunov(np.array([(1 - 10.0**-j) * 0.4, 0.0]), k) for j in range(1, 16)]
    assert all(b > a for a, b in zip(values, values[1:], strict=False))
    # V_1 = -1/2 log(1 - r^2) ~ -1/2 log(2 (1 - r)): 17.1 at 1 - r = 1e-15.
    assert values[-1] == pytest.approx(-0.5 * math.log(2e-15), rel=1e-3)
    last = np.array([np.nextafter(0.4, 0.0), np.nextafter(-1.4, 0.0)])
    assert math.isfinite(barrier_lyapunov(last, k)) and barrier_lyapunov(last, k) > 35.0
    assert np.isfinite(barrier_term_jacobian_diagonal(last, k)).all()


@HYP
@given(inside())
def test_jacobian_diagonal_matches_finite_differences(case):
    e, k = case
    assume(bool((np.abs(e) < 0.999 * k).all()))
    jacobian = barrier_term_jacobian_diagonal(e, k)
    np.testing.assert_allclose(jacobian, (k**2 + e**2) / (k**2 - e**2) ** 2, rtol=1e-12)
    step = 1e-4 * (k - np.abs(e))  # relative to the distance to the bound: stays inside
    difference = (barrier_term(e + step, k) - barrier_term(e - step, k)) / (2 * step)
    np.testing.assert_allclose(difference, jacobian, rtol=1e-6)
    assert (jacobian >= 1.0 / k**2 * (1 - 4 * EPS)).all()


@HYP
@given(
    st.lists(st.tuples(bounds, st.floats(0.0, 0.95), st.floats(-3, 3), st.floats(-3, 3)),
             min_size=1, max_size=4),
    st.floats(0.0, 10.0),
)  # fmt: skip
def test_lyapunov_rate_is_e_phi_edot_along_a_path(axes, t):
    """d/dt V_1(e(t)) = e^T phi(e) edot, checked by central differences along e_i(t)."""
    k = np.array([a[0] for a in axes])
    rho = np.array([a[1] for a in axes])
    w = np.array([a[2] for a in axes])
    phase = np.array([a[3] for a in axes])

    def path(time: float) -> np.ndarray:
        return k * rho * np.sin(w * time + phase)

    rate = k * rho * w * np.cos(w * t + phase)
    expected = float(path(t) @ (barrier_gain(path(t), k) * rate))
    step = 1e-5
    numeric = (barrier_lyapunov(path(t + step), k) - barrier_lyapunov(path(t - step), k)) / (
        2 * step
    )
    # Truncation: step^2/6 |V'''| with |V'''| <= ~ 1e3 for rho <= 0.95, |w| <= 3; rounding:
    # 4 eps V / step.
    assert numeric == pytest.approx(expected, rel=1e-6, abs=1e-7)


@pytest.mark.parametrize(
    "function",
    [
        barrier_gain,
        barrier_lyapunov,
        barrier_term,
        barrier_term_jacobian_diagonal,
        barrier_margin,
        evaluate_barrier,
    ],
)
@pytest.mark.parametrize("error", [[0.1, 1.4], [0.1, -1.4], [0.1, 2.0], [0.1, -7.0]])
def test_violation_at_and_beyond_the_bound(function, error):
    k = np.array([0.4, 1.4])
    with pytest.raises(BarrierViolation, match="axis 1") as raised:
        function(np.array(error), k)
    message = str(raised.value)
    assert "axis 1" in message
    assert repr(abs(error[1])) in message and "1.4" in message
    assert isinstance(raised.value, RuntimeFault)
    assert not isinstance(raised.value, ValueError)


def test_violation_names_the_first_offending_axis():
    with pytest.raises(BarrierViolation, match="axis 0"):
        barrier_gain([0.5, 3.0], [0.4, 1.4])


def test_margin_without_raising_reports_how_far_out():
    assert barrier_margin([0.6, 0.0], [0.4, 1.4], raise_on_violation=False) == pytest.approx(-0.5)
    assert barrier_margin([0.2, 0.7], [0.4, 1.4]) == pytest.approx(0.5)
    assert barrier_margin([0.0, 0.0], 0.4) == 1.0


@pytest.mark.parametrize(
    ("error", "bound", "fragment"),
    [
        ([0.1, 0.1], [0.4, 0.0], "bound\\[1\\]"),
        ([0.1, 0.1], [0.4, -1.0], "bound\\[1\\]"),
        ([0.1, 0.1], [math.nan, 1.0], "bound\\[0\\]"),
        ([0.1, math.nan], [0.4, 1.4], "error\\[1\\]"),
        ([0.1, 0.1], [0.4, 1.4, 1.0], "shape"),
        ([[0.1, 0.1]], [0.4, 1.4], "shape"),
        ([], [], "non-empty"),
        ("abc", 1.0, "numeric"),
    ],
)
def test_input_errors(error, bound, fragment):
    for function in (barrier_gain, barrier_lyapunov, barrier_margin):
        with pytest.raises(InputError, match=fragment):
            function(error, bound)


@HYP
@given(inside())
def test_evaluate_barrier_agrees_with_the_single_functions(case):
    e, k = case
    result = evaluate_barrier(e, k)
    assert isinstance(result, BarrierEvaluation)
    np.testing.assert_array_equal(result.gain, barrier_gain(e, k))
    np.testing.assert_array_equal(result.term, barrier_term(e, k))
    np.testing.assert_array_equal(
        result.term_jacobian_diagonal, barrier_term_jacobian_diagonal(e, k)
    )
    assert result.lyapunov == barrier_lyapunov(e, k)
    assert result.margin == barrier_margin(e, k)


def test_scalar_bound_broadcasts():
    np.testing.assert_array_equal(
        barrier_gain([0.0, 0.1], 0.5), barrier_gain([0.0, 0.1], [0.5, 0.5])
    )
