"""Whether vectors are finite, in one compiled call (the supervisor's per-tick checks).

``np.isfinite(a).all()`` is two NumPy calls and a temporary per vector (about 1.5 us each from
Python for a robot's few entries); :func:`all_finite3` answers for three vectors at once with
the same result (True iff no entry is NaN or +-inf).
"""

from __future__ import annotations

import math

from numba import njit

__all__ = ["all_finite3"]


@njit(cache=True)
def all_finite3(a, b, c):  # pragma: no cover - compiled
    """Whether every entry of the 1-D float64 arrays ``a``, ``b`` and ``c`` is finite."""
    return _all_finite(a) and _all_finite(b) and _all_finite(c)


@njit(cache=True)
def _all_finite(vector):  # pragma: no cover - compiled
    for i in range(vector.shape[0]):  # noqa: SIM110 - a generator does not compile
        if not math.isfinite(vector[i]):
            return False
    return True
