"""Initial configuration from a task-space start p(0), on a chosen inverse-kinematics branch.

The initial configuration is a property of the plant, so it is solved on the true model
(damped Newton iterations from many seeded starting points). Branches:

* ``elbow_up`` / ``elbow_down``: among the solutions, the one whose elbow (the origin of the last
  joint) is highest / lowest along -gravity;
* ``nearest``: the solution closest to ``ik_seed`` in joint space, ||q - q_seed||_2 over the
  joint angles. It starts with a local solve from the seed (damped Newton). On a redundant arm
  (n joints > m task axes) the solutions form an (n - m)-dimensional self-motion manifold, and
  the Newton point is only near the closest one: it is then slid along the manifold toward the
  seed (steps along (I - J^+ J)(q_seed - q), each projected back onto p(q) = p(0) by Newton,
  kept only when the distance decreases) until (I - J^+ J)(q_seed - q) vanishes, the
  first-order condition of min ||q - q_seed|| subject to p(q) = p(0). The multi-start
  solutions compete too; the nearest inside the limits wins, so the answer is never farther
  from the seed than the local solve's.

Only solutions inside the URDF's joint position limits count. For ``elbow_up`` /
``elbow_down`` every revolute angle is first wrapped to (-pi, pi] and, where that leaves its
limits, shifted by a multiple of 2 pi into them; for ``nearest`` each angle takes the
representative angle + 2 pi k inside its limits that is nearest the seed's angle (a joint with
a range of +-2 pi has two, which are the same pose but not the same joint-space start: the
distance to the limits and the controller's posture differ). Continuous joints, stored as
(cos, sin), need no wrapping. When every solution violates a limit, the error says which joint
and by how much.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin

from safesync.exceptions import InputError
from safesync.model.plant import RigidBodyPlant

BRANCHES = ("elbow_up", "elbow_down", "nearest")


class JointLimits(NamedTuple):
    """Position limits of the revolute joints (nv entries; continuous joints are unlimited).

    Attributes:
        lower, upper: Limits [rad]; -inf / inf where the joint is unlimited.
        names: Joint names.
    """

    lower: np.ndarray
    upper: np.ndarray
    names: tuple[str, ...]


def joint_limits(model: pin.Model) -> JointLimits:
    """The position limits of each joint; a joint whose URDF limits are missing or empty
    (lower >= upper, as Pinocchio reads an absent ``<limit>``) counts as unlimited."""
    lower = np.full(model.nv, -np.inf)
    upper = np.full(model.nv, np.inf)
    for j in range(1, model.njoints):
        joint = model.joints[j]
        if joint.nq != 1:
            continue
        lo = float(model.lowerPositionLimit[joint.idx_q])
        hi = float(model.upperPositionLimit[joint.idx_q])
        if np.isfinite(lo) and np.isfinite(hi) and lo < hi:
            lower[joint.idx_v], upper[joint.idx_v] = lo, hi
    return JointLimits(lower, upper, tuple(model.names[1:]))


def joint_angles(model: pin.Model, q: np.ndarray) -> np.ndarray:
    """Joint angles [rad] (nv) of a configuration: q itself for revolute joints, atan2(sin, cos)
    for continuous ones."""
    return np.asarray(pin.difference(model, pin.neutral(model), q))


def wrap_into_limits(model: pin.Model, q: np.ndarray) -> np.ndarray:
    """Revolute angles wrapped to (-pi, pi], then shifted by 2 pi k into their limits where
    that helps (the same physical configuration)."""
    limits = joint_limits(model)
    q = np.array(q, dtype=float)
    for j in range(1, model.njoints):
        joint = model.joints[j]
        if joint.nq != 1:
            continue
        k, v = joint.idx_q, joint.idx_v
        angle = q[k] - 2.0 * np.pi * np.ceil((q[k] - np.pi) / (2.0 * np.pi))
        if not limits.lower[v] <= angle <= limits.upper[v]:
            for shift in (2.0 * np.pi, -2.0 * np.pi, 4.0 * np.pi, -4.0 * np.pi):
                if limits.lower[v] <= angle + shift <= limits.upper[v]:
                    angle += shift
                    break
        q[k] = angle
    return q


def representative_near(model: pin.Model, q: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """q with each revolute angle shifted by 2 pi k to the value inside its limits nearest the
    same joint's angle in ``reference`` (the same physical configuration); a joint with no such
    value keeps the one nearest the reference (it is then outside its limits)."""
    limits = joint_limits(model)
    q = np.array(q, dtype=float)
    for j in range(1, model.njoints):
        joint = model.joints[j]
        if joint.nq != 1:
            continue
        k, v = joint.idx_q, joint.idx_v
        nearest = q[k] - 2.0 * np.pi * np.round((q[k] - reference[k]) / (2.0 * np.pi))
        candidates = sorted(
            (nearest + 2.0 * np.pi * turns for turns in range(-2, 3)),
            key=lambda angle: abs(angle - reference[k]),
        )
        inside = [a for a in candidates if limits.lower[v] <= a <= limits.upper[v]]
        q[k] = inside[0] if inside else nearest
    return q


def joint_distance(model: pin.Model, reference: np.ndarray, q: np.ndarray) -> float:
    """||q - reference||_2 over the joint angles [rad] (continuous joints by their angle)."""
    return float(np.linalg.norm(pin.difference(model, reference, q)))


def limit_excess(model: pin.Model, q: np.ndarray) -> np.ndarray:
    """How far each joint is outside its position limits [rad] (0 inside), nv entries."""
    limits = joint_limits(model)
    angles = joint_angles(model, q)
    return np.maximum(0.0, np.maximum(limits.lower - angles, angles - limits.upper))


def _newton(plant: RigidBodyPlant, target: np.ndarray, q: np.ndarray, iterations: int = 100):
    for _ in range(iterations):
        p, J = plant.task_kinematics(q)
        error = target - p
        if np.linalg.norm(error) < 1e-12:
            return q, True
        step = np.linalg.solve(J.T @ J + 1e-6 * np.eye(J.shape[1]), J.T @ error)
        q = pin.integrate(plant.model, q, step)
    p = plant.task_position(q)
    return q, bool(np.linalg.norm(target - p) < 1e-9)


def slide_toward(
    plant: RigidBodyPlant,
    target: np.ndarray,
    q: np.ndarray,
    reference: np.ndarray,
    iterations: int = 100,
) -> np.ndarray:
    """The point of the self-motion manifold {p(q) = target} nearest ``reference``, reached from
    the solution ``q`` by projected steps (a local minimum of ||q - reference||; q itself for a
    square arm, whose solutions are isolated).

    Each step moves along t = (I - J^+ J)(reference - q), the part of the way to the reference
    that leaves p unchanged to first order, and Newton projects the result back onto
    p(q) = target; a step is kept only when the distance to the reference decreases (its length
    halves until it does, and doubles after a success, at most 1). Stops when
    ||t|| < 1e-8 (1 + ||reference - q||), the first-order optimality condition (the Newton
    projection's 1e-12 m leaves ||t|| at about 3e-10), or when no step of length 1e-4 helps.
    """
    model = plant.model
    if plant.nv <= target.size:
        return q
    distance = joint_distance(model, reference, q)
    length = 1.0
    for _ in range(iterations):
        jacobian = plant.task_kinematics(q).jacobian
        toward = pin.difference(model, q, reference)
        tangent = toward - np.linalg.pinv(jacobian, rcond=1e-12) @ (jacobian @ toward)
        if np.linalg.norm(tangent) < 1e-8 * (1.0 + distance):
            break
        while length > 1e-4:
            trial, converged = _newton(plant, target, pin.integrate(model, q, length * tangent))
            trial_distance = joint_distance(model, reference, trial) if converged else np.inf
            if trial_distance < distance:
                q, distance, length = trial, trial_distance, min(1.0, 2.0 * length)
                break
            length *= 0.5
        else:
            break
    return q


def _elbow_height(plant: RigidBodyPlant, q: np.ndarray) -> float:
    data = plant.data
    pin.forwardKinematics(plant.model, data, q)
    elbow = data.oMi[plant.model.njoints - 1].translation
    up = -np.asarray(plant.model.gravity.linear)
    norm = np.linalg.norm(up)
    up = up / norm if norm > 0 else np.array([0.0, 0.0, 1.0])
    return float(elbow @ up)


def solve_initial_configuration(
    plant: RigidBodyPlant,
    position: np.ndarray,
    branch: str = "elbow_up",
    seed_configuration: np.ndarray | None = None,
    attempts: int = 64,
    seed: int = 0,
) -> np.ndarray:
    """Joint configuration q with p(q) = position on the requested branch.

    Args:
        plant: The true plant.
        position: Desired task position p(0) [m].
        branch: ``elbow_up``, ``elbow_down`` or ``nearest``.
        seed_configuration: Joint angles for ``nearest``: the reference of the distance and the
            start of the local solve.
        attempts: Random starting points tried.
        seed: Seed of the starting points.

    Returns:
        q in Pinocchio's layout.

    Raises:
        InputError: Unknown branch, or p(0) not reachable.
    """
    if branch not in BRANCHES:
        raise InputError(f"initial.ik_branch: must be one of {list(BRANCHES)}, got {branch!r}")
    model = plant.model
    target = np.asarray(position, dtype=float)
    rng = np.random.default_rng(seed)
    neutral = pin.neutral(model)
    seeded = None
    if seed_configuration is not None:
        seeded = pin.integrate(model, neutral, np.asarray(seed_configuration, dtype=float))
    reference = neutral if seeded is None else seeded
    starts = [] if seeded is None else [seeded]
    starts += [
        pin.integrate(model, neutral, rng.uniform(-np.pi, np.pi, plant.nv)) for _ in range(attempts)
    ]
    solutions = []
    outside = []
    for index, start in enumerate(starts):
        q, ok = _newton(plant, target, start)
        if not ok:
            continue
        if branch == "nearest":
            if index == 0 and seeded is not None:
                q = _slid_inside_limits(plant, target, q, reference)
            q = representative_near(model, q, reference)
        else:
            q = wrap_into_limits(model, q)
        (solutions if not np.any(limit_excess(model, q) > 0) else outside).append(q)
    if not solutions:
        raise _unreachable_error(plant, target, outside)
    if branch == "nearest":
        return min(solutions, key=lambda q: joint_distance(model, reference, q))
    heights = [_elbow_height(plant, q) for q in solutions]
    index = int(np.argmax(heights) if branch == "elbow_up" else np.argmin(heights))
    return solutions[index]


def _slid_inside_limits(
    plant: RigidBodyPlant, target: np.ndarray, q: np.ndarray, reference: np.ndarray
) -> np.ndarray:
    """The local solve's solution slid toward the seed (:func:`slide_toward`), unless the slide
    ends outside the joint limits where the solution itself was inside (then q itself)."""
    model = plant.model
    slid = slide_toward(plant, target, q, reference)
    if np.any(limit_excess(model, representative_near(model, slid, reference)) > 0) and not (
        np.any(limit_excess(model, representative_near(model, q, reference)) > 0)
    ):
        return q
    return slid


def _unreachable_error(
    plant: RigidBodyPlant, target: np.ndarray, outside: list[np.ndarray]
) -> InputError:
    """The error when no solution lies inside the limits: unreachable, or which joint of the
    solution closest to the limits leaves them and by how much."""
    if not outside:
        return InputError(
            f"initial.p: {target.tolist()} is not reachable by the robot (no IK solution found)"
        )
    excess = [limit_excess(plant.model, q) for q in outside]
    best = int(np.argmin([e.sum() for e in excess]))
    limits = joint_limits(plant.model)
    angles = joint_angles(plant.model, outside[best])
    detail = ", ".join(
        f"{limits.names[i]} = {angles[i]:.4f} rad outside [{limits.lower[i]:.4f}, "
        f"{limits.upper[i]:.4f}]"
        for i in np.flatnonzero(excess[best] > 0)
    )
    return InputError(
        f"initial.p: {target.tolist()} is reachable only outside the joint limits (closest "
        f"solution: {detail}); move initial.p or give initial.q within the limits"
    )
