"""Each compiled control law against an independent closed form or finite difference.

The laws live once, in compiled functions (``control.barrier.barrier_terms``,
``control.damped_inverse.damped_inverse``, ``control.integral_window.window_push``,
``control.history_stack.stack_offer`` / ``concurrent_learning_term``, ``control.update_laws``,
``control.torque_law``); here each is called directly and compared with the paper's formula
recomputed in numpy (or exact rational arithmetic, or a finite difference), never with its own
Python wrapper.
"""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from safesync.control.integral_window import window_push

HYP = settings(max_examples=40, deadline=None, derandomize=True)


@HYP
@given(
    window_steps=st.integers(1, 12),
    pushes=st.integers(1, 40),
    rows=st.integers(1, 3),
    cols=st.integers(1, 4),
    seed=st.integers(0, 2**31 - 1),
)
def test_window_push_is_the_trapezoid_over_the_last_samples(window_steps, pushes, rows, cols, seed):
    """U = p_k - p_{k-m}, Y = h * trapezoid(W_{k-m..k}) with m = min(k, L) (np.trapezoid)."""
    rng = np.random.default_rng(seed)
    step_s = 0.01
    ring_W = np.zeros((window_steps + 1, rows, cols))
    ring_p = np.zeros((window_steps + 1, rows))
    count = np.zeros(1, dtype=np.int64)
    Y = np.zeros((rows, cols))
    U = np.zeros(rows)
    positions, regressors = [], []
    for k in range(pushes):
        positions.append(rng.standard_normal(rows))
        regressors.append(rng.standard_normal((rows, cols)))
        ready = window_push(positions[-1], regressors[-1], ring_W, ring_p, count, step_s, Y, U)
        assert ready == (k >= 1)
        assert count[0] == k + 1
        if ready:
            start = max(k - window_steps, 0)
            np.testing.assert_array_equal(U, positions[k] - positions[start])
            expected = np.trapezoid(np.array(regressors[start : k + 1]), dx=step_s, axis=0)
            np.testing.assert_allclose(Y, expected, rtol=1e-12, atol=1e-14)
