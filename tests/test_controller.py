"""Unit tests of the synchronization controller (paper Section III), without the simulator.

Every expected value is recomputed here from the paper's equations with plain numpy (or from
Pinocchio's M, C, G, or by finite differences): the controller is never checked against itself.

* it knows the structure, not the numbers: the true parameters stored next to the regressors can
  be garbage, and an arm with the same structure but other numbers gives the same torques;
* eq. (robot_input) tau = W_yT zeta_y + k_r eta_T + k_phi J-hat^T phi e_pT at one step;
* qddot_r = d/dt qdot_r against central finite differences along a smooth trajectory;
* eq. (zeta_y_update) integrated by explicit Euler over one period, and the kinematic law;
* the singularity-robust inverse: exact away from singularities, bounded near them, and its
  derivative against finite differences (hypothesis);
* a BarrierViolation when |e_pT,i| >= k_m,i, leaving the state untouched.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from safesync.control.damped_inverse import robust_inverse
from safesync.control.synchronization_controller import (
    ControllerSettings,
    Measurement,
    SynchronizationController,
)
from safesync.exceptions import BarrierViolation, RuntimeFault
from safesync.human import HumanSample, LissajousTrajectory
from safesync.model import load_robot
from safesync.settings import ControllerConfig, IclConfig, InverseConfig

ROOT = Path(__file__).resolve().parents[1]
OTHER_VALUES = ROOT / "tests" / "data" / "model" / "planar_2dof_other_values.yaml"

HYP = settings(max_examples=80, deadline=None, derandomize=True)
DT = 0.01
EXACT = InverseConfig(method="exact")



@pytest.fixture(scope="module")
def robots(planar, spatial):
    return {"planar": planar, "spatial": spatial}


# Per robot: an estimate zeta_j-hat (not the truth), a non-singular configuration, a joint
# velocity, bounds k_m and a human offset from the tip that stays well inside the bounds.
CASES = {
    "planar": dict(
        zeta_j=np.array([0.5, 0.25]),
        q=np.array([0.4, 1.1]),
        qdot=np.array([0.3, -0.5]),
        bounds=np.array([0.4, 1.4]),
        offset=np.array([0.07, -0.05]),
    ),
    "spatial": dict(
        zeta_j=np.array([0.02, 0.02, 0.3, 0.01, 0.25, -0.02]),
        q=np.array([0.3, 0.6, -1.4]),
        qdot=np.array([0.2, -0.4, 0.35]),
        bounds=np.array([0.3, 0.3, 0.3]),
        offset=np.array([0.04, -0.03, 0.05]),
    ),
}


def make_settings(robot, bounds, inverse=EXACT, sigma=0.05):
    """Distinct, non-uniform gains, so that a swapped or dropped term shows."""
    gains = ControllerConfig(
        k_r=0.7,
        k_phi=1.3,
        k1=0.8,
        k_icl=100.0,
        gamma_kinematic=1.0 + 0.5 * np.arange(robot.kinematic.size),
        gamma_dynamic=0.5 + 0.25 * np.arange(robot.dynamic.size),
        sigma=sigma,
        inverse=inverse,
    )
    return ControllerSettings(
        controller=gains, icl=IclConfig(stack_size=25, window=0.2),
        bounds=np.asarray(bounds, dtype=float), control_period_s=DT,
    )


def dynamic_estimate(robot):
    """A zeta_y-hat that is neither zero nor the truth (deterministic)."""
    return 0.6 * robot.dynamic.zeta_true + 0.05 * np.cos(np.arange(robot.dynamic.size))


def human_near_tip(robot, case):
    """An analytic human hand path that, at t = 0, sits ``offset`` away from the tip p(q)."""
    p0 = robot.plant.task_position(case["q"])
    n = p0.size
    amplitude = np.full(n, 0.05)
    frequency = 0.7 + 0.2 * np.arange(n)
    phase = np.full(n, np.pi / 3)
    center = p0 + case["offset"] - amplitude * np.cos(phase)
    return LissajousTrajectory(center, amplitude, frequency, phase)


def reference_step(robot, settings_, zeta_j, zeta_y, q, qdot, p, human, fd_step=1e-6):
    """One controller step recomputed from the paper's equations (empty ICL stack).

    J-hat comes from ``robot.kinematic.jacobian`` and W_j, W_y from the regressors (the model
    layer is tested elsewhere); the inverse is ``np.linalg.inv`` (no damping), and d/dt J-hat is
    a central finite difference along (q + s qdot, zeta_j + s zeta_j_rate).
    """
    g = settings_.controller
    gamma_kinematic, gamma_dynamic = np.asarray(g.gamma_kinematic), np.asarray(g.gamma_dynamic)
    k = settings_.bounds
    e = human.position - p  # eq. (pos_coord_err_T)
    phi = 1.0 / (k**2 - e**2)  # eq. (phi)
    W_j = robot.kinematic.regressor(q, qdot)
    zeta_j_rate = gamma_kinematic * (-(W_j.T @ (phi * e)))  # eq. (ICLUpdateLaw), empty stack
    J = robot.kinematic.jacobian(q, zeta_j)
    J_dot = (
        robot.kinematic.jacobian(q + fd_step * qdot, zeta_j + fd_step * zeta_j_rate)
        - robot.kinematic.jacobian(q - fd_step * qdot, zeta_j - fd_step * zeta_j_rate)
    ) / (2.0 * fd_step)
    J_inv = np.linalg.inv(J)
    v = human.velocity + g.k1 * phi * e
    qdot_r = J_inv @ v  # eq. (eta_T): eta_T = qdot_r - qdot
    e_dot = human.velocity - J @ qdot  # what J-hat implies (docs/deviations.md)
    d_phi_e = (k**2 + e**2) / (k**2 - e**2) ** 2  # d(phi_i e_i)/de_i
    v_dot = human.acceleration + g.k1 * d_phi_e * e_dot
    qddot_r = -J_inv @ J_dot @ J_inv @ v + J_inv @ v_dot
    eta = qdot_r - qdot
    W_y = robot.dynamic.regressor(q, qdot, qdot_r, qddot_r)
    tau = W_y @ zeta_y + g.k_r * eta + g.k_phi * J.T @ (phi * e)  # eq. (robot_input)
    zeta_y_rate = gamma_dynamic * (W_y.T @ eta - g.sigma * zeta_y)  # eq. (zeta_y_update)
    return dict(
        e=e, phi=phi, J=J, qdot_r=qdot_r, qddot_r=qddot_r, eta=eta, tau=tau,
        zeta_j_rate=zeta_j_rate, zeta_y_rate=zeta_y_rate,
        zeta_y_next=zeta_y + DT * zeta_y_rate,
        zeta_j_next=zeta_j + DT * zeta_j_rate,
    )


def one_step(robot, case, inverse=EXACT, zeta_y=None):
    """A fresh controller, one step at the case's state; returns (controller, output, expected)."""
    s = make_settings(robot, case["bounds"], inverse)
    zeta_y = dynamic_estimate(robot) if zeta_y is None else zeta_y
    controller = SynchronizationController(robot.kinematic, robot.dynamic, s, case["zeta_j"],
                                           zeta_y)
    human = human_near_tip(robot, case).sample(0.0)
    p = robot.plant.task_position(case["q"])
    output = controller.step(Measurement(0.0, case["q"].copy(), case["qdot"].copy(), p, human))
    expected = reference_step(robot, s, case["zeta_j"], zeta_y, case["q"], case["qdot"], p, human)
    return controller, output, expected


# --------------------------------------------------------------------------- structure, not numbers


def measurement_sequence(robot, steps=65):
    """A fixed, smooth sequence of measurements inside the bounds (deterministic)."""
    out = []
    for k in range(steps):
        t = k * DT
        q = np.array([0.4 + 0.3 * np.sin(0.9 * t), 1.1 + 0.4 * np.sin(1.3 * t)])
        qdot = np.array([0.27 * np.cos(0.9 * t), 0.52 * np.cos(1.3 * t)])
        p = robot.plant.task_position(q)
        human = HumanSample(
            t - 0.45,
            p + np.array([0.06 * np.cos(t), 0.05 * np.sin(2 * t)]),
            np.array([-0.1 * np.sin(0.5 * t), 0.1 * np.cos(0.5 * t)]),
            np.array([-0.05 * np.cos(0.5 * t), -0.05 * np.sin(0.5 * t)]),
        )
        out.append(Measurement(t, q, qdot, p, human))
    return out


def drive(kinematic, dynamic, measurements):
    s = make_settings_for(kinematic, dynamic)
    controller = SynchronizationController(
        kinematic, dynamic, s, np.array([0.5, 0.25]),
        np.array([0.3, 0.2, 0.1, 0.15, 0.12, 0.02, 0.03]),
    )
    outputs = [controller.step(m) for m in measurements]
    return controller, outputs


def make_settings_for(kinematic, dynamic):
    gains = ControllerConfig(
        k_r=0.7, k_phi=1.3, k1=0.8, k_icl=100.0,
        gamma_kinematic=1.0 + 0.5 * np.arange(kinematic.size),
        gamma_dynamic=0.5 + 0.25 * np.arange(dynamic.size), sigma=0.05,
        inverse=InverseConfig(method="damped", damping=0.2, threshold=0.3),
    )
    return ControllerSettings(controller=gains, icl=IclConfig(stack_size=25, window=0.2),
                              bounds=np.array([0.4, 1.4]), control_period_s=DT)


def assert_same_outputs(outputs, reference):
    for got, want in zip(outputs, reference, strict=True):
        np.testing.assert_array_equal(got.torque, want.torque, strict=True)
        for a, b in zip(got.diagnostics, want.diagnostics, strict=True):
            np.testing.assert_array_equal(a, b)


def test_controller_does_not_read_the_true_parameters(planar):
    """Replacing every true value stored next to the regressors by NaN changes nothing, bitwise."""
    measurements = measurement_sequence(planar)
    controller, reference = drive(planar.kinematic, planar.dynamic, measurements)
    assert controller.state.stack_size[0] >= 2  # the ICL term was exercised, not only the gradient
    kinematic = dataclasses.replace(
        planar.kinematic, zeta_true=np.full_like(planar.kinematic.zeta_true, np.nan)
    )
    table = dataclasses.replace(
        planar.dynamic.table, true_values=np.full_like(planar.dynamic.table.true_values, np.nan)
    )
    dynamic = dataclasses.replace(
        planar.dynamic, zeta_true=np.full_like(planar.dynamic.zeta_true, np.nan), table=table
    )
    garbage, outputs = drive(kinematic, dynamic, measurements)
    assert_same_outputs(outputs, reference)
    np.testing.assert_array_equal(garbage.state.zeta_j, controller.state.zeta_j)
    np.testing.assert_array_equal(garbage.state.zeta_y, controller.state.zeta_y)


def test_same_structure_other_numbers_gives_identical_torques(planar):
    """The arm of tests/data/model (same structure, other lengths, masses, friction) drives an
    identical controller: same inputs and estimates give bitwise identical torques."""
    other = load_robot(OTHER_VALUES)
    # The test is only meaningful if the numbers really differ.
    assert not np.allclose(other.kinematic.zeta_true, planar.kinematic.zeta_true)
    assert not np.allclose(other.dynamic.zeta_true, planar.dynamic.zeta_true)
    assert other.kinematic.names == planar.kinematic.names
    assert other.dynamic.names == planar.dynamic.names
    measurements = measurement_sequence(planar)
    _, reference = drive(planar.kinematic, planar.dynamic, measurements)
    _, outputs = drive(other.kinematic, other.dynamic, measurements)
    assert_same_outputs(outputs, reference)


# --------------------------------------------------------------------------- the torque law


@pytest.mark.parametrize("name", ["planar", "spatial"])
@pytest.mark.parametrize(
    "inverse",
    [InverseConfig(method="exact"), InverseConfig(method="damped", damping=0.01, threshold=0.05)],
    ids=["exact", "damped-inactive"],
)
def test_torque_law_at_one_step(robots, name, inverse):
    """eq. (robot_input) with every term recomputed (J-hat^{-1} by np.linalg.inv).

    Tolerance: d/dt J-hat is a central difference with step 1e-6 (error ~1e-10 relative), which
    enters qddot_r and through M qddot_r the torque; rtol 1e-7 leaves a wide margin while any
    wrong gain, sign or term (all O(1) changes) is caught.
    """
    robot = robots[name]
    controller, output, expected = one_step(robot, CASES[name], inverse)
    d = output.diagnostics
    assert d.damping_squared == 0.0  # precondition: a non-singular configuration
    assert d.sigma_min > 0.05
    np.testing.assert_allclose(d.error_delayed, expected["e"], rtol=0, atol=1e-15)
    np.testing.assert_allclose(d.qdot_r, expected["qdot_r"], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(d.eta, expected["eta"], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(d.qddot_r, expected["qddot_r"], rtol=1e-7, atol=1e-8)
    np.testing.assert_allclose(output.torque, expected["tau"], rtol=1e-7, atol=1e-8)
    assert np.linalg.norm(expected["tau"]) > 0.1  # not a trivially small comparison
    sigma = np.linalg.svd(expected["J"], compute_uv=False)[-1]
    assert d.sigma_min == pytest.approx(sigma, rel=1e-12)
    # The barrier diagnostics, from eq. (BLF).
    k = CASES[name]["bounds"]
    e = expected["e"]
    assert d.barrier_value == pytest.approx(0.5 * np.sum(np.log(k**2 / (k**2 - e**2))), rel=1e-12)
    assert d.barrier_margin == pytest.approx(np.min(1 - np.abs(e) / k), rel=1e-12)


@pytest.mark.parametrize("name", ["planar", "spatial"])
def test_torque_with_true_dynamics_is_inverse_dynamics_plus_feedback(robots, name):
    """With zeta_y-hat = zeta_y, W_yT zeta_y must be M qddot_r + C(q, qdot) qdot_r + f(qdot) + G
    from Pinocchio: the torque checked without the dynamic regressor at all."""
    robot = robots[name]
    case = CASES[name]
    _, output, expected = one_step(robot, case, zeta_y=robot.dynamic.zeta_true.copy())
    q, qdot = case["q"], case["qdot"]
    plant = robot.plant
    feed_forward = (
        plant.mass_matrix(q) @ expected["qddot_r"]
        + plant.coriolis_matrix(q, qdot) @ expected["qdot_r"]
        + plant.friction_torque(qdot)
        + plant.gravity_torque(q)
    )
    g = make_settings(robot, case["bounds"]).controller
    barrier = expected["J"].T @ (expected["phi"] * expected["e"])
    feedback = g.k_r * expected["eta"] + g.k_phi * barrier
    np.testing.assert_allclose(output.torque, feed_forward + feedback, rtol=1e-7, atol=1e-8)


# --------------------------------------------------------------------------- qddot_r


def damping_schedule(sigma_min: float, inverse: InverseConfig) -> float:
    """lambda^2 = lambda_max^2 (1 - (sigma_min / eps)^2)^2 below eps, else 0 (the documented
    schedule of control/damped_inverse.py: continuously differentiable at eps)."""
    if inverse.method != "damped" or sigma_min >= inverse.threshold:
        return 0.0
    return inverse.damping**2 * (1.0 - (sigma_min / inverse.threshold) ** 2) ** 2


def damped_pinv(J, inverse: InverseConfig):
    """J# of damped least squares, recomputed from the formula of docs/deviations.md."""
    lam2 = damping_schedule(np.linalg.svd(J, compute_uv=False)[-1], inverse)
    if lam2 == 0.0:
        return np.linalg.inv(J)
    return np.linalg.solve(J.T @ J + lam2 * np.eye(J.shape[1]), J.T)


QDDOT_CASES = {
    # (robot, q, inverse settings, whether the damping is active at q)
    "planar-exact": ("planar", np.array([0.4, 1.1]), InverseConfig(method="exact"), False),
    "planar-damped-zone": (
        "planar", np.array([0.4, 0.05]),
        InverseConfig(method="damped", damping=0.2, threshold=0.3), True,
    ),
    "spatial-exact": ("spatial", np.array([0.3, 0.6, -1.4]), InverseConfig(method="exact"), False),
    "spatial-damped-zone": (
        "spatial", np.array([0.3, 0.6, -1.4]),
        InverseConfig(method="damped", damping=0.2, threshold=0.5), True,
    ),
}


@pytest.mark.parametrize("key", list(QDDOT_CASES))
def test_reference_acceleration_against_finite_differences(robots, key):
    """qddot_r = d/dt qdot_r along q(s) = q0 + s qdot, zeta_j(s) = zeta_j + s zeta_j_rate and the
    human path p_h(s), with e(s) = p_h(s) - p(q(s)) the TRUE error. zeta_j-hat = zeta_j, so that
    J-hat = J at s = 0 and the controller's edot = pdot_h - J-hat qdot is the true one.

    Central difference, step 1e-6 s: truncation ~1e-12 |qdot_r'''|, rounding ~1e-16 |qdot_r| /
    1e-6; rtol 1e-6 of |qddot_r| is far above both and far below any formula error.
    """
    name, q0, inverse, damped = QDDOT_CASES[key]
    robot = robots[name]
    case = dict(CASES[name], q=q0)
    trajectory = human_near_tip(robot, case)
    zeta = robot.kinematic.zeta_true.copy()
    qdot = case["qdot"]
    s_ = make_settings(robot, case["bounds"], inverse)
    controller = SynchronizationController(
        robot.kinematic, robot.dynamic, s_, zeta, dynamic_estimate(robot)
    )
    p0 = robot.plant.task_position(q0)
    out = controller.step(Measurement(0.0, q0.copy(), qdot.copy(), p0, trajectory.sample(0.0)))
    d = out.diagnostics
    assert (d.damping_squared > 0.0) == damped  # precondition: the intended zone
    k = case["bounds"]
    g = s_.controller
    W_j = robot.kinematic.regressor(q0, qdot)
    e0 = trajectory.sample(0.0).position - p0
    zeta_rate = np.asarray(g.gamma_kinematic) * (-(W_j.T @ (e0 / (k**2 - e0**2))))
    np.testing.assert_allclose(d.zeta_j_rate, zeta_rate, rtol=1e-12, atol=1e-15)

    def qdot_r(s):
        q = q0 + s * qdot
        human = trajectory.sample(s)
        e = human.position - robot.plant.task_position(q)
        J = robot.kinematic.jacobian(q, zeta + s * zeta_rate)
        return damped_pinv(J, inverse) @ (human.velocity + g.k1 * e / (k**2 - e**2))

    np.testing.assert_allclose(d.qdot_r, qdot_r(0.0), rtol=1e-10, atol=1e-12)
    h = 1e-6
    fd = (qdot_r(h) - qdot_r(-h)) / (2 * h)
    scale = np.linalg.norm(fd)
    assert scale > 1e-2  # a non-trivial acceleration
    np.testing.assert_allclose(d.qddot_r, fd, rtol=0, atol=1e-6 * scale)


# --------------------------------------------------------------------------- update laws


@pytest.mark.parametrize("name", ["planar", "spatial"])
def test_dynamic_update_law_is_one_explicit_euler_step(robots, name):
    """zeta_y(dt) = zeta_y0 + dt Gamma2 (W_y^T eta - alpha zeta_y0), eq. (zeta_y_update); the
    kinematic law with an empty stack is zeta_j0 - dt Gamma1 W_j^T phi e."""
    robot = robots[name]
    controller, output, expected = one_step(robot, CASES[name])
    zeta_y0 = dynamic_estimate(robot)
    change = controller.state.zeta_y - zeta_y0
    assert np.linalg.norm(change) > 1e-6  # the step did move the estimate
    np.testing.assert_allclose(output.diagnostics.zeta_y_rate, expected["zeta_y_rate"],
                               rtol=1e-7, atol=1e-8)
    # Compare the increments (not the absolute values) so the tolerance is not hidden by zeta_y0.
    np.testing.assert_allclose(change, expected["zeta_y_next"] - zeta_y0, rtol=1e-7, atol=1e-10)
    np.testing.assert_allclose(controller.state.zeta_j - CASES[name]["zeta_j"],
                               expected["zeta_j_next"] - CASES[name]["zeta_j"],
                               rtol=1e-10, atol=1e-15)
    assert controller.state.steps[0] == 1


def test_sigma_modification_alone_decays_geometrically(planar):
    """With eta = 0 in W_y^T eta only the leakage acts: a sanity check of the alpha term's sign.

    Two controllers that differ only in alpha: the difference of their zeta_y increments is
    -dt Gamma2 (alpha_2 - alpha_1) zeta_y0 exactly (up to rounding).
    """
    case = CASES["planar"]
    results = []
    for sigma in (0.0, 0.4):
        s = make_settings(planar, case["bounds"], sigma=sigma)
        zeta_y0 = dynamic_estimate(planar)
        controller = SynchronizationController(planar.kinematic, planar.dynamic, s,
                                               case["zeta_j"], zeta_y0)
        human = human_near_tip(planar, case).sample(0.0)
        p = planar.plant.task_position(case["q"])
        controller.step(Measurement(0.0, case["q"], case["qdot"], p, human))
        results.append(controller.state.zeta_y - zeta_y0)
    gamma = np.asarray(make_settings(planar, case["bounds"]).controller.gamma_dynamic)
    expected = -DT * gamma * 0.4 * dynamic_estimate(planar)
    np.testing.assert_allclose(results[1] - results[0], expected, rtol=1e-9, atol=1e-15)


# --------------------------------------------------------------------------- damped inverse

INVERSE_SETTINGS = [
    InverseConfig(method="damped", damping=0.01, threshold=0.05),
    InverseConfig(method="damped", damping=0.05, threshold=0.1),
    InverseConfig(method="damped", damping=0.2, threshold=0.3),
]


@st.composite
def orthogonal(draw, n):
    entries = draw(st.lists(st.floats(-1.0, 1.0), min_size=n * n, max_size=n * n))
    a = np.array(entries).reshape(n, n) + 3.0 * np.eye(n)  # keeps QR well defined
    qmat, r = np.linalg.qr(a)
    return qmat * np.sign(np.diag(r))


@st.composite
def jacobian_case(draw, zone):
    """(J0 = U diag(s) V^T, J1, settings, s) with sigma_min inside or outside the damping zone,
    distinct singular values, and a random direction J1."""
    n = draw(st.sampled_from([2, 3]))
    inverse = draw(st.sampled_from(INVERSE_SETTINGS))
    eps = inverse.threshold
    if zone == "inside":
        s_min = eps * draw(st.floats(0.05, 0.9))
    else:
        s_min = eps * draw(st.floats(1.1, 4.0))
    gaps = [draw(st.floats(0.3, 3.0)) for _ in range(n - 1)]
    s = np.sort(s_min + eps * np.cumsum([0.0, *gaps]))[::-1]
    U = draw(orthogonal(n))
    V = draw(orthogonal(n))
    J1 = np.array(draw(st.lists(st.floats(-1.0, 1.0), min_size=n * n, max_size=n * n)))
    return U @ np.diag(s) @ V.T, J1.reshape(n, n), inverse, s


@HYP
@given(jacobian_case("outside"))
def test_damped_inverse_is_the_exact_inverse_away_from_singularities(data):
    J0, J1, inverse, s = data
    out = robust_inverse(J0, J1, inverse)
    assert out.damping_squared == 0.0
    assert out.sigma_min == pytest.approx(s[-1], rel=1e-12)
    exact = np.linalg.inv(J0)
    condition = s[0] / s[-1]
    size = np.linalg.norm(exact)
    np.testing.assert_allclose(out.inverse, exact, rtol=0, atol=1e-12 * size * condition)
    # The exact inverse's derivative, -J^-1 J1 J^-1 (closed form).
    rate_size = size**2 * max(np.linalg.norm(J1), 1e-3)
    np.testing.assert_allclose(out.rate, -exact @ J1 @ exact, rtol=0,
                               atol=1e-11 * rate_size * condition)


@HYP
@given(jacobian_case("inside"))
def test_damped_inverse_is_bounded_near_singularities(data):
    """Inside the zone lambda^2 follows the documented schedule and the singular values of J# are
    s_i / (s_i^2 + lambda^2) <= 1 / (2 lambda) (closed forms from the construction)."""
    J0, J1, inverse, s = data
    out = robust_inverse(J0, J1, inverse)
    lam2 = damping_schedule(s[-1], inverse)
    assert lam2 > 0.0
    assert out.damping_squared == pytest.approx(lam2, rel=1e-9)
    norm = np.linalg.norm(out.inverse, 2)
    assert norm == pytest.approx(np.max(s / (s**2 + lam2)), rel=1e-9)
    assert norm <= (1.0 + 1e-12) / (2.0 * np.sqrt(lam2))
    assert norm < 1.0 / s[-1]  # strictly better conditioned than the exact inverse


@pytest.mark.parametrize("inverse", INVERSE_SETTINGS, ids=lambda i: f"lambda={i.damping}")
@pytest.mark.parametrize("n", [2, 3])
def test_damped_inverse_of_an_exactly_singular_matrix_is_finite(inverse, n):
    """sigma_min = 0: no exact inverse exists; J# is finite with ||J#|| <= 1/(2 lambda_max)."""
    rng = np.random.default_rng(n)
    U, _ = np.linalg.qr(rng.standard_normal((n, n)))
    V, _ = np.linalg.qr(rng.standard_normal((n, n)))
    s = np.array([0.7, 0.0]) if n == 2 else np.array([1.0, 0.5, 0.0])
    J = U @ np.diag(s) @ V.T
    out = robust_inverse(J, rng.standard_normal((n, n)), inverse)
    assert np.all(np.isfinite(out.inverse)) and np.all(np.isfinite(out.rate))
    assert out.damping_squared == pytest.approx(inverse.damping**2, rel=1e-9)
    assert np.linalg.norm(out.inverse, 2) <= (1.0 + 1e-9) / (2.0 * inverse.damping)


@HYP
@given(jacobian_case("inside") | jacobian_case("outside"))
def test_damped_inverse_rate_against_finite_differences(data):
    """d/dt J# along J(t) = J0 + t J1 against a central difference of J# itself.

    Both zones; sigma_min is kept >= 5 % of epsilon away from the threshold (where d lambda^2/dt
    jumps) and the singular values distinct, so J# is smooth over the stencil. The step is
    1e-5 of the smallest feature scale; truncation and rounding are both below 1e-6 relative.
    """
    J0, J1, inverse, s = data
    assume(abs(s[-1] - inverse.threshold) > 0.05 * inverse.threshold)
    out = robust_inverse(J0, J1, inverse)
    scale = min(s[-1], np.sqrt(out.damping_squared) if out.damping_squared else np.inf)
    h = 1e-5 * scale / max(np.linalg.norm(J1, 2), 1e-3)
    plus = robust_inverse(J0 + h * J1, J1, inverse).inverse
    minus = robust_inverse(J0 - h * J1, J1, inverse).inverse
    fd = (plus - minus) / (2 * h)
    tolerance = 1e-6 * max(np.linalg.norm(out.rate), np.linalg.norm(fd)) + 1e-9
    assert np.linalg.norm(out.rate - fd) <= tolerance


# --------------------------------------------------------------------------- barrier


@pytest.mark.parametrize("axis", [0, 1])
@pytest.mark.parametrize("factor", [1.0, 1.5], ids=["at-bound", "beyond"])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_barrier_violation_when_the_delayed_error_reaches_the_bound(planar, axis, factor, sign):
    """|e_pT,i| >= k_m,i raises BarrierViolation (a RuntimeFault) and leaves the state as it was."""
    case = CASES["planar"]
    s = make_settings(planar, case["bounds"])
    controller = SynchronizationController(planar.kinematic, planar.dynamic, s, case["zeta_j"],
                                           dynamic_estimate(planar))
    trajectory = human_near_tip(planar, case)
    p = planar.plant.task_position(case["q"])
    for k in range(3):  # a few normal steps first, so the state is not the initial one
        controller.step(Measurement(k * DT, case["q"], case["qdot"], p, trajectory.sample(k * DT)))
    before = (controller.state.zeta_j.copy(), controller.state.zeta_y.copy(),
              int(controller.state.steps[0]), int(controller.state.stack_size[0]))
    origin = np.zeros(2)  # p = 0 so that e = p_h exactly
    e = np.zeros(2)
    e[axis] = sign * factor * case["bounds"][axis]
    human = HumanSample(0.0, e, np.zeros(2), np.zeros(2))
    with pytest.raises(BarrierViolation, match=f"on axis {axis}") as info:
        controller.step(Measurement(3 * DT, case["q"], case["qdot"], origin, human))
    assert isinstance(info.value, RuntimeFault)
    assert str(axis) in str(info.value)
    np.testing.assert_array_equal(controller.state.zeta_j, before[0])
    np.testing.assert_array_equal(controller.state.zeta_y, before[1])
    assert (int(controller.state.steps[0]), int(controller.state.stack_size[0])) == before[2:]
    # Just inside the bound the same step goes through.
    e[axis] = sign * np.nextafter(case["bounds"][axis], 0.0)
    controller.step(Measurement(3 * DT, case["q"], case["qdot"], origin,
                                HumanSample(0.0, e, np.zeros(2), np.zeros(2))))


def test_damped_inverse_rate_is_continuous_across_the_threshold():
    """d/dt J# (hence qddot_r and the M qddot_r feed-forward) must not jump when sigma_min crosses
    eps. With the plain ramp lambda^2 = lambda_max^2 (1 - r^2) it did (-1.235 just below vs
    -11.11 just above for these numbers); fixed in 9e5bc08 by squaring the ramp."""
    inverse = InverseConfig(method="damped", damping=0.2, threshold=0.3)
    J1 = np.diag([0.0, 1.0])
    below = robust_inverse(np.diag([1.0, 0.3 - 1e-9]), J1, inverse)
    above = robust_inverse(np.diag([1.0, 0.3 + 1e-9]), J1, inverse)
    np.testing.assert_allclose(below.inverse, above.inverse, rtol=1e-6)  # J# itself is continuous
    # 2e-9 apart in sigma_min: a continuous rate moves by O(1e-9) of its size, a jump by O(1).
    scale = np.linalg.norm(above.rate)
    np.testing.assert_allclose(below.rate, above.rate, rtol=0, atol=1e-6 * scale)
