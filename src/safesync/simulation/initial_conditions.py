"""Initial configuration from a task-space start p(0), on a chosen inverse-kinematics branch.

The initial configuration is a property of the plant, so it is solved on the true model
(damped Newton iterations from many seeded starting points). Branches:

* ``elbow_up`` / ``elbow_down``: among the solutions, the one whose elbow (the origin of the last
  joint) is highest / lowest along -gravity;
* ``nearest``: the solution closest to ``ik_seed`` (joint space).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from safesync.exceptions import InputError
from safesync.model.plant import RigidBodyPlant

BRANCHES = ("elbow_up", "elbow_down", "nearest")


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
    for start in starts:
        q, ok = _newton(plant, target, start)
        if ok:
            if plant.nq == plant.nv:
                q = (q + np.pi) % (2 * np.pi) - np.pi
            solutions.append(q)
    if not solutions:
        raise InputError(
            f"initial.p: {target.tolist()} is not reachable by the robot (no IK solution found)"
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
