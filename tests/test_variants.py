"""``controller.variant``: every variant is the one controller with switches, not a second law.

Checked: ``no_icl`` is exactly the paper's controller with k = 0; ``known_model`` starts at the
true estimates and never moves them; ``predictive`` with T = 0 and no shift is exactly the
paper's run, keeps its prediction within delta of the delayed sample, records the measured
delayed error and keeps it inside k_m; the variant is refused where it cannot run.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from safesync.assembly.assembly import assemble, build_control_loop
from safesync.exceptions import ConfigError
from safesync.settings import load_experiment
from safesync.simulation.closed_loop import run_closed_loop

ROOT = Path(__file__).resolve().parents[1]
TUNED = ROOT / "configs" / "paper_planar2dof_tuned.yaml"
SHORT = ["simulation.duration=3.0"]


def simulate(*overrides: str, config: Path = TUNED):
    cfg = load_experiment(config, [*SHORT, *overrides])
    parts = assemble(cfg)
    result = run_closed_loop(parts.robot.plant, build_control_loop(cfg, parts), parts.human,
                             parts.initial_state, parts.simulation)
    assert result.completed, result.fault
    return cfg, parts, result.series


def test_no_icl_is_the_paper_controller_with_k_zero():
    _, _, variant = simulate("controller.variant=no_icl")
    _, _, k_zero = simulate("controller.k_icl=0")
    for name in ("q", "tau", "zeta_j", "zeta_y", "e_pT"):
        np.testing.assert_array_equal(variant[name], k_zero[name])


def test_known_model_holds_the_true_estimates():
    _, parts, s = simulate("controller.variant=known_model")
    np.testing.assert_array_equal(s["zeta_j"], np.broadcast_to(parts.robot.kinematic.zeta_true,
                                                                s["zeta_j"].shape))
    np.testing.assert_array_equal(s["zeta_y"], np.broadcast_to(parts.robot.dynamic.zeta_true,
                                                                s["zeta_y"].shape))
    _, _, paper = simulate()
    assert not np.allclose(paper["zeta_j"][-1], parts.robot.kinematic.zeta_true)


def test_predictive_without_horizon_or_shift_is_the_paper_run():
    _, _, predictive = simulate("controller.variant=predictive", "delay.T=0",
                                "controller.prediction.max_shift=0")
    _, _, paper = simulate("delay.T=0")
    for name in ("q", "tau", "zeta_j", "e_pT", "p_hT"):
        np.testing.assert_array_equal(predictive[name], paper[name])
    np.testing.assert_array_equal(predictive["p_pred"], paper["p_hT"])


@pytest.mark.parametrize("method", ["taylor", "kalman"])
def test_predictive_keeps_the_measured_bound_and_follows_the_current_hand(method):
    cfg, parts, s = simulate("controller.variant=predictive",
                             f"controller.prediction.method={method}", "delay.T=0.45")
    k_m = np.array(cfg.bounds.k_m)
    delta = cfg.controller.prediction.max_shift * k_m
    assert np.all(np.abs(s["p_pred"] - s["p_hT"]) <= delta + 1e-15)
    np.testing.assert_allclose(s["e_pT"], s["p_hT"] - s["p"], rtol=0, atol=1e-15)
    assert np.all(np.abs(s["e_pT"]) < k_m)
    # after the start, the prediction is nearer to the current hand than the delayed sample
    late = s["t"] > 1.0
    to_now = np.linalg.norm(s["p_pred"][late] - s["p_h"][late], axis=1).mean()
    delayed_to_now = np.linalg.norm(s["p_hT"][late] - s["p_h"][late], axis=1).mean()
    assert to_now < 0.2 * delayed_to_now


def test_variant_refused_where_it_cannot_run():
    with pytest.raises(ConfigError, match="variant=predictive: the predictive variant runs "
                                          "without a channel"):
        load_experiment(ROOT / "configs" / "paper_planar2dof_tuned_channel.yaml",
                        ["controller.variant=predictive"])
    with pytest.raises(ConfigError, match="must be one of paper, no_barrier, no_icl, known_model"):
        load_experiment(TUNED, ["controller.variant=quadratic"])


def test_quadratic_terms_are_phi_identity():
    from safesync.control.barrier import quadratic_terms

    e, k = np.array([0.3, -2.0]), np.array([0.4, 1.4])  # the second axis is outside its bound
    gain, term, slope = np.empty(2), np.empty(2), np.empty(2)
    axis, value, margin = quadratic_terms(e, k, gain, term, slope)
    assert axis == -1
    np.testing.assert_array_equal(gain, [1.0, 1.0])
    np.testing.assert_array_equal(term, e)
    np.testing.assert_array_equal(slope, [1.0, 1.0])
    assert value == pytest.approx(0.5 * (0.09 + 4.0))
    assert margin == pytest.approx(1 - 2.0 / 1.4)


def test_no_barrier_leaves_a_tight_bound_that_the_barrier_keeps():
    tight = ["bounds={k_m: [0.25, 1.4]}", "simulation.control_rate=1000",
             "simulation.plant_rate=2000"]
    cfg, _, barrier = simulate(*tight)
    _, _, quadratic = simulate(*tight, "controller.variant=no_barrier")
    k_m = np.array(cfg.bounds.k_m)
    assert np.max(np.abs(barrier["e_pT"]) / k_m) < 1.0
    assert np.max(np.abs(quadratic["e_pT"][:, 0]) / k_m[0]) > 1.0
    assert np.min(quadratic["barrier_margin"]) < 0.0  # reported, not enforced
