"""Inverse kinematics along a reference path, by continuation.

Used with the true plant by the preflight (is the reference reachable, how well conditioned,
within the joint limits?) and with the nominal plant by the gain design (which inertias does
the path visit?). At each sample, damped Newton iterations start from the previous solution;
where the target is not met, a Levenberg-Marquardt polish finds the closest reachable point
(so the residual is the distance to the workspace), and a few seeded random restarts try other
branches.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
import pinocchio as pin

from safesync.human.trajectory import HumanTrajectory
from safesync.model.plant import RigidBodyPlant

REACH_TOLERANCE_M = 1e-4
"""IK residual [m] above which a reference point counts as unreachable."""


class ReferenceMotion(NamedTuple):
    """The joint motion that puts the task point on the reference.

    Attributes:
        t: Sample times [s], (K,).
        q: Configurations (K, nq).
        qdot: Joint velocities by central differences (K, n) [rad/s].
        qddot: Joint accelerations by differences (K, n) [rad/s^2].
        residual: Distance from the reached point to the reference [m], (K,).
    """

    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    qddot: np.ndarray
    residual: np.ndarray


def solve_point(plant: RigidBodyPlant, target: np.ndarray, q: np.ndarray, iterations: int = 60):
    """IK of one point by damped Newton from ``q``; when the target is not met, the closest
    reachable point is found by a Levenberg-Marquardt least-squares polish (Newton stalls near
    the workspace boundary, where the Jacobian is singular).

    Returns:
        (q, residual [m]).
    """
    best_q, best = q, np.inf
    for _ in range(iterations):
        p, J = plant.task_kinematics(q)
        error = target - p
        norm = float(np.linalg.norm(error))
        if norm < best:
            best_q, best = q, norm
        if norm < 1e-10:
            return best_q, best
        step = np.linalg.solve(J.T @ J + 1e-4 * np.eye(J.shape[1]), J.T @ error)
        q = pin.integrate(plant.model, q, step)
    if best > REACH_TOLERANCE_M:
        from scipy.optimize import least_squares  # 0.26 s to import: only off the workspace

        model = plant.model
        base = best_q

        def residual(dq):
            return plant.task_position(pin.integrate(model, base, dq)) - target

        def jacobian(dq):
            qq = pin.integrate(model, base, dq)
            return plant.task_kinematics(qq).jacobian @ pin.dIntegrate(model, base, dq, pin.ARG1)

        # scipy has no annotations: pyright would take the type of `jac` from its default, a str
        callable_jacobian: dict[str, Any] = {"jac": jacobian}
        fit = least_squares(
            residual,
            np.zeros(model.nv),
            **callable_jacobian,
            # Levenberg-Marquardt needs at least as many residuals as unknowns (m >= n); a
            # redundant arm (n > m) takes the trust-region reflective method
            method="lm" if target.size >= model.nv else "trf",
            xtol=1e-14,
            ftol=1e-14,
            gtol=1e-14,
            max_nfev=400,
        )
        polished = pin.integrate(model, base, fit.x)
        distance = float(np.linalg.norm(plant.task_position(polished) - target))
        if distance < best:
            best_q, best = polished, distance
    return best_q, best


def follow_reference(
    plant: RigidBodyPlant,
    human: HumanTrajectory,
    t: np.ndarray,
    q_start: np.ndarray,
    seed: int = 0,
    restarts: int = 4,
) -> ReferenceMotion:
    """IK by continuation along p_h(t).

    Args:
        plant: The model to solve on (true or nominal).
        human: The reference p_h(t).
        t: Sample times [s], increasing.
        q_start: Starting configuration (Pinocchio layout).
        seed: Seed of the random restarts.
        restarts: Random restarts tried where the continuation misses the target.
    """
    rng = np.random.default_rng(seed)
    model = plant.model
    q = np.array(q_start, dtype=float)
    qs = np.zeros((t.size, model.nq))
    residual = np.zeros(t.size)
    for k, tk in enumerate(t):
        target = human.sample(float(tk)).position
        q_new, res = solve_point(plant, target, q)
        attempts = 0
        while res > REACH_TOLERANCE_M and attempts < restarts:
            start = pin.integrate(model, pin.neutral(model), rng.uniform(-np.pi, np.pi, model.nv))
            q_try, res_try = solve_point(plant, target, start)
            if res_try < res:
                q_new, res = q_try, res_try
            attempts += 1
        q = q_new
        qs[k] = q
        residual[k] = res
    qdot = np.zeros((t.size, model.nv))
    qddot = np.zeros((t.size, model.nv))
    if t.size > 1:
        steps = np.array([pin.difference(model, qs[k], qs[k + 1]) for k in range(t.size - 1)])
        spacing = np.diff(t)[:, None]
        rates = np.divide(steps, spacing, out=np.zeros_like(steps), where=spacing > 0)
        qdot[0], qdot[-1] = rates[0], rates[-1]
        qdot[1:-1] = 0.5 * (rates[:-1] + rates[1:])
        if np.all(np.diff(t) > 0):
            qddot[:] = np.gradient(qdot, t, axis=0)
    return ReferenceMotion(t, qs, qdot, qddot, residual)
