"""Installed, not checked out: a fresh venv outside the source tree gets everything a new user
needs. Marked ``install`` (about 2 minutes: a real ``pip install .``); it runs in the default
test command and therefore in CI (only ``slow`` is left out by default)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.install


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """A venv in a temporary folder with ``pip install <checkout>`` (not editable)."""
    base = tmp_path_factory.mktemp("fresh")
    venv = base / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    done = subprocess.run(
        [str(venv / "bin" / "pip"), "install", "--quiet", str(ROOT)],
        capture_output=True, text=True, timeout=900,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    work = base / "elsewhere"  # no configs/ or robots/ here, and not the source tree
    work.mkdir()
    return venv, work


def safesync(installed, *args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    venv, work = installed
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    return subprocess.run([str(venv / "bin" / "safesync"), *args], cwd=work, env=env,
                          capture_output=True, text=True, timeout=timeout)


def test_the_wheel_ships_configs_robots_schema_and_py_typed(installed):
    venv, _ = installed
    code = ("import safesync, pathlib; p = pathlib.Path(safesync.__file__).parent; "
            "print(p); print(*sorted(x.name for x in (p / 'shipped' / 'robots').iterdir()))")
    out = subprocess.run([str(venv / "bin" / "python"), "-c", code], capture_output=True,
                         text=True, check=True, cwd=installed[1]).stdout.splitlines()
    package = Path(out[0])
    assert ROOT not in package.parents  # the installed copy, not the checkout
    assert {"planar_2dof.yaml", "planar_2dof.urdf", "spatial_3dof.urdf"} <= set(out[1].split())
    assert (package / "py.typed").is_file()
    assert (package / "shipped" / "configs" / "experiment.schema.json").is_file()


def test_run_a_shipped_experiment_by_name_from_any_folder(installed):
    out = installed[1] / "X"
    done = safesync(installed, "run", "paper_planar2dof_tuned", "--out", str(out),
                    "--set", "simulation.duration=1")
    assert done.returncode == 0, done.stderr[-3000:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["completed"] is True
    assert summary["provenance"]["git"] is None  # an installed package, not a checkout
    assert (out / "timeseries.parquet").is_file()
    assert (out / "figures" / "fig1a_errors.png").is_file()


def test_inspect_and_list_shipped_robots(installed):
    done = safesync(installed, "inspect", "planar_2dof", "--samples", "5")
    assert done.returncode == 0, done.stderr[-3000:]
    assert "joint2.x" in done.stdout
    listing = safesync(installed, "list")
    assert listing.returncode == 0 and "paper_planar2dof_tuned" in listing.stdout
    assert safesync(installed, "--version").stdout.startswith("safesync ")


def test_yourdfpy_is_not_installed_for_users(installed):
    venv, _ = installed
    done = subprocess.run([str(venv / "bin" / "python"), "-c", "import yourdfpy"],
                          capture_output=True, text=True)
    assert done.returncode != 0
