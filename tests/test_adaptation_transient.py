"""Gain design step 4c and the ``adaptation_transient`` check: the start transient winds
zeta_y-hat up when Gamma2 is designed for the control rate alone.

The finding (issue 17, the UR5 with its wrist locked at 1 kHz): step 4a gives Gamma2 ~ k_r^2 ~
1/dt^2, and the start error (eta(0) of a few rad/s, k_r eta(0) beyond the effort limit) drives
zeta_y-hat to a hundred times the truth within tens of milliseconds; the adapted inertia
M-hat(zeta_y-hat), fed back through qddot_r, then exceeds the zero-order-hold limit and the
torque alternates sign on consecutive ticks. The paper's planar arm at 1 kHz shows the same
windup in a few ticks, cheaply."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from safesync.assembly.assembly import assemble_parts, design_start
from safesync.control import gain_design
from safesync.experiment.runner import run_experiment
from safesync.preflight import failure_prediction
from safesync.settings import GAIN_KEYS, load_experiment

ROOT = Path(__file__).resolve().parents[1]
TUNED = ROOT / "configs" / "paper_planar2dof_tuned.yaml"
FAST = [
    "robot.nominal={spread: 0.1}",
    "controller.gains=auto",
    *(f"controller.{g}=auto" for g in GAIN_KEYS),
    "simulation.control_rate=1000",
    "simulation.plant_rate=10000",
    "simulation.duration=2",
]
STEP_4A_GAMMA = 27.96
"""Gamma2 of rule step 4a alone for FAST (what main designed before step 4c)."""


@pytest.fixture(scope="module")
def designed():
    return assemble_parts(load_experiment(TUNED, FAST))


def test_designed_gamma_dynamic_keeps_the_start_excursion_at_its_share(designed):
    config = designed.config
    start = design_start(config, designed.nominal, designed.human, designed.initial_state)
    assert start is not None
    bounds = np.array(config.bounds.k_m)
    kinetic = gain_design.start_kinetic_term(start, designed.designed_gains.k1, bounds)
    gamma = designed.designed_gains.gamma_dynamic
    excursion = np.sqrt(gamma * kinetic)
    # the cap binds here (step 4a alone: 27.96) and puts the bound exactly at its share
    assert gamma < STEP_4A_GAMMA / 100
    assert excursion == pytest.approx(gain_design.EXCURSION_SHARE * start.parameter_norm)


def test_the_designs_eta0_is_the_controllers_first_eta():
    """With the nominal model equal to the plant, eta(0) of step 4c is the controller's own."""
    exact = ["robot.nominal={spread: 0.0}", "initial.zeta_j=nominal", "initial.zeta_y=nominal",
             "initial.zeta_y_convention=base"]
    parts = assemble_parts(load_experiment(TUNED, [*FAST, *exact]))
    config = parts.config
    start = design_start(config, parts.nominal, parts.human, parts.initial_state)
    first = failure_prediction._first_command(
        parts, lambda: parts.controller
    )  # the assembled controller, not yet stepped
    assert first is not None
    eta = first[0].diagnostics.eta
    mass = parts.robot.plant.mass_matrix(parts.initial_state.q)
    k1 = parts.designed_gains.k1
    assert gain_design.start_kinetic_term(start, k1, np.array(config.bounds.k_m)) == (
        pytest.approx(float(eta @ mass @ eta), rel=1e-9)
    )


def _excursion(tmp_path, name, gains):
    given = [f"controller.{key}={value}" for key, value in gains.items()]
    config = load_experiment(TUNED, [*FAST, "simulation.duration=0.015", *given])
    outcome = run_experiment(config, tmp_path / name, plots=False)
    with np.load(tmp_path / name / "timeseries.npz") as series:
        zeta = series["zeta_y"]
    assert outcome.summary["completed"]
    return float(np.max(np.linalg.norm(zeta - zeta[0], axis=1)) / np.linalg.norm(zeta[0]))


def test_step_4a_alone_winds_zeta_y_up_and_step_4c_does_not(designed, tmp_path):
    """15 ticks at 1 kHz with the gains of the 2 s design (a 15 ms path does not excite
    zeta_j for the design itself). The first command saturates (k_r eta(0) = 670 N m against
    50 N m), so the Lyapunov bound of step 4c is not a guarantee: measured 0.59 ||zeta_y(0)||
    with step 4c's Gamma2 (below the check's EXCURSION_LIMIT), ~150 with step 4a's. Later
    (~20 ms) this arm leaves its bounds for another reason (the saturated start against a
    100 rad/s task loop; docs/deviations.md)."""
    gains = designed.designed_gains.as_config()
    with_4c = _excursion(tmp_path, "designed", gains)
    assert with_4c < failure_prediction.EXCURSION_LIMIT
    step_4a = {**gains, "gamma_dynamic": STEP_4A_GAMMA}
    assert _excursion(tmp_path, "step4a", step_4a) > 50 * with_4c


def test_check_predicts_the_windup_and_its_suggestion_passes(designed):
    config = load_experiment(TUNED, [*FAST, f"controller.gamma_dynamic={STEP_4A_GAMMA}"])
    parts = assemble_parts(config)
    found = failure_prediction.adaptation_transient_findings(
        parts.config, parts, lambda: parts.controller
    )
    assert [(f.check, f.severity, f.key) for f in found] == [
        ("adaptation_transient", failure_prediction.DIVERGES, "controller.gamma_dynamic")
    ]
    assert "alternates sign" in found[0].message
    suggested = float(found[0].suggestion.split()[0])
    fixed = assemble_parts(load_experiment(TUNED, [*FAST, f"controller.gamma_dynamic={suggested}"]))
    assert not failure_prediction.adaptation_transient_findings(
        fixed.config, fixed, lambda: fixed.controller
    )
    assert not failure_prediction.adaptation_transient_findings(
        designed.config, designed, lambda: designed.controller
    )
