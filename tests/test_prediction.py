"""The human-state predictors of the ``predictive`` variant, against closed-form signals.

Taylor extrapolation: exact on a quadratic, within the Lagrange remainder r (w T)^3 / 6 on a
circle, third order in T. Kalman (constant acceleration): F and Q against their defining
integral, exact in the limit on a noise-free quadratic from positions alone, and on a noisy
circle far better than extrapolating finite-difference derivatives. The clamp: the measured
delayed error stays inside k_m whenever the predicted one stays inside k_m - delta.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad_vec

from safesync.exceptions import InputError
from safesync.human.prediction import (
    KalmanPredictor,
    PredictionClamp,
    TaylorPredictor,
    constant_acceleration_model,
    taylor_extrapolation,
)
from safesync.human.trajectory import HumanSample

R, W = 0.2, 0.5  # the paper's circle: radius [m], angular frequency [rad/s]


def circle(t: np.ndarray | float) -> HumanSample:
    t = np.asarray(t, dtype=float)
    c, s = np.cos(W * t), np.sin(W * t)
    return HumanSample(float(t), R * np.array([c, s]), R * W * np.array([-s, c]),
                       -R * W * W * np.array([c, s]))


def quadratic(t: float, p0, v0, a0) -> HumanSample:
    p0, v0, a0 = map(np.asarray, (p0, v0, a0))
    return HumanSample(t, p0 + v0 * t + 0.5 * a0 * t * t, v0 + a0 * t, a0.copy())


finite = st.floats(-5.0, 5.0)


@settings(max_examples=50, deadline=None)
@given(p0=st.lists(finite, min_size=2, max_size=3), t=st.floats(0, 10), T=st.floats(0, 2))
def test_taylor_is_exact_on_a_quadratic(p0, t, T):
    n = len(p0)
    v0, a0 = np.linspace(-1, 1, n), np.linspace(0.5, -0.3, n)
    predicted = TaylorPredictor(T).predict(quadratic(t, p0, v0, a0))
    truth = quadratic(t + T, p0, v0, a0)
    assert predicted.time == pytest.approx(t + T)
    for a, b in zip(predicted[1:], truth[1:], strict=True):
        np.testing.assert_allclose(a, b, atol=1e-12 * (1 + np.abs(b).max()))


def test_taylor_error_on_the_circle_is_the_third_order_remainder():
    t = np.linspace(0.0, 4 * np.pi / W, 400)
    errors = {}
    for T in (0.45, 0.225):
        e = np.array([taylor_extrapolation(circle(tk), T).position - circle(tk + T).position
                      for tk in t])
        norm = np.linalg.norm(e, axis=1)
        assert norm.max() <= R * (W * T) ** 3 / 6 * 1.0001  # Lagrange remainder bound
        errors[T] = norm.max()
    assert errors[0.45] / errors[0.225] == pytest.approx(8.0, rel=0.02)  # O(T^3)


def test_constant_acceleration_model_matches_its_integral():
    h, q = 0.37, 2.5
    F, Q = constant_acceleration_model(h, q)
    np.testing.assert_allclose(F @ np.array([1.0, 2.0, 3.0]), [1 + 2 * h + 1.5 * h * h,
                                                               2 + 3 * h, 3.0])
    F2, _ = constant_acceleration_model(2 * h, q)
    np.testing.assert_allclose(F @ F, F2, atol=1e-14)
    G = np.array([0.0, 0.0, 1.0])

    def integrand(s):
        Fs, _ = constant_acceleration_model(s, 0.0)
        g = Fs @ G
        return q * np.outer(g, g)

    Q_numeric, _ = quad_vec(integrand, 0.0, h, epsabs=1e-14)
    np.testing.assert_allclose(Q, Q_numeric, rtol=1e-10, atol=1e-15)


def test_kalman_learns_a_quadratic_from_positions_alone():
    p0, v0, a0 = [0.3, -0.2, 0.5], [0.1, 0.4, -0.2], [0.05, -0.1, 0.2]
    T = 0.6
    kf = KalmanPredictor(T, jerk_psd=1e-6, position_std=1e-4, use_derivatives_at_start=False)
    for k in range(600):
        s = quadratic(0.01 * k, p0, v0, a0)
        blind = HumanSample(s.time, s.position, np.zeros(3), np.zeros(3))
        predicted = kf.predict(blind)
    truth = quadratic(0.01 * 599 + T, p0, v0, a0)
    np.testing.assert_allclose(predicted.position, truth.position, atol=2e-5)
    np.testing.assert_allclose(predicted.velocity, truth.velocity, atol=2e-4)
    np.testing.assert_allclose(kf.estimate().acceleration, a0, atol=2e-3)


def test_kalman_beats_finite_differences_on_a_noisy_circle():
    T, dt, sigma = 0.45, 0.01, 0.001
    rng = np.random.default_rng(0)
    kf = KalmanPredictor(T, jerk_psd=0.001, position_std=sigma)
    taylor = TaylorPredictor(T)
    t = np.arange(0.0, 30.0, dt)
    noisy = np.array([circle(tk).position for tk in t]) + sigma * rng.standard_normal((t.size, 2))
    kalman_errors, fd_errors = [], []
    for k in range(2, t.size):
        truth = circle(t[k] + T).position
        blind = HumanSample(t[k], noisy[k], np.zeros(2), np.zeros(2))
        kalman_errors.append(kf.predict(blind).position - truth)
        velocity = (noisy[k] - noisy[k - 1]) / dt
        acceleration = (noisy[k] - 2 * noisy[k - 1] + noisy[k - 2]) / dt**2
        fd = taylor.predict(HumanSample(t[k], noisy[k], velocity, acceleration))
        fd_errors.append(fd.position - truth)
    settled = slice(1000, None)
    kalman = np.sqrt(np.mean(np.sum(np.array(kalman_errors)[settled] ** 2, axis=1)))
    fd = np.sqrt(np.mean(np.sum(np.array(fd_errors)[settled] ** 2, axis=1)))
    assert kalman < 0.01 < 1.0 < fd  # measured: 0.003 m against 3.5 m
    # and not far from the oracle that knows the exact derivatives (r (w T)^3 / 6 = 0.4 mm,
    # plus the measurement noise carried over T)
    assert kalman < 5 * sigma


def test_kalman_refuses_time_going_back_and_bad_settings():
    kf = KalmanPredictor(0.3)
    kf.predict(circle(1.0))
    with pytest.raises(InputError, match="older than the last one"):
        kf.update(circle(0.5))
    with pytest.raises(InputError, match="position_std"):
        KalmanPredictor(0.3, position_std=0.0)
    with pytest.raises(InputError, match="horizon"):
        TaylorPredictor(float("nan"))
    with pytest.raises(InputError, match=r"fraction of k_m in \[0, 1\)"):
        PredictionClamp.from_fraction(np.ones(2), 1.0)


@settings(max_examples=200, deadline=None)
@given(
    bounds=st.lists(st.floats(0.01, 2.0), min_size=2, max_size=3),
    fraction=st.floats(0.0, 0.95),
    data=st.data(),
)
def test_clamped_prediction_keeps_the_measured_delayed_error_inside_k_m(bounds, fraction, data):
    k_m = np.array(bounds)
    n = k_m.size
    vec = st.lists(st.floats(-3.0, 3.0), min_size=n, max_size=n).map(np.array)
    delayed = HumanSample(0.0, data.draw(vec), np.zeros(n), np.zeros(n))
    predicted = HumanSample(0.5, data.draw(vec), data.draw(vec), data.draw(vec))
    clamp = PredictionClamp.from_fraction(k_m, fraction)
    out = clamp.apply(delayed, predicted)
    assert np.all(np.abs(out.sample.position - delayed.position) <= clamp.max_shift + 1e-15)
    # any robot position inside the tightened box around the prediction ...
    unit = data.draw(st.lists(st.floats(-0.999, 0.999), min_size=n, max_size=n).map(np.array))
    robot = out.sample.position - unit * clamp.tightened_bounds(k_m)
    # ... is inside the paper's box around the delayed sample
    assert np.all(np.abs(delayed.position - robot) < k_m)
    np.testing.assert_array_equal(out.sample.velocity, predicted.velocity)
