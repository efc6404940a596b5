"""Sliding-window integrals of integral concurrent learning (ICL), paper eq. (UZeta).

The kinematic update law uses, at each time t,

    U(t) = p(t) - p(t - Delta t) = integral_{max(t - Delta t, 0)}^{t} pdot(xi) dxi,
    Y(t) = integral_{max(t - Delta t, 0)}^{t} W_j(theta(xi), thetadot(xi)) dxi,

so that U = Y zeta_j, because pdot = J_p thetadot = W_j zeta_j (paper Property 3). Here both
are built from samples (p_k, W_k) taken once per control step h at t_k = k h. U is the exact
position difference, Y the trapezoidal rule over the window:

    Y_k = h [W_{k-m}/2 + W_{k-m+1} + ... + W_{k-1} + W_k/2],  m = min(k, window_steps).

The trapezoidal rule is exact for W linear in time only, so U = Y zeta_j holds to
O(h^2) (error <= Delta t h^2 / 12 max|d^2 W/dt^2 zeta_j|), not exactly: the residual
U - Y zeta_j acts as a small, step-dependent bias in the ICL term. Before the window is full
the integral starts at the first sample, the paper's max(t - Delta t, 0).

The samples live in a ring buffer of the last window_steps + 1 pairs. Each push sums the held
regressors afresh, oldest first (O(window_steps rows cols), a few hundred flops for the
paper's 20-step window): no running sum, so no rounding can accumulate over a long run.

One body: :func:`window_push` (compiled) is what the control step calls, on the ring arrays of
the controller's state (:class:`safesync.control.step_kernel.ControllerState`);
:class:`IntegralWindow` validates and wraps it for Python callers, on its own ring arrays.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from safesync.exceptions import InputError


@njit(cache=True)
def window_push(
    position, regressor, window_regressors, window_positions, window_count, step_s, Y, U
):
    """Pushes (p, W_j) into the ICL ring buffer and forms U and Y (trapezoidal rule).

    Args:
        position: p(t_k), shape (rows,) [m].
        regressor: W_j(t_k), shape (rows, cols).
        window_regressors: Ring of the last L + 1 regressors, (L + 1, rows, cols) (in/out).
        window_positions: Ring of the last L + 1 positions, (L + 1, rows) [m] (in/out).
        window_count: Pushes so far, int64 array of shape (1,) (in/out).
        step_s: Control step h [s].
        Y: Out, h (sum of the held samples - (oldest + newest) / 2), shape (rows, cols).
        U: Out, p_newest - p_oldest, shape (rows,) [m].

    Returns:
        True once two samples are held (Y and U written), False after the first push.
    """
    slots = window_positions.shape[0]
    head = window_count[0] % slots
    window_positions[head] = position
    window_regressors[head] = regressor
    window_count[0] += 1
    held = min(window_count[0], slots)
    if held < 2:
        return False
    oldest = (window_count[0] - held) % slots
    rows, cols = Y.shape
    for r in range(rows):
        U[r] = position[r] - window_positions[oldest, r]
        for c in range(cols):
            acc = 0.0
            slot = oldest  # the held samples oldest first, without an integer division each
            for _ in range(held):
                acc += window_regressors[slot, r, c]
                slot += 1
                if slot == slots:
                    slot = 0
            acc -= 0.5 * (window_regressors[oldest, r, c] + regressor[r, c])
            Y[r, c] = step_s * acc
    return True


class IclSample(NamedTuple):
    """One ICL data pair.

    Attributes:
        U: p(t) - p(t - t_window_s), shape (rows,) [m].
        Y: Trapezoidal integral of W_j over the window, shape (rows, cols) [m per unit of
            zeta_j, e.g. m/m = - for link lengths], so that U ~ Y zeta_j.
        t_window_s: Length of the integration window [s]: min(k, window_steps) h.
    """

    U: np.ndarray
    Y: np.ndarray
    t_window_s: float


def _positive_integer(value: object, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise InputError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


class IntegralWindow:
    """Builds the ICL pairs (U, Y) over a sliding window of ``window_steps`` control steps.

    State is explicit and local: one instance per learning channel; :meth:`reset` clears it.
    """

    def __init__(self, window_steps: int, step_s: float, rows: int, cols: int) -> None:
        """Creates an empty window.

        Args:
            window_steps: Window length in control steps, Delta t = window_steps * step_s
                (the paper: Delta t = 0.2 s at 100 Hz gives 20).
            step_s: Control step h > 0 [s] between pushes.
            rows: Task dimension n (length of p, rows of W_j).
            cols: Number of kinematic parameters m_1 (columns of W_j).

        Raises:
            InputError: If a count is not a positive integer or the step is not finite and > 0.
        """
        self._window_steps = _positive_integer(window_steps, "window_steps")
        number_types = (int, float, np.integer, np.floating)
        if isinstance(step_s, bool) or not isinstance(step_s, number_types):
            raise InputError(f"step_s must be a finite number of seconds > 0, got {step_s!r}")
        if not (math.isfinite(float(step_s)) and step_s > 0.0):
            raise InputError(f"step_s must be a finite number of seconds > 0, got {step_s!r}")
        self._step_s = float(step_s)
        self._rows = _positive_integer(rows, "rows")
        self._cols = _positive_integer(cols, "cols")
        slots = self._window_steps + 1
        self._positions = np.zeros((slots, self._rows))
        self._regressors = np.zeros((slots, self._rows, self._cols))
        self._count = np.zeros(1, dtype=np.int64)

    @property
    def window_steps(self) -> int:
        """Window length in steps."""
        return self._window_steps

    @property
    def step_s(self) -> float:
        """Control step h [s]."""
        return self._step_s

    @property
    def window_s(self) -> float:
        """Full window length Delta t = window_steps * h [s]."""
        return self._window_steps * self._step_s

    @property
    def rows(self) -> int:
        """Rows of W_j (task dimension)."""
        return self._rows

    @property
    def cols(self) -> int:
        """Columns of W_j (parameter count)."""
        return self._cols

    @property
    def is_full(self) -> bool:
        """Whether the window spans the full Delta t."""
        return int(self._count[0]) >= self._window_steps + 1

    def reset(self) -> None:
        """Forgets every sample (the next push starts a new window at max(t - Delta t, 0))."""
        self._count[0] = 0

    def push(self, position: object, regressor: object) -> IclSample | None:
        """Adds the samples of one control step and returns the current pair.

        Args:
            position: p(t_k), shape (rows,) [m].
            regressor: W_j(theta(t_k), thetadot(t_k)), shape (rows, cols) [m/s per unit of
                zeta_j].

        Returns:
            ``None`` after the first push (no step to integrate over yet), then the pair
            (U, Y, t_window_s) over the last min(k, window_steps) steps (new arrays).

        Raises:
            InputError: On a wrong shape or a NaN/inf entry.
        """
        p = np.asarray(position, dtype=np.float64)
        w = np.asarray(regressor, dtype=np.float64)
        if p.shape != (self._rows,):
            raise InputError(f"position must have shape ({self._rows},), got shape {p.shape}")
        if w.shape != (self._rows, self._cols):
            raise InputError(
                f"regressor must have shape ({self._rows}, {self._cols}), got shape {w.shape}"
            )
        if not (np.isfinite(p).all() and np.isfinite(w).all()):
            raise InputError(
                f"position and regressor must be finite, got position {p.tolist()} and "
                f"regressor {w.tolist()}"
            )
        Y = np.empty((self._rows, self._cols))
        U = np.empty(self._rows)
        ready = window_push(
            np.ascontiguousarray(p),
            np.ascontiguousarray(w),
            self._regressors,
            self._positions,
            self._count,
            self._step_s,
            Y,
            U,
        )
        if not ready:
            return None
        held = min(int(self._count[0]), self._window_steps + 1)
        return IclSample(U, Y, (held - 1) * self._step_s)

    def __repr__(self) -> str:
        return (
            f"IntegralWindow(window_steps={self._window_steps}, step_s={self._step_s!r}, "
            f"rows={self._rows}, cols={self._cols})"
        )
