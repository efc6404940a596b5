"""The compiled torque guard and finiteness checks against their NumPy array forms, bit for bit.

``TorqueGuard.apply`` runs :func:`~safesync.safety.torque_guard.guard_into` (one compiled call);
the reference here is the array form it replaced (NumPy ``maximum``/``minimum``/``abs``), run on
the same commands, with NaN/inf entries, saturating and rate-limited steps, with and without a
previous torque and a rate limit.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from safesync.safety.finite_check import all_finite3
from safesync.safety.torque_guard import TorqueGuard, any_each, clipped


class ArrayGuard:
    """The guard's three steps as NumPy array operations (the form before the compiled one)."""

    def __init__(self, limits: np.ndarray, rate_limit: float | None, period_s: float) -> None:
        self.limits, self.lower = limits, -limits
        self.max_step = math.inf if rate_limit is None else rate_limit * period_s
        self.previous: np.ndarray | None = None

    def apply(self, torque: np.ndarray) -> tuple[np.ndarray, ...]:
        command = np.array(torque, dtype=float)
        previous = self.previous
        non_finite = ~np.isfinite(command)
        if non_finite.any():
            command[non_finite] = 0.0 if previous is None else previous[non_finite]
        saturated = np.abs(command) > self.limits
        target = clipped(command, self.lower, self.limits)
        if previous is None or self.max_step == math.inf:
            rate_limited = np.zeros(self.limits.shape, dtype=bool)
            out = target
        else:
            change = target - previous
            rate_limited = np.abs(change) > self.max_step
            np.maximum(change, -self.max_step, out=change)
            np.minimum(change, self.max_step, out=change)
            out = previous + change
            np.maximum(out, self.lower, out=out)
            np.minimum(out, self.limits, out=out)
        self.previous = out.copy()
        return out, saturated, rate_limited, non_finite


@pytest.mark.parametrize("rate_limit", [None, 50.0, 2000.0])
def test_the_compiled_guard_is_the_array_form_bit_for_bit(rate_limit):
    rng = np.random.default_rng(7)
    limits = np.array([3.0, 1.5, 0.7])
    guard, reference = TorqueGuard(limits, rate_limit, 0.01), ArrayGuard(limits, rate_limit, 0.01)
    seen = {"saturated": 0, "rate_limited": 0, "non_finite": 0}
    for _ in range(400):
        command = rng.normal(0.0, 2.0, 3)
        special = rng.random(3)
        command[special < 0.05] = np.nan
        command[(special >= 0.05) & (special < 0.08)] = np.inf
        command[(special >= 0.08) & (special < 0.1)] = -0.0
        got = guard.apply(command)
        want = reference.apply(command)
        for name, a, b in zip(
            ("torque", "saturated", "rate_limited", "non_finite"), got, want, strict=True
        ):
            assert a.dtype == b.dtype and a.tobytes() == b.tobytes(), name
        assert any_each(got.saturated, got.rate_limited, got.non_finite) == (
            bool(want[1].any()), bool(want[2].any()), bool(want[3].any())
        )  # fmt: skip
        seen["saturated"] += int(want[1].any())
        seen["rate_limited"] += int(want[2].any())
        seen["non_finite"] += int(want[3].any())
    assert seen["saturated"] > 10 and seen["non_finite"] > 10  # every branch was exercised
    assert (seen["rate_limited"] > 10) == (rate_limit == 50.0)


def test_all_finite3_is_numpys_isfinite_all():
    rng = np.random.default_rng(3)
    for _ in range(200):
        vectors = [rng.normal(size=size) for size in (2, 3, 1)]
        for v in vectors:
            v[rng.random(v.size) < 0.1] = rng.choice([np.nan, np.inf, -np.inf])
        expected = all(bool(np.isfinite(v).all()) for v in vectors)
        assert all_finite3(*vectors) is expected
