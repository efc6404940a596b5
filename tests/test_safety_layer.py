"""The safety layer in closed loop: stress scenarios built to leave the workspace end with a
stop whose margin is still positive and whose joint speeds stay within the URDF limits; the
ideal loop applies the effort limits unless told not to."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from safesync.exceptions import InputError
from safesync.experiment.config import load_experiment
from safesync.experiment.runner import run_experiment

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"
# Hand paths that leave the workspace on the far side of their cycle (the start is reachable).
LEAVING = {
    "ur5_3dof": [
        "human.amplitude=[0.5, 0.1, 0.08]",
        "human.phase=[3.14159, -1.5708, 0.0]",
        "initial.p=[-0.04, 0.3, 0.28]",
    ],
    "spatial_3dof_lissajous": [
        "human.amplitude=[0.35, 0.12, 0.08]",
        "human.phase=[3.14159, -1.5708, 0.0]",
        "initial.p=[0.16, 0.15, 0.48]",
    ],
}


def _stress(tmp_path: Path, name: str, *extra: str) -> dict:
    overrides = [*LEAVING[name], "safety={}", "simulation.duration=8.0", *extra]
    config = load_experiment(CONFIGS / f"{name}.yaml", overrides)
    return run_experiment(config, tmp_path / name, plots=False).summary


@pytest.mark.parametrize("name", sorted(LEAVING))
def test_a_run_leaving_the_workspace_stops_inside_the_bound_and_the_velocity_limits(tmp_path, name):
    s = _stress(tmp_path, name)
    assert not s["completed"] and s["fault"]["kind"] in ("JointSpeedFault", "BarrierMarginFault")
    assert s["min_barrier_margin"] > 0.0
    assert max(s["max_abs_ep_over_km"]) < 1.0
    assert s["max_joint_speed_over_limit"] <= 1.0


def test_the_fixed_stop_of_before_exceeds_the_velocity_limits_on_the_same_run(tmp_path):
    """The comparison the layer is for: the fixed stop (stop_kp 50, stop_kd 3, current margin,
    no brake) lets the UR5 reach several times its velocity limits on the same scenario."""
    s = _stress(tmp_path, "ur5_3dof", "safety.stop_law=fixed")
    assert s["max_joint_speed_over_limit"] > 2.0


def test_ideal_loop_applies_the_effort_limits_unless_turned_off(tmp_path):
    base = ["simulation.duration=1.0", "robot.limits={effort: [2.0, 2.0]}"]
    limited = run_experiment(
        load_experiment(CONFIGS / "planar_2dof_ellipse.yaml", base), tmp_path / "a", plots=False
    )
    assert np.max(np.abs(limited.result.series["tau"])) <= 2.0 + 1e-12
    free = run_experiment(
        load_experiment(
            CONFIGS / "planar_2dof_ellipse.yaml", [*base, "simulation.torque_limits=none"]
        ),
        tmp_path / "b",
        plots=False,
    )
    assert np.max(np.abs(free.result.series["tau"])) > 2.0


def test_zero_effort_limits_are_an_error_that_names_the_way_out(tmp_path):
    config = load_experiment(
        CONFIGS / "planar_2dof_ellipse.yaml",
        [
            "simulation.duration=0.5",
            "robot.file=double_pendulum",
            "robot.task_axes=yz",
            "robot.task_offset=[0, 0, 0.2]",
            "human.center=[0.0, 0.15]",
            "human.semi_axes=[0.02, 0.02]",
            "initial.p=[0.02, 0.15]",
            "bounds.k_m=[0.1, 0.1]",
            "initial.zeta_j=0.1",
            "initial.zeta_y=0",
            "initial.zeta_y_convention=base",
        ],
    )
    with pytest.raises(InputError, match=r"simulation.torque_limits.*robot.limits.effort"):
        run_experiment(config, tmp_path / "dp", plots=False)
