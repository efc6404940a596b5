"""Numerical reduction of a linearly parametrized model to its base (identifiable) parameters.

Given a regressor W(x) whose columns are linear in the full parameter vector theta, stacking W
over random states gives a tall matrix whose column space is the identifiable part. Columns are
visited in their natural order and kept when they add a direction (re-orthogonalized
Gram-Schmidt on unit-norm columns, relative tolerance); every dropped column is an exact linear
combination of the kept ones, ``W_dropped = W_kept K``. Then ``W theta = W_kept beta`` with the
base parameters ``beta = theta_kept + K theta_dropped``, and the base regressor is simply the kept
columns. Keeping natural order (rather than QR pivoting by norm) keeps the physically named
parameters first, so the base set reads like the textbook one (e.g. link lengths for W_j).

Only the structure is used to build the samples, so K is structural too.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from safesync.exceptions import SafesyncError

RANK_TOLERANCE = 1e-8
"""Relative residual below which a unit-norm column counts as dependent on the kept ones."""


@dataclasses.dataclass(frozen=True, eq=False)
class BaseParameters:
    """The map from full (lumped) parameters to base parameters.

    Attributes:
        full_names: Names of the full parameters.
        kept: Indices of the full parameters kept as base parameters (ascending).
        dropped: Indices of the dependent (or never excited) full parameters.
        combination: K, shape (len(kept), len(dropped)): W_dropped = W_kept K.
        names: Readable name of each base parameter, e.g. ``link1.Izz + link2.m*joint2.x^2``.
    """

    full_names: tuple[str, ...]
    kept: np.ndarray
    dropped: np.ndarray
    combination: np.ndarray
    names: tuple[str, ...]

    @property
    def size(self) -> int:
        """Number of base parameters."""
        return int(self.kept.size)

    def from_full(self, theta: np.ndarray) -> np.ndarray:
        """Base parameters beta = theta_kept + K theta_dropped of a full parameter vector."""
        theta = np.asarray(theta, dtype=float)
        return theta[self.kept] + self.combination @ theta[self.dropped]


def reduce_to_base(stacked: np.ndarray, full_names: tuple[str, ...]) -> BaseParameters:
    """Finds the base parameters of a stacked regressor.

    Args:
        stacked: Regressor stacked over many random states, shape (rows, P).
        full_names: Names of the P full parameters.

    Returns:
        The base-parameter map.

    Raises:
        SafesyncError: When the dependent columns are not reproduced by the kept ones (a sign
            of too few samples).
    """
    rows, count = stacked.shape
    norms = np.linalg.norm(stacked, axis=0)
    scale = max(float(norms.max(initial=0.0)), 1e-300)
    basis = np.zeros((rows, 0))
    kept: list[int] = []
    for j in range(count):
        if norms[j] <= 1e-12 * scale:
            continue
        column = stacked[:, j] / norms[j]
        residual = column - basis @ (basis.T @ column)
        residual -= basis @ (basis.T @ residual)
        size = np.linalg.norm(residual)
        if size > RANK_TOLERANCE:
            kept.append(j)
            basis = np.column_stack([basis, residual / size])
    kept_idx = np.array(kept, dtype=np.int64)
    dropped_idx = np.array([j for j in range(count) if j not in set(kept)], dtype=np.int64)
    if dropped_idx.size:
        W_kept = stacked[:, kept_idx]
        K, *_ = np.linalg.lstsq(W_kept, stacked[:, dropped_idx], rcond=None)
        misfit = np.abs(W_kept @ K - stacked[:, dropped_idx]).max()
        if misfit > 1e-6 * scale:
            raise SafesyncError(
                "base-parameter reduction failed: dependent columns reproduced only to "
                f"{misfit:.2e}"
            )
        K[np.abs(K) < 1e-9] = 0.0
        # Snap coefficients that are integers up to round-off (typical for sums of products).
        snapped = np.round(K)
        close = np.abs(K - snapped) < 1e-9
        K[close] = snapped[close]
    else:
        K = np.zeros((kept_idx.size, 0))
    names = []
    for row, j in enumerate(kept_idx):
        terms = [full_names[j]]
        for col, d in enumerate(dropped_idx):
            coefficient = K[row, col]
            if coefficient == 0.0:
                continue
            if coefficient == 1.0:
                terms.append(f"+ {full_names[d]}")
            elif coefficient == -1.0:
                terms.append(f"- {full_names[d]}")
            else:
                terms.append(
                    f"{'+' if coefficient > 0 else '-'} {abs(coefficient):.6g}*{full_names[d]}"
                )
        names.append(" ".join(terms))
    return BaseParameters(
        full_names=tuple(full_names),
        kept=kept_idx,
        dropped=dropped_idx,
        combination=K,
        names=tuple(names),
    )
