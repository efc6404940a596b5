"""Integrating the plant over one control period with the torque held (zero-order hold).

Two integrators:

* :func:`rk4_hold` — fixed-step classical Runge-Kutta at the plant rate (default 1 kHz). Each
  step costs four forward-dynamics (ABA) calls. Continuous joints (nq != nv) are handled by
  taking the stage configurations with ``pinocchio.integrate``.
* :func:`scipy_hold` — tolerance-controlled ``scipy.integrate.solve_ivp`` (DOP853) over the
  period, for accuracy checks of the fixed-step run.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin
from scipy.integrate import solve_ivp

from safesync.exceptions import InputError
from safesync.model.plant import RigidBodyPlant


class PlantState(NamedTuple):
    """Joint configuration (Pinocchio layout) and velocity [rad/s]."""

    q: np.ndarray
    v: np.ndarray


def rk4_hold(plant: RigidBodyPlant, state: PlantState, torque: np.ndarray, step_s: float,
             steps: int) -> PlantState:
    """Integrates ``steps`` RK4 steps of length ``step_s`` [s] with constant ``torque`` [N m].

    Args:
        plant: The true plant.
        state: State at the start of the period.
        torque: Held joint torque.
        step_s: Plant step h [s].
        steps: Number of steps.

    Returns:
        The state at the end of the period.
    """
    model, data = plant.model, plant.data
    friction = plant.friction
    viscous = friction.viscous
    coulomb = friction.coulomb if friction.coulomb.any() else None
    smoothing = friction.smoothing
    aba = pin.aba
    q, v = state.q, state.v
    half = 0.5 * step_s
    sixth = step_s / 6.0
    euclidean = model.nq == model.nv

    def accel(qs, vs):
        tau = torque - viscous * vs
        if coulomb is not None:
            tau = tau - coulomb * np.tanh(vs / smoothing)
        return aba(model, data, qs, vs, tau).copy()

    for _ in range(steps):
        a1 = accel(q, v)
        v2 = v + half * a1
        q2 = q + half * v if euclidean else pin.integrate(model, q, half * v)
        a2 = accel(q2, v2)
        v3 = v + half * a2
        q3 = q + half * v2 if euclidean else pin.integrate(model, q, half * v2)
        a3 = accel(q3, v3)
        v4 = v + step_s * a3
        q4 = q + step_s * v3 if euclidean else pin.integrate(model, q, step_s * v3)
        a4 = accel(q4, v4)
        dq = sixth * (v + 2.0 * v2 + 2.0 * v3 + v4)
        q = q + dq if euclidean else pin.integrate(model, q, dq)
        v = v + sixth * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    return PlantState(q, v)


def scipy_hold(plant: RigidBodyPlant, state: PlantState, torque: np.ndarray, duration_s: float,
               rtol: float, atol: float) -> PlantState:
    """Integrates over ``duration_s`` with ``solve_ivp`` (DOP853) and constant ``torque``.

    Raises:
        InputError: For models with continuous joints (the state must be Euclidean).
    """
    model = plant.model
    if model.nq != model.nv:
        raise InputError(
            "simulation.integrator: 'scipy' needs nq == nv (no continuous joints); use 'rk4'"
        )
    n = model.nv

    def rhs(_t, y):
        return np.concatenate([y[n:], plant.forward_dynamics(y[:n], y[n:], torque)])

    solution = solve_ivp(rhs, (0.0, duration_s), np.concatenate([state.q, state.v]),
                         method="DOP853", rtol=rtol, atol=atol)
    y = solution.y[:, -1]
    return PlantState(y[:n].copy(), y[n:].copy())
