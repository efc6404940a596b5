"""Closed-loop claims of the paper (Sections III-IV) on short, seeded horizons.

The true error e_p = p_h(t) - p(t) is recomputed here from the analytic hand path and the
plant's forward kinematics of the recorded q (not read from the recorder), the delay is
checked against the analytic trajectory on the grid, and the fixed-step RK4 plant against a
tolerance-controlled DOP853 integration.
"""

from __future__ import annotations

import functools
import json
from pathlib import Path

import numpy as np
import pytest

from safesync.assembly.assembly import assemble
from safesync.experiment.runner import run_experiment
from safesync.settings import load_experiment
from safesync.simulation.closed_loop import simulate
from safesync.simulation.integrators import ScipyHold

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"
# The series the run folder documents (experiment/runner.py module docstring).
SERIES_NAMES = {
    "t", "q", "qdot", "tau", "p", "p_h", "p_hT", "e_p", "e_pT", "eta", "zeta_j", "zeta_y",
    "lambda_min", "sigma_min", "damping_sq", "barrier_value", "barrier_margin", "stack_size",
}
PAPER_ZETA_J = np.array([0.85, 1.3])  # the paper's link lengths (Section IV)


@functools.cache
def run(config: str, *overrides: str):
    """Loads, assembles and simulates a config (cached per module run: results are read-only)."""
    cfg = load_experiment(CONFIGS / config, list(overrides))
    parts = assemble(cfg)
    result = simulate(parts.robot.plant, parts.controller, parts.human, parts.delayed_human,
                      parts.initial_state, parts.simulation, plant_hold=parts.plant_hold)
    return cfg, parts, result


def rms(errors: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum(errors**2, axis=1))))


def true_error(parts, series) -> np.ndarray:
    """e_p(t) = p_h(t) - p(q(t)) from the trajectory and the plant FK of the recorded q."""
    p = np.array([parts.robot.plant.task_position(q) for q in series["q"]])
    p_h = np.array([parts.human.sample(float(t)).position for t in series["t"]])
    return p_h - p


def paper_circle(t: np.ndarray) -> np.ndarray:
    """p_h = [0.55 + 0.2 cos 0.5t, 0.25 + 0.2 sin 0.5t] (paper Section IV)."""
    return np.stack([0.55 + 0.2 * np.cos(0.5 * t), 0.25 + 0.2 * np.sin(0.5 * t)], axis=1)


TUNED = ("paper_planar2dof_tuned.yaml", "simulation.duration=15")


# --------------------------------------------------------------------------- the paper scenario


def test_tuned_paper_scenario_keeps_the_true_error_inside_the_bounds():
    cfg, parts, result = run(*TUNED)
    assert result.completed and result.fault is None
    s = result.series
    assert s["t"][-1] == pytest.approx(15.0)
    e_p = true_error(parts, s)
    np.testing.assert_allclose(s["e_p"], e_p, rtol=0, atol=1e-12)  # the recorder agrees
    t = s["t"]
    np.testing.assert_allclose(s["p_h"], paper_circle(t), rtol=0, atol=1e-15)
    k_m = np.array([0.4, 1.4])  # 1.15 - 0.75, 1.85 - 0.45 (paper Section IV)
    np.testing.assert_allclose(cfg.bounds.k_m, k_m, rtol=1e-15)
    assert np.all(np.abs(e_p) < k_m), np.max(np.abs(e_p) / k_m, axis=0)


def test_tuned_paper_scenario_learns_the_link_lengths():
    """zeta_j-hat -> [0.85, 1.3] (the paper's l1, l2) within 2 % after 15 s, from [0.5, 0.25]."""
    _, _, result = run(*TUNED)
    zeta = result.series["zeta_j"]
    np.testing.assert_array_equal(zeta[0], [0.5, 0.25])
    np.testing.assert_allclose(zeta[-1], PAPER_ZETA_J, rtol=0.02)


def test_tuned_paper_scenario_delayed_error_shrinks():
    """RMS ||e_pT|| over the last 5 s is smaller than over the first 5 s."""
    _, _, result = run(*TUNED)
    s = result.series
    t = s["t"]
    first = rms(s["e_pT"][t < 5.0])
    last = rms(s["e_pT"][t > t[-1] - 5.0])
    assert last < first, (first, last)


# --------------------------------------------------------------------------- 3-DoF arms


@pytest.mark.parametrize("config", ["ur5_3dof.yaml", "spatial_3dof_lissajous.yaml"])
def test_three_dof_arms_synchronize_and_learn(config):
    cfg, parts, result = run(config, "simulation.duration=8")
    assert result.completed, result.fault
    s = result.series
    k_m = np.array(cfg.bounds.k_m)
    e_p = true_error(parts, s)
    assert np.all(np.abs(e_p) < k_m), np.max(np.abs(e_p) / k_m, axis=0)
    truth = parts.robot.kinematic.zeta_true
    initial = np.linalg.norm(s["zeta_j"][0] - truth)
    final = np.linalg.norm(s["zeta_j"][-1] - truth)
    assert initial > 0.01  # precondition: the estimate starts off the truth
    assert final < 0.3 * initial, (initial, final)
    t = s["t"]
    assert rms(s["e_pT"][t > t[-1] - 2.0]) < rms(s["e_pT"][t < 2.0])


# ------------------------------------------------------------------ the paper's exact values


def test_paper_exact_values_end_honestly(tmp_path: Path):
    """The paper's exact gains (light damping) either complete or stop on a typed fault that the
    summary names with its time; no NaN is ever recorded."""
    cfg = load_experiment(CONFIGS / "paper_planar2dof.yaml", ["simulation.duration=10"])
    outcome = run_experiment(cfg, tmp_path / "paper", overwrite=False, plots=False)
    summary_path = outcome.folder / "summary.json"
    assert summary_path.is_file()
    summary = json.loads(summary_path.read_text())
    series = np.load(outcome.folder / "timeseries.npz")
    assert set(series.files) == SERIES_NAMES
    for name in series.files:
        assert np.all(np.isfinite(series[name])), name
    t = series["t"]
    if summary["completed"]:
        assert summary["fault"] is None
        assert t[-1] == pytest.approx(10.0)
        return
    fault = summary["fault"]
    assert fault["kind"] in ("BarrierViolation", "RuntimeFault"), fault  # not a crash
    assert not (outcome.folder / "error.txt").exists()  # no traceback: an honest fault
    # The fault is at the first step that was not recorded.
    assert t[-1] < fault["time_s"] <= t[-1] + 1.0 / cfg.simulation.control_rate + 1e-12
    assert fault["reason"]
    assert summary["simulated_s"] == pytest.approx(t[-1])
    if fault["kind"] == "BarrierViolation":
        # docs/paper_scenario.md: the reference leaves the workspace for t in ~[6, 8.3] s.
        assert 5.5 < fault["time_s"] < 8.5


# --------------------------------------------------------------------------- ICL stack


def test_history_stack_min_eigenvalue_never_decreases_once_full():
    cfg, _, result = run(*TUNED)
    s = result.series
    full = s["stack_size"] == cfg.icl.stack_size
    assert full.any(), "precondition: the stack fills within the run"
    first = int(np.argmax(full))
    assert np.all(full[first:])  # once full, it stays full
    lam = s["lambda_min"][first:]
    assert lam[0] > 0.0
    assert np.all(np.diff(lam) >= 0.0), np.min(np.diff(lam))
    # Before it is full every pair is appended: S grows by PSD terms, so lambda_min cannot drop.
    assert np.all(np.diff(s["lambda_min"][: first + 1]) >= 0.0)


def test_icl_min_increment_reaches_the_history_stack():
    """A pair must bring at least min_increment of information to be stored: with a huge value
    no replacement can pass once the stack is full, so lambda_min stays constant."""
    cfg, _, result = run("paper_planar2dof_tuned.yaml", "simulation.duration=10",
                         "icl.min_increment=1e9")
    s = result.series
    full = s["stack_size"] == cfg.icl.stack_size
    assert full.any()
    lam = s["lambda_min"][full]
    assert lam[-1] == lam[0], (lam[0], lam[-1])


# --------------------------------------------------------------------------- reproducibility


def test_same_config_twice_gives_bitwise_identical_series():
    def fresh():
        cfg = load_experiment(CONFIGS / "paper_planar2dof_tuned.yaml", ["simulation.duration=5"])
        parts = assemble(cfg)
        return simulate(parts.robot.plant, parts.controller, parts.human, parts.delayed_human,
                        parts.initial_state, parts.simulation).series

    first, second = fresh(), fresh()
    assert first.keys() == second.keys()
    for name in first:
        np.testing.assert_array_equal(first[name], second[name], strict=True, err_msg=name)


# --------------------------------------------------------------------------- integrators


def test_rk4_at_1khz_agrees_with_scipy():
    """2 s of the benign ellipse, RK4 at 1 kHz vs DOP853 (rtol 1e-9, atol 1e-11).

    RK4's global error is O(h^4): h = 1e-3 s gives ~1e-12 times the size of the 5th derivatives
    of the state (rates of a few rad/s here), DOP853's is bounded by its tolerances, ~1e-9
    relative. The closed loop feeds both through the same controller for 200 periods without
    amplifying them much (a stable loop), so 1e-8 rad and 1e-7 rad/s bound both errors with a
    margin of 10x, while a wrong RK4 stage weight (an O(h^2) error, ~1e-6) would fail.
    """
    _, rk4_parts, rk4 = run("planar_2dof_ellipse.yaml", "simulation.duration=2")
    _, parts, ref = run("planar_2dof_ellipse.yaml", "simulation.duration=2",
                        "plant.integrator=scipy")
    assert rk4_parts.plant_hold is None and isinstance(parts.plant_hold, ScipyHold)
    assert rk4.completed and ref.completed
    assert not np.array_equal(rk4.series["q"], ref.series["q"])  # two integrators ran
    np.testing.assert_allclose(rk4.series["q"], ref.series["q"], rtol=0, atol=1e-8)
    np.testing.assert_allclose(rk4.series["qdot"], ref.series["qdot"], rtol=0, atol=1e-7)
    np.testing.assert_allclose(rk4.series["tau"], ref.series["tau"], rtol=0, atol=1e-6)


def test_rk4_converges_at_fourth_order():
    """Halving the plant step divides the error against a tight DOP853 reference by ~2^4 = 16."""
    reference = run("planar_2dof_ellipse.yaml", "simulation.duration=2",
                    "plant.integrator=scipy", "simulation.rtol=1e-12",
                    "simulation.atol=1e-14")[2].series["q"]
    errors = []
    for rate in (100, 200):
        q = run("planar_2dof_ellipse.yaml", "simulation.duration=2",
                f"simulation.plant_rate={rate}")[2].series["q"]
        errors.append(np.max(np.abs(q - reference)))
    ratio = errors[0] / errors[1]
    assert 12.0 < ratio < 20.0, (errors, ratio)


# --------------------------------------------------------------------------- the delay


def test_recorded_delayed_human_is_the_trajectory_t_seconds_late():
    """p_hT(t) = p_h(t - T) exactly on the grid for t >= T; before T the first sample is held."""
    cfg, parts, result = run(*TUNED)
    s = result.series
    T = cfg.delay.T
    h = 1.0 / cfg.simulation.control_rate
    t = s["t"]
    late = t >= T - 1e-12
    assert late.sum() > 100 and (~late).sum() == round(T / h)
    ticks = np.round((t[late] - T) / h).astype(int)
    np.testing.assert_allclose(ticks * h, t[late] - T, rtol=0, atol=1e-12)  # on the grid
    on_grid = np.array([parts.human.sample(float(k) * h).position for k in ticks])
    np.testing.assert_array_equal(s["p_hT"][late], on_grid)  # the stored sample, bit for bit
    np.testing.assert_allclose(s["p_hT"][late], paper_circle(t[late] - T), rtol=0, atol=1e-15)
    held = np.tile(parts.human.sample(0.0).position, ((~late).sum(), 1))
    np.testing.assert_array_equal(s["p_hT"][~late], held)  # "hold": p_h(0), bit for bit
    np.testing.assert_allclose(held[0], [0.75, 0.25], rtol=0, atol=1e-15)
    # And the controller saw exactly that: e_pT = p_hT - p.
    np.testing.assert_array_equal(s["e_pT"], s["p_hT"] - s["p"])
