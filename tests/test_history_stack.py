"""Tests of the ICL history stack (S = sum Y^T Y, b = sum Y^T U, lambda_min-maximizing)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from safesync.control.history_stack import HistoryStack, StackEntry, StackUpdate
from safesync.control.integral_window import IntegralWindow
from safesync.exceptions import InputError

HYP = settings(max_examples=80, deadline=None, derandomize=True)
EPS = np.finfo(float).eps


@st.composite
def streams(draw: st.DrawFn) -> tuple[int, int, list[tuple[np.ndarray, np.ndarray]]]:
    """(capacity, cols, pairs): pairs of mixed scales, including zero and rank-1 pairs."""
    capacity = draw(st.integers(1, 8))
    cols = draw(st.integers(1, 5))
    seed = draw(st.integers(0, 2**32 - 1))
    length = draw(st.integers(1, 40))
    rng = np.random.default_rng(seed)
    pairs = []
    for _ in range(length):
        rows = int(rng.integers(1, 4))
        kind = rng.integers(0, 4)
        scale = 10.0 ** rng.uniform(-4, 2)
        Y = rng.normal(size=(rows, cols)) * scale
        if kind == 0:
            Y = np.zeros((rows, cols))
        elif kind == 1:
            Y = np.outer(rng.normal(size=rows), rng.normal(size=cols)) * scale
        pairs.append((Y, rng.normal(size=rows)))
    return capacity, cols, pairs


@HYP
@given(streams())
def test_min_eigenvalue_never_decreases_once_full_and_capacity_is_respected(stream):
    capacity, cols, pairs = stream
    stack = HistoryStack(capacity, cols)
    for Y, U in pairs:
        was_full = stack.is_full
        update = stack.offer(Y, U)
        assert isinstance(update, StackUpdate)
        assert stack.size <= capacity
        assert update.min_eigenvalue_after == stack.min_eigenvalue
        if was_full:
            assert update.min_eigenvalue_after >= update.min_eigenvalue_before
            assert update.accepted == (update.replaced_index is not None)
            if update.accepted:
                assert update.min_eigenvalue_after > update.min_eigenvalue_before
        else:
            assert update.accepted and update.replaced_index is None


@HYP
@given(streams(), st.data())
def test_information_matrix_and_vector_are_the_sums_over_the_stored_pairs(stream, data):
    capacity, cols, pairs = stream
    stack = HistoryStack(capacity, cols)
    for Y, U in pairs:
        stack.offer(Y, U)
    entries = stack.entries
    assert len(entries) == stack.size == min(capacity, len(pairs))
    S = sum((e.Y.T @ e.Y for e in entries), np.zeros((cols, cols)))
    b = sum((e.Y.T @ e.U for e in entries), np.zeros(cols))
    scale = max(float(np.trace(S)), 1e-300)
    np.testing.assert_allclose(stack.information_matrix, S, rtol=0, atol=64 * EPS * scale)
    np.testing.assert_allclose(
        stack.information_vector, b, rtol=0, atol=64 * EPS * max(np.abs(b).max(), 1e-300)
    )
    np.testing.assert_array_equal(stack.information_matrix, stack.information_matrix.T)
    assert stack.min_eigenvalue == pytest.approx(np.linalg.eigvalsh(S)[0], abs=64 * EPS * scale)
    zeta_hat = np.array(data.draw(st.lists(st.floats(-2, 2), min_size=cols, max_size=cols)))
    direct = sum((e.Y.T @ (e.U - e.Y @ zeta_hat) for e in entries), np.zeros(cols))
    np.testing.assert_allclose(
        stack.concurrent_learning_term(zeta_hat),
        direct,
        rtol=0,
        atol=64 * EPS * (scale * np.abs(zeta_hat).max() + np.abs(b).max() + 1e-300),
    )


@HYP
@given(st.integers(1, 6), st.integers(1, 4), st.integers(0, 2**32 - 1))
def test_concurrent_term_is_zero_at_the_true_parameters(capacity, cols, seed):
    """U = Y zeta exactly (small integers and dyadic zeta: every product is exact)."""
    rng = np.random.default_rng(seed)
    zeta = rng.integers(-8, 9, size=cols) / 4.0
    stack = HistoryStack(capacity, cols)
    for _ in range(3 * capacity):
        Y = rng.integers(-5, 6, size=(2, cols)).astype(float)
        stack.offer(Y, Y @ zeta)
    np.testing.assert_array_equal(stack.concurrent_learning_term(zeta), np.zeros(cols))
    # And for real-valued data to rounding: |b - S zeta| <= c eps (||b|| + ||S|| ||zeta||).
    stack.reset()
    for _ in range(3 * capacity):
        Y = rng.normal(size=(2, cols))
        stack.offer(Y, Y @ zeta)
    bound = 64 * EPS * (np.abs(stack.information_vector).max() + np.trace(stack.information_matrix))
    assert np.abs(stack.concurrent_learning_term(zeta)).max() <= bound * (1 + np.abs(zeta).max())


def test_replacement_picks_the_entry_maximizing_min_eigenvalue():
    rng = np.random.default_rng(7)
    stack = HistoryStack(4, 3)
    for _ in range(4):
        stack.offer(rng.normal(size=(2, 3)) * 0.1, rng.normal(size=2))
    grams = [e.Y.T @ e.Y for e in stack.entries]
    for _ in range(30):
        Y, U = rng.normal(size=(2, 3)), rng.normal(size=2)
        new = Y.T @ Y
        S = sum(grams)
        candidates = [np.linalg.eigvalsh(S - g + new)[0] for g in grams]
        before = stack.min_eigenvalue
        update = stack.offer(Y, U)
        best = int(np.argmax(candidates))
        if candidates[best] > before * (1 + 1e-6) + 1e-12:
            assert update.accepted and update.replaced_index == best
            grams[best] = new
            np.testing.assert_array_equal(stack.entries[best].Y, Y)
        else:
            assert not update.accepted
    assert stack.min_eigenvalue > 0.1  # the small initial pairs have been replaced


def test_tiny_pairs_are_skipped_without_a_search():
    stack = HistoryStack(3, 2)
    for Y in (np.eye(2), 2 * np.eye(2), 3 * np.eye(2)):
        stack.offer(Y, np.ones(2))
    before = stack.min_eigenvalue
    for Y in (np.zeros((2, 2)), 1e-9 * np.eye(2)):  # ||Y||_F^2 <= 1e-6 lambda_min = 1e-6
        update = stack.offer(Y, np.ones(2))
        assert update == StackUpdate(False, None, before, before)
    # A pair well above the threshold is searched and replaces the weakest entry.
    update = stack.offer(10 * np.eye(2), np.zeros(2))
    assert update.accepted and update.replaced_index == 0
    assert stack.min_eigenvalue == pytest.approx(4.0 + 9.0 + 100.0)


def test_zero_threshold_accepts_any_strict_gain():
    stack = HistoryStack(1, 1, min_increment=0.0)
    stack.offer([[1.0]], [1.0])
    assert stack.offer([[1.0 + 1e-6]], [1.0]).accepted
    assert not stack.offer([[1.0]], [1.0]).accepted


def test_stack_feeds_from_the_integral_window_and_identifies_zeta():
    """Least squares on the stack recovers zeta to the O(h^2) of the trapezoidal rule."""
    zeta = np.array([0.85, 1.3])
    step = 0.01
    window = IntegralWindow(20, step, 2, 2)
    stack = HistoryStack(25, 2)
    for k in range(1000):
        t = k * step
        A = np.array([[math.sin(t), -math.cos(t)], [math.cos(2 * t), math.sin(t)]])
        W = np.array([[math.cos(t), math.sin(t)], [-2 * math.sin(2 * t), math.cos(t)]])
        sample = window.push(A @ zeta, W)
        if sample is not None:
            stack.offer(sample.Y, sample.U)
    estimate = np.linalg.solve(stack.information_matrix, stack.information_vector)
    np.testing.assert_allclose(estimate, zeta, atol=1e-4)
    assert stack.min_eigenvalue > 0.0
    assert isinstance(stack.entries[0], StackEntry)


def test_reset_and_entries_are_read_only():
    stack = HistoryStack(2, 2)
    stack.offer(np.eye(2), np.ones(2))
    with pytest.raises(ValueError, match="read-only"):
        stack.entries[0].Y[0, 0] = 5.0
    stack.reset()
    assert stack.size == 0 and stack.min_eigenvalue == 0.0
    np.testing.assert_array_equal(stack.information_matrix, np.zeros((2, 2)))
    np.testing.assert_array_equal(stack.concurrent_learning_term([1.0, 1.0]), np.zeros(2))


@pytest.mark.parametrize(
    ("arguments", "fragment"),
    [
        (dict(capacity=0, cols=2), "capacity"),
        (dict(capacity=25, cols=0), "cols"),
        (dict(capacity=2.5, cols=2), "capacity"),
        (dict(capacity=25, cols=2, min_increment=-1.0), "min_increment"),
        (dict(capacity=25, cols=2, min_increment=math.nan), "min_increment"),
    ],
)
def test_constructor_errors(arguments, fragment):
    with pytest.raises(InputError, match=fragment):
        HistoryStack(**arguments)


def test_offer_and_term_errors():
    stack = HistoryStack(3, 2)
    with pytest.raises(InputError, match=r"Y must have shape \(rows, 2\)"):
        stack.offer(np.zeros((2, 3)), np.zeros(2))
    with pytest.raises(InputError, match=r"U must have shape \(2,\)"):
        stack.offer(np.zeros((2, 2)), np.zeros(3))
    with pytest.raises(InputError, match="finite"):
        stack.offer(np.full((2, 2), math.inf), np.zeros(2))
    with pytest.raises(InputError, match="zeta_hat"):
        stack.concurrent_learning_term([1.0])
    assert stack.size == 0
