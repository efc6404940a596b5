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
from numba import njit
from scipy.integrate import solve_ivp

from safesync.exceptions import InputError
from safesync.model.plant import RigidBodyPlant


class PlantState(NamedTuple):
    """Joint configuration (Pinocchio layout) and velocity [rad/s]."""

    q: np.ndarray
    v: np.ndarray


# Rows of the RK4 work array.
_Q, _V, _TAU, _QS, _VS, _TAUS, _SUM_Q, _SUM_V, _VISCOUS, _COULOMB = range(10)


@njit(cache=True)
def _rk4_advance(stage, acceleration, work, h, smoothing):
    """Consumes the acceleration of RK4 stage ``stage`` and prepares the next stage in place.

    ``work`` rows: q, v, held torque, stage q, stage v, stage torque (held torque minus
    friction at the stage velocity), the two RK4 sums, viscous and Coulomb coefficients.
    After stage 3 the state (q, v) has advanced by one step and the next step's first stage is
    prepared. The stage configurations are Euclidean (nq == nv).
    """
    n = work.shape[1]
    weight = 1.0 if (stage == 0 or stage == 3) else 2.0
    fraction = 0.5 if stage < 2 else 1.0
    for i in range(n):
        vs = work[_VS, i]
        if stage == 0:
            work[_SUM_Q, i] = vs
            work[_SUM_V, i] = acceleration[i]
        else:
            work[_SUM_Q, i] += weight * vs
            work[_SUM_V, i] += weight * acceleration[i]
        if stage < 3:
            work[_QS, i] = work[_Q, i] + fraction * h * vs
            work[_VS, i] = work[_V, i] + fraction * h * acceleration[i]
        else:
            work[_Q, i] += h / 6.0 * work[_SUM_Q, i]
            work[_V, i] += h / 6.0 * work[_SUM_V, i]
            work[_QS, i] = work[_Q, i]
            work[_VS, i] = work[_V, i]
        v = work[_VS, i]
        friction = work[_VISCOUS, i] * v
        if work[_COULOMB, i] != 0.0:
            friction += work[_COULOMB, i] * np.tanh(v / smoothing)
        work[_TAUS, i] = work[_TAU, i] - friction


def rk4_hold(
    plant: RigidBodyPlant, state: PlantState, torque: np.ndarray, step_s: float, steps: int
) -> PlantState:
    """Integrates ``steps`` RK4 steps of length ``step_s`` [s] with constant ``torque`` [N m].

    Each step costs four ``pinocchio.aba`` calls; the small-vector arithmetic between them is
    compiled (:func:`_rk4_advance`), so the loop stays close to the cost of ABA itself.
    Continuous joints (nq != nv) take their stage configurations with ``pinocchio.integrate``.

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
    if model.nq != model.nv:
        return _rk4_hold_manifold(plant, state, torque, step_s, steps)
    friction = plant.friction
    work = np.empty((10, model.nv))
    work[_Q] = state.q
    work[_V] = state.v
    work[_TAU] = torque
    work[_VISCOUS] = friction.viscous
    work[_COULOMB] = friction.coulomb
    work[_QS] = state.q
    work[_VS] = state.v
    v0 = work[_V]
    work[_TAUS] = torque - friction.viscous * v0
    if friction.coulomb.any():
        work[_TAUS] -= friction.coulomb * np.tanh(v0 / friction.smoothing)
    qs, vs, taus = work[_QS], work[_VS], work[_TAUS]
    aba = pin.aba
    smoothing = friction.smoothing
    for _ in range(steps):
        _rk4_advance(0, aba(model, data, qs, vs, taus), work, step_s, smoothing)
        _rk4_advance(1, aba(model, data, qs, vs, taus), work, step_s, smoothing)
        _rk4_advance(2, aba(model, data, qs, vs, taus), work, step_s, smoothing)
        _rk4_advance(3, aba(model, data, qs, vs, taus), work, step_s, smoothing)
    return PlantState(work[_Q].copy(), work[_V].copy())


def _rk4_hold_manifold(
    plant: RigidBodyPlant, state: PlantState, torque: np.ndarray, step_s: float, steps: int
) -> PlantState:
    """RK4 with stage configurations on the configuration manifold (continuous joints)."""
    model = plant.model
    q, v = state.q, state.v
    half = 0.5 * step_s

    def accel(qs, vs):
        return plant.forward_dynamics(qs, vs, torque)

    for _ in range(steps):
        a1 = accel(q, v)
        v2 = v + half * a1
        a2 = accel(pin.integrate(model, q, half * v), v2)
        v3 = v + half * a2
        a3 = accel(pin.integrate(model, q, half * v2), v3)
        v4 = v + step_s * a3
        a4 = accel(pin.integrate(model, q, step_s * v3), v4)
        q = pin.integrate(model, q, step_s / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4))
        v = v + step_s / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    return PlantState(q, v)


def scipy_hold(
    plant: RigidBodyPlant,
    state: PlantState,
    torque: np.ndarray,
    duration_s: float,
    rtol: float,
    atol: float,
) -> PlantState:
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

    solution = solve_ivp(
        rhs,
        (0.0, duration_s),
        np.concatenate([state.q, state.v]),
        method="DOP853",
        rtol=rtol,
        atol=atol,
    )
    y = solution.y[:, -1]
    return PlantState(y[:n].copy(), y[n:].copy())
