"""Fixtures shared by the test files (issue 15, item 6).

``planar`` and ``spatial`` are the two shipped reference arms, loaded once per session (loading
parses the URDF, builds the Pinocchio model and derives the base parameters). A test must treat
them as read-only: it builds its own controllers, states and plants around them.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import settings

from safesync.model import load_robot
from safesync.model.robot_model import RobotModel

ROOT = Path(__file__).resolve().parents[1]
ROBOTS = ROOT / "robots"

# Every property test draws the same examples on every run and machine (a failure found in CI
# is found again by whoever runs the suite): the house rule ``derandomize=True``, for all.
settings.register_profile("safesync", derandomize=True)
settings.load_profile("safesync")


@pytest.fixture(scope="session")
def planar() -> RobotModel:
    """The planar 2-DOF arm of ``robots/planar_2dof.yaml`` (the paper's, task axes xy)."""
    return load_robot(ROBOTS / "planar_2dof.yaml")


@pytest.fixture(scope="session")
def spatial() -> RobotModel:
    """The spatial 3-DOF arm of ``robots/spatial_3dof.yaml`` (task axes xyz)."""
    return load_robot(ROBOTS / "spatial_3dof.yaml")


SLOWEST_FILES = (
    "test_sweep_runs.py",
    "test_install.py",
    "test_animate_gif.py",
    "test_docs_run.py",
    "test_report.py",
    "test_sweep_batched.py",
    "test_examples.py",
    "test_tutorial.py",
    "test_static_checks.py",
    "test_run_folder.py",
    "test_memory_estimate.py",
    "test_animate.py",
)
"""The test files that take longest (clean-clone CI, `--durations`), slowest first.

The README's test command runs the suite on two workers, a file per worker at a time
(``--dist loadfile``; ``--no-loadscope-reorder`` keeps this order, where xdist would otherwise
start the files with the most tests first): these start first, so that the last minutes are not
one long file running while the other worker idles. An unlisted file keeps its place after
them."""


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Moves the files of :data:`SLOWEST_FILES` to the front, in that order (a stable sort)."""
    rank = {name: position for position, name in enumerate(SLOWEST_FILES)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))
