"""Gain design (``controller.gains: auto``): the rule's pieces against independent computations,
and the paper arm's run with designed gains against the tuned config's claims."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from safesync.assembly.assembly import assemble
from safesync.control import gain_design
from safesync.exceptions import InputError
from safesync.experiment.runner import run_experiment
from safesync.settings import GAIN_KEYS, load_experiment

ROOT = Path(__file__).resolve().parents[1]
TUNED = ROOT / "configs" / "paper_planar2dof_tuned.yaml"
ELLIPSE = ROOT / "configs" / "planar_2dof_ellipse.yaml"
AUTO = [
    "robot.nominal={spread: 0.1}",
    "controller.gains=auto",
    *(f"controller.{g}=auto" for g in GAIN_KEYS),
]


@settings(max_examples=30, deadline=None)
@given(bound=st.floats(0.05, 2.0), fraction=st.floats(-0.95, 0.95))
def test_barrier_slope_is_the_derivative_of_phi_e(bound, fraction):
    e = fraction * bound
    h = 1e-7 * bound

    def phi_e(x):
        return x / (bound**2 - x**2)

    numeric = (phi_e(e + h) - phi_e(e - h)) / (2 * h)
    assert gain_design.barrier_slope(e, bound) == pytest.approx(numeric, rel=1e-5)


def test_icl_information_is_n_times_the_mean_window_information():
    rng = np.random.default_rng(0)
    W = rng.standard_normal((40, 2, 3))
    dt, steps, N = 0.01, 8, 25
    S = gain_design.icl_information(W, dt, steps, N)
    windows = [W[i * steps : (i + 1) * steps].sum(axis=0) * dt for i in range(5)]
    expected = N * sum(Y.T @ Y for Y in windows) / 5
    np.testing.assert_allclose(S, expected, rtol=1e-12)


def test_zoh_velocity_loop_limit_is_ratio_two():
    """The discrete damper v+ = v - (k_r dt / lambda) v diverges beyond ratio 2: the reason for
    VELOCITY_LOOP_RATIO (checked on the iteration itself, not on the formula)."""
    for ratio, stable in ((gain_design.VELOCITY_LOOP_RATIO, True), (1.99, True), (2.01, False)):
        v = 1.0
        for _ in range(2000):
            v -= ratio * v
        assert (abs(v) < 1.0) is stable


def test_designed_paper_arm_gains_follow_the_rule():
    parts = assemble(load_experiment(TUNED, AUTO))
    gains = parts.designed_gains
    config = parts.config
    dt = 1.0 / 100.0
    assert gains.k_r * dt / gains.lambda_min == pytest.approx(gain_design.VELOCITY_LOOP_RATIO)
    # lambda_min(M-hat) of the nominal model along the path is not below its minimum over q2,
    # which for the 2-link arm depends on q2 only (closed form over a grid, Pinocchio's CRBA).
    plant = parts.nominal.plant
    grid = [
        np.linalg.eigvalsh(plant.mass_matrix(np.array([0.0, q2])))[0]
        for q2 in np.linspace(-np.pi, np.pi, 721)
    ]
    assert gains.lambda_min >= min(grid) - 1e-12
    margins = gain_design.sampled_data_margins(
        gains.k_r, gains.k1, gains.k_phi, gains.lambda_min, gains.jacobian_norm_max, 0.4, dt
    )
    assert margins.stiffness_ratio <= gain_design.STIFFNESS_LIMIT + 1e-12
    assert config.controller.k_r == gains.k_r and config.controller.gains is None


def test_auto_on_the_paper_arm_does_at_least_as_well_as_the_tuned_config(tmp_path):
    """Issue 7: no violation, RMS e_pT over the last 10 s <= 0.047 m, zeta_j within 1 %."""
    outcome = run_experiment(load_experiment(TUNED, AUTO), tmp_path / "auto", plots=False)
    s = outcome.summary
    assert s["completed"]
    assert max(s["max_abs_ep_over_km"]) < 1.0
    assert s["rms_epT_last10s"] <= 0.047
    assert s["zeta_j_max_rel_err"] < 0.01
    resolved = load_experiment(tmp_path / "auto" / "config.resolved.yaml")
    assert resolved.controller.auto_gains == ()
    assert resolved.controller.k_r == pytest.approx(s["designed_gains"]["k_r"])


def test_auto_without_excitation_names_the_key(tmp_path):
    still = [
        "human={source: lissajous, center: [0.9, 0.4], amplitude: [0.0, 0.0], "
        "angular_frequency: [0.5, 0.5], phase: [0.0, 0.0]}",
        "initial.p=[0.9, 0.4]",
        "simulation.duration=2.0",
    ]
    with pytest.raises(
        InputError, match="controller.k_icl: 'auto' needs a reference path that excites"
    ):
        assemble(load_experiment(ELLIPSE, AUTO + still))


def test_auto_without_excitation_follows_its_own_advice():
    """The refusal's advice works: with controller.k_icl given a number the same still path
    assembles, the other gains designed (k_r by step 1: 0.5 lambda_min / dt) and k taken as it
    is; a given gamma_kinematic is also taken, the rest still designed."""
    still = [
        "human={source: lissajous, center: [0.9, 0.4], amplitude: [0.0, 0.0], "
        "angular_frequency: [0.5, 0.5], phase: [0.0, 0.0]}",
        "initial.p=[0.9, 0.4]",
        "simulation.duration=2.0",
    ]
    parts = assemble(
        load_experiment(
            ELLIPSE, [*AUTO, *still, "controller.k_icl=50", "controller.gamma_kinematic=0.3"]
        )
    )
    controller, designed = parts.config.controller, parts.designed_gains
    assert controller.k_icl == 50 and controller.gamma_kinematic == 0.3
    assert controller.k_r == designed.k_r
    assert designed.k_r * 0.01 / designed.lambda_min == pytest.approx(
        gain_design.VELOCITY_LOOP_RATIO
    )
    assert controller.auto_gains == ()


def test_a_given_gamma_kinematic_is_the_one_the_designed_k_uses():
    """Step 5 with gamma_kinematic given: k = 1 / (tau Gamma1 lambda_min(S)) with the given
    Gamma1, so k Gamma1 (the ICL term's rate) is the same whatever Gamma1 is given."""
    rates = []
    for gamma in (0.2, 0.8):
        designed = assemble(
            load_experiment(
                TUNED, [*AUTO, "simulation.duration=5", f"controller.gamma_kinematic={gamma}"]
            )
        ).designed_gains
        rates.append(designed.k_icl * gamma)
        assert designed.gamma_kinematic == gamma
    assert rates[0] == pytest.approx(rates[1], rel=1e-12)


def test_gains_auto_that_designs_nothing_is_said_once_by_check_and_by_run(tmp_path, capsys):
    """``controller.gains: auto`` on a config that gives every gain a number designs nothing:
    ``check`` reports it as a warning naming the key (exit 0, 1 with --strict), ``run`` prints
    it once; with a gain left to design, neither says it."""
    import json

    from safesync.cli.app import main

    config = str(ROOT / "configs" / "planar_2dof_ellipse.yaml")
    idle = ["--set", "controller.gains=auto"]
    capsys.readouterr()
    assert main(["check", config, "--json", "--rate", "5", *idle]) == 0
    findings = json.loads(capsys.readouterr().out)["findings"]
    (finding,) = [f for f in findings if f["check"] == "gains_auto"]
    assert finding["key"] == "controller.gains" and finding["severity"] == "warning"
    assert main(["check", config, "--rate", "5", "--strict", "-q", *idle]) == 1
    capsys.readouterr()
    short = ["--set", "simulation.duration=0.2", "--no-plots", "-q"]
    assert main(["run", config, "--out", str(tmp_path / "a"), *short, *idle]) == 0
    assert capsys.readouterr().out.count("designs nothing") == 1
    designing = [*idle, "--set", "controller.k_r=auto", "--set", "robot.nominal={spread: 0.1}"]
    assert main(["check", config, "--json", "--rate", "5", *designing]) == 0
    findings = json.loads(capsys.readouterr().out)["findings"]
    assert not [f for f in findings if f["check"] == "gains_auto"]
    assert main(["run", config, "--out", str(tmp_path / "b"), *short, *designing]) == 0
    assert "designs nothing" not in capsys.readouterr().out
