"""The adaptation laws of the paper and their integration over one control period (numba).

Per control step, with phi e the barrier term (:func:`safesync.control.barrier.barrier_terms`),
eta_T the auxiliary error and S, b the history stack's information
(:mod:`safesync.control.history_stack`):

    zeta_j' = Gamma1 (-W_j^T phi e_pT + k (b - S zeta_j))        eq. (ICLUpdateLaw)
    zeta_y' = Gamma2 (W_yT^T eta_T - alpha zeta_y)                eq. (zeta_y_update)

Integration over one period dt (``docs/deviations.md`` section 3): zeta_y by explicit Euler,
zeta_j semi-implicitly,

    (I + dt k Gamma1 S) zeta_j+ = zeta_j + dt Gamma1 (-W_j^T phi e + k b),

which is stable whatever k lambda_max(S) dt is. Over that period zeta_j moves at

    (zeta_j+ - zeta_j) / dt = (I + dt k Gamma1 S)^{-1} zeta_j'        (the step's own rate),

which is zeta_j' while dt k Gamma1 lambda_max(S) << 1 and far smaller where the ICL term is
stiff (:func:`semi_implicit_rate`; a redundant arm's J-hat rate uses it, docs/theory.md).
Gamma1, Gamma2 are diagonal (their diagonals are passed). Every function writes into its
outputs and allocates nothing but the small systems of :func:`integrate_kinematic` and
:func:`semi_implicit_rate`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from safesync.control.history_stack import concurrent_learning_term
from safesync.control.linear_algebra import solve_in_place


@njit(cache=True)
def kinematic_rate(
    regressor, barrier_term, information_matrix, information_vector, zeta_j, gamma, k_icl,
    gradient, icl_term, rate,
):  # fmt: skip
    """zeta_j' of eq. (ICLUpdateLaw).

    Args:
        regressor: W_j(q, qdot), shape (rows, m_1).
        barrier_term: phi(e_pT) e_pT, shape (rows,) [1/m].
        information_matrix: S = sum Y_i^T Y_i, (m_1, m_1).
        information_vector: b = sum Y_i^T U_i, (m_1,).
        zeta_j: zeta_j-hat, (m_1,) [m].
        gamma: Diagonal of Gamma_1, (m_1,).
        k_icl: The ICL gain k.
        gradient: Out, -W_j^T phi e, (m_1,).
        icl_term: Out, b - S zeta_j, (m_1,).
        rate: Out, zeta_j', (m_1,) [m/s].
    """
    concurrent_learning_term(information_matrix, information_vector, zeta_j, icl_term)
    for a in range(rate.shape[0]):
        g = 0.0
        for i in range(barrier_term.shape[0]):
            g -= regressor[i, a] * barrier_term[i]
        gradient[a] = g
        rate[a] = gamma[a] * (g + k_icl * icl_term[a])


@njit(cache=True)
def semi_implicit_rate(rate, information_matrix, gamma, k_icl, period_s):
    """rate <- (I + dt k Gamma1 S)^{-1} rate, in place: the rate at which the semi-implicit
    step of :func:`integrate_kinematic` moves zeta_j over the period, given the law's
    zeta_j' (from :func:`kinematic_rate`).

    From (I + dt k Gamma1 S) zeta_j+ = zeta_j + dt Gamma1 (g + k b):
    zeta_j+ - zeta_j = dt (I + dt k Gamma1 S)^{-1} Gamma1 (g + k (b - S zeta_j)). Along an
    eigendirection of Gamma1 S with eigenvalue lambda the factor is 1 / (1 + dt k lambda): 1
    for an empty stack, about 1 / (dt k lambda) where the ICL term closes its gap within a
    period (the law's zeta_j' is then that many times the estimate's actual motion).

    Args:
        rate: zeta_j' of eq. (ICLUpdateLaw) (in/out), (m_1,) [m/s].
        information_matrix: S, (m_1, m_1).
        gamma: Diagonal of Gamma_1, (m_1,).
        k_icl: The ICL gain k.
        period_s: dt [s].
    """
    m = rate.shape[0]
    lhs = np.empty((m, m))
    for a in range(m):
        for b in range(m):
            lhs[a, b] = period_s * k_icl * gamma[a] * information_matrix[a, b]
        lhs[a, a] += 1.0
    solve_in_place(lhs, rate)


@njit(cache=True)
def dynamic_rate(regressor, eta, zeta_y, gamma, sigma, rate):
    """zeta_y' of eq. (zeta_y_update), with the sigma-modification alpha = ``sigma``.

    Args:
        regressor: W_yT(q, qdot, qdot_r, qddot_r), shape (n, m_2).
        eta: eta_T, shape (n,) [rad/s].
        zeta_y: zeta_y-hat, shape (m_2,).
        gamma: Diagonal of Gamma_2, (m_2,).
        sigma: alpha >= 0.
        rate: Out, zeta_y', (m_2,).
    """
    for a in range(rate.shape[0]):
        acc = -sigma * zeta_y[a]
        for i in range(eta.shape[0]):
            acc += regressor[i, a] * eta[i]
        rate[a] = gamma[a] * acc


@njit(cache=True)
def integrate_dynamic(zeta_y, rate, period_s):
    """zeta_y += dt zeta_y' (explicit Euler, in place)."""
    for a in range(zeta_y.shape[0]):
        zeta_y[a] += period_s * rate[a]


@njit(cache=True)
def integrate_kinematic(
    zeta_j, gradient, information_matrix, information_vector, gamma, k_icl, period_s
):
    """The semi-implicit step of the module docstring, in place on ``zeta_j``.

    Args:
        zeta_j: zeta_j-hat (in/out), (m_1,) [m].
        gradient: -W_j^T phi e of this step (from :func:`kinematic_rate`), (m_1,).
        information_matrix: S, (m_1, m_1).
        information_vector: b, (m_1,).
        gamma: Diagonal of Gamma_1, (m_1,).
        k_icl: The ICL gain k.
        period_s: dt [s].
    """
    m = zeta_j.shape[0]
    lhs = np.empty((m, m))
    rhs = np.empty(m)
    for a in range(m):
        for b in range(m):
            lhs[a, b] = period_s * k_icl * gamma[a] * information_matrix[a, b]
        lhs[a, a] += 1.0
        rhs[a] = zeta_j[a] + period_s * gamma[a] * (gradient[a] + k_icl * information_vector[a])
    solve_in_place(lhs, rhs)
    for a in range(m):
        zeta_j[a] = rhs[a]
