"""Named identities of a robot model, checked on seeded random states (for `safesync inspect`).

Each check evaluates one identity that the plant and the structural regressors must satisfy on
``samples`` random states drawn by :func:`sample_states` and returns the *worst* residual over the
samples. Residuals are dimensionless: relative to the magnitude of the quantities compared
(see :func:`_relative`), except where noted. The tolerance of every check is in
:data:`TOLERANCES` (read at call time, so tests may tighten one to force a failure):

``mass_matrix_spd``
    M(q) from the plant is symmetric positive definite. Residual = max(0, -lambda_min(M)) /
    ||M|| plus the symmetry error ||M - M^T|| / ||M|| of the mass matrix rebuilt column by column
    from the plant's inverse dynamics (``M e_i = ID(q, 0, e_i) - ID(q, 0, 0)``, so the check does
    not just see ``plant.mass_matrix``'s own symmetrization) plus its mismatch with
    ``plant.mass_matrix``. Passes only if lambda_min > 0 on every sample as well.
``skew_Mdot_minus_2C``
    x^T (Mdot - 2 C(q, qdot)) x = 0 (Property 2 of the paper), Mdot by central finite differences
    of ``plant.mass_matrix`` along qdot (step :data:`FD_STEP`, on the configuration manifold).
    Residual = |x^T (Mdot - 2C) x| / (||x||^2 (||Mdot|| + 2 ||C|| + ||M|| ||qdot||)); the last
    term (the natural size of Mdot) keeps states where Mdot and C nearly vanish (e.g. a straight
    planar arm) from dividing finite-difference round-off by almost zero.
``christoffel_symmetry``
    C(q, v) w = C(q, w) v for the Christoffel-consistent C of the plant, relative to
    ||C(q, v) w|| + ||C(q, w) v|| + ||M|| ||v|| ||w||.
``dynamic_regressor``
    W_y(q, qdot, qdot_r, qddot_r) zeta_y = M qddot_r + C(q, qdot) qdot_r + f(qdot) + G(q),
    right-hand side from the plant, relative to the sum of the magnitudes of its four terms.
``kinematic_regressor``
    W_j(q, qdot) zeta_j = J_p(q) qdot (Property 3), J_p from the plant, relative to
    ||J_p qdot|| + ||J_p|| ||qdot|| (near-singular states have a small J_p qdot).
``jacobian_estimate``
    J-hat(q, zeta_j) = J_p(q) at the true zeta_j.
``jacobian_rate``
    The analytic d/dt J-hat(q, zeta) along (qdot, zeta_rate) equals the central finite difference
    of J-hat along the same direction (random zeta_rate, so both terms of the rate are checked),
    relative to ||FD|| + ||J-hat|| (||qdot|| + ||zeta_rate|| / ||zeta||).
``forward_dynamics_inverts_rnea``
    forward_dynamics(q, qdot, inverse_dynamics(q, qdot, qddot)) = qddot (friction included).
``base_reproduces_full``
    The full lumped-parameter regressor (every row of ``robot.dynamic.table``) times the true
    lumped values equals W_y zeta_y: the base-parameter reduction loses nothing.

Norms are max-abs norms. Finite-difference checks have looser tolerances (truncation O(h^2)
plus round-off O(eps / h), about 1e-10 relative at h = 1e-5).
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np

from safesync.model.kernels import slotine_li_regressor_kernel
from safesync.model.robot_model import RobotModel

FD_STEP = 1e-5
"""Step [s] of the central finite differences (states are O(1) rad/s)."""

TOLERANCES: dict[str, float] = {
    "mass_matrix_spd": 1e-12,
    "skew_Mdot_minus_2C": 1e-6,
    "christoffel_symmetry": 1e-10,
    "dynamic_regressor": 1e-10,
    "kinematic_regressor": 1e-10,
    "jacobian_estimate": 1e-10,
    "jacobian_rate": 1e-6,
    "forward_dynamics_inverts_rnea": 1e-9,
    "base_reproduces_full": 1e-10,
}
"""Tolerance of each identity on its (dimensionless, relative) worst residual."""

IDENTITY_NAMES: tuple[str, ...] = tuple(TOLERANCES)
"""The identities, in the order :func:`check_identities` reports them."""

_TINY = 1e-300


@dataclasses.dataclass(frozen=True)
class IdentityResult:
    """Outcome of one identity check.

    Attributes:
        name: Name of the identity (a key of :data:`TOLERANCES`).
        worst_residual: Largest residual over the samples (dimensionless, see the module doc);
            NaN if a sample produced a non-finite value.
        tolerance: The tolerance it was compared to.
        passed: ``worst_residual <= tolerance`` (and, for ``mass_matrix_spd``, lambda_min > 0).
    """

    name: str
    worst_residual: float
    tolerance: float
    passed: bool


class SampledStates(NamedTuple):
    """Seeded random states of a robot.

    Attributes:
        q: Configurations in Pinocchio's layout, shape (samples, nq) (joint angles uniform within
            the joint limits intersected with [-pi, pi]; continuous joints store cos, sin).
        v: Joint velocities qdot, shape (samples, n) [rad/s], standard normal.
        vr: Reference velocities qdot_r, shape (samples, n) [rad/s], standard normal.
        ar: Reference accelerations qddot_r, shape (samples, n) [rad/s^2], standard normal.
    """

    q: np.ndarray
    v: np.ndarray
    vr: np.ndarray
    ar: np.ndarray


class ReachableExtent(NamedTuple):
    """The task-space region swept by random configurations.

    Attributes:
        axes: The task axes, e.g. ``"xy"``.
        minimum: Smallest p(q) per task axis, shape (m,) [m].
        maximum: Largest p(q) per task axis, shape (m,) [m].
        min_distance: Smallest 3-D distance of the task point from the first joint's origin [m].
        max_distance: Largest such distance [m].
        samples: Number of configurations used.
        sigma_min_lowest: Smallest sigma_min(J_p) over the configurations [m/rad].
        sigma_min_median: Median sigma_min(J_p) over them [m/rad] (J_p is m x n: for a
            redundant arm the smallest singular value of the wide Jacobian).
    """

    axes: str
    minimum: np.ndarray
    maximum: np.ndarray
    min_distance: float
    max_distance: float
    samples: int
    sigma_min_lowest: float
    sigma_min_median: float


def _joint_angles(robot: RobotModel, count: int, rng: np.random.Generator) -> np.ndarray:
    """Random configurations, angles uniform within [max(lower, -pi), min(upper, pi)]."""
    structure = robot.structure
    model = robot.plant.model
    q = np.zeros((count, structure.nq))
    for i in range(structure.dof):
        k = int(structure.idx_q[i])
        if structure.continuous[i]:
            angle = rng.uniform(-np.pi, np.pi, size=count)
            q[:, k] = np.cos(angle)
            q[:, k + 1] = np.sin(angle)
            continue
        lower = float(model.lowerPositionLimit[k])
        upper = float(model.upperPositionLimit[k])
        lower = max(lower, -np.pi) if np.isfinite(lower) else -np.pi
        upper = min(upper, np.pi) if np.isfinite(upper) else np.pi
        if not upper > lower:
            lower, upper = -np.pi, np.pi
        q[:, k] = rng.uniform(lower, upper, size=count)
    return q


def sample_states(robot: RobotModel, samples: int, seed: int) -> SampledStates:
    """Seeded random states (q, qdot, qdot_r, qddot_r) for the identity checks and the export.

    Args:
        robot: The robot.
        samples: Number of states (> 0).
        seed: Seed of ``numpy.random.default_rng``; the same seed gives the same states.

    Returns:
        The states.
    """
    if samples < 1:
        raise ValueError(f"samples must be >= 1, got {samples}")
    rng = np.random.default_rng(seed)
    q = _joint_angles(robot, samples, rng)
    n = robot.dof
    v, vr, ar = rng.standard_normal((3, samples, n))
    return SampledStates(q=q, v=v, vr=vr, ar=ar)


def reachable_extent(robot: RobotModel, samples: int, seed: int) -> ReachableExtent:
    """Bounding box of p(q) and the range of distances of the task point from the first joint.

    Configurations are drawn as in :func:`sample_states` (within the joint limits), so this is
    an inner estimate of the reachable set that tightens as ``samples`` grows.

    Args:
        robot: The robot.
        samples: Number of random configurations (> 0).
        seed: Random seed.

    Returns:
        The extent.
    """
    if samples < 1:
        raise ValueError(f"samples must be >= 1, got {samples}")
    plant = robot.plant
    qs = _joint_angles(robot, samples, np.random.default_rng(seed))
    origin = np.array(plant.model.jointPlacements[1].translation, dtype=float)
    points = np.array([plant.task_position_3d(q) for q in qs])
    task = points[:, list(plant.task_axes)]
    distance = np.linalg.norm(points - origin, axis=1)
    sigma = np.array(
        [np.linalg.svd(plant.task_kinematics(q).jacobian, compute_uv=False)[-1] for q in qs]
    )
    return ReachableExtent(
        axes=robot.task_axes,
        minimum=task.min(axis=0),
        maximum=task.max(axis=0),
        min_distance=float(distance.min()),
        max_distance=float(distance.max()),
        samples=samples,
        sigma_min_lowest=float(sigma.min()),
        sigma_min_median=float(np.median(sigma)),
    )


def _relative(error: float, scale: float) -> float:
    """error / scale, with 0 / 0 = 0 (both exactly zero: the identity holds exactly)."""
    if error == 0.0:
        return 0.0
    return float(error / max(scale, _TINY))


def _norm(x: np.ndarray) -> float:
    return float(np.max(np.abs(x))) if np.size(x) else 0.0


def _mass_matrix_columns(robot: RobotModel, q: np.ndarray) -> np.ndarray:
    plant = robot.plant
    n = robot.dof
    zero = np.zeros(n)
    bias = plant.inverse_dynamics(q, zero, zero)
    M = np.empty((n, n))
    for i in range(n):
        unit = np.zeros(n)
        unit[i] = 1.0
        M[:, i] = plant.inverse_dynamics(q, zero, unit) - bias
    return M


def _check_mass_matrix_spd(robot, states, rng):
    residuals, definite = [], True
    for q in states.q:
        M = robot.plant.mass_matrix(q)
        M_cols = _mass_matrix_columns(robot, q)
        scale = _norm(M)
        lam_min = float(np.linalg.eigvalsh(M).min())
        definite &= lam_min > 0.0
        residual = (
            max(0.0, -lam_min) / max(scale, _TINY)
            + _relative(_norm(M_cols - M_cols.T), scale)
            + _relative(_norm(M_cols - M), scale)
        )
        residuals.append(residual)
    return residuals, definite


def _check_skew(robot, states, rng):
    plant = robot.plant
    h = FD_STEP
    residuals = []
    for q, v in zip(states.q, states.v, strict=True):
        M_plus = plant.mass_matrix(plant.integrate(q, h * v))
        M_minus = plant.mass_matrix(plant.integrate(q, -h * v))
        Mdot = (M_plus - M_minus) / (2.0 * h)
        C = plant.coriolis_matrix(q, v)
        x = rng.standard_normal(robot.dof)
        error = abs(float(x @ (Mdot - 2.0 * C) @ x))
        magnitude = _norm(Mdot) + 2.0 * _norm(C) + _norm(plant.mass_matrix(q)) * _norm(v)
        scale = float(x @ x) * magnitude
        residuals.append(_relative(error, scale))
    return residuals, True


def _check_christoffel(robot, states, rng):
    plant = robot.plant
    residuals = []
    for q, v, w in zip(states.q, states.v, states.vr, strict=True):
        a = plant.coriolis_matrix(q, v) @ w
        b = plant.coriolis_matrix(q, w) @ v
        natural = _norm(plant.mass_matrix(q)) * _norm(v) * _norm(w)
        residuals.append(_relative(_norm(a - b), _norm(a) + _norm(b) + natural))
    return residuals, True


def _check_dynamic_regressor(robot, states, rng):
    plant, dyn = robot.plant, robot.dynamic
    residuals = []
    for q, v, vr, ar in zip(*states, strict=True):
        terms = (
            plant.mass_matrix(q) @ ar,
            plant.coriolis_matrix(q, v) @ vr,
            plant.friction_torque(v),
            plant.gravity_torque(q),
        )
        lhs = dyn.regressor(q, v, vr, ar) @ dyn.zeta_true
        error = _norm(lhs - sum(terms))
        residuals.append(_relative(error, sum(_norm(t) for t in terms)))
    return residuals, True


def _check_kinematic_regressor(robot, states, rng):
    plant, kin = robot.plant, robot.kinematic
    residuals = []
    for q, v in zip(states.q, states.v, strict=True):
        J = plant.task_kinematics(q).jacobian
        expected = J @ v
        got = kin.regressor(q, v) @ kin.zeta_true
        residuals.append(_relative(_norm(got - expected), _norm(expected) + _norm(J) * _norm(v)))
    return residuals, True


def _check_jacobian_estimate(robot, states, rng):
    plant, kin = robot.plant, robot.kinematic
    residuals = []
    for q in states.q:
        J = plant.task_kinematics(q).jacobian
        J_hat = kin.jacobian(q, kin.zeta_true)
        residuals.append(_relative(_norm(J_hat - J), _norm(J)))
    return residuals, True


def _check_jacobian_rate(robot, states, rng):
    plant, kin = robot.plant, robot.kinematic
    h = FD_STEP
    zeta = kin.zeta_true
    zeta_scale = max(_norm(zeta), 1e-3)
    residuals = []
    for q, v in zip(states.q, states.v, strict=True):
        zeta_rate = rng.standard_normal(kin.size) * zeta_scale
        estimate = kin.jacobian_and_rate(q, v, zeta, zeta_rate)
        plus = kin.jacobian(plant.integrate(q, h * v), zeta + h * zeta_rate)
        minus = kin.jacobian(plant.integrate(q, -h * v), zeta - h * zeta_rate)
        fd = (plus - minus) / (2.0 * h)
        magnitude = _norm(fd) + _norm(estimate.jacobian) * (
            _norm(v) + _norm(zeta_rate) / zeta_scale
        )
        residuals.append(_relative(_norm(estimate.rate - fd), magnitude))
    return residuals, True


def _check_forward_dynamics(robot, states, rng):
    plant = robot.plant
    residuals = []
    for q, v, ar in zip(states.q, states.v, states.ar, strict=True):
        tau = plant.inverse_dynamics(q, v, ar)
        a = plant.forward_dynamics(q, v, tau)
        residuals.append(_relative(_norm(a - ar), _norm(ar)))
    return residuals, True


def _check_base_reproduces_full(robot, states, rng):
    dyn, s = robot.dynamic, robot.structure
    table = dyn.table
    rows = np.ascontiguousarray(table.rows, dtype=np.int64)
    slot_frame = np.array([slot.frame for slot in table.slots], dtype=np.int64)
    slot_component = np.array([slot.component for slot in table.slots], dtype=np.int64)
    slot_joint = np.array([slot.joint for slot in table.slots], dtype=np.int64)
    full = np.empty((s.dof, rows.shape[0]))
    residuals = []
    for q, v, vr, ar in zip(*states, strict=True):
        slotine_li_regressor_kernel(
            np.asarray(q, dtype=float),
            v,
            vr,
            ar,
            False,
            dyn.gravity,
            s.idx_q,
            s.continuous,
            s.parent,
            s.fixed_rotation,
            s.axis,
            s.support,
            slot_frame,
            slot_component,
            slot_joint,
            rows,
            dyn.coulomb_smoothing,
            full,
        )
        expected = full @ table.true_values
        got = dyn.regressor(q, v, vr, ar) @ dyn.zeta_true
        scale = _norm(np.abs(full) @ np.abs(table.true_values))
        residuals.append(_relative(_norm(got - expected), scale))
    return residuals, True


_CHECKS = {
    "mass_matrix_spd": _check_mass_matrix_spd,
    "skew_Mdot_minus_2C": _check_skew,
    "christoffel_symmetry": _check_christoffel,
    "dynamic_regressor": _check_dynamic_regressor,
    "kinematic_regressor": _check_kinematic_regressor,
    "jacobian_estimate": _check_jacobian_estimate,
    "jacobian_rate": _check_jacobian_rate,
    "forward_dynamics_inverts_rnea": _check_forward_dynamics,
    "base_reproduces_full": _check_base_reproduces_full,
}


def check_identities(
    robot: RobotModel, samples: int, seed: int, states: SampledStates | None = None
) -> tuple[IdentityResult, ...]:
    """Runs every identity of :data:`IDENTITY_NAMES` on seeded random states.

    Args:
        robot: The robot.
        samples: Number of random states (> 0).
        seed: Random seed (states from :func:`sample_states`; the random probe vectors of some
            checks come from a generator seeded by ``seed`` too).
        states: Use these states instead of drawing them (must hold ``samples`` states).

    Returns:
        One result per identity, in the order of :data:`IDENTITY_NAMES`.
    """
    if states is None:
        states = sample_states(robot, samples, seed)
    results = []
    for index, name in enumerate(IDENTITY_NAMES):
        rng = np.random.default_rng([seed, index, 1])
        with np.errstate(all="ignore"):
            residuals, condition = _CHECKS[name](robot, states, rng)
        worst = float(np.max(residuals))  # propagates NaN
        tolerance = float(TOLERANCES[name])
        passed = bool(np.isfinite(worst) and worst <= tolerance and condition)
        results.append(
            IdentityResult(name, worst if np.isfinite(worst) else float("nan"), tolerance, passed)
        )
    return tuple(results)
