"""Each compiled control law against an independent closed form or finite difference.

The laws live once, in compiled functions (``control.barrier.barrier_terms``,
``control.damped_inverse.damped_inverse``, ``control.integral_window.window_push``,
``control.history_stack.stack_offer`` / ``concurrent_learning_term``, ``control.update_laws``,
``control.torque_law``); here each is called directly and compared with the paper's formula
recomputed in numpy (or exact rational arithmetic, or a finite difference), never with its own
Python wrapper.
"""

from __future__ import annotations

from decimal import Decimal, getcontext
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from safesync.control.barrier import barrier_terms, evaluate_barrier, margin_value
from safesync.control.damped_inverse import damped_inverse, robust_inverse
from safesync.control.history_stack import HistoryStack, concurrent_learning_term, stack_offer
from safesync.control.integral_window import IntegralWindow, window_push
from safesync.control.synchronization_controller import (
    ControllerSettings,
    Measurement,
    SynchronizationController,
)
from safesync.control.torque_law import (
    control_torque,
    reference_acceleration,
    reference_velocity,
)
from safesync.control.update_laws import (
    dynamic_rate,
    integrate_dynamic,
    integrate_kinematic,
    kinematic_rate,
    semi_implicit_rate,
)
from safesync.human import HumanSample
from safesync.model import load_robot
from safesync.settings import ControllerConfig, IclConfig, InverseConfig

HYP = settings(max_examples=40, deadline=None, derandomize=True)


@HYP
@given(
    window_steps=st.integers(1, 12),
    pushes=st.integers(1, 40),
    rows=st.integers(1, 3),
    cols=st.integers(1, 4),
    seed=st.integers(0, 2**31 - 1),
)
def test_window_push_is_the_trapezoid_over_the_last_samples(window_steps, pushes, rows, cols, seed):
    """U = p_k - p_{k-m}, Y = h * trapezoid(W_{k-m..k}) with m = min(k, L) (np.trapezoid)."""
    rng = np.random.default_rng(seed)
    step_s = 0.01
    ring_W = np.zeros((window_steps + 1, rows, cols))
    ring_p = np.zeros((window_steps + 1, rows))
    count = np.zeros(1, dtype=np.int64)
    Y = np.zeros((rows, cols))
    U = np.zeros(rows)
    positions, regressors = [], []
    for k in range(pushes):
        positions.append(rng.standard_normal(rows))
        regressors.append(rng.standard_normal((rows, cols)))
        ready = window_push(positions[-1], regressors[-1], ring_W, ring_p, count, step_s, Y, U)
        assert ready == (k >= 1)
        assert count[0] == k + 1
        if ready:
            start = max(k - window_steps, 0)
            np.testing.assert_array_equal(U, positions[k] - positions[start])
            expected = np.trapezoid(np.array(regressors[start : k + 1]), dx=step_s, axis=0)
            np.testing.assert_allclose(Y, expected, rtol=1e-12, atol=1e-14)


# --------------------------------------------------------------------------- barrier

EPS = np.finfo(float).eps


def exact_lyapunov(e: float, k: float) -> float:
    """-1/2 ln(1 - (e/k)^2) with 60 significant digits (e, k exact binary floats)."""
    getcontext().prec = 60
    r = Decimal(e) / Decimal(k)
    x = r * r
    if x < Decimal("1e-30"):  # ln(1 - x) = -x - x^2/2 - ...: the rest is below 1e-30 relative
        return float(x / 2)
    return float(-Decimal(1) / 2 * (1 - x).ln())


@HYP
@given(
    st.lists(
        st.tuples(st.floats(0.05, 2.0), st.floats(-1.0, 1.0), st.integers(0, 45)),
        min_size=1,
        max_size=4,
    )
)
def test_barrier_terms_against_exact_arithmetic(axes):
    """phi, phi e, D against rational arithmetic; V_1 against 60-digit decimals, also within an
    ulp-scale distance of the bound (r = 1 - 2^-j)."""
    bound = np.array([k for k, _, _ in axes])
    error = np.array([k * f * (1.0 - 2.0**-j) for k, f, j in axes])
    gain, term, slope = (np.empty_like(error) for _ in range(3))
    axis, value, margin = barrier_terms(error, bound, gain, term, slope)
    assert axis == -1
    for i, (e, k) in enumerate(zip(error.tolist(), bound.tolist(), strict=True)):
        gap = Fraction(k) ** 2 - Fraction(e) ** 2
        assert gain[i] == pytest.approx(float(1 / gap), rel=4 * EPS)
        assert term[i] == pytest.approx(float(Fraction(e) / gap), rel=4 * EPS, abs=0)
        assert slope[i] == pytest.approx(
            float((Fraction(k) ** 2 + Fraction(e) ** 2) / gap**2), rel=8 * EPS
        )
    expected = sum(
        exact_lyapunov(e, k) for e, k in zip(error.tolist(), bound.tolist(), strict=True)
    )
    assert value == pytest.approx(expected, rel=32 * EPS, abs=1e-300)
    exact_margin = min(
        1 - abs(Fraction(e)) / Fraction(k) for e, k in zip(error, bound, strict=True)
    )
    assert margin == pytest.approx(float(min(exact_margin, 1)), rel=0, abs=2 * EPS)


def test_barrier_terms_report_the_first_violated_axis_and_margin_propagates_nan():
    bound = np.array([0.4, 1.4, 0.3])
    out = [np.empty(3) for _ in range(3)]
    assert barrier_terms(np.array([0.1, 1.4, 0.5]), bound, *out)[0] == 1  # at the bound
    assert barrier_terms(np.array([0.1, 0.2, -0.5]), bound, *out)[0] == 2  # beyond
    assert barrier_terms(np.array([np.nan, 0.0, 0.0]), bound, *out)[0] == 0
    assert margin_value(np.array([0.2, 0.7, 0.6]), bound) == pytest.approx(-1.0)
    assert np.isnan(margin_value(np.array([0.0, np.nan, 0.0]), bound))


# --------------------------------------------------------------------------- damped inverse


@st.composite
def jacobian_and_rate(draw):
    """J0 = U diag(s) V^T with distinct singular values, a random direction J1, (lambda, eps)."""
    n = draw(st.sampled_from([2, 3]))
    rng = np.random.default_rng(draw(st.integers(0, 2**31 - 1)))
    U, _ = np.linalg.qr(rng.standard_normal((n, n)))
    V, _ = np.linalg.qr(rng.standard_normal((n, n)))
    threshold = draw(st.floats(0.05, 0.5))
    smallest = threshold * draw(st.sampled_from([0.2, 0.5, 0.8, 1.3, 3.0]))
    s = smallest + threshold * np.cumsum([0.0, *rng.uniform(0.3, 2.0, n - 1)])[::-1]
    return U @ np.diag(s) @ V.T, rng.standard_normal((n, n)), threshold, s


def damped_pinv(J, damping, threshold):
    """J# from the formula of docs/deviations.md section 1 (numpy solve, not an SVD)."""
    sigma_min = np.linalg.svd(J, compute_uv=False)[-1]
    if sigma_min >= threshold:
        return np.linalg.inv(J)
    lam2 = damping**2 * (1.0 - (sigma_min / threshold) ** 2) ** 2
    return np.linalg.solve(J.T @ J + lam2 * np.eye(J.shape[0]), J.T)


@HYP
@given(jacobian_and_rate(), st.booleans())
def test_damped_inverse_against_its_formula_and_finite_differences(case, damped):
    J0, J1, threshold, s = case
    damping = 0.4 * threshold
    inverse, rate = np.empty_like(J0), np.empty_like(J0)
    sigma_min, lam2 = damped_inverse(J0, J1, damped, damping, threshold, inverse, rate)
    assert sigma_min == pytest.approx(s[-1], rel=1e-12)
    active = damped and s[-1] < threshold
    assert (lam2 > 0.0) == active
    if not damped:
        damping = 0.0  # the exact inverse whatever sigma_min
    expected = damped_pinv(J0, damping, threshold) if damped else np.linalg.inv(J0)
    np.testing.assert_allclose(inverse, expected, rtol=0, atol=1e-11 * np.linalg.norm(expected))
    h = 1e-6 * s[-1]
    fd = (
        damped_pinv(J0 + h * J1, damping, threshold) - damped_pinv(J0 - h * J1, damping, threshold)
    ) / (2 * h)
    np.testing.assert_allclose(rate, fd, rtol=0, atol=1e-6 * np.linalg.norm(fd) + 1e-9)


# --------------------------------------------------------------------------- history stack


@HYP
@given(st.integers(1, 6), st.integers(2, 4), st.integers(1, 30), st.integers(0, 2**31 - 1))
def test_stack_offer_keeps_the_sums_and_replaces_the_best_entry(capacity, cols, offers, seed):
    """S and b are the sums of Y_i^T Y_i and Y_i^T U_i over the stored pairs; once full, a pair
    replaces the entry whose replacement maximizes lambda_min (brute force with numpy), and only
    if that gains more than the threshold; concurrent_learning_term is b - S zeta."""
    rng = np.random.default_rng(seed)
    grams = np.zeros((capacity, cols, cols))
    moments = np.zeros((capacity, cols))
    S, b = np.zeros((cols, cols)), np.zeros(cols)
    size, lam = np.zeros(1, dtype=np.int64), np.zeros(1)
    stored: list[tuple[np.ndarray, np.ndarray]] = []
    for _ in range(offers):
        Y = rng.standard_normal((2, cols)) * rng.uniform(0.1, 2.0)
        U = rng.standard_normal(2)
        candidates = None
        if len(stored) == capacity:
            candidates = [
                np.linalg.eigvalsh(
                    sum(
                        (y.T @ y for y, _ in stored[:j] + [(Y, U)] + stored[j + 1 :]),
                        np.zeros((cols, cols)),
                    )
                )[0]
                for j in range(capacity)
            ]
        before = lam[0]
        slot = stack_offer(Y, U, grams, moments, S, b, size, lam, 0.0)
        if candidates is None:
            assert slot == len(stored)
            stored.append((Y, U))
        elif slot >= 0:
            assert candidates[slot] == pytest.approx(max(candidates), rel=1e-12)
            assert max(candidates) > before
            stored[slot] = (Y, U)
        else:
            assert max(candidates) <= before * (1 + 1e-9) + 1e-12
        assert size[0] == len(stored)
        expected_S = sum((y.T @ y for y, _ in stored), np.zeros((cols, cols)))
        expected_b = sum((y.T @ u for y, u in stored), np.zeros(cols))
        np.testing.assert_allclose(S, expected_S, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(b, expected_b, rtol=1e-12, atol=1e-12)
        assert lam[0] == pytest.approx(np.linalg.eigvalsh(expected_S)[0], rel=1e-9, abs=1e-12)
    zeta = rng.standard_normal(cols)
    term = np.empty(cols)
    concurrent_learning_term(S, b, zeta, term)
    direct = sum((y.T @ (u - y @ zeta) for y, u in stored), np.zeros(cols))
    np.testing.assert_allclose(term, direct, rtol=1e-12, atol=1e-12)


# --------------------------------------------------------------------------- update laws, torque


@HYP
@given(st.integers(1, 3), st.integers(1, 6), st.integers(1, 8), st.integers(0, 2**31 - 1))
def test_update_laws_against_their_equations(n, m1, m2, seed):
    """eqs. (ICLUpdateLaw), (zeta_y_update) and their discrete steps, recomputed with numpy; the
    semi-implicit zeta_j step solves zeta+ = zeta + dt Gamma1 (g + k (b - S zeta+))."""
    rng = np.random.default_rng(seed)
    W_j, term = rng.standard_normal((n, m1)), rng.standard_normal(n)
    Y = rng.standard_normal((4, m1))
    S, b = Y.T @ Y, Y.T @ rng.standard_normal(4)
    zeta_j, gamma_j = rng.standard_normal(m1), rng.uniform(0.5, 3.0, m1)
    k, dt = rng.uniform(1.0, 300.0), 0.01
    gradient, icl, rate = np.empty(m1), np.empty(m1), np.empty(m1)
    kinematic_rate(W_j, term, S, b, zeta_j, gamma_j, k, gradient, icl, rate)
    np.testing.assert_allclose(gradient, -W_j.T @ term, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(icl, b - S @ zeta_j, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(
        rate, gamma_j * (-W_j.T @ term + k * (b - S @ zeta_j)), rtol=1e-12, atol=1e-11
    )
    after = zeta_j.copy()
    integrate_kinematic(after, gradient, S, b, gamma_j, k, dt)
    implicit = zeta_j + dt * gamma_j * (gradient + k * (b - S @ after))
    np.testing.assert_allclose(after, implicit, rtol=1e-11, atol=1e-12)
    # The step's own rate (a redundant arm's J-hat rate): (zeta+ - zeta) / dt, which is the
    # law's rate shrunk by (I + dt k Gamma1 S)^-1 (equal to it for an empty stack).
    own = rate.copy()
    semi_implicit_rate(own, S, gamma_j, k, dt)
    np.testing.assert_allclose(own, (after - zeta_j) / dt, rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose(
        own, np.linalg.solve(np.eye(m1) + dt * k * gamma_j[:, None] * S, rate), rtol=1e-10,
        atol=1e-11,
    )  # fmt: skip
    empty = rate.copy()
    semi_implicit_rate(empty, np.zeros_like(S), gamma_j, k, dt)
    assert np.array_equal(empty, rate)
    W_y, eta = rng.standard_normal((n, m2)), rng.standard_normal(n)
    zeta_y, gamma_y, sigma = rng.standard_normal(m2), rng.uniform(0.1, 2.0, m2), 0.3
    rate_y = np.empty(m2)
    dynamic_rate(W_y, eta, zeta_y, gamma_y, sigma, rate_y)
    np.testing.assert_allclose(
        rate_y, gamma_y * (W_y.T @ eta - sigma * zeta_y), rtol=1e-12, atol=1e-13
    )
    stepped = zeta_y.copy()
    integrate_dynamic(stepped, rate_y, dt)
    np.testing.assert_allclose(stepped, zeta_y + dt * rate_y, rtol=1e-15, atol=1e-15)


@HYP
@given(st.integers(1, 3), st.integers(1, 8), st.integers(0, 2**31 - 1))
def test_reference_motion_and_torque_against_their_equations(n, m2, seed):
    """qdot_r = J# u, qddot_r = (d/dt J#) u + J# (pddot_h + k1 D (pdot_h - J qdot)), eq. (eta_T);
    tau = W_y zeta_y + K_r eta + k_phi J^T phi e with a diagonal K_r, eq. (robot_input); a NaN
    torque is reported."""
    rng = np.random.default_rng(seed)
    J, inverse, inverse_rate = (rng.standard_normal((n, n)) for _ in range(3))
    qdot, hv, ha, term, slope = (rng.standard_normal(n) for _ in range(5))
    k1 = rng.uniform(0.1, 3.0)
    u, qdot_r, qddot_r = np.empty(n), np.empty(n), np.empty(n)
    reference_velocity(inverse, hv, term, k1, u, qdot_r)
    np.testing.assert_allclose(u, hv + k1 * term, rtol=1e-15, atol=1e-15)
    np.testing.assert_allclose(qdot_r, inverse @ (hv + k1 * term), rtol=1e-12, atol=1e-12)
    reference_acceleration(J, inverse, inverse_rate, qdot, hv, ha, slope, u, k1, qddot_r)
    expected = inverse_rate @ u + inverse @ (ha + k1 * slope * (hv - J @ qdot))
    np.testing.assert_allclose(qddot_r, expected, rtol=1e-12, atol=1e-12)
    W_y, zeta_y = rng.standard_normal((n, m2)), rng.standard_normal(m2)
    eta = qdot_r - qdot
    k_r, k_phi = rng.uniform(0.1, 30.0, n), rng.uniform(0.0, 5.0)
    torque = np.empty(n)
    assert control_torque(W_y, zeta_y, eta, J, term, k_r, k_phi, torque)
    np.testing.assert_allclose(
        torque, W_y @ zeta_y + k_r * eta + k_phi * J.T @ term, rtol=1e-12, atol=1e-11
    )
    zeta_y[0] = np.nan
    assert not control_torque(W_y, zeta_y, eta, J, term, k_r, k_phi, torque)


# --------------------------------------------------------------------------- the composition

EXACT = InverseConfig(method="exact")
ROOT = Path(__file__).resolve().parents[1]
ROBOTS = {
    name: load_robot(ROOT / "robots" / f"{name}.yaml") for name in ("planar_2dof", "spatial_3dof")
}
CONFIGURATIONS = {"planar_2dof": np.array([0.4, 1.1]), "spatial_3dof": np.array([0.3, 0.6, -1.4])}


class WrapperComposition:
    """The step written with the Python API of each law (barrier functions, regressors,
    robust_inverse, IntegralWindow, HistoryStack) and numpy for the one-line formulas: the
    reference the compiled composition must equal."""

    def __init__(self, robot, settings, zeta_j, zeta_y):
        self.robot, self.s = robot, settings
        self.zeta_j, self.zeta_y = zeta_j.copy(), zeta_y.copy()
        rows = len(robot.kinematic.task_axes)
        self.window = IntegralWindow(
            settings.window_steps, settings.control_period_s, rows, robot.kinematic.size
        )
        self.stack = HistoryStack(
            settings.icl.stack_size,
            robot.kinematic.size,
            min_increment=settings.icl.min_increment,
        )
        self.steps = 0

    def step(self, m: Measurement, adapt: bool):
        g, dt = self.s.controller, self.s.control_period_s
        gamma_kinematic = np.asarray(g.gamma_kinematic)
        gamma_dynamic = np.asarray(g.gamma_dynamic)
        e = m.human.position - m.position
        barrier = evaluate_barrier(e, self.s.bounds)
        W_j = self.robot.kinematic.regressor(m.q, m.qdot)
        S, b = self.stack.information_matrix, self.stack.information_vector
        gradient = -W_j.T @ barrier.term
        zeta_j_rate = gamma_kinematic * (
            gradient + g.k_icl * self.stack.concurrent_learning_term(self.zeta_j)
        )
        J, J_rate = self.robot.kinematic.jacobian_and_rate(m.q, m.qdot, self.zeta_j, zeta_j_rate)
        inverse = robust_inverse(J, J_rate, self.s.controller.inverse)
        u = m.human.velocity + g.k1 * barrier.term
        qdot_r = inverse.inverse @ u
        edot = m.human.velocity - J @ m.qdot
        qddot_r = inverse.rate @ u + inverse.inverse @ (
            m.human.acceleration + g.k1 * barrier.term_jacobian_diagonal * edot
        )
        eta = qdot_r - m.qdot
        W_y = self.robot.dynamic.regressor(m.q, m.qdot, qdot_r, qddot_r)
        torque = W_y @ self.zeta_y + g.k_r * eta + g.k_phi * J.T @ barrier.term
        zeta_y_rate = gamma_dynamic * (W_y.T @ eta - g.sigma * self.zeta_y)
        pair = self.window.push(m.position, W_j)
        if adapt:
            self.zeta_y = self.zeta_y + dt * zeta_y_rate
            A = np.eye(len(self.zeta_j)) + dt * g.k_icl * gamma_kinematic[:, None] * S
            self.zeta_j = np.linalg.solve(
                A, self.zeta_j + dt * gamma_kinematic * (gradient + g.k_icl * b)
            )
        self.steps += 1
        if pair is not None and self.steps % self.s.window_steps == 0:
            self.stack.offer(pair.Y, pair.U)
        return dict(
            torque=torque,
            error_delayed=e,
            eta=eta,
            qdot_r=qdot_r,
            qddot_r=qddot_r,
            zeta_j_rate=zeta_j_rate,
            zeta_y_rate=zeta_y_rate,
            barrier_value=barrier.lyapunov,
            barrier_margin=barrier.margin,
            sigma_min=inverse.sigma_min,
            damping_squared=inverse.damping_squared,
            min_eigenvalue=self.stack.min_eigenvalue,
            stack_size=self.stack.size,
        )


@settings(max_examples=12, deadline=None, derandomize=True)
@given(
    robot_name=st.sampled_from(sorted(ROBOTS)),
    seed=st.integers(0, 2**31 - 1),
    damped=st.booleans(),
    window_steps=st.integers(2, 6),
    adapt_every=st.integers(1, 3),
)
def test_compiled_step_equals_the_composition_of_the_python_wrappers(
    robot_name, seed, damped, window_steps, adapt_every
):
    """Random smooth measurement sequences (q, qdot, p, the delayed human sample) long enough to
    fill the ICL window and the stack several times, adaptation skipped on some steps: every
    output and the state agree to 1e-12."""
    robot = ROBOTS[robot_name]
    rng = np.random.default_rng(seed)
    n, m1, m2 = robot.dof, robot.kinematic.size, robot.dynamic.size
    dt = 0.01
    inverse = InverseConfig(method="damped", damping=0.2, threshold=0.3) if damped else EXACT
    gains = ControllerConfig(
        k_r=rng.uniform(0.5, 5.0),
        k_phi=rng.uniform(0.1, 2.0),
        k1=rng.uniform(0.1, 1.0),
        k_icl=rng.uniform(10.0, 200.0),
        gamma_kinematic=rng.uniform(0.5, 3.0, m1),
        gamma_dynamic=rng.uniform(0.1, 1.0, m2),
        sigma=rng.uniform(0, 0.1),
        inverse=inverse,
    )
    settings_ = ControllerSettings(
        controller=gains, icl=IclConfig(stack_size=3, window=window_steps * dt),
        bounds=np.full(n, 0.5), control_period_s=dt,
    )
    zeta_j = robot.kinematic.zeta_true * rng.uniform(0.6, 1.4, m1)
    zeta_y = robot.dynamic.zeta_true * rng.uniform(0.5, 1.5, m2)
    compiled = SynchronizationController(robot.kinematic, robot.dynamic, settings_, zeta_j, zeta_y)
    reference = WrapperComposition(robot, settings_, zeta_j, zeta_y)
    q0 = CONFIGURATIONS[robot_name]
    amplitude, frequency, phase = (
        rng.uniform(0.05, 0.3, n),
        rng.uniform(0.5, 2.0, n),
        rng.uniform(0, 6, n),
    )
    for k in range(4 * window_steps * 3 + 5):
        t = k * dt
        q = q0 + amplitude * np.sin(frequency * t + phase)
        qdot = amplitude * frequency * np.cos(frequency * t + phase)
        p = robot.plant.task_position(q)
        human = HumanSample(
            t - 0.3,
            p + 0.1 * np.sin(t + np.arange(n)),
            rng.uniform(-0.2, 0.2, n),
            rng.uniform(-0.2, 0.2, n),
        )
        m = Measurement(t, q, qdot, p, human)
        adapt = k % adapt_every == 0
        out = compiled.step(m, adapt=adapt)
        expected = reference.step(m, adapt)
        got = dict(out.diagnostics._asdict(), torque=out.torque)
        for name, value in expected.items():
            np.testing.assert_allclose(got[name], value, rtol=1e-12, atol=1e-12, err_msg=name)
        np.testing.assert_allclose(compiled.state.zeta_j, reference.zeta_j, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(compiled.state.zeta_y, reference.zeta_y, rtol=1e-12, atol=1e-12)
    assert reference.stack.size == 3  # the ICL term was exercised


# --------------------------------------------------------------------------- the compiled tick


def test_the_ideal_loops_compiled_tick_records_what_its_step_returns():
    """IdealDelayLoop.tick (one compiled call: step and recording) and IdealDelayLoop.step (the
    public, validated controller step and a dictionary of values) on two identical loops: the
    same torques and the same recorded values, bit for bit, and the same controller state."""
    from safesync.assembly.assembly import assemble, build_control_loop
    from safesync.settings import load_experiment
    from safesync.simulation.closed_loop import TimeSeriesRecorder

    config = load_experiment(ROOT / "configs" / "paper_planar2dof_tuned.yaml", [])
    loops = [build_control_loop(config, assemble(config)) for _ in range(2)]
    plant = assemble(config).robot.plant
    steps = 65
    recorder = TimeSeriesRecorder(steps, dict(loops[0].series))
    expected = {name: np.full_like(array, np.nan) for name, array in recorder.arrays.items()}
    for k in range(steps):
        t = k / config.simulation.control_rate
        q = np.array([0.3 + 0.2 * np.sin(t), 1.2 + 0.1 * np.cos(2 * t)])
        qdot = np.array([0.2 * np.cos(t), -0.2 * np.sin(2 * t)])
        p = plant.task_position(q)
        torque = loops[0].tick(k, t, q, qdot, p, recorder.arrays)
        out = loops[1].step(t, q, qdot, p)
        np.testing.assert_array_equal(torque, out.torque)
        for name, value in out.values.items():
            expected[name][k] = value
    for name, array in recorder.arrays.items():
        np.testing.assert_array_equal(array, expected[name], err_msg=name)
    for a, b in zip(loops[0].controller.state, loops[1].controller.state, strict=True):
        np.testing.assert_array_equal(a, b)
    assert loops[0].controller.state.stack_size[0] >= 2
