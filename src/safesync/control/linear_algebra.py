"""Allocation-free dense linear algebra on the small arrays of the control step (numba).

numpy's per-call overhead on 2 x 2 or 6 x 6 arrays is larger than the arithmetic, so the
compiled laws use these loops instead. Every function writes its result into ``out`` (or in
place) and allocates nothing, but :func:`svd_into` (its LAPACK workspace).
"""

from __future__ import annotations

import llvmlite.binding as llvm
import numpy as np
from numba import njit, types
from numba.extending import get_cython_function_address

_DGESDD_SYMBOL = "safesync_lapack_dgesdd"
llvm.add_symbol(_DGESDD_SYMBOL, get_cython_function_address("scipy.linalg.cython_lapack", "dgesdd"))
_dgesdd = types.ExternalFunction(_DGESDD_SYMBOL, types.void(*(types.voidptr,) * 14))
"""LAPACK's dgesdd, the routine numba's ``np.linalg.svd`` calls (scipy's LAPACK), declared by
symbol name so that the compiled functions calling it stay cacheable (as numba's own LAPACK
bindings are)."""

SVD_JOB_ALL = ord("A")
"""dgesdd's JOBZ = 'A' (all of U and V^T), as ``np.linalg.svd(a)`` asks."""


@njit(cache=True, inline="always")
def matmul_into(A, B, out):
    """out = A @ B for A (r, k), B (k, c), out (r, c); out must not alias A or B."""
    for i in range(A.shape[0]):
        for j in range(B.shape[1]):
            acc = 0.0
            for k in range(A.shape[1]):
                acc += A[i, k] * B[k, j]
            out[i, j] = acc


@njit(cache=True, inline="always")
def matvec_into(A, x, out):
    """out = A @ x for A (r, c), x (c,), out (r,); out must not alias x."""
    for i in range(A.shape[0]):
        acc = 0.0
        for k in range(A.shape[1]):
            acc += A[i, k] * x[k]
        out[i] = acc


@njit(cache=True)
def solve_in_place(A, b):
    """Solves A x = b (A square, (n, n)) by Gaussian elimination with partial pivoting.

    x overwrites ``b``; ``A`` is overwritten by its elimination and lost.
    """
    n = b.shape[0]
    for c in range(n):
        p = c
        for r in range(c + 1, n):
            if abs(A[r, c]) > abs(A[p, c]):
                p = r
        if p != c:
            for k in range(n):
                A[c, k], A[p, k] = A[p, k], A[c, k]
            b[c], b[p] = b[p], b[c]
        for r in range(c + 1, n):
            f = A[r, c] / A[c, c]
            for k in range(c, n):
                A[r, k] -= f * A[c, k]
            b[r] -= f * b[c]
    for c in range(n - 1, -1, -1):
        acc = b[c]
        for k in range(c + 1, n):
            acc -= A[c, k] * b[k]
        b[c] = acc / A[c, c]


@njit(cache=True)
def svd_workspace_size(n):
    """Length of dgesdd's real workspace for a square n x n matrix with JOBZ = 'A': 8 n^2 +
    160 n, above LAPACK's documented minimum (4 n^2 + 7 n) and above the optimum its workspace
    query returns (3 n + 2 n NB for block sizes NB <= 64; 134 for n = 2, 201 for n = 3 here)."""
    return 8 * n * n + 160 * n


@njit(cache=True)
def svd_into(matrix, left, sigma, right_t):
    """The SVD matrix = left diag(sigma) right_t of a square matrix, as ``np.linalg.svd(matrix)``
    computes it in compiled code, bit for bit (the same LAPACK dgesdd, JOBZ = 'A'), into
    preallocated outputs: without numba's per-call workspace query, its copies and its three
    result allocations (about 1 us of the 2.5 us it costs on a 2 x 2).

    Args:
        matrix: A, shape (n, n), finite (read only).
        left: Out, U, (n, n), orthogonal.
        sigma: Out, the singular values in decreasing order, (n,).
        right_t: Out, V^T, (n, n), orthogonal.

    Raises:
        numpy.linalg.LinAlgError: On a non-finite entry or when LAPACK does not converge (as
            ``np.linalg.svd``).
    """
    n = matrix.shape[0]
    for i in range(n):
        for j in range(n):
            if not np.isfinite(matrix[i, j]):
                raise np.linalg.LinAlgError("Array must not contain infs or NaNs.")
    lwork = svd_workspace_size(n)
    real = np.empty(3 * n * n + lwork)  # A in Fortran order, U and V^T (Fortran), workspace
    fortran_a = real[: n * n]
    fortran_u = real[n * n : 2 * n * n]
    fortran_vt = real[2 * n * n : 3 * n * n]
    work = real[3 * n * n :]
    for i in range(n):
        for j in range(n):
            fortran_a[j * n + i] = matrix[i, j]
    integers = np.empty(8 * n + 3, dtype=np.int32)  # LAPACK's int: iwork, then n, lwork, info
    iwork = integers[: 8 * n]
    size = integers[8 * n : 8 * n + 1]
    work_length = integers[8 * n + 1 : 8 * n + 2]
    info = integers[8 * n + 2 : 8 * n + 3]
    size[0] = n
    work_length[0] = lwork
    info[0] = 0
    job = np.empty(1, dtype=np.uint8)
    job[0] = SVD_JOB_ALL
    _dgesdd(
        job.ctypes, size.ctypes, size.ctypes, fortran_a.ctypes, size.ctypes, sigma.ctypes,
        fortran_u.ctypes, size.ctypes, fortran_vt.ctypes, size.ctypes, work.ctypes,
        work_length.ctypes, iwork.ctypes, info.ctypes,
    )  # fmt: skip
    if info[0] != 0:
        raise np.linalg.LinAlgError("SVD did not converge.")
    for i in range(n):
        for j in range(n):
            left[i, j] = fortran_u[j * n + i]
            right_t[i, j] = fortran_vt[j * n + i]
