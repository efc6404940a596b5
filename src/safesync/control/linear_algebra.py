"""Allocation-free dense linear algebra on the small arrays of the control step (numba).

numpy's per-call overhead on 2 x 2 or 6 x 6 arrays is larger than the arithmetic, so the
compiled laws use these loops instead. Every function writes its result into ``out`` (or in
place) and allocates nothing.
"""

from __future__ import annotations

from numba import njit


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
