"""The fixed-step plant's smoothed Coulomb friction and the ICL data it biases
(``safesync.preflight.friction_chatter``): its modes against an independent formula, the premise
(an RK4 step beyond its stability limit chatters at about eps, bounded; inside it, it does not),
the residual and the rate that resolves it, and init's choice of the plant rate."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from safesync.model.friction import FrictionModel
from safesync.model.robot_model import load_robot
from safesync.preflight.experiment_generator import yaml_number
from safesync.preflight.failure_prediction import RK4_DAMPING_LIMIT, largest_damping_rate
from safesync.preflight.friction_chatter import (
    CHATTER_RESIDUAL_LIMIT,
    COULOMB_STEP_RATIO,
    FrictionModes,
    chatter_residual,
    friction_modes,
    friction_slope,
    predict_chatter,
    resolving_plant_rate,
)
from safesync.simulation.integrators import PlantState, rk4_hold

ROOT = Path(__file__).resolve().parents[1]


def _spd(rng: np.random.Generator, n: int) -> np.ndarray:
    a = rng.normal(size=(n, n))
    return a @ a.T + 0.05 * np.eye(n)


@settings(max_examples=40, deadline=None, derandomize=True)
@given(st.integers(1, 7), st.integers(2, 3), st.integers(0, 2**32 - 1))
def test_friction_modes_are_the_generalized_eigenpairs(n, m, seed) -> None:
    """F v_k = mu_k M v_k for every mode, mu_k >= 0 ascending, the largest equal to
    failure_prediction's lambda_max(M^-1 F) (another formula), and g_k = ||J v_k|| / ||v_k||_inf
    (the mode's task speed at a largest joint speed of 1 rad/s)."""
    rng = np.random.default_rng(seed)
    mass = _spd(rng, n)
    slope = rng.uniform(0.0, 100.0, size=n) * (rng.uniform(size=n) < 0.8)
    slope[rng.integers(n)] = rng.uniform(1.0, 100.0)  # at least one joint with friction
    jacobian = rng.normal(size=(m, n))
    modes = friction_modes(mass, slope, jacobian)
    assert np.all(modes.rates >= 0.0) and np.all(np.diff(modes.rates) >= 0.0)
    np.testing.assert_allclose(modes.rates[-1], largest_damping_rate(mass, slope), rtol=1e-8)
    # Recover each v_k from its rate and check the pair and its gain.
    lower = np.linalg.cholesky(mass)
    inverse = np.linalg.inv(lower)
    _, vectors = np.linalg.eigh((inverse * slope) @ inverse.T)
    v = inverse.T @ vectors
    scale = np.max(np.abs(v))
    np.testing.assert_allclose(
        slope[:, None] * v, mass @ v * modes.rates, atol=1e-8 * scale * max(slope.max(), 1.0)
    )
    np.testing.assert_allclose(
        modes.task_gains,
        np.linalg.norm(jacobian @ v, axis=0) / np.abs(v).max(axis=0),
        rtol=1e-10,
    )


def test_one_joint_mode_is_its_closed_form() -> None:
    """n = 1: mu = F / M, g = |J|; rho = eps |J| / (v_p sqrt(L)) once dt_p F / M passes the
    RK4 limit, 0 below it."""
    friction = FrictionModel(np.array([0.5]), np.array([2.0]), 0.01)
    slope = friction_slope(friction)
    assert slope[0] == pytest.approx(0.5 + 2.0 / 0.01)
    mass, jacobian = np.array([[0.04]]), np.array([[0.3], [0.1]])
    modes = friction_modes(mass, slope, jacobian)
    assert modes.rates[0] == pytest.approx(slope[0] / 0.04)
    assert modes.task_gains[0] == pytest.approx(np.hypot(0.3, 0.1))
    mu = slope[0] / 0.04
    speed, samples = 0.05, 40
    slow = predict_chatter(friction, [mass], [jacobian], speed, samples, mu / 3.0)
    fast = predict_chatter(friction, [mass], [jacobian], speed, samples, mu / 2.0)
    assert slow.residual == pytest.approx(0.01 * np.hypot(0.3, 0.1) / (speed * np.sqrt(40)))
    assert fast.residual == 0.0
    assert slow.resolving_rate_hz == pytest.approx(mu / RK4_DAMPING_LIMIT)
    no_coulomb = FrictionModel(np.array([0.5]), np.array([0.0]), 0.01)
    assert predict_chatter(no_coulomb, [mass], [jacobian], speed, samples, 1.0) == (0.0, 0.0)


mode_sets = st.lists(
    st.lists(st.tuples(st.floats(0.0, 1e6), st.floats(0.0, 1.0)), min_size=1, max_size=7),
    min_size=1,
    max_size=4,
)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(mode_sets, st.floats(1e-4, 1e-2))
@example([[(1e5, 0.5), (2e4, 0.3)], [(5e4, 0.8)]], 1e-3)
def test_the_resolving_rate_is_the_smallest_that_passes(sets, scale) -> None:
    """At resolving_plant_rate the residual is within the limit; just below it (when it is not
    0) it is not: the rate is the smallest that passes."""
    modes = []
    for pairs in sets:
        rates, gains = np.array(pairs).T
        order = np.argsort(rates)
        modes.append(FrictionModes(rates[order], gains[order]))
    rate = resolving_plant_rate(modes, scale)
    assert chatter_residual(modes, rate, scale) <= CHATTER_RESIDUAL_LIMIT
    if rate > 0:
        assert chatter_residual(modes, rate * (1 - 1e-9), scale) > CHATTER_RESIDUAL_LIMIT


@pytest.fixture(scope="module")
def rough_arm():
    """The paper's planar arm with 1 N m of Coulomb friction on both joints, smoothed over
    0.01 rad/s (the URDF default of the Talos arm)."""
    return load_robot(
        ROOT / "robots" / "planar_2dof.yaml",
        friction={"viscous": [0.0, 0.0], "coulomb": [1.0, 1.0], "coulomb_smoothing": 0.01},
    ).plant


@pytest.mark.parametrize(
    ("ratio", "least", "most"), [(2.6, 0.0, 1e-4), (3.0, 0.1, 10.0), (6.0, 0.5, 10.0)]
)
def test_an_unresolved_coulomb_mode_moves_q_off_its_velocity(rough_arm, ratio, least, most):
    """The premise of the model: the arm held against gravity plus half its friction on the
    shoulder creeps at a constant speed. With dt_p mu_max inside RK4's limit (2.785) its
    position advances at its velocity, (q_k+1 - q_k) / dt_p = (v_k + v_k+1) / 2 (the trapezoid
    ICL uses) to rounding (2.6: 1e-9 eps); just beyond it RK4 settles on a spurious motion whose
    position increments disagree with its velocity by a share of eps = 0.01 rad/s that grows
    with the ratio (3.0: 0.15 eps, 6.0: 1.0 eps; the ICL data's U against Y), bounded (the tanh
    saturates)."""
    plant = rough_arm
    q = np.array([0.3, 0.8])
    mu = friction_modes(plant.mass_matrix(q), friction_slope(plant.friction), np.eye(2)).rates
    step = ratio / mu[-1]
    torque = plant.gravity_torque(q) + np.array([0.5, 0.0])
    state = PlantState(q, np.zeros(2))
    positions, velocities = [], []
    for _ in range(200):
        state = rk4_hold(plant, state, torque, step, 1)
        positions.append(state.q.copy())
        velocities.append(state.v.copy())
    qs, vs = np.array(positions[100:]), np.array(velocities[100:])
    mismatch = np.max(np.abs(np.diff(qs, axis=0) / step - 0.5 * (vs[1:] + vs[:-1])))
    eps = plant.friction.smoothing
    assert np.all(np.abs(vs) < 10 * eps)  # bounded: a few eps, not a divergence
    assert least * eps <= mismatch < most * eps


@pytest.fixture(scope="module")
def talos_init():
    """`safesync init talos_arm --duration 10` (no other flag): its rules' choices."""
    from safesync.preflight.experiment_generator import generate_experiment

    return generate_experiment("talos_arm", duration_s=10.0)


def test_init_resolves_the_talos_arms_coulomb_modes_and_check_names_the_old_rate(
    talos_init, tmp_path, capsys
) -> None:
    """The Talos arm's URDF gives every joint 1 N m of Coulomb friction (smoothed over
    0.01 rad/s): at the 5 kHz of the viscous rule alone its wrist mode (dt_p mu = 10.7) moved
    q off its velocity and left zeta_j-hat 2.88 % off. init now resolves every Coulomb mode
    (dt_p mu_max <= COULOMB_STEP_RATIO along the path: 21.5 kHz) and compensates the friction
    at qdot_r; `check` passes init's rate and warns on the old 5 kHz, naming init's rate."""
    import importlib
    import json

    from safesync.preflight.experiment_generator import render_experiment

    assert talos_init.control_rate_hz == 500.0
    assert talos_init.friction_velocity == "reference"
    assert talos_init.friction_chatter == 0.0  # no mode left unresolved
    main = importlib.import_module("safesync.cli.app").main
    text = render_experiment(talos_init, "talos_arm")
    assert "  friction_velocity: reference\n" in text
    rate = yaml_number(talos_init.plant_rate_hz)
    reports = {}
    for name, written in (("init", rate), ("5k", "5000")):
        path = tmp_path / f"talos_{name}.yaml"
        path.write_text(text.replace(f"plant_rate: {rate}\n", f"plant_rate: {written}\n"))
        capsys.readouterr()
        assert main(["check", str(path), "--json", "--rate", "5"]) == 0  # a warning at most
        reports[name] = json.loads(capsys.readouterr().out)
    assert not [f for f in reports["init"]["findings"] if f["check"] == "friction_chatter"]
    (warning,) = [f for f in reports["5k"]["findings"] if f["check"] == "friction_chatter"]
    assert warning["severity"] == "warning" and warning["key"] == "simulation.plant_rate"
    assert float(warning["suggestion"]) == talos_init.plant_rate_hz
    mode_rate = float(warning["message"].split("mu_max = ")[1].split(" 1/s")[0])
    assert mode_rate / talos_init.plant_rate_hz <= COULOMB_STEP_RATIO < mode_rate / 5000.0
    assert "the joint velocities chatter" in warning["message"]


def test_init_says_so_when_no_plant_rate_resolves_the_friction(talos_init) -> None:
    """Where even MAX_PLANT_SUBSTEPS plant steps per control period leave rho above the
    limit, the written config says so above its plant rate, with rho; below it, nothing."""
    import dataclasses

    from safesync.preflight.experiment_generator import render_experiment

    assert "does not resolve" not in render_experiment(talos_init, "talos_arm")
    rough = dataclasses.replace(talos_init, friction_chatter=1.3e-3)
    text = render_experiment(rough, "talos_arm")
    comment, rate = text.split("does not resolve", 1)[1].split("plant_rate:", 1)
    assert "about 0.0013 of a window's" in comment
    assert rate.strip().startswith(yaml_number(talos_init.plant_rate_hz))
