"""The compiled arithmetic of one control step (numba), called by
:class:`safesync.control.synchronization_controller.SynchronizationController`.

One kernel call does the whole per-step arithmetic of paper Section III on small arrays: the
barrier terms, W_j, the ICL window, the update rates, J-hat and its derivative, the
singularity-robust inverse, qdot_r and qddot_r, W_y and the torque, and the integration of the
update laws. It mirrors, equation by equation, the readable reference functions
(:mod:`safesync.control.barrier`, :mod:`safesync.control.integral_window`,
:mod:`safesync.control.damped_inverse`), against which it is tested. Keeping the small-array
work in one compiled call is what makes the controller step a few microseconds instead of
hundreds (numpy's per-call overhead on 2x2 arrays dominates otherwise).

Status codes returned: ``STATUS_OK``, ``STATUS_BARRIER`` (some |e_i| >= k_m,i; nothing is
updated), ``STATUS_NON_FINITE`` (a non-finite torque or rate; nothing is updated).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from safesync.model.kernels import (
    jacobian_estimate_kernel,
    kinematic_regressor_kernel,
    slotine_li_regressor_kernel,
)

STATUS_OK = 0
STATUS_BARRIER = 1
STATUS_NON_FINITE = 2

# Indices into the ``scalars`` settings vector.
K_R, K_PHI, K1, K_ICL, SIGMA, DT, DAMPING, THRESHOLD, DAMPED, ANALYTIC, ADAPT, HAS_PREVIOUS = range(
    12
)
SCALAR_SETTINGS = 12

# Indices into the ``report`` output vector.
R_BARRIER_VALUE, R_MARGIN, R_SIGMA_MIN, R_DAMPING_SQ, R_VIOLATED_AXIS, R_ICL_READY = range(6)
REPORT_SIZE = 6


@njit(cache=True)
def window_push(
    position, regressor, window_regressors, window_positions, window_count, step_s, Y, U
):
    """Pushes (p, W_j) into the ICL ring buffer and forms U and Y (trapezoidal rule).

    The ring holds the last L + 1 samples (L = window steps); ``window_count[0]`` counts pushes.
    Returns True once two samples exist: U = p_newest - p_oldest and
    Y = h (sum of samples - (first + last) / 2) over the samples held.
    """
    slots = window_positions.shape[0]
    head = window_count[0] % slots
    window_positions[head] = position
    window_regressors[head] = regressor
    window_count[0] += 1
    held = min(window_count[0], slots)
    if held < 2:
        return False
    oldest = (window_count[0] - held) % slots
    rows, cols = Y.shape
    for r in range(rows):
        U[r] = position[r] - window_positions[oldest, r]
        for c in range(cols):
            acc = 0.0
            for k in range(held):
                acc += window_regressors[(oldest + k) % slots, r, c]
            acc -= 0.5 * (window_regressors[oldest, r, c] + regressor[r, c])
            Y[r, c] = step_s * acc
    return True


@njit(cache=True)
def controller_step_kernel(
    q,
    qdot,
    position,
    human_position,
    human_velocity,
    human_acceleration,
    idx_q,
    continuous,
    parent,
    fixed_rotation,
    axis,
    support,
    kin_slot_frame,
    kin_slot_component,
    rows,
    gravity,
    dyn_slot_frame,
    dyn_slot_component,
    dyn_slot_joint,
    dyn_table,
    coulomb_smoothing,
    bounds,
    gamma_j,
    gamma_y,
    scalars,
    zeta_j,
    zeta_y,
    information_matrix,
    information_vector,
    previous_qdot_r,
    window_regressors,
    window_positions,
    window_count,
    torque,
    error,
    eta,
    qdot_r,
    qddot_r,
    zeta_j_rate,
    zeta_y_rate,
    report,
    Y,
    U,
):
    """One control step; see the module docstring. Outputs are written in place."""
    n = qdot.shape[0]
    m1 = zeta_j.shape[0]
    m2 = zeta_y.shape[0]
    k1 = scalars[K1]
    dt = scalars[DT]

    # Delayed error and barrier terms, eqs. (pos_coord_err_T), (phi), (BLF).
    phi_e = np.empty(n)
    d_phi_e = np.empty(n)
    value = 0.0
    margin = 1.0
    for i in range(n):
        e = human_position[i] - position[i]
        error[i] = e
        k = bounds[i]
        if not abs(e) < k:
            report[R_VIOLATED_AXIS] = i
            return STATUS_BARRIER
        gap = (k - abs(e)) * (k + abs(e))  # k^2 - e^2 without cancellation
        phi_e[i] = e / gap
        d_phi_e[i] = (k * k + e * e) / (gap * gap)
        ratio = e / k
        value -= 0.5 * np.log1p(-ratio * ratio)
        margin = min(margin, 1.0 - abs(e) / k)
    report[R_BARRIER_VALUE] = value
    report[R_MARGIN] = margin

    # Kinematic regressor and ICL data.
    W_j = np.empty((n, m1))
    kinematic_regressor_kernel(
        q,
        qdot,
        idx_q,
        continuous,
        parent,
        fixed_rotation,
        axis,
        kin_slot_frame,
        kin_slot_component,
        rows,
        W_j,
    )
    ready = window_push(position, W_j, window_regressors, window_positions, window_count, dt, Y, U)
    report[R_ICL_READY] = 1.0 if ready else 0.0

    # ICL rate, eq. (ICLUpdateLaw).
    gradient_j = np.empty(m1)
    for a in range(m1):
        g = 0.0
        for i in range(n):
            g -= W_j[i, a] * phi_e[i]
        gradient_j[a] = g
        c = information_vector[a]
        for b in range(m1):
            c -= information_matrix[a, b] * zeta_j[b]
        zeta_j_rate[a] = gamma_j[a] * (g + scalars[K_ICL] * c)

    # J-hat, its derivative and the singularity-robust inverse.
    J = np.empty((n, n))
    J_rate = np.empty((n, n))
    jacobian_estimate_kernel(
        q,
        qdot,
        zeta_j,
        zeta_j_rate,
        idx_q,
        continuous,
        parent,
        fixed_rotation,
        axis,
        support,
        kin_slot_frame,
        kin_slot_component,
        rows,
        J,
        J_rate,
        True,
    )
    left, sigma, right_t = np.linalg.svd(J)
    sigma_min = sigma[n - 1]
    report[R_SIGMA_MIN] = sigma_min
    damping_sq = 0.0
    damping_sq_rate = 0.0
    threshold = scalars[THRESHOLD]
    if scalars[DAMPED] > 0.5 and sigma_min < threshold:
        damping = scalars[DAMPING]
        r = sigma_min / threshold
        damping_sq = damping * damping * (1.0 - r * r)
        left_min = np.ascontiguousarray(left[:, n - 1])
        sigma_rate = left_min @ (J_rate @ np.ascontiguousarray(right_t[n - 1]))
        damping_sq_rate = (
            -2.0 * damping * damping * sigma_min * sigma_rate / (threshold * threshold)
        )
    report[R_DAMPING_SQ] = damping_sq
    if damping_sq == 0.0:
        inverse = (right_t.T / sigma) @ left.T
        inverse_rate = -(inverse @ J_rate @ inverse)
    else:
        A_inv = (right_t.T / (sigma * sigma + damping_sq)) @ right_t
        inverse = A_inv @ J.T
        A_rate = J_rate.T @ J + J.T @ J_rate
        for i in range(n):
            A_rate[i, i] += damping_sq_rate
        inverse_rate = A_inv @ (J_rate.T - A_rate @ inverse)

    # Reference velocity and acceleration, auxiliary error, eq. (eta_T).
    u = np.empty(n)
    for i in range(n):
        u[i] = human_velocity[i] + k1 * phi_e[i]
    qdot_r[:] = inverse @ u
    if scalars[ANALYTIC] > 0.5:
        task_velocity = J @ qdot
        u_rate = np.empty(n)
        for i in range(n):
            u_rate[i] = human_acceleration[i] + k1 * d_phi_e[i] * (
                human_velocity[i] - task_velocity[i]
            )
        qddot_r[:] = inverse_rate @ u + inverse @ u_rate
    elif scalars[HAS_PREVIOUS] > 0.5:
        for i in range(n):
            qddot_r[i] = (qdot_r[i] - previous_qdot_r[i]) / dt
    else:
        qddot_r[:] = 0.0
    for i in range(n):
        eta[i] = qdot_r[i] - qdot[i]

    # Torque, eq. (robot_input), and the dynamic rate, eq. (zeta_y_update).
    W_y = np.empty((n, m2))
    slotine_li_regressor_kernel(
        q,
        qdot,
        qdot_r,
        qddot_r,
        gravity,
        idx_q,
        continuous,
        parent,
        fixed_rotation,
        axis,
        support,
        dyn_slot_frame,
        dyn_slot_component,
        dyn_slot_joint,
        dyn_table,
        coulomb_smoothing,
        W_y,
    )
    finite = True
    for i in range(n):
        t = scalars[K_R] * eta[i]
        for a in range(m2):
            t += W_y[i, a] * zeta_y[a]
        for j in range(n):
            t += scalars[K_PHI] * J[j, i] * phi_e[j]
        torque[i] = t
        finite = finite and np.isfinite(t)
    for a in range(m2):
        s = -scalars[SIGMA] * zeta_y[a]
        for i in range(n):
            s += W_y[i, a] * eta[i]
        zeta_y_rate[a] = gamma_y[a] * s
        finite = finite and np.isfinite(zeta_y_rate[a])
    for a in range(m1):
        finite = finite and np.isfinite(zeta_j_rate[a])
    if not finite:
        return STATUS_NON_FINITE

    # Integrate the update laws over one period (explicit for zeta_y, semi-implicit for zeta_j).
    if scalars[ADAPT] > 0.5:
        for a in range(m2):
            zeta_y[a] += dt * zeta_y_rate[a]
        lhs = np.empty((m1, m1))
        rhs = np.empty(m1)
        for a in range(m1):
            for b in range(m1):
                lhs[a, b] = dt * scalars[K_ICL] * gamma_j[a] * information_matrix[a, b]
            lhs[a, a] += 1.0
            rhs[a] = zeta_j[a] + dt * gamma_j[a] * (
                gradient_j[a] + scalars[K_ICL] * information_vector[a]
            )
        zeta_j[:] = np.linalg.solve(lhs, rhs)
    previous_qdot_r[:] = qdot_r
    return STATUS_OK
