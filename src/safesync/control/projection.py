"""Optional projection of the parameter estimates onto boxes, after each adaptive step.

A box is a lower and an upper bound per parameter (``-inf`` / ``+inf`` where a parameter is not
bounded). After an adaptive controller step the supervisor calls
:meth:`EstimateProjection.apply`, which clips ``state.zeta_j`` and ``state.zeta_y`` in place onto
their boxes (the Euclidean projection onto a box is the elementwise clip). This is the classic
parameter projection of adaptive control: it keeps the estimates in a region known to be
physically meaningful (positive link lengths, masses) without changing the law inside it.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from safesync.exceptions import InputError
from safesync.settings.supervision_sections import ProjectionBoxConfig, ProjectionConfig

Bounds = Sequence[float | None]
"""One side of a box as a list: a number per parameter, None for unbounded."""



class ParameterBox(NamedTuple):
    """Lower and upper bounds per parameter (``-inf`` / ``inf`` = unbounded).

    Attributes:
        lower: Lower bounds, shape (m,).
        upper: Upper bounds, shape (m,), >= lower.
    """

    lower: np.ndarray
    upper: np.ndarray

    @classmethod
    def from_lists(
        cls, lower: Bounds | None, upper: Bounds | None, size: int, name: str = "box"
    ) -> ParameterBox:
        """Builds a box from lists (None entries = unbounded), checking sizes and order.

        Raises:
            InputError: Wrong length, NaN, or some lower > upper.
        """

        def vector(values: Bounds | None, fill: float, side: str) -> np.ndarray:
            if values is None:
                return np.full(size, fill)
            items = [fill if v is None else v for v in values]
            array = np.array(items, dtype=float).reshape(-1)
            if array.shape != (size,) or np.any(np.isnan(array)):
                raise InputError(
                    f"{name}.{side}: expected {size} numbers (null = unbounded) for this robot, "
                    f"got {list(values)}"

                )
            return array

        lo = vector(lower, -np.inf, "lower")
        hi = vector(upper, np.inf, "upper")
        bad = np.flatnonzero(lo > hi)
        if bad.size:
            raise InputError(
                f"{name}: lower must be <= upper, violated at {bad.tolist()} "
                f"(lower {lo[bad].tolist()}, upper {hi[bad].tolist()})"
            )
        return cls(lo, hi)

    def contains(self, values: np.ndarray) -> bool:
        """Whether every value lies inside the box."""
        return bool(np.all(values >= self.lower) and np.all(values <= self.upper))


class EstimateProjection:
    """Clips the controller's estimates onto their boxes.

    Args:
        zeta_j: Box of the kinematic estimate, or None (not projected).
        zeta_y: Box of the dynamic estimate, or None (not projected).

    Attributes:
        projections: Number of :meth:`apply` calls that changed an estimate.
    """

    def __init__(self, zeta_j: ParameterBox | None, zeta_y: ParameterBox | None) -> None:
        self.zeta_j = zeta_j
        self.zeta_y = zeta_y
        self.projections = 0

    @classmethod
    def from_config(
        cls, config: ProjectionConfig | None, zeta_j: np.ndarray, zeta_y: np.ndarray
    ) -> EstimateProjection:
        """The boxes of ``safety.projection`` sized for the initial estimates ``zeta_j``,
        ``zeta_y`` (one bound per parameter and side), each of which must lie in its box.

        Raises:
            InputError: A box of another size, or an initial estimate outside its box.
        """
        if config is None:
            return cls(None, None)
        return cls(
            _configured_box("zeta_j", config.zeta_j, zeta_j),
            _configured_box("zeta_y", config.zeta_y, zeta_y),
        )

    @property
    def active(self) -> bool:
        """Whether any box is configured."""
        return self.zeta_j is not None or self.zeta_y is not None

    def apply(self, zeta_j: np.ndarray, zeta_y: np.ndarray) -> bool:
        """Projects both estimates in place; returns whether anything was clipped."""
        changed = False
        for box, values in ((self.zeta_j, zeta_j), (self.zeta_y, zeta_y)):
            if box is None:
                continue
            if not box.contains(values):
                np.clip(values, box.lower, box.upper, out=values)
                changed = True
        if changed:
            self.projections += 1
        return changed


def _configured_box(
    name: str, box: ProjectionBoxConfig | None, initial: np.ndarray
) -> ParameterBox | None:
    """One estimate's box of ``safety.projection.<name>`` (``initial.size`` bounds per side),
    or None without one.

    Raises:
        InputError: A box of another size, or ``initial`` outside it.
    """
    if box is None:
        return None
    key = f"safety.projection.{name}"
    built = ParameterBox.from_lists(box.lower, box.upper, initial.size, key)
    if not built.contains(initial):
        raise InputError(f"{key}: the initial estimate {initial.tolist()} is not inside the box")
    return built
