"""The compiled ICL window of the control step agrees with the reference IntegralWindow."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from safesync.control.integral_window import IntegralWindow
from safesync.control.step_kernel import window_push


@settings(max_examples=30, deadline=None)
@given(
    window_steps=st.integers(1, 12),
    pushes=st.integers(1, 40),
    rows=st.integers(1, 3),
    cols=st.integers(1, 4),
    seed=st.integers(0, 2**31 - 1),
)
def test_compiled_window_matches_the_reference(window_steps, pushes, rows, cols, seed):
    rng = np.random.default_rng(seed)
    step_s = 0.01
    reference = IntegralWindow(window_steps, step_s, rows, cols)
    ring_W = np.zeros((window_steps + 1, rows, cols))
    ring_p = np.zeros((window_steps + 1, rows))
    count = np.zeros(1, dtype=np.int64)
    Y = np.zeros((rows, cols))
    U = np.zeros(rows)
    for _ in range(pushes):
        p = rng.standard_normal(rows)
        W = rng.standard_normal((rows, cols))
        expected = reference.push(p, W)
        ready = window_push(p, W, ring_W, ring_p, count, step_s, Y, U)
        assert ready == (expected is not None)
        if expected is not None:
            np.testing.assert_allclose(U, expected.U, rtol=0, atol=1e-13)
            np.testing.assert_allclose(Y, expected.Y, rtol=1e-12, atol=1e-13)
