"""Every shipped experiment loads, assembles and runs (0.5 s) without a fault."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from safesync.experiment.runner import run_experiment
from safesync.settings import load_experiment

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = sorted((ROOT / "configs").glob("*.yaml"))


def test_there_are_configs_for_every_shipped_robot():
    robots = {load_experiment(path).robot.file_path.name for path in CONFIGS}
    shipped = {path.name for path in (ROOT / "robots").glob("*.yaml")}
    assert robots == shipped and len(shipped) >= 5  # the 2/3-joint arms and the 6/7-joint ones


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.stem)
def test_shipped_config_runs(path: Path, tmp_path: Path):
    config = load_experiment(path, ["simulation.duration=0.5"])
    outcome = run_experiment(config, tmp_path / "run", plots=False)
    assert outcome.summary["completed"], outcome.summary["fault"]
    # (sample_age / used_stamp are inf / NaN by design before the first sample arrives)
    for name in ("q", "qdot", "tau", "p", "e_p", "e_pT", "zeta_j", "zeta_y"):
        assert np.all(np.isfinite(outcome.result.series[name])), name
    assert max(outcome.summary["max_abs_ep_over_km"]) < 1.0
