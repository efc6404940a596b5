"""A per-joint K_r (``controller.k_r`` a number or one gain per active joint, issue 17).

* the gain design's per-joint K_r keeps the zero-order-hold velocity loop
  eta+ = (I - dt M^{-1} K_r) eta stable on random inertias (hypothesis; the spectrum against
  scipy's generalized symmetric eigensolver, the contraction on the iteration itself);
* a list of the wrong length is refused with the config's file, line and expected length;
* a scalar and the same number written once per joint give the same run, bit for bit (m = n).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
from hypothesis import example, given, settings
from hypothesis import strategies as st

from safesync.assembly.assembly import assemble
from safesync.control import gain_design
from safesync.exceptions import InputError
from safesync.settings import load_experiment
from safesync.simulation.closed_loop import simulate

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


def random_inertias(rng: np.random.Generator, n: int, count: int) -> list[np.ndarray]:
    """SPD inertias like an arm's: joint scales spread over three decades (shoulder to wrist),
    coupled through a random congruence."""
    scale = np.sqrt(10.0 ** rng.uniform(-3.0, 0.5, n))
    out = []
    for _ in range(count):
        A = rng.standard_normal((n, n))
        core = A @ A.T / n + 0.05 * np.eye(n)
        out.append(core * np.outer(scale, scale))
    return out


@settings(max_examples=40, deadline=None)
@given(n=st.integers(4, 7), seed=st.integers(0, 2**31 - 1), dt=st.sampled_from([1e-3, 1e-2]))
@example(n=4, seed=45649267, dt=1e-3)  # Jacobi scaling slower than none: the rule takes D = I
def test_designed_k_r_keeps_the_sampled_velocity_loop_stable(n, seed, dt):
    """K_r = VELOCITY_LOOP_RATIO / (dt mu_D) D: dt max mu(M^{-1} K_r) = VELOCITY_LOOP_RATIO on
    every sampled inertia (scipy's eigh(K_r, M) as the independent spectrum), so the spectral
    radius of I - dt M^{-1} K_r is below 1, and every step of the loop shrinks eta^T M eta
    (I - dt M^{-1} K_r is self-adjoint in the M inner product: its M-norm is its spectral
    radius)."""
    rng = np.random.default_rng(seed)
    masses = random_inertias(rng, n, 5)
    shape = gain_design.velocity_loop_shape(masses)
    k_r = gain_design.VELOCITY_LOOP_RATIO / (dt * shape.mu_max) * shape.diagonal
    largest = 0.0
    for M in masses:
        mu = scipy.linalg.eigh(np.diag(k_r), M, eigvals_only=True)  # K_r v = mu M v
        low, high = gain_design.velocity_loop_spectrum(M, k_r)
        assert low == pytest.approx(mu.min(), rel=1e-9)
        assert high == pytest.approx(mu.max(), rel=1e-9)
        step = np.eye(n) - dt * np.linalg.solve(M, np.diag(k_r))
        assert np.max(np.abs(np.linalg.eigvals(step))) < 1.0
        eta = rng.standard_normal(n)
        for _ in range(50):
            following = step @ eta
            assert following @ M @ following < eta @ M @ eta
            eta = following
        largest = max(largest, dt * high)
    assert largest == pytest.approx(gain_design.VELOCITY_LOOP_RATIO, rel=1e-9)
    # the per-joint loop is never slower than the scalar rule's k_r = ratio lambda_min / dt
    lam = [np.linalg.eigvalsh(M) for M in masses]
    scalar_rate = gain_design.VELOCITY_LOOP_RATIO * min(e[0] for e in lam) / dt / max(
        e[-1] for e in lam
    )
    omega_v = gain_design.VELOCITY_LOOP_RATIO * shape.ratio / dt
    assert omega_v >= scalar_rate * (1 - 1e-9)


def test_k_r_of_the_wrong_length_is_refused_with_file_line_and_length(tmp_path):
    text = (CONFIGS / "ur5_6dof.yaml").read_text()
    text = text.replace("file: ../robots/", f"file: {CONFIGS.parent / 'robots'}/")
    text = text.replace("  gains: auto\n", "  gains: auto\n  k_r: [1.0, 2.0, 3.0]\n", 1)
    path = tmp_path / "ur5_six.yaml"
    path.write_text(text)
    line = text.splitlines().index("  k_r: [1.0, 2.0, 3.0]") + 1
    with pytest.raises(
        InputError,
        match=rf"ur5_six\.yaml:{line}: controller\.k_r: expected a number or 6 numbers, one per "
        r"active joint \(shoulder_pan_joint, .*\), got 3",
    ):
        assemble(load_experiment(path))


def test_a_scalar_k_r_and_the_same_number_per_joint_give_the_same_run():
    """m = n: k_r: 5.0 and k_r: [5.0, 5.0, 5.0] multiply the same numbers (bit-identical)."""
    series = []
    for k_r in ("5.0", "[5.0, 5.0, 5.0]"):
        config = load_experiment(
            CONFIGS / "spatial_3dof_lissajous.yaml",
            ["simulation.duration=0.3", f"controller.k_r={k_r}"],
        )
        parts = assemble(config)
        result = simulate(parts.robot.plant, parts.controller, parts.human, parts.delayed_human,
                          parts.initial_state, parts.simulation)  # fmt: skip
        series.append(result.series)
    for name in ("tau", "q", "qdot", "zeta_j", "zeta_y"):
        np.testing.assert_array_equal(series[0][name], series[1][name])


def test_the_scalar_rule_is_the_per_joint_rule_with_the_identity_shape():
    """For D = I the per-joint scale VELOCITY_LOOP_RATIO / (dt mu_D) is the scalar rule's
    k_r = VELOCITY_LOOP_RATIO lambda_min / dt (mu_D = 1 / lambda_min)."""
    rng = np.random.default_rng(3)
    masses = random_inertias(rng, 3, 4)
    dt = 0.01
    mu_max = max(gain_design.velocity_loop_spectrum(M, np.ones(3))[1] for M in masses)
    lam = min(np.linalg.eigvalsh(M)[0] for M in masses)
    assert gain_design.VELOCITY_LOOP_RATIO / (dt * mu_max) == pytest.approx(
        gain_design.VELOCITY_LOOP_RATIO * lam / dt, rel=1e-12
    )
