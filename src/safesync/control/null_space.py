"""The null-space term of a redundant arm (n joints > m task axes): a secondary objective.

With J# the right inverse of J-hat (m x n, :func:`~safesync.control.damped_inverse.right_inverse`)
the reference velocity of the paper gains a term in the null space of J-hat,

    qdot_r  = J# u + P nu,           P = I - J# J-hat                 (n x n)
    qddot_r = (d/dt J#) u + J# udot + Pdot nu + P nudot,
    Pdot    = -((d/dt J#) J-hat + J# Jdot-hat),

so that J-hat qdot_r = u exactly when J# is the exact right inverse (lambda = 0: J-hat P = 0)
and the task-space loop of the paper is not changed by nu; only the joints' self-motion is.
nu is the secondary objective, a joint velocity [rad/s] with gain k_nu = ``null_space.gain``:

* ``posture``: nu = -k_nu (q - q_home) (q_home = q(0) by default), nudot = -k_nu qdot;
* ``joint_limits``: nu_i = -k_nu w_i (q_i - c_i), c_i the middle of joint i's range,
  w_i = (rho / r_i)^2 with r_i its half range and rho the smallest r_i (the gradient of
  H = 1/2 sum (rho (q_i - c_i) / r_i)^2; w_i = 0 for a joint without limits),
  nudot_i = -k_nu w_i qdot_i;
* ``manipulability``: nu = k_nu grad_q w(q), w = sqrt(det(J-hat J-hat^T)), nudot = 0 (below).

For ``manipulability`` the gradient is formed from the SVD J-hat = U diag(sigma) V^T and the
partial derivatives dJ/dq_k (the estimated Jacobian's rate along the unit velocity e_k):
dw/dq_k = sum_i (prod_{j != i} sigma_j) u_i^T (dJ/dq_k) v_i, bounded at singularities. Its rate
would need the Hessian of w; it is left out of qddot_r (``docs/deviations.md``).

Angles of continuous joints (cos, sin in Pinocchio's layout) are read as atan2 and posture
differences are wrapped into (-pi, pi].
"""

from __future__ import annotations

import numpy as np
from numba import njit

from safesync.control.linear_algebra import matmul_into, svd_into
from safesync.model.kernels import chain_rates, jacobian_from_chain

OBJECTIVE_NONE = 0
OBJECTIVE_POSTURE = 1
OBJECTIVE_JOINT_LIMITS = 2
OBJECTIVE_MANIPULABILITY = 3
OBJECTIVE_CODES = {
    "none": OBJECTIVE_NONE,
    "posture": OBJECTIVE_POSTURE,
    "joint_limits": OBJECTIVE_JOINT_LIMITS,
    "manipulability": OBJECTIVE_MANIPULABILITY,
}
"""``controller.null_space.objective`` -> the code the compiled step reads."""


@njit(cache=True)
def joint_angles(q, idx_q, continuous, angles):
    """The n joint angles [rad] of a configuration in Pinocchio's layout (out)."""
    for i in range(angles.shape[0]):
        k = idx_q[i]
        angles[i] = np.arctan2(q[k + 1], q[k]) if continuous[i] else q[k]


@njit(cache=True)
def wrapped(angle):
    """angle wrapped into (-pi, pi] [rad]."""
    return angle - 2.0 * np.pi * np.floor((angle + np.pi) / (2.0 * np.pi))


@njit(cache=True)
def posture_objective(angles, qdot, target, weights, continuous, gain, nu, nu_rate):
    """nu_i = -k_nu w_i (q_i - target_i) and its rate -k_nu w_i qdot_i (out), the ``posture``
    (w = 1) and ``joint_limits`` (w, target of the module docstring) objectives."""
    for i in range(nu.shape[0]):
        difference = angles[i] - target[i]
        if continuous[i]:
            difference = wrapped(difference)
        nu[i] = -gain * weights[i] * difference
        nu_rate[i] = -gain * weights[i] * qdot[i]


@njit(cache=True)
def manipulability_gradient(jacobian, partials, gain, nu, nu_rate):
    """nu = k_nu grad_q sqrt(det(J J^T)) (out), nu_rate = 0 (module docstring).

    Args:
        jacobian: J-hat, (m, n) [m/rad].
        partials: dJ-hat/dq_k for k = 0..n-1, (n, m, n) [m/rad^2].
        gain: k_nu.
        nu: Out, (n,).
        nu_rate: Out, zeros, (n,).
    """
    m = jacobian.shape[0]
    n = jacobian.shape[1]
    square = np.empty((3, m, m))
    gram, left, right_t = square[0], square[1], square[2]
    matmul_into(jacobian, jacobian.T, gram)
    eigen = np.empty(m)
    svd_into(gram, left, eigen, right_t)
    sigma = np.empty(m)
    for i in range(m):
        sigma[i] = np.sqrt(max(eigen[i], 0.0))
    # right singular vectors v_i = J^T u_i / sigma_i; w_i sigma_i = prod of the others.
    products = np.empty(m)
    for i in range(m):
        product = 1.0
        for j in range(m):
            if j != i:
                product *= sigma[j]
        products[i] = product
    column = np.empty(n)
    for k in range(n):
        nu[k] = 0.0
        nu_rate[k] = 0.0
    for i in range(m):
        if sigma[i] <= 0.0:
            continue
        for c in range(n):  # v_i
            acc = 0.0
            for r in range(m):
                acc += jacobian[r, c] * left[r, i]
            column[c] = acc / sigma[i]
        for k in range(n):
            acc = 0.0
            for r in range(m):
                for c in range(n):
                    acc += left[r, i] * partials[k, r, c] * column[c]
            nu[k] += gain * products[i] * acc


@njit(cache=True)
def jacobian_partials(R, z, zeta, structure, partials, scratch):
    """dJ-hat/dq_k (k = 0..n-1) at the chain (R, z), with the estimate zeta (out, (n, m, n)).

    Each is the rate of J-hat along the unit joint velocity e_k with zeta fixed
    (:func:`~safesync.model.kernels.jacobian_from_chain`).
    """
    n = z.shape[0]
    m = partials.shape[1]
    unit = np.zeros(n)
    rates = np.empty((2, n, 3))
    w, w_scratch = rates[0], rates[1]
    frozen = np.zeros(zeta.shape[0])
    jac = np.empty((m, n))
    for k in range(n):
        unit[k] = 1.0
        chain_rates(unit, unit, structure.parent, z, w, w_scratch)
        jacobian_from_chain(
            R, z, w, zeta, frozen, structure.support, structure.kinematic_slot_frame,
            structure.kinematic_slot_component, structure.task_rows, jac, partials[k], True,
            scratch,
        )  # fmt: skip
        unit[k] = 0.0


@njit(cache=True)
def add_null_space_term(jacobian, jacobian_rate, inverse, inverse_rate, nu, nu_rate, qdot_r,
                        qddot_r, with_acceleration):  # fmt: skip
    """qdot_r += P nu and, when ``with_acceleration``, qddot_r += Pdot nu + P nudot (module
    docstring), with P = I - J# J-hat.

    Args:
        jacobian: J-hat, (m, n).
        jacobian_rate: d/dt J-hat, (m, n).
        inverse: J#, (n, m).
        inverse_rate: d/dt J#, (n, m).
        nu: The objective's joint velocity [rad/s], (n,).
        nu_rate: Its rate [rad/s^2], (n,).
        qdot_r: In/out [rad/s], (n,).
        qddot_r: In/out [rad/s^2], (n,).
        with_acceleration: Add the acceleration terms (the analytic qddot_r).
    """
    n = nu.shape[0]
    m = jacobian.shape[0]
    task = np.empty((3, m))
    j_nu, j_nu_rate, jdot_nu = task[0], task[1], task[2]
    for r in range(m):
        a = 0.0
        b = 0.0
        c = 0.0
        for k in range(n):
            a += jacobian[r, k] * nu[k]
            b += jacobian[r, k] * nu_rate[k]
            c += jacobian_rate[r, k] * nu[k]
        j_nu[r] = a
        j_nu_rate[r] = b
        jdot_nu[r] = c
    for i in range(n):  # P nu = nu - J# (J nu)
        acc = nu[i]
        for r in range(m):
            acc -= inverse[i, r] * j_nu[r]
        qdot_r[i] += acc
    if not with_acceleration:
        return
    for i in range(n):  # Pdot nu + P nudot = -(d/dt J#) J nu - J# Jdot nu + nudot - J# J nudot
        acc = nu_rate[i]
        for r in range(m):
            acc -= inverse_rate[i, r] * j_nu[r] + inverse[i, r] * (jdot_nu[r] + j_nu_rate[r])
        qddot_r[i] += acc
