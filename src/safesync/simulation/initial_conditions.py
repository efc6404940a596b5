"""Initial configuration from a task-space start p(0), on a chosen inverse-kinematics branch.

The initial configuration is a property of the plant, so it is solved on the true model
(damped Newton iterations from many seeded starting points). Branches:

* ``elbow_up`` / ``elbow_down``: among the solutions, the one whose elbow (the origin of the last
  joint) is highest / lowest along -gravity;
* ``nearest``: the solution closest to ``ik_seed`` (joint space).

Only solutions inside the URDF's joint position limits count: every revolute angle is first
wrapped to (-pi, pi] and, where that leaves its limits, shifted by a multiple of 2 pi into them
(continuous joints, stored as (cos, sin), need no wrapping). When every solution violates a
limit, the error says which joint and by how much.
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
        seed_configuration: Joint angles for ``nearest`` (and a first starting point).
        attempts: Random starting points tried.
        seed: Seed of the starting points.

    Returns:
        q in Pinocchio's layout.

    Raises:
        InputError: Unknown branch, or p(0) not reachable.
    """
    if branch not in BRANCHES:
        raise InputError(f"initial.ik_branch: must be one of {list(BRANCHES)}, got {branch!r}")
    target = np.asarray(position, dtype=float)
    rng = np.random.default_rng(seed)
    starts = []
    if seed_configuration is not None:
        q0 = pin.neutral(plant.model)
        q0 = pin.integrate(plant.model, q0, np.asarray(seed_configuration, dtype=float))
        starts.append(q0)
    neutral = pin.neutral(plant.model)
    starts += [
        pin.integrate(plant.model, neutral, rng.uniform(-np.pi, np.pi, plant.nv))
        for _ in range(attempts)
    ]
    solutions = []
    outside = []
    for start in starts:
        q, ok = _newton(plant, target, start)
        if ok:
            q = wrap_into_limits(plant.model, q)
            (solutions if not np.any(limit_excess(plant.model, q) > 0) else outside).append(q)
    if not solutions and not outside:
        raise InputError(
            f"initial.p: {target.tolist()} is not reachable by the robot (no IK solution found)"
        )
    if not solutions:
        excess = [limit_excess(plant.model, q) for q in outside]
        best = int(np.argmin([e.sum() for e in excess]))
        limits = joint_limits(plant.model)
        angles = joint_angles(plant.model, outside[best])
        detail = ", ".join(
            f"{limits.names[i]} = {angles[i]:.4f} rad outside [{limits.lower[i]:.4f}, "
            f"{limits.upper[i]:.4f}]"
            for i in np.flatnonzero(excess[best] > 0)
        )
        raise InputError(
            f"initial.p: {target.tolist()} is reachable only outside the joint limits (closest "
            f"solution: {detail}); move initial.p or give initial.q within the limits"
        )
    if branch == "nearest":
        reference = starts[0] if seed_configuration is not None else pin.neutral(plant.model)
        return min(
            solutions,
            key=lambda q: float(np.linalg.norm(pin.difference(plant.model, reference, q))),
        )
    heights = [_elbow_height(plant, q) for q in solutions]
    index = int(np.argmax(heights) if branch == "elbow_up" else np.argmin(heights))
    return solutions[index]
