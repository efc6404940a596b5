"""The ICL history stack: N recorded pairs (Y_i, U_i) and the information they carry.

The kinematic update law (paper eq. ICLUpdateLaw) uses

    sum_{i=1}^{N} Y_i^T (U_i - Y_i zeta_hat) = b - S zeta_hat,
    S = sum_i Y_i^T Y_i  (information matrix),  b = sum_i Y_i^T U_i  (information vector),

and its convergence needs lambda_min(S) >= lambda_m > 0 (finite excitation, Assumption 4).
The stack keeps at most N pairs. While it is not full every offered pair is appended. Once
full, a new pair replaces the stored pair whose replacement maximizes lambda_min(S), and only if
that increases lambda_min by more than the gain threshold delta below (singular-value-maximizing
replacement, Chowdhary & Johnson 2011). Hence lambda_min(S) never decreases once the stack is
full.

Gain threshold. delta = min_increment * max(lambda_min(S), 0) + a rounding floor
16 (N + cols) eps (trace(S) + ||Y||_F^2), which bounds the rounding of the summed S and of
``eigvalsh``: a replacement must gain more than that. The relative part
(default 1e-6) stops the stack from churning for gains nobody can measure; the rounding floor
guarantees that the lambda_min recomputed from the freshly summed S after a replacement is still
larger than before, despite rounding.

Cheap skip. Replacing G_j = Y_j^T Y_j by G = Y^T Y increases lambda_min by at most
lambda_max(G) <= ||Y||_F^2, because lambda_min(S - G_j) <= lambda_min(S) (G_j is PSD) and
lambda_min(A + G) <= lambda_min(A) + lambda_max(G) (Weyl). So when ||Y||_F^2 <= delta (a
"tiny" pair, e.g. taken while the robot is at rest) no replacement can be accepted and the
candidate search is skipped. The skip is therefore exact, never loses a useful pair.

Otherwise the N candidates S - G_j + G are evaluated by N ``eigvalsh`` of cols x cols
matrices: cheap for the cols = 2..10 of kinematic parameter vectors.

One body: :func:`stack_offer` and :func:`concurrent_learning_term` (compiled) are what the
control step calls, on the stack arrays of the controller's state
(:class:`safesync.control.step_kernel.ControllerState`); :class:`HistoryStack` validates and
wraps them for Python callers, on its own arrays, and keeps copies of the stored pairs.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from safesync.exceptions import InputError
from safesync.settings.setting_rules import DEFAULT_MIN_INCREMENT

ROUNDING_FLOOR_FACTOR = 16.0 * np.finfo(np.float64).eps
"""16 eps: the rounding floor of the gain threshold is this x (N + cols) x the scale."""


@njit(cache=True)
def concurrent_learning_term(information_matrix, information_vector, zeta_hat, out):
    """out = sum_i Y_i^T (U_i - Y_i zeta_hat) = b - S zeta_hat (the ICL sum of eq. ICLUpdateLaw).

    Args:
        information_matrix: S, shape (cols, cols).
        information_vector: b, shape (cols,).
        zeta_hat: The estimate, shape (cols,).
        out: Out, shape (cols,).
    """
    cols = information_vector.shape[0]
    for a in range(cols):
        c = information_vector[a]
        for b in range(cols):
            c -= information_matrix[a, b] * zeta_hat[b]
        out[a] = c


@njit(cache=True)
def _refresh(grams, moments, size, information_matrix, information_vector):
    """S = sum of the first ``size`` grams, b = sum of the moments; returns lambda_min(S)."""
    cols = information_vector.shape[0]
    for r in range(cols):
        acc = 0.0
        for j in range(size):
            acc += moments[j, r]
        information_vector[r] = acc
        for c in range(cols):
            acc = 0.0
            for j in range(size):
                acc += grams[j, r, c]
            information_matrix[r, c] = acc
    return np.linalg.eigvalsh(information_matrix)[0]


@njit(cache=True)
def stack_offer(
    Y,
    U,
    grams,
    moments,
    information_matrix,
    information_vector,
    size,
    min_eigenvalue,
    min_increment,
):
    """Offers the pair (Y, U) to the stack held in the arrays (module docstring).

    Args:
        Y: Integrated regressor, shape (rows, cols).
        U: Position difference, shape (rows,) [m].
        grams: Y_i^T Y_i of the stored pairs, (N, cols, cols) (in/out).
        moments: Y_i^T U_i of the stored pairs, (N, cols) (in/out).
        information_matrix: S (in/out).
        information_vector: b (in/out).
        size: Stored pairs, int64 array (1,) (in/out).
        min_eigenvalue: lambda_min(S), float array (1,) (in/out).
        min_increment: Relative lambda_min gain a replacement must exceed, >= 0.

    Returns:
        The slot written (an append or a replacement), or -1 when the pair was rejected.
    """
    capacity, cols = moments.shape
    gram = np.empty((cols, cols))
    for a in range(cols):
        for b in range(cols):
            acc = 0.0
            for r in range(Y.shape[0]):
                acc += Y[r, a] * Y[r, b]
            gram[a, b] = acc
    for a in range(cols):  # exactly symmetric, so S is too
        for b in range(a, cols):
            value = 0.5 * (gram[a, b] + gram[b, a])
            gram[a, b] = value
            gram[b, a] = value
    moment = np.empty(cols)
    for a in range(cols):
        acc = 0.0
        for r in range(Y.shape[0]):
            acc += Y[r, a] * U[r]
        moment[a] = acc
    before = min_eigenvalue[0]
    stored = size[0]
    if stored < capacity:
        slot = stored
    else:
        new_trace = 0.0  # = ||Y||_F^2, bounds any gain of lambda_min
        scale = 0.0  # trace(S) + ||Y||_F^2 >= ||S - G_j + G||_2
        for a in range(cols):
            new_trace += gram[a, a]
            scale += information_matrix[a, a]
        scale += new_trace
        floor = ROUNDING_FLOOR_FACTOR * (capacity + cols) * scale
        threshold = min_increment * max(before, 0.0) + floor
        if new_trace <= threshold:  # a tiny pair: no replacement can pass, skip the search
            return -1
        candidate = np.empty((cols, cols))
        slot = -1
        best = -np.inf
        for j in range(capacity):
            for a in range(cols):
                for b in range(cols):
                    candidate[a, b] = information_matrix[a, b] - grams[j, a, b] + gram[a, b]
            value = np.linalg.eigvalsh(candidate)[0]
            if value > best:
                best = value
                slot = j
        if not best - before > threshold:
            return -1
    grams[slot] = gram
    moments[slot] = moment
    if stored < capacity:
        size[0] = stored + 1
    min_eigenvalue[0] = _refresh(grams, moments, size[0], information_matrix, information_vector)
    return slot


class StackUpdate(NamedTuple):
    """What :meth:`HistoryStack.offer` did with a pair.

    Attributes:
        accepted: Whether the pair was stored (appended or replacing an entry).
        replaced_index: Index of the replaced entry, ``None`` for an append or a rejection.
        min_eigenvalue_before: lambda_min(S) before the offer [units of Y^2].
        min_eigenvalue_after: lambda_min(S) after the offer [units of Y^2].
    """

    accepted: bool
    replaced_index: int | None
    min_eigenvalue_before: float
    min_eigenvalue_after: float


class StackEntry(NamedTuple):
    """A stored pair.

    Attributes:
        Y: The integrated regressor, shape (rows, cols).
        U: The position difference, shape (rows,) [m].
    """

    Y: np.ndarray
    U: np.ndarray


def _positive_integer(value: object, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise InputError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


class HistoryStack:
    """Up to ``capacity`` ICL pairs with S = sum Y_i^T Y_i and b = sum Y_i^T U_i maintained.

    Pairs may have different row counts (only Y^T Y and Y^T U enter S and b); the column count
    is fixed. Stored pairs are copies, read-only.
    """

    def __init__(
        self,
        capacity: int,
        cols: int,
        *,
        min_increment: float = DEFAULT_MIN_INCREMENT,
    ) -> None:
        """Creates an empty stack.

        Args:
            capacity: N, the most pairs kept (the paper uses N = 25).
            cols: m_1, the number of parameters (columns of every Y).
            min_increment: Relative increase of lambda_min(S) a replacement must exceed,
                >= 0 (see the module docstring).

        Raises:
            InputError: If ``capacity`` or ``cols`` is not a positive integer or
                ``min_increment`` is negative or not finite.
        """
        self._capacity = _positive_integer(capacity, "capacity")
        self._cols = _positive_integer(cols, "cols")
        if isinstance(min_increment, bool) or not isinstance(
            min_increment, (int, float, np.integer, np.floating)
        ):
            raise InputError(f"min_increment must be a number >= 0, got {min_increment!r}")
        if not (math.isfinite(float(min_increment)) and min_increment >= 0.0):
            raise InputError(f"min_increment must be a number >= 0, got {min_increment!r}")
        self._min_increment = float(min_increment)
        self._grams = np.zeros((self._capacity, self._cols, self._cols))
        self._moments = np.zeros((self._capacity, self._cols))
        self._information_matrix = np.zeros((self._cols, self._cols))
        self._information_vector = np.zeros(self._cols)
        self._size = np.zeros(1, dtype=np.int64)
        self._min_eigenvalue = np.zeros(1)
        self._entries: list[StackEntry] = []

    @property
    def capacity(self) -> int:
        """N, the most pairs kept."""
        return self._capacity

    @property
    def cols(self) -> int:
        """m_1, the parameter count."""
        return self._cols

    @property
    def size(self) -> int:
        """Number of stored pairs."""
        return len(self._entries)

    def __len__(self) -> int:
        return len(self._entries)

    @property
    def is_full(self) -> bool:
        """Whether ``size == capacity``."""
        return len(self._entries) == self._capacity

    @property
    def min_increment(self) -> float:
        """Relative lambda_min gain a replacement must exceed."""
        return self._min_increment

    @property
    def information_matrix(self) -> np.ndarray:
        """S = sum_i Y_i^T Y_i, shape (cols, cols), symmetric PSD (a copy)."""
        return self._information_matrix.copy()

    @property
    def information_vector(self) -> np.ndarray:
        """b = sum_i Y_i^T U_i, shape (cols,) (a copy)."""
        return self._information_vector.copy()

    @property
    def min_eigenvalue(self) -> float:
        """lambda_min(S) (0 for an empty stack); Assumption 4 asks for lambda_min >= lambda_m."""
        return float(self._min_eigenvalue[0])

    @property
    def entries(self) -> tuple[StackEntry, ...]:
        """The stored pairs, in slot order (``replaced_index`` refers to this order)."""
        return tuple(self._entries)

    def reset(self) -> None:
        """Removes every pair."""
        self._entries.clear()
        self._grams.fill(0.0)
        self._moments.fill(0.0)
        self._information_matrix.fill(0.0)
        self._information_vector.fill(0.0)
        self._size[0] = 0
        self._min_eigenvalue[0] = 0.0

    def concurrent_learning_term(self, zeta_hat: object) -> np.ndarray:
        """sum_i Y_i^T (U_i - Y_i zeta_hat) = b - S zeta_hat.

        Args:
            zeta_hat: Parameter estimate, shape (cols,).

        Returns:
            The ICL term of the update law, shape (cols,) (0 for an empty stack).

        Raises:
            InputError: On a wrong shape or a NaN/inf entry.
        """
        estimate = np.asarray(zeta_hat, dtype=np.float64)
        if estimate.shape != (self._cols,):
            raise InputError(
                f"zeta_hat must have shape ({self._cols},), got shape {estimate.shape}"
            )
        if not np.isfinite(estimate).all():
            raise InputError(f"zeta_hat must be finite, got {estimate.tolist()}")
        out = np.empty(self._cols)
        concurrent_learning_term(
            self._information_matrix, self._information_vector, np.ascontiguousarray(estimate), out
        )
        return out

    def offer(self, Y: object, U: object) -> StackUpdate:
        """Offers a pair (Y, U); appends it, lets it replace an entry, or rejects it.

        Args:
            Y: Integrated regressor, shape (rows, cols).
            U: Position difference, shape (rows,) [m].

        Returns:
            What happened, with lambda_min(S) before and after.

        Raises:
            InputError: On wrong shapes or NaN/inf entries.
        """
        regressor = np.array(Y, dtype=np.float64, order="C")
        difference = np.array(U, dtype=np.float64, order="C")
        if regressor.ndim != 2 or regressor.shape[1] != self._cols or regressor.shape[0] == 0:
            raise InputError(f"Y must have shape (rows, {self._cols}), got shape {regressor.shape}")
        if difference.shape != (regressor.shape[0],):
            raise InputError(
                f"U must have shape ({regressor.shape[0]},) to match Y, got {difference.shape}"
            )
        if not (np.isfinite(regressor).all() and np.isfinite(difference).all()):
            raise InputError(
                f"Y and U must be finite, got Y = {regressor.tolist()}, U = {difference.tolist()}"
            )
        before = self.min_eigenvalue
        slot = stack_offer(
            regressor,
            difference,
            self._grams,
            self._moments,
            self._information_matrix,
            self._information_vector,
            self._size,
            self._min_eigenvalue,
            self._min_increment,
        )
        if slot < 0:
            return StackUpdate(False, None, before, before)
        regressor.setflags(write=False)
        difference.setflags(write=False)
        entry = StackEntry(regressor, difference)
        if slot == len(self._entries):
            self._entries.append(entry)
            return StackUpdate(True, None, before, self.min_eigenvalue)
        self._entries[slot] = entry
        return StackUpdate(True, int(slot), before, self.min_eigenvalue)

    def __repr__(self) -> str:
        return (
            f"HistoryStack(capacity={self._capacity}, cols={self._cols}, size={self.size}, "
            f"min_eigenvalue={self.min_eigenvalue!r})"
        )
