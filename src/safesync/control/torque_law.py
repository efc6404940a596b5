"""The reference motion and the torque of the paper's controller, eqs. (eta_T), (robot_input).

With the delayed error e = e_pT, its barrier term phi e and slope D = d(phi e)/de
(:func:`safesync.control.barrier.barrier_terms`), J# the (robust) inverse of J-hat and its rate
(:func:`safesync.control.damped_inverse.damped_inverse`):

    u        = pdot_hT + k1 phi(e) e                          [m/s]
    qdot_r   = J# u                                           [rad/s]     eq. (eta_T)
    qddot_r  = (d/dt J#) u + J# (pddot_hT + k1 D (pdot_hT - J-hat qdot))  [rad/s^2]
    eta_T    = qdot_r - qdot                                   [rad/s]
    tau      = W_yT zeta_y + K_r eta_T + k_phi J-hat^T phi(e) e   [N m]   eq. (robot_input)

(K_r = diag(k_r,1 ... k_r,n): the paper's scalar k_r broadcast, or one gain per joint.)

(qddot_r is d/dt qdot_r with edot = pdot_hT - J-hat qdot: the task velocity the current
kinematic estimate implies, ``docs/deviations.md`` section 2.) Outputs are written in place.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from safesync.control.linear_algebra import matvec_into


@njit(cache=True)
def reference_velocity(inverse, human_velocity, barrier_term, k1, u, qdot_r):
    """u = pdot_hT + k1 phi e and qdot_r = J# u (both out)."""
    for i in range(u.shape[0]):
        u[i] = human_velocity[i] + k1 * barrier_term[i]
    matvec_into(inverse, u, qdot_r)


@njit(cache=True)
def reference_acceleration(
    jacobian, inverse, inverse_rate, qdot, human_velocity, human_acceleration, barrier_slope, u,
    k1, qddot_r,
):  # fmt: skip
    """qddot_r = (d/dt J#) u + J# (pddot_hT + k1 D (pdot_hT - J-hat qdot)) (out).

    Args:
        jacobian: J-hat, (m, n) [m/rad] (m task axes, n >= m joints).
        inverse: J#, (n, m) [rad/m].
        inverse_rate: d/dt J#, (n, m) [rad/(m s)].
        qdot: Joint velocity [rad/s].
        human_velocity: pdot_hT [m/s].
        human_acceleration: pddot_hT [m/s^2].
        barrier_slope: D, the diagonal of d(phi e)/de [1/m^2].
        u: pdot_hT + k1 phi e (from :func:`reference_velocity`) [m/s].
        k1: Task-space error gain [m^2/s].
        qddot_r: Out [rad/s^2].
    """
    m = u.shape[0]
    n = qddot_r.shape[0]
    work = np.empty((2, m))
    task_velocity, u_rate = work[0], work[1]
    tmp = np.empty(n)
    matvec_into(jacobian, qdot, task_velocity)
    for i in range(m):
        u_rate[i] = human_acceleration[i] + k1 * barrier_slope[i] * (
            human_velocity[i] - task_velocity[i]
        )
    matvec_into(inverse_rate, u, qddot_r)
    matvec_into(inverse, u_rate, tmp)
    for i in range(n):
        qddot_r[i] += tmp[i]


@njit(cache=True)
def control_torque(regressor, zeta_y, eta, jacobian, barrier_term, k_r, k_phi, torque):
    """tau = W_yT zeta_y + K_r eta_T + k_phi J-hat^T phi e (out); returns whether it is finite.

    Args:
        regressor: W_yT(q, qdot, qdot_r, qddot_r), (n, m_2).
        zeta_y: zeta_y-hat, (m_2,).
        eta: eta_T [rad/s].
        jacobian: J-hat [m/rad].
        barrier_term: phi(e) e [1/m].
        k_r: Diagonal of K_r, the auxiliary-error gain [N m s/rad], (n,).
        k_phi: Barrier feedback gain.
        torque: Out [N m].
    """
    finite = True
    for i in range(torque.shape[0]):
        t = k_r[i] * eta[i]
        for a in range(zeta_y.shape[0]):
            t += regressor[i, a] * zeta_y[a]
        for j in range(barrier_term.shape[0]):
            t += k_phi * jacobian[j, i] * barrier_term[j]
        torque[i] = t
        finite = finite and np.isfinite(t)
    return finite
