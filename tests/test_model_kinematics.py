"""The kinematic model (task point, J_p, W_j, J-hat and its rate) against independent references.

References: Pinocchio frame Jacobians computed directly (on the loaded model's task-point frame
and on a fresh ``pin.buildModelFromUrdf`` model's frame named in the robot file), central finite
differences, the closed-form planar 2-link kinematics, and a numerically integrated trajectory
(``scipy.integrate.solve_ivp``) for the ICL identity p(t) - p(t0) = (int W_j dt) zeta_j.

Tolerances: products of O(10) float64 numbers of order one are exact to ~1e-15, so identities
are checked to 1e-12 (scaled by |qdot| where a velocity multiplies); finite-difference checks
state their own truncation/round-off budget; the ICL identity is limited by the ODE solver
(rtol 1e-10, atol 1e-12 on every state), so it is checked to 1e-8.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import example_robot_data
import numpy as np
import pinocchio as pin
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from scipy.integrate import solve_ivp

from safesync.model import load_robot
from safesync.model.pinocchio_loading import TASK_POINT_FRAME

ROOT = Path(__file__).resolve().parents[1]
ROBOTS_DIR = ROOT / "robots"
ROBOT_FILES = sorted(ROBOTS_DIR.glob("*.yaml"))
ROBOT_NAMES = [p.stem for p in ROBOT_FILES]
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

HYP = settings(max_examples=40, deadline=None, derandomize=True)
FLOATS = st.floats(-3.0, 3.0, allow_nan=False, allow_infinity=False)
# rows: joint angles [rad], qdot [rad/s] (first n columns used; n <= 7)
STATES = hnp.arrays(np.float64, (2, 7), elements=FLOATS)
# zeta estimates and their rates (first m_1 entries used); kinematic sizes are <= 6
ZETAS = hnp.arrays(np.float64, (2, 6), elements=st.floats(-1.0, 1.0, allow_nan=False))

OFFSETS = {  # non-zero task offsets, to exercise offsets expressed in rotated frames
    "planar_2dof": (0.1, 0.05, 0.0),
    "spatial_3dof": (0.05, -0.02, 0.1),
    "ur5_3dof": (0.01, 0.02, 0.1),
}


class FreshModel:
    """A fresh Pinocchio model of a robot file, built here, with its named task frame."""

    def __init__(self, robot_file: Path, offset=None) -> None:
        spec = yaml.safe_load(robot_file.read_text())
        if "urdf" in spec:
            urdf = (robot_file.parent / spec["urdf"]).resolve()
        else:
            urdf = Path(example_robot_data.load(spec["example_robot_data"]).urdf)
        model = pin.buildModelFromUrdf(str(urdf))
        lock = spec.get("lock") or {}
        if lock:
            q0 = pin.neutral(model)
            for name, value in lock.items():
                if value is not None:
                    q0[model.joints[model.getJointId(name)].idx_q] = value
            model = pin.buildReducedModel(model, sorted(model.getJointId(n) for n in lock), q0)
        self.model = model
        self.data = model.createData()
        self.frame_id = model.getFrameId(spec["task"]["frame"])
        assert self.frame_id < len(model.frames)
        self.offset = np.array(spec["task"]["offset"] if offset is None else offset, dtype=float)
        self.axes = ["xyz".index(c) for c in spec["task"]["axes"]]

    def point(self, q):
        """Task point (3-D) and its linear Jacobian (3 x n)."""
        J = pin.computeFrameJacobian(self.model, self.data, q, self.frame_id, LWA)
        placement = self.data.oMf[self.frame_id]
        r = placement.rotation @ self.offset
        return placement.translation + r, J[:3] - pin.skew(r) @ J[3:]


@functools.cache
def robot(name: str, offset: tuple | None = None):
    return load_robot(ROBOTS_DIR / f"{name}.yaml", task_offset=offset)


@functools.cache
def fresh(name: str, offset: tuple | None = None) -> FreshModel:
    return FreshModel(ROBOTS_DIR / f"{name}.yaml", offset)


def configuration(model: pin.Model, angles) -> np.ndarray:
    q = np.zeros(model.nq)
    for j in range(1, model.njoints):
        joint = model.joints[j]
        angle = angles[joint.idx_v]
        if joint.nq == 1:
            q[joint.idx_q] = angle
        else:
            q[joint.idx_q : joint.idx_q + 2] = (math.cos(angle), math.sin(angle))
    return q


CASES = [pytest.param(n, None, id=n) for n in ROBOT_NAMES] + [
    pytest.param(n, OFFSETS[n], id=f"{n}-offset") for n in ROBOT_NAMES if n in OFFSETS
]


# --------------------------------------------------------------------------------------
# W_j and J_p against Pinocchio
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize(("name", "offset"), CASES)
@HYP
@given(state=STATES)
def test_kinematic_regressor_matches_frame_jacobian(name, offset, state) -> None:
    r, ref = robot(name, offset), fresh(name, offset)
    n = r.dof
    q, v = configuration(ref.model, state[0, :n]), state[1, :n]
    # (a) the loaded model's task-point frame, Jacobian computed here
    model = r.loaded.model
    data = model.createData()
    fid = model.getFrameId(TASK_POINT_FRAME)
    assert fid == r.loaded.task_frame_id
    J_loaded = pin.computeFrameJacobian(model, data, q, fid, LWA)[:3][ref.axes]
    # (b) the fresh model's named frame plus the offset
    p_ref, J_ref = ref.point(q)
    J_ref = J_ref[ref.axes]
    np.testing.assert_allclose(J_loaded, J_ref, rtol=0, atol=1e-12)
    position, J_plant = r.plant.task_kinematics(q)
    np.testing.assert_allclose(J_plant, J_ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(position, p_ref[ref.axes], rtol=0, atol=1e-12)
    np.testing.assert_allclose(r.plant.task_position(q), p_ref[ref.axes], rtol=0, atol=1e-12)
    np.testing.assert_allclose(r.plant.task_position_3d(q), p_ref, rtol=0, atol=1e-12)
    W = r.kinematic.regressor(q, v)
    assert W.shape == (len(ref.axes), r.kinematic.size)
    np.testing.assert_allclose(
        W @ r.kinematic.zeta_true, J_ref @ v, rtol=0, atol=1e-12 * (1 + np.abs(v).max())
    )


@pytest.mark.parametrize(("name", "offset"), CASES)
def test_task_jacobian_by_finite_differences(name, offset) -> None:
    """J_p columns are central differences of p(q) along each joint.

    h = 1e-5: truncation h^2/6 |p'''| <= 2e-11 |p|, round-off eps |p| / h ~ 1e-11 |p|; |p| < 2 m,
    so 1e-8 is a safe bound that a wrong column (error of order 0.01 m/rad and up) cannot meet.
    """
    r, ref = robot(name, offset), fresh(name, offset)
    rng = np.random.default_rng(29)
    h = 1e-5
    for _ in range(10):
        q = configuration(ref.model, rng.uniform(-3, 3, r.dof))
        _, J = r.plant.task_kinematics(q)
        for i in range(r.dof):
            e = np.zeros(r.dof)
            e[i] = h
            fd = (
                ref.point(pin.integrate(ref.model, q, e))[0]
                - ref.point(pin.integrate(ref.model, q, -e))[0]
            ) / (2 * h)
            np.testing.assert_allclose(J[:, i], fd[ref.axes], rtol=0, atol=1e-8)


@pytest.mark.parametrize(("name", "offset"), CASES)
@HYP
@given(state=STATES, zetas=ZETAS)
def test_estimated_jacobian(name, offset, state, zetas) -> None:
    r, ref = robot(name, offset), fresh(name, offset)
    n, m1 = r.dof, r.kinematic.size
    q, v = configuration(ref.model, state[0, :n]), state[1, :n]
    _, J_ref = ref.point(q)
    J_hat_true = r.kinematic.jacobian(q, r.kinematic.zeta_true)
    np.testing.assert_allclose(J_hat_true, J_ref[ref.axes], rtol=0, atol=1e-12)
    zeta = zetas[0, :m1]
    J_hat = r.kinematic.jacobian(q, zeta)
    assert J_hat.shape == (len(ref.axes), n)  # m task axes by n joints (m <= n)
    np.testing.assert_allclose(
        J_hat @ v, r.kinematic.regressor(q, v) @ zeta, rtol=0, atol=1e-12 * (1 + np.abs(v).max())
    )
    # linear in zeta
    zeta2 = zetas[1, :m1]
    np.testing.assert_allclose(
        r.kinematic.jacobian(q, zeta + 2 * zeta2),
        J_hat + 2 * r.kinematic.jacobian(q, zeta2),
        rtol=0,
        atol=1e-12,
    )


@pytest.mark.parametrize(("name", "offset"), CASES)
@HYP
@given(state=STATES, zetas=ZETAS)
def test_jacobian_rate_by_finite_differences(name, offset, state, zetas) -> None:
    """d/dt J-hat(q(t), zeta(t)) with q(t) = q (+) t qdot, zeta(t) = zeta + t zeta_rate.

    Central difference with h = 1e-5: truncation h^2/6 |J'''| <= 2e-11 (|qdot| + |zeta_rate|)^3
    |J| ~ 1e-9 for |qdot| <= 3, round-off eps |J| / h ~ 1e-11; tolerance 1e-7 (1 + |J|).
    """
    r, ref = robot(name, offset), fresh(name, offset)
    n, m1 = r.dof, r.kinematic.size
    q, v = configuration(ref.model, state[0, :n]), state[1, :n]
    zeta = r.kinematic.zeta_true + zetas[0, :m1]
    zeta_rate = zetas[1, :m1]
    J, J_rate = r.kinematic.jacobian_and_rate(q, v, zeta, zeta_rate)
    np.testing.assert_allclose(J, r.kinematic.jacobian(q, zeta), rtol=0, atol=1e-14)
    h = 1e-5

    def at(t):
        return r.kinematic.jacobian(r.plant.integrate(q, t * v), zeta + t * zeta_rate)

    fd = (at(h) - at(-h)) / (2 * h)
    np.testing.assert_allclose(J_rate, fd, rtol=0, atol=1e-7 * (1 + np.abs(J).max()))


@pytest.mark.parametrize(("name", "offset"), CASES)
def test_true_jacobian_rate_matches_pinocchio(name, offset) -> None:
    """With zeta = zeta_true and zeta_rate = 0 the rate is Pinocchio's dJ/dt (LWA, linear part,
    as a point velocity derivative: d/dt (J_lin - [r]x J_ang))."""
    r, ref = robot(name, offset), fresh(name, offset)
    rng = np.random.default_rng(31)
    h = 1e-5
    for _ in range(10):
        q = configuration(ref.model, rng.uniform(-3, 3, r.dof))
        v = rng.uniform(-2, 2, r.dof)
        _, rate = r.kinematic.jacobian_and_rate(
            q, v, r.kinematic.zeta_true, np.zeros(r.kinematic.size)
        )
        fd = (
            ref.point(pin.integrate(ref.model, q, h * v))[1]
            - ref.point(pin.integrate(ref.model, q, -h * v))[1]
        ) / (2 * h)
        np.testing.assert_allclose(rate, fd[ref.axes], rtol=0, atol=1e-7)


# --------------------------------------------------------------------------------------
# The planar arm
# --------------------------------------------------------------------------------------

L1, L2 = 0.85, 1.3


def planar_closed_form(q, l2=L2):
    c1, s1 = math.cos(q[0]), math.sin(q[0])
    c12, s12 = math.cos(q[0] + q[1]), math.sin(q[0] + q[1])
    p = np.array([L1 * c1 + l2 * c12, L1 * s1 + l2 * s12])
    J = np.array([[-L1 * s1 - l2 * s12, -l2 * s12], [L1 * c1 + l2 * c12, l2 * c12]])
    return p, J


def test_planar_kinematic_parameters() -> None:
    r = robot("planar_2dof")
    np.testing.assert_array_equal(r.kinematic.zeta_true, [L1, L2])
    assert r.kinematic.names == ("joint2.x", "task.x")
    assert r.task_axes == "xy"


@HYP
@given(state=STATES)
def test_planar_closed_form_kinematics(state) -> None:
    r = robot("planar_2dof")
    q, v = state[0, :2], state[1, :2]
    p, J = planar_closed_form(q)
    position, jacobian = r.plant.task_kinematics(q)
    np.testing.assert_allclose(position, p, rtol=0, atol=1e-12)
    np.testing.assert_allclose(jacobian, J, rtol=0, atol=1e-12)
    c1, s1 = math.cos(q[0]), math.sin(q[0])
    c12, s12 = math.cos(q[0] + q[1]), math.sin(q[0] + q[1])
    W = np.array(
        [[-s1 * v[0], -s12 * (v[0] + v[1])], [c1 * v[0], c12 * (v[0] + v[1])]]
    )  # d/dt of p = l1 (c1, s1) + l2 (c12, s12), columns for l1 and l2
    np.testing.assert_allclose(r.kinematic.regressor(q, v), W, rtol=0, atol=1e-12)


def test_task_positions_of_many_configurations_match_the_closed_form() -> None:
    r = robot("planar_2dof")
    qs = np.random.default_rng(5).uniform(-3, 3, (6, 2))
    out = np.full((6, 2), np.nan)
    r.plant.task_positions(qs, out)
    for q, position in zip(qs, out, strict=True):
        np.testing.assert_allclose(position, planar_closed_form(q)[0], rtol=0, atol=1e-12)
        np.testing.assert_array_equal(position, r.plant.task_position(q))  # the same calls


def test_planar_task_offset_option() -> None:
    base = robot("planar_2dof")
    shifted = load_robot(ROBOTS_DIR / "planar_2dof.yaml", task_offset=(0.1, 0.0, 0.0))
    np.testing.assert_allclose(shifted.kinematic.zeta_true, [L1, L2 + 0.1], rtol=0, atol=1e-15)
    assert shifted.kinematic.names == base.kinematic.names
    rng = np.random.default_rng(37)
    for _ in range(20):
        q, v = rng.uniform(-3, 3, 2), rng.uniform(-3, 3, 2)
        np.testing.assert_array_equal(
            shifted.kinematic.regressor(q, v), base.kinematic.regressor(q, v)
        )
        p, J = planar_closed_form(q, l2=L2 + 0.1)
        position, jacobian = shifted.plant.task_kinematics(q)
        np.testing.assert_allclose(position, p, rtol=0, atol=1e-12)
        np.testing.assert_allclose(jacobian, J, rtol=0, atol=1e-12)
    # the dynamics do not depend on where the task point is
    q, v, vr, a = rng.uniform(-3, 3, (4, 2))
    np.testing.assert_array_equal(
        shifted.dynamic.regressor(q, v, vr, a), base.dynamic.regressor(q, v, vr, a)
    )
    np.testing.assert_array_equal(shifted.dynamic.zeta_true, base.dynamic.zeta_true)


@pytest.mark.parametrize("axes", ["xz", "yz"])
def test_planar_other_task_axes_select_rows(axes: str) -> None:
    r = load_robot(ROBOTS_DIR / "planar_2dof.yaml", task_axes=axes)
    rows = ["xyz".index(c) for c in axes]
    assert r.task_axes == axes
    rng = np.random.default_rng(41)
    for _ in range(10):
        q, v = rng.uniform(-3, 3, 2), rng.uniform(-3, 3, 2)
        p3 = np.append(planar_closed_form(q)[0], 0.0)
        J3 = np.vstack([planar_closed_form(q)[1], np.zeros(2)])
        position, jacobian = r.plant.task_kinematics(q)
        np.testing.assert_allclose(position, p3[rows], rtol=0, atol=1e-12)
        np.testing.assert_allclose(jacobian, J3[rows], rtol=0, atol=1e-12)
        np.testing.assert_allclose(
            r.kinematic.regressor(q, v) @ r.kinematic.zeta_true, J3[rows] @ v, rtol=0, atol=1e-12
        )


# --------------------------------------------------------------------------------------
# ICL identity on an integrated trajectory
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_icl_identity_on_integrated_trajectory(name: str) -> None:
    """p(t) - p(t0) = (int_t0^t W_j(q, qdot) ds) zeta_j along a simulated motion."""
    r, ref = robot(name), fresh(name)
    n, m, m1 = r.dof, len(ref.axes), r.kinematic.size
    assert r.plant.nq == n  # the robots/ arms have revolute joints only
    M0 = r.plant.mass_matrix(r.plant.neutral())
    stiffness = 20.0 * np.diag(M0)
    damping = 4.0 * np.diag(M0)
    q0 = np.linspace(0.3, -0.6, n)
    amplitude = np.linspace(0.8, 0.5, n)
    omega = np.linspace(1.7, 2.9, n)

    def rhs(t, x):
        q, v = x[:n], x[n : 2 * n]
        target = q0 + amplitude * np.sin(omega * t)
        tau = r.plant.gravity_torque(q) + stiffness * (target - q) - damping * v
        a = r.plant.forward_dynamics(q, v, tau)
        return np.concatenate([v, a, r.kinematic.regressor(q, v).ravel()])

    x0 = np.concatenate([q0, np.zeros(n), np.zeros(m * m1)])
    times = np.linspace(0.0, 2.0, 21)
    sol = solve_ivp(rhs, (0.0, 2.0), x0, method="DOP853", rtol=1e-10, atol=1e-12, t_eval=times)
    assert sol.success, sol.message
    p0 = ref.point(q0)[0][ref.axes]
    travel = 0.0
    for k in range(times.size):
        q = sol.y[:n, k]
        Y = sol.y[2 * n :, k].reshape(m, m1)
        dp = ref.point(q)[0][ref.axes] - p0
        travel = max(travel, np.abs(dp).max())
        np.testing.assert_allclose(Y @ r.kinematic.zeta_true, dp, rtol=0, atol=1e-8)
    assert travel > 0.05, "the trajectory must actually move the task point"
