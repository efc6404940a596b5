"""Fixtures shared by the test files (issue 15, item 6).

``planar`` and ``spatial`` are the two shipped reference arms, loaded once per session (loading
parses the URDF, builds the Pinocchio model and derives the base parameters). A test must treat
them as read-only: it builds its own controllers, states and plants around them.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from safesync.model import load_robot
from safesync.model.robot_model import RobotModel

ROOT = Path(__file__).resolve().parents[1]
ROBOTS = ROOT / "robots"


@pytest.fixture(scope="session")
def planar() -> RobotModel:
    """The planar 2-DOF arm of ``robots/planar_2dof.yaml`` (the paper's, task axes xy)."""
    return load_robot(ROBOTS / "planar_2dof.yaml")


@pytest.fixture(scope="session")
def spatial() -> RobotModel:
    """The spatial 3-DOF arm of ``robots/spatial_3dof.yaml`` (task axes xyz)."""
    return load_robot(ROBOTS / "spatial_3dof.yaml")
