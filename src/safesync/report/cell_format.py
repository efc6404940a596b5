"""How the studies' sections write a table cell: one definition shared by the sections of
``docs/results.md`` that print a study's numbers (:mod:`safesync.report.plant_robustness`,
:mod:`safesync.report.joint_locking`)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any


def cell(value: Any, digits: int = 3) -> str:
    """``value`` with ``digits`` cell digits; ``n/a`` for None, ``yes``/``no`` for a
    bool, an int as it is."""
    if value is None:
        return "n/a"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    return f"{value:.{digits}g}"


def outcome(row: Mapping[str, Any]) -> str:
    """``completed``, or the run's fault and when it came (``BarrierViolation at t = 0.66 s``)."""
    if row["completed"]:
        return "completed"
    return f"{row['fault_kind']} at t = {cell(row['fault_time_s'])} s"
