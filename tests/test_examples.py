"""Every script in examples/ runs headless to completion (exit 0) with a short --duration."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "examples").glob("*.py"))
# Flags beyond --duration that keep an example short: the delay sweep's 11 delays on two arms
# (22 runs, the suite's slowest test) become 3 on each, the same code path.
SHORTER = {"delay_sweep.py": ["--delays", "3"]}


def test_there_are_examples():
    assert {p.name for p in EXAMPLES} >= {
        "custom_control_loop.py", "delay_sweep.py", "gain_grid.py", "nominal_monte_carlo.py"
    }  # fmt: skip


@pytest.mark.parametrize("script", EXAMPLES, ids=lambda p: p.name)
def test_example_runs(script: Path, tmp_path: Path):
    env = dict(os.environ, MPLBACKEND="Agg")
    completed = subprocess.run(
        [sys.executable, str(script), "--duration", "2", *SHORTER.get(script.name, [])],
        cwd=tmp_path,  # examples must not depend on the working directory
        env=env,
        capture_output=True,
        text=True,
        timeout=900,  # a hang guard, not a speed target (a loaded machine needs minutes)
    )
    assert completed.returncode == 0, completed.stdout + completed.stderr
    assert completed.stdout.strip(), "an example should report what it did"
    assert "Traceback" not in completed.stderr
