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
    SCRATCH_ROWS,
    chain_rates,
    chain_rotations,
    jacobian_from_chain,
    kinematic_columns_from_chain,
    slotine_li_from_chain,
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


@njit(cache=True, inline="always")
def _matmul(A, B, out):
    """out = A @ B for small matrices (no allocation)."""
    for i in range(A.shape[0]):
        for j in range(B.shape[1]):
            acc = 0.0
            for k in range(A.shape[1]):
                acc += A[i, k] * B[k, j]
            out[i, j] = acc


@njit(cache=True, inline="always")
def _matvec(A, x, out):
    """out = A @ x (no allocation)."""
    for i in range(A.shape[0]):
        acc = 0.0
        for k in range(A.shape[1]):
            acc += A[i, k] * x[k]
        out[i] = acc


@njit(cache=True)
def _solve_in_place(A, b):
    """Solves A x = b by Gaussian elimination with partial pivoting; x overwrites b, A is lost."""
    n = b.shape[0]
    for c in range(n):
        p = c
        for r in range(c + 1, n):
            if abs(A[r, c]) > abs(A[p, c]):
                p = r
        if p != c:
            for k in range(n):
                A[c, k], A[p, k] = A[p, k], A[c, k]
            b[c], b[p] = b[p], b[c]
        for r in range(c + 1, n):
            f = A[r, c] / A[c, c]
            for k in range(c, n):
                A[r, k] -= f * A[c, k]
            b[r] -= f * b[c]
    for c in range(n - 1, -1, -1):
        acc = b[c]
        for k in range(c + 1, n):
            acc -= A[c, k] * b[k]
        b[c] = acc / A[c, c]


@njit(cache=True)
def controller_step_kernel(
    q, qdot, position, human_position, human_velocity, human_acceleration,
    idx_q, continuous, parent, fixed_rotation, axis, support, kin_slot_frame, kin_slot_component,
    rows, gravity, dyn_slot_frame, dyn_slot_component, dyn_slot_joint, dyn_table,
    coulomb_smoothing, bounds, gamma_j, gamma_y, scalars,
    zeta_j, zeta_y, information_matrix, information_vector, previous_qdot_r,
    window_regressors, window_positions, window_count,
    torque, error, eta, qdot_r, qddot_r, zeta_j_rate, zeta_y_rate, report, Y, U,
):  # fmt: skip
    """One control step; see the module docstring. Outputs are written in place."""
    n = qdot.shape[0]
    m1 = zeta_j.shape[0]
    m2 = zeta_y.shape[0]
    k1 = scalars[K1]
    dt = scalars[DT]
    # One workspace for every intermediate (no allocation further down).
    vectors = np.empty((8, n))
    phi_e, d_phi_e, u, u_rate, task_velocity, sigma_vec, tmp_n, _ = (
        vectors[0],
        vectors[1],
        vectors[2],
        vectors[3],
        vectors[4],
        vectors[5],
        vectors[6],
        vectors[7],
    )
    matrices = np.empty((8, n, n))
    J, J_rate, inverse, inverse_rate, A_inv, A_rate, tmp_nn, tmp_nn2 = (
        matrices[0],
        matrices[1],
        matrices[2],
        matrices[3],
        matrices[4],
        matrices[5],
        matrices[6],
        matrices[7],
    )
    R = np.empty((n, 3, 3))
    chain = np.empty((4, n, 3))
    z, w, wd, w_scratch = chain[0], chain[1], chain[2], chain[3]
    scratch = np.empty((SCRATCH_ROWS, 3))
    half = np.empty((3, n))
    W_j = np.empty((n, m1))
    W_y = np.empty((n, m2))
    gradient_j = np.empty(m1)

    # Delayed error and barrier terms, eqs. (pos_coord_err_T), (phi), (BLF).
    value = 0.0
    margin = 1.0
    for i in range(n):
        error[i] = human_position[i] - position[i]
    for i in range(n):
        e = error[i]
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

    # The chain at (q, qdot), computed once for W_j, J-hat and its rate.
    chain_rotations(q, idx_q, continuous, parent, fixed_rotation, axis, R, z)
    chain_rates(qdot, qdot, parent, z, w, w_scratch)
    kinematic_columns_from_chain(R, w, kin_slot_frame, kin_slot_component, rows, W_j)

    # ICL rate, eq. (ICLUpdateLaw).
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
    jacobian_from_chain(
        R,
        z,
        w,
        zeta_j,
        zeta_j_rate,
        support,
        kin_slot_frame,
        kin_slot_component,
        rows,
        J,
        J_rate,
        True,
        scratch,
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
        gap = 1.0 - r * r
        damping_sq = damping * damping * gap * gap  # C1 ramp: see control/damped_inverse.py
        sigma_rate = 0.0  # u_min^T Jdot v_min
        for i in range(n):
            for j in range(n):
                sigma_rate += left[i, n - 1] * J_rate[i, j] * right_t[n - 1, j]
        damping_sq_rate = -4.0 * damping * damping * gap * r * sigma_rate / threshold
    report[R_DAMPING_SQ] = damping_sq
    if damping_sq == 0.0:
        for i in range(n):  # J^-1 = V diag(1 / sigma) U^T
            for j in range(n):
                acc = 0.0
                for k in range(n):
                    acc += right_t[k, i] * left[j, k] / sigma[k]
                inverse[i, j] = acc
        _matmul(inverse, J_rate, tmp_nn)  # d/dt J^-1 = -J^-1 Jdot J^-1
        _matmul(tmp_nn, inverse, inverse_rate)
        for i in range(n):
            for j in range(n):
                inverse_rate[i, j] = -inverse_rate[i, j]
    else:
        for i in range(n):
            sigma_vec[i] = 1.0 / (sigma[i] * sigma[i] + damping_sq)
        for i in range(n):  # A^-1 = V diag(1 / (sigma^2 + lambda^2)) V^T
            for j in range(n):
                acc = 0.0
                for k in range(n):
                    acc += right_t[k, i] * sigma_vec[k] * right_t[k, j]
                A_inv[i, j] = acc
        for i in range(n):  # J# = A^-1 J^T
            for j in range(n):
                acc = 0.0
                for k in range(n):
                    acc += A_inv[i, k] * J[j, k]
                inverse[i, j] = acc
        for i in range(n):  # Adot = Jdot^T J + J^T Jdot + d(lambda^2)/dt I
            for j in range(n):
                acc = 0.0
                for k in range(n):
                    acc += J_rate[k, i] * J[k, j] + J[k, i] * J_rate[k, j]
                A_rate[i, j] = acc + (damping_sq_rate if i == j else 0.0)
        _matmul(A_rate, inverse, tmp_nn)
        for i in range(n):  # Jdot^T - Adot J#
            for j in range(n):
                tmp_nn2[i, j] = J_rate[j, i] - tmp_nn[i, j]
        _matmul(A_inv, tmp_nn2, inverse_rate)  # d/dt J# = A^-1 (Jdot^T - Adot J#)

    # Reference velocity and acceleration, auxiliary error, eq. (eta_T).
    for i in range(n):
        u[i] = human_velocity[i] + k1 * phi_e[i]
    _matvec(inverse, u, qdot_r)
    if scalars[ANALYTIC] > 0.5:
        _matvec(J, qdot, task_velocity)
        for i in range(n):
            u_rate[i] = human_acceleration[i] + k1 * d_phi_e[i] * (
                human_velocity[i] - task_velocity[i]
            )
        _matvec(inverse_rate, u, qddot_r)
        _matvec(inverse, u_rate, tmp_n)
        for i in range(n):
            qddot_r[i] += tmp_n[i]
    elif scalars[HAS_PREVIOUS] > 0.5:
        for i in range(n):
            qddot_r[i] = (qdot_r[i] - previous_qdot_r[i]) / dt
    else:
        for i in range(n):
            qddot_r[i] = 0.0
    for i in range(n):
        eta[i] = qdot_r[i] - qdot[i]

    # Torque, eq. (robot_input), and the dynamic rate, eq. (zeta_y_update).
    slotine_li_from_chain(
        R,
        z,
        qdot,
        qdot_r,
        qddot_r,
        gravity,
        parent,
        support,
        dyn_slot_frame,
        dyn_slot_component,
        dyn_slot_joint,
        dyn_table,
        coulomb_smoothing,
        W_y,
        w,
        wd,
        half,
        scratch,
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
        acc = -scalars[SIGMA] * zeta_y[a]
        for i in range(n):
            acc += W_y[i, a] * eta[i]
        zeta_y_rate[a] = gamma_y[a] * acc
        finite = finite and np.isfinite(zeta_y_rate[a])
    for a in range(m1):
        finite = finite and np.isfinite(zeta_j_rate[a])
    if not finite:
        return STATUS_NON_FINITE

    # ICL data (after the checks: a rejected step leaves the window untouched too).
    ready = window_push(position, W_j, window_regressors, window_positions, window_count, dt, Y, U)
    report[R_ICL_READY] = 1.0 if ready else 0.0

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
        _solve_in_place(lhs, rhs)
        for a in range(m1):
            zeta_j[a] = rhs[a]
    for i in range(n):
        previous_qdot_r[i] = qdot_r[i]
    return STATUS_OK
