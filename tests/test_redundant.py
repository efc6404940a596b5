"""Redundant arms (n joints > m task axes): the right inverse, the null-space term, the regressors
of n joints, and the controller step (issue 17).

Random serial chains are built in code (Pinocchio models with random joint axes, offsets and
inertias) and checked against Pinocchio's frame Jacobian and RNEA, finite differences and the
algebraic identities of the law: J J# = I, J-hat (I - J# J-hat) nu = 0.
"""

from __future__ import annotations

import dataclasses
import functools
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize

from safesync.assembly.assembly import (
    assemble,
    build_control_loop,
    build_controller,
    build_experiment_robot,
    initial_plant_state,
)
from safesync.control.damped_inverse import robust_inverse
from safesync.control.null_space import (
    add_null_space_term,
    jacobian_partials,
    manipulability_gradient,
)
from safesync.control.step_kernel import StepStructure
from safesync.control.synchronization_controller import Measurement
from safesync.exceptions import InputError
from safesync.model.kernels import SCRATCH_ROWS, chain_rotations
from safesync.model.pinocchio_loading import LoadedModel
from safesync.model.plant import RigidBodyPlant
from safesync.model.robot_model import RobotModel, load_robot
from safesync.settings import InverseConfig, load_experiment
from safesync.simulation import initial_conditions
from safesync.simulation.closed_loop import run_closed_loop, simulate

EXACT = InverseConfig(method="exact")
JOINT_AXES = (pin.JointModelRX, pin.JointModelRY, pin.JointModelRZ)


def random_chain(rng: np.random.Generator, joints: int) -> pin.Model:
    """A serial chain of ``joints`` revolute joints with random axes, offsets and inertias."""
    model = pin.Model()
    parent = 0
    for j in range(joints):
        axis = JOINT_AXES[int(rng.integers(3))]()
        placement = pin.SE3(
            pin.rpy.rpyToMatrix(*rng.uniform(-0.5, 0.5, 3)),
            rng.uniform(-0.3, 0.3, 3) if j else np.zeros(3),
        )
        parent = model.addJoint(parent, axis, placement, f"joint{j}")
        inertia = pin.Inertia(
            float(rng.uniform(0.5, 3.0)),
            rng.uniform(-0.1, 0.1, 3),
            np.diag(rng.uniform(0.03, 0.05, 3)),  # I1 + I2 >= I3
        )
        model.appendBodyToJoint(parent, inertia, pin.SE3.Identity())
        model.addBodyFrame(f"link{j}", parent, pin.SE3.Identity(), 0)
    model.lowerPositionLimit[:] = -np.pi
    model.upperPositionLimit[:] = np.pi
    return model


@functools.cache
def chain_robot(seed: int, joints: int) -> RobotModel:
    rng = np.random.default_rng(seed)
    model = random_chain(rng, joints)
    return load_robot(
        model, task_frame=f"link{joints - 1}", task_offset=rng.uniform(-0.2, 0.2, 3),
        task_axes="xyz", gravity=(0.0, 0.0, -9.81),
    )  # fmt: skip


CHAINS = st.tuples(st.integers(0, 10_000), st.integers(4, 7))
SETTINGS = settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def state(robot: RobotModel, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed + 1)
    model = robot.plant.model
    q = pin.integrate(model, pin.neutral(model), rng.uniform(-2, 2, robot.dof))
    qdot = rng.uniform(-1.0, 1.0, robot.dof)
    zeta = robot.kinematic.zeta_true * (1.0 + rng.uniform(-0.3, 0.3, robot.kinematic.size))
    return q, qdot, zeta


@SETTINGS
@given(chain=CHAINS)
def test_regressors_of_n_joints_match_pinocchio(chain) -> None:
    """J q-dot = W_j zeta_j (Pinocchio's frame Jacobian) and W_y zeta_y = RNEA, for n > m."""
    seed, joints = chain
    robot = chain_robot(seed, joints)
    assert robot.dof == joints > robot.task_dimension == 3
    q, qdot, _ = state(robot, seed)
    rng = np.random.default_rng(seed + 2)
    jacobian = robot.plant.task_kinematics(q).jacobian
    assert jacobian.shape == (3, joints)
    W_j = robot.kinematic.regressor(q, qdot)
    np.testing.assert_allclose(W_j @ robot.kinematic.zeta_true, jacobian @ qdot, atol=1e-12)
    np.testing.assert_allclose(
        robot.kinematic.jacobian(q, robot.kinematic.zeta_true), jacobian, atol=1e-12
    )
    qddot = rng.uniform(-2.0, 2.0, joints)
    W_y = robot.dynamic.regressor(q, qdot, qdot, qddot)
    assert W_y.shape == (joints, robot.dynamic.size)
    torque = pin.rnea(robot.plant.model, robot.plant.data, q, qdot, qddot)
    np.testing.assert_allclose(W_y @ robot.dynamic.zeta_true, torque, atol=1e-9, rtol=1e-9)


@SETTINGS
@given(chain=CHAINS)
def test_right_inverse_and_null_space_term(chain) -> None:
    """J-hat J# = I, J-hat (I - J# J-hat) nu = 0 and its rate = 0, to rounding."""
    seed, joints = chain
    robot = chain_robot(seed, joints)
    q, qdot, zeta = state(robot, seed)
    zeta_rate = np.random.default_rng(seed + 3).uniform(-0.1, 0.1, zeta.size)
    J, J_rate = robot.kinematic.jacobian_and_rate(q, qdot, zeta, zeta_rate)
    assume(np.linalg.svd(J, compute_uv=False)[-1] > 0.05)
    result = robust_inverse(J, J_rate, EXACT)
    np.testing.assert_allclose(J @ result.inverse, np.eye(3), atol=1e-10)
    np.testing.assert_allclose(result.inverse, np.linalg.pinv(J), atol=1e-9)
    np.testing.assert_allclose(result.sigma_min, np.linalg.svd(J, compute_uv=False)[-1])

    def inverse_at(t):  # J# along q(t) = q + t qdot, zeta(t) = zeta + t zeta_rate
        qt = pin.integrate(robot.plant.model, q, t * qdot)
        return np.linalg.pinv(robot.kinematic.jacobian(qt, zeta + t * zeta_rate))

    h = 1e-6
    numeric = (inverse_at(h) - inverse_at(-h)) / (2 * h)
    np.testing.assert_allclose(result.rate, numeric, atol=1e-5 * max(1.0, np.abs(numeric).max()))

    rng = np.random.default_rng(seed + 4)
    nu, nu_rate = rng.uniform(-1, 1, joints), rng.uniform(-1, 1, joints)
    u = rng.uniform(-1, 1, 3)
    qdot_r = result.inverse @ u
    qddot_r = np.zeros(joints)
    task_before = J @ qdot_r
    add_null_space_term(J, J_rate, result.inverse, result.rate, nu, nu_rate, qdot_r, qddot_r, True)
    np.testing.assert_allclose(J @ qdot_r, task_before, atol=1e-12 * max(1.0, np.abs(nu).max()))
    assert np.linalg.norm(qdot_r - result.inverse @ u) > 1e-3  # the term did move the joints
    # d/dt (J P nu) = Jdot P nu + J (Pdot nu + P nudot) = 0: the task acceleration is unchanged
    P_nu = qdot_r - result.inverse @ u
    np.testing.assert_allclose(J_rate @ P_nu + J @ qddot_r, 0.0, atol=1e-9)


def test_damped_right_inverse_matches_the_square_formula_and_stays_bounded() -> None:
    """The damped right inverse J^T (J J^T + lambda^2 I)^{-1} equals (J^T J + lambda^2)^{-1} J^T,
    and its norm stays <= 1 / (2 lambda) at a singular J-hat."""
    robot = chain_robot(7, 6)
    q, qdot, zeta = state(robot, 7)
    J, J_rate = robot.kinematic.jacobian_and_rate(q, qdot, zeta, np.zeros(zeta.size))
    sigma = np.linalg.svd(J, compute_uv=False)
    config = InverseConfig(method="damped", damping=0.05, threshold=2.0 * sigma[-1])
    result = robust_inverse(J, J_rate, config)
    lam2 = result.damping_squared
    assert lam2 > 0.0
    np.testing.assert_allclose(
        result.inverse, np.linalg.solve(J.T @ J + lam2 * np.eye(6), J.T), atol=1e-10
    )
    singular = J.copy()
    singular[2] = singular[1]
    damped = robust_inverse(singular, J_rate, InverseConfig(damping=0.05, threshold=0.1))
    assert damped.sigma_min < 1e-7
    assert np.linalg.norm(damped.inverse, 2) <= 1.0 / (2 * 0.05) + 1e-9


def test_robust_inverse_refuses_a_tall_jacobian() -> None:
    with pytest.raises(InputError, match=r"n >= m"):
        robust_inverse(np.ones((3, 2)), np.ones((3, 2)), EXACT)


def test_manipulability_gradient_by_finite_differences() -> None:
    """nu = k grad sqrt(det(J-hat J-hat^T)) against central differences of w(q)."""
    robot = chain_robot(11, 6)
    q, _, zeta = state(robot, 11)
    s = StepStructure.from_regressors(robot.kinematic, robot.dynamic)
    n = robot.dof

    def chain_at(qq):
        R, z = np.empty((n, 3, 3)), np.empty((n, 3))
        chain_rotations(qq, s.idx_q, s.continuous, s.parent, s.fixed_rotation, s.axis, R, z)
        return R, z

    R, z = chain_at(q)
    partials = np.empty((n, 3, n))
    jacobian_partials(R, z, zeta, s, partials, np.empty((SCRATCH_ROWS, 3)))
    J = robot.kinematic.jacobian(q, zeta)
    nu, nu_rate = np.empty(n), np.empty(n)
    manipulability_gradient(J, partials, 2.0, nu, nu_rate)

    def w(qq):
        Jq = robot.kinematic.jacobian(qq, zeta)
        return np.sqrt(np.linalg.det(Jq @ Jq.T))

    h = 1e-6
    model = robot.plant.model
    numeric = np.array(
        [
            (w(pin.integrate(model, q, h * e)) - w(pin.integrate(model, q, -h * e))) / (2 * h)
            for e in np.eye(n)
        ]
    )
    np.testing.assert_allclose(nu, 2.0 * numeric, atol=1e-7)
    np.testing.assert_array_equal(nu_rate, 0.0)


# ------------------------------------------------------------------ closed loop, every joint

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


@functools.cache
def closed_loop(config: str, *overrides: str):
    """A short run of a shipped redundant config through the loop ``safesync run`` builds (the
    URDF effort limits applied), cached: the results are read-only."""
    cfg = load_experiment(CONFIGS / config, ["simulation.duration=1.5", *overrides])
    parts = assemble(cfg)
    loop = build_control_loop(cfg, parts)
    result = run_closed_loop(
        parts.robot.plant, loop, parts.human, parts.initial_state, parts.simulation
    )
    return cfg, parts, result


@pytest.mark.parametrize(
    ("config", "joints"), [("panda_7dof.yaml", 7), ("ur5_6dof.yaml", 6)]
)
def test_closed_loop_on_every_joint_keeps_every_bound(config, joints) -> None:
    """All joints active: the run completes, |e_pT| < k_m (the barrier), every joint inside its
    position and velocity limits, |tau| within the effort limits, and the current error
    |e_p| < k_m. (With one scalar k_r, bounded by the Panda's joint-7 inertia of 0.0065 kg m^2,
    the Panda's e_p left k_m on z, 1.05 k_m at 1.5 s; the designed per-joint K_r keeps it
    inside: docs/theory.md, "Sampled data with n joints".)"""
    cfg, parts, result = closed_loop(config)
    robot = parts.robot
    assert robot.dof == joints and robot.task_dimension == 3
    assert cfg.controller.null_space.objective == "posture"
    assert result.completed, result.fault
    s = result.series
    k_m = np.array(cfg.bounds.k_m)
    assert np.all(np.abs(s["e_pT"]) < k_m)
    assert np.all(np.abs(s["e_p"]) < k_m)
    lower, upper = robot.joint_position_limits()
    angles = np.array([robot.joint_angles(q) for q in s["q"]])
    assert np.all(angles > lower) and np.all(angles < upper)
    model = robot.plant.model
    assert np.all(np.abs(s["qdot"]) < model.velocityLimit)
    assert np.all(np.abs(s["tau"]) <= model.effortLimit + 1e-9)


def test_null_space_term_changes_the_joints_not_the_task() -> None:
    """One controller step of the UR5 without and with the posture objective (home 0.3 rad from
    q on every joint): the same task velocity J-hat qdot_r to rounding, other joint velocities."""
    _, parts, _ = closed_loop("ur5_6dof.yaml")
    robot = parts.robot
    q = parts.initial_state.q
    home = robot.plant.integrate(q, np.full(robot.dof, -0.3))
    measurement = Measurement(
        0.01, q, np.full(robot.dof, 0.05), robot.plant.task_position(q), parts.human.sample(0.0)
    )
    steps = {}
    for objective in ("none", "posture"):
        base = parts.config
        null_space = dataclasses.replace(base.controller.null_space, objective=objective)
        config = dataclasses.replace(
            base, controller=dataclasses.replace(base.controller, null_space=null_space)
        )
        controller = build_controller(config, robot, home)
        steps[objective] = controller.compute(measurement).diagnostics
        zeta = controller.state.zeta_j
    J = robot.kinematic.jacobian(q, zeta)
    none, posture = steps["none"], steps["posture"]
    assert none.damping_squared == 0.0  # the exact right inverse: J-hat P = 0
    np.testing.assert_allclose(J @ posture.qdot_r, J @ none.qdot_r, atol=1e-12)
    assert np.linalg.norm(posture.qdot_r - none.qdot_r) > 0.05


def test_square_arm_ignores_the_objective() -> None:
    """n = m: the null space is empty; a posture objective leaves the step bit for bit."""
    cfg = load_experiment(CONFIGS / "ur5_3dof.yaml", ["simulation.duration=0.2"])
    posture = load_experiment(
        CONFIGS / "ur5_3dof.yaml",
        ["simulation.duration=0.2", "controller.null_space.objective=posture"],
    )
    series = []
    for config in (cfg, posture):
        parts = assemble(config)
        result = simulate(parts.robot.plant, parts.controller, parts.human, parts.delayed_human,
                          parts.initial_state, parts.simulation)  # fmt: skip
        series.append(result.series)
    for name in ("tau", "q", "zeta_j", "zeta_y"):
        np.testing.assert_array_equal(series[0][name], series[1][name])


def test_posture_of_the_wrong_length_is_refused() -> None:
    _, parts, _ = closed_loop("ur5_6dof.yaml")
    base = parts.config
    null_space = dataclasses.replace(base.controller.null_space, posture=(0.1, 0.2))
    config = dataclasses.replace(
        base, controller=dataclasses.replace(base.controller, null_space=null_space)
    )
    with pytest.raises(InputError, match=r"controller.null_space.posture: expected 6 finite"):
        build_controller(config, parts.robot, parts.initial_state.q)


# ------------------------------------------------------------------ the ICL rate in J-hat's rate


def _rates_with_a_stack(config: str, *overrides: str):
    """One step's zeta_j' with an empty stack (the gradient term alone) and with a stack S, b
    written into the state (the ICL term stiff: dt k Gamma1 lambda_max(S) >> 1)."""
    _, parts, _ = closed_loop(config, *overrides)
    robot, q = parts.robot, parts.initial_state.q
    controller = build_controller(parts.config, robot, q)
    measurement = Measurement(
        0.01, q, np.full(robot.dof, 0.05), robot.plant.task_position(q) + 0.003,
        parts.human.sample(0.0),
    )  # fmt: skip
    gradient_only = controller.compute(measurement).diagnostics.zeta_j_rate.copy()
    rng = np.random.default_rng(5)
    Y = rng.standard_normal((3 * robot.kinematic.size, robot.kinematic.size))
    S, b = Y.T @ Y, Y.T @ rng.standard_normal(Y.shape[0])
    controller.state.information_matrix[:] = S
    controller.state.information_vector[:] = b
    with_stack = controller.compute(measurement).diagnostics.zeta_j_rate.copy()
    settings_ = controller.step_settings
    gamma, k, dt = settings_.gamma_kinematic, settings_.k_icl, settings_.period_s
    law = gradient_only + gamma * k * (b - S @ controller.state.zeta_j)  # eq. (ICLUpdateLaw)
    stiffness = dt * k * np.linalg.eigvalsh(gamma[:, None] * S).max()
    return with_stack, law, np.eye(S.shape[0]) + dt * k * gamma[:, None] * S, stiffness


def test_a_redundant_step_takes_the_semi_implicit_rate_and_a_square_one_the_law() -> None:
    """J-hat's rate in qddot_r: for n > m along the motion of zeta_j the semi-implicit step
    makes, (I + dt k Gamma1 S)^-1 zeta_j' (the Bravo 7's 9.4x wrist spike came from the law's
    zeta_j', 8 times that motion when its stack first became full rank); for m = n the law's
    zeta_j' itself (the paper's; the shipped square results unchanged)."""
    rate, law, shrink, stiffness = _rates_with_a_stack("ur5_6dof.yaml")
    assert stiffness > 10.0  # the two differ
    np.testing.assert_allclose(shrink @ rate, law, rtol=1e-9, atol=1e-12)
    assert np.linalg.norm(rate) < 0.5 * np.linalg.norm(law)
    rate, law, _, stiffness = _rates_with_a_stack("ur5_3dof.yaml", "controller.k_icl=1e5")
    assert stiffness > 10.0
    np.testing.assert_allclose(rate, law, rtol=1e-12, atol=1e-12)


FIRST_TRY = Path(__file__).resolve().parent / "data" / "first_try"


def test_bravo7_first_try_keeps_every_joint_inside_its_speed_limit() -> None:
    """`safesync init bravo7_no_ee` (no flags; written for 2 s, for which the design gives
    k = 4.5e10): with the law's zeta_j' in J-hat's rate the run left its bound at 0.44 s, the
    wrist at 29 times its velocity limit; with the step's own rate it completes with every joint
    below a third of its limit and every bound kept."""
    cfg = load_experiment(FIRST_TRY / "bravo7_no_ee_init.yaml")
    parts = assemble(cfg)
    loop = build_control_loop(cfg, parts)
    result = run_closed_loop(
        parts.robot.plant, loop, parts.human, parts.initial_state, parts.simulation
    )
    assert result.completed, result.fault
    s = result.series
    assert np.all(np.abs(s["e_p"]) < np.array(cfg.bounds.k_m))
    speed = np.abs(s["qdot"]) / parts.robot.plant.model.velocityLimit
    assert speed.max() < 0.5


# ------------------------------------------------------- the start nearest initial.ik_seed


def _local_solve(plant: RigidBodyPlant, target: np.ndarray, seed_q: np.ndarray):
    """The plain local solve from the seed (damped Newton), its angles taken near the seed."""
    q, converged = initial_conditions._newton(plant, target, seed_q)
    return initial_conditions.representative_near(plant.model, q, seed_q), converged


def chain_plant(seed: int, joints: int) -> RigidBodyPlant:
    """The kinematics of :func:`random_chain` with a task point off its last link, without the
    regressors :func:`chain_robot` builds (1-3 s a chain)."""
    rng = np.random.default_rng(seed)
    model = random_chain(rng, joints)
    offset = pin.SE3(np.eye(3), rng.uniform(-0.2, 0.2, 3))
    frame = model.addFrame(pin.Frame("tip", joints, 0, offset, pin.FrameType.OP_FRAME))
    zeros = np.zeros(joints)
    names = tuple(f"link{j}" for j in range(joints))
    return RigidBodyPlant(LoadedModel(model, "", frame, "tip", (0, 1, 2), zeros, zeros, 0.0, names))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    chain=CHAINS,
    angles_seed=st.integers(0, 10_000),
    spread=st.floats(0.02, 0.4),
)
def test_nearest_start_is_no_farther_from_the_seed_than_the_local_solve(
    chain, angles_seed, spread
) -> None:
    """Random redundant chains, a solution q*, a seed near it: ``nearest`` returns q with
    p(q) = p(q*) to 1e-9 m inside the limits, no farther from the seed than the local solve
    from the seed, at a point where the self-motion no longer approaches the seed
    ((I - J^+ J)(q_seed - q) = 0) and no farther than SLSQP's constrained minimum of
    ||q - q_seed|| started from the local solve (an independent optimizer)."""
    seed, joints = chain
    plant = chain_plant(seed, joints)
    model = plant.model
    rng = np.random.default_rng(angles_seed)
    solution = rng.uniform(-2.0, 2.0, joints)
    target = plant.task_position(solution)
    seed_q = solution + spread * rng.uniform(-1.0, 1.0, joints)
    local, converged = _local_solve(plant, target, seed_q)
    assume(converged and not np.any(initial_conditions.limit_excess(model, local) > 0))
    q = initial_conditions.solve_initial_configuration(plant, target, "nearest", seed_q, attempts=8)
    assert np.linalg.norm(plant.task_position(q) - target) < 1e-9
    assert not np.any(initial_conditions.limit_excess(model, q) > 0)
    distance = initial_conditions.joint_distance(model, seed_q, q)
    assert distance <= initial_conditions.joint_distance(model, seed_q, local) + 1e-12
    jacobian = plant.task_kinematics(q).jacobian
    toward = seed_q - q
    tangent = toward - np.linalg.pinv(jacobian) @ (jacobian @ toward)
    assert np.linalg.norm(tangent) < 1e-6
    fit = minimize(
        lambda x: float(np.sum((x - seed_q) ** 2)),
        local,
        jac=lambda x: 2.0 * (x - seed_q),
        constraints=[{"type": "eq", "fun": lambda x: plant.task_position(x) - target}],
        method="SLSQP",
        options={"ftol": 1e-14, "maxiter": 200},
    )
    if fit.success and np.linalg.norm(plant.task_position(fit.x) - target) < 1e-9:
        assert distance <= float(np.linalg.norm(fit.x - seed_q)) + 1e-7


@pytest.mark.parametrize("config", ["ur5_6dof.yaml", "panda_7dof.yaml"])
def test_shipped_redundant_start_is_on_the_seed_branch(config) -> None:
    """The shipped ``ik_seed`` (the path's own IK, whose FK is 11.9 mm from initial.p): the start
    is within 0.04 rad of it. (The UR5's joint 1 at 5.39 rad, inside its +-2 pi limits, was
    wrapped to -0.89 rad, and a random solution 2.8 rad away on joint 1 was taken instead.)"""
    cfg = load_experiment(CONFIGS / config)
    robot = build_experiment_robot(cfg)
    model = robot.plant.model
    seed_q = pin.integrate(model, pin.neutral(model), np.array(cfg.initial.ik_seed))
    q0 = initial_plant_state(cfg, robot).q
    target = np.array(cfg.initial.p)
    local, converged = _local_solve(robot.plant, target, seed_q)
    assert converged
    distance = initial_conditions.joint_distance(model, seed_q, q0)
    assert distance <= initial_conditions.joint_distance(model, seed_q, local) + 1e-12
    assert distance < 0.04
