"""The compiled small linear algebra of the control step against independent references."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit

from safesync.control.linear_algebra import solve_in_place, svd_into

HYP = settings(max_examples=60, deadline=None, derandomize=True)


@njit(cache=False)
def numba_svd(matrix):
    """numba's own np.linalg.svd, compiled (what damped_inverse called before svd_into)."""
    return np.linalg.svd(matrix)


def compiled_svd(matrix):
    n = matrix.shape[0]
    left, sigma, right_t = np.empty((n, n)), np.empty(n), np.empty((n, n))
    svd_into(matrix, left, sigma, right_t)
    return left, sigma, right_t


@HYP
@given(st.integers(1, 8), st.integers(0, 2**32 - 1), st.sampled_from([1.0, 1e-6, 1e-12, 0.0]))
def test_svd_into_is_numbas_svd_bit_for_bit(n, seed, smallest):
    """The same LAPACK routine on the same input: identical bits, also near and at a
    singularity (one singular value scaled down to ``smallest``)."""
    rng = np.random.default_rng(seed)
    u, _ = np.linalg.qr(rng.normal(size=(n, n)))
    v, _ = np.linalg.qr(rng.normal(size=(n, n)))
    values = np.sort(rng.uniform(0.1, 2.0, n))[::-1]
    values[-1] *= smallest
    matrix = (u * values) @ v.T
    for got, expected in zip(compiled_svd(matrix), numba_svd(matrix), strict=True):
        np.testing.assert_array_equal(got, expected, strict=True)


@HYP
@given(st.integers(1, 6), st.integers(0, 2**32 - 1))
def test_svd_into_reconstructs_the_matrix(n, seed):
    """Independent of LAPACK's bits: U diag(s) V^T = A, U and V orthogonal, s sorted >= 0."""
    matrix = np.random.default_rng(seed).normal(size=(n, n))
    left, sigma, right_t = compiled_svd(matrix)
    np.testing.assert_allclose((left * sigma) @ right_t, matrix, atol=1e-12)
    np.testing.assert_allclose(left.T @ left, np.eye(n), atol=1e-12)
    np.testing.assert_allclose(right_t @ right_t.T, np.eye(n), atol=1e-12)
    assert np.all(sigma >= 0) and np.all(np.diff(sigma) <= 0)
    np.testing.assert_allclose(sigma, np.linalg.svd(matrix, compute_uv=False), rtol=1e-12)


def test_svd_into_refuses_non_finite_input_as_numpy_does():
    for bad in (np.nan, np.inf):
        matrix = np.eye(2)
        matrix[1, 0] = bad
        with pytest.raises(np.linalg.LinAlgError, match="infs or NaNs"):
            compiled_svd(matrix)


def test_solve_in_place_against_numpy():
    rng = np.random.default_rng(3)
    for n in range(1, 7):
        A = rng.normal(size=(n, n)) + n * np.eye(n)
        b = rng.normal(size=n)
        x = b.copy()
        solve_in_place(A.copy(), x)
        np.testing.assert_allclose(A @ x, b, atol=1e-12)
