"""The shipped experiments and robots live in the package; ``configs/`` and ``robots/`` at the top
of a checkout are symlinks to them, so every relative path resolves the same way in both."""

from __future__ import annotations

from pathlib import Path

import pytest

from safesync.settings import load_experiment

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "src" / "safesync" / "shipped"


@pytest.mark.parametrize("name", ["configs", "robots"])
def test_top_level_folder_is_a_symlink_into_the_package(name):
    link = ROOT / name
    assert link.is_symlink()
    assert link.resolve() == (SHIPPED / name).resolve()


@pytest.mark.parametrize(
    "config", sorted(p.name for p in (SHIPPED / "configs").glob("*.yaml")), ids=str
)
def test_robot_file_resolves_through_the_symlink_and_in_the_package(config):
    through_link = load_experiment(ROOT / "configs" / config).robot.file_path
    in_package = load_experiment(SHIPPED / "configs" / config).robot.file_path
    assert through_link == in_package
    assert in_package.is_file()
    assert in_package.parent == (SHIPPED / "robots").resolve()
