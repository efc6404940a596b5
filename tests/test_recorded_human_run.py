"""A recorded hand trajectory (CSV of t and p only) drives a run like its analytic original."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from safesync.experiment.config import load_experiment
from safesync.experiment.runner import run_experiment

ROOT = Path(__file__).resolve().parents[1]


def test_recorded_positions_only_csv_runs_like_the_analytic_circle(tmp_path: Path):
    t = np.arange(0.0, 3.0 + 1e-9, 0.01)
    p = np.column_stack([0.55 + 0.2 * np.cos(0.5 * t), 0.25 + 0.2 * np.sin(0.5 * t)])
    csv = tmp_path / "hand.csv"
    rows = "".join(
        f"{float(a)!r},{float(b)!r},{float(c)!r}\n" for a, (b, c) in zip(t, p, strict=True)
    )
    csv.write_text("t,x,y\n" + rows)
    config = yaml.safe_load((ROOT / "configs/paper_planar2dof_tuned.yaml").read_text())
    config["robot"]["file"] = str(ROOT / "robots/planar_2dof.yaml")
    config["human"] = {"source": "recorded", "path": str(csv)}
    config["simulation"]["duration"] = 2.5
    path = tmp_path / "recorded.yaml"
    path.write_text(yaml.safe_dump(config))

    recorded = run_experiment(load_experiment(path), tmp_path / "rec", plots=False)
    analytic = run_experiment(
        load_experiment(ROOT / "configs/paper_planar2dof_tuned.yaml", ["simulation.duration=2.5"]),
        tmp_path / "ana",
        plots=False,
    )
    assert recorded.summary["completed"] and analytic.summary["completed"]
    # Positions at the stamps are exact; velocities/accelerations come from smoothing splines,
    # so the two closed loops differ only through the derivative estimates (< 1 mm here).
    rec, ana = recorded.result.series, analytic.result.series
    assert np.abs(rec["p_hT"] - ana["p_hT"]).max() < 1e-12
    assert np.abs(rec["p"] - ana["p"]).max() < 1e-3
