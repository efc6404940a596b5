"""Compiled (numba) kernels of the structural regressors.

These functions see only the *structure* of the arm: joint parents, the fixed rotation of each
joint origin, joint axes, which offset slot is expressed in which frame, and the table of lumped
parameters. They never see a length, offset, mass or inertia. Python wrappers with docstrings
live in :mod:`safesync.model.kinematic_regressor` and :mod:`safesync.model.dynamic_regressor`;
the notation follows ``docs/regressors.md``:

* joint ``i`` of the chain has world rotation ``R_i``, world axis ``z_i``, world angular velocity
  ``w_i = w_parent + z_i v_i`` and angular acceleration ``wd_i = wd_parent + z_i a_i +
  w_parent x z_i v_i``;
* offset slot ``s`` is the component ``c_s`` of a constant translation expressed in the frame of
  joint ``f_s``; its world direction is ``b_s = R_{f_s} e_{c_s}``, with ``db_s/dt = w_{f_s} x b_s``
  and ``d2b_s/dt2 = beta_s = wd_{f_s} x b_s + w_{f_s} x (w_{f_s} x b_s)``.

The ``*_from_chain`` functions take the chain quantities (R, z, w, wd) already computed, so a
caller that needs several regressors at one state (the controller step) computes the chain once.
They allocate nothing: scratch vectors are rows of a ``scratch`` array of shape
(``SCRATCH_ROWS``, 3). The public ``*_kernel`` functions allocate their workspace and call them.
"""

from __future__ import annotations

import numpy as np
from numba import njit

# Lumped dynamic parameter kinds (column 0 of the parameter table).
KIND_INERTIA = 0  # body k, inertia component c (Ixx, Ixy, Iyy, Ixz, Iyz, Izz), joint origin
KIND_FIRST_MOMENT = 1  # body k, first moment m c_c (joint frame)
KIND_FIRST_MOMENT_OFFSET = 2  # body k, first moment component c times offset slot s
KIND_MASS_OFFSET = 3  # body k, mass times offset slot s
KIND_MASS_OFFSET_OFFSET = 4  # body k, mass times offset slots s and t (s <= t)
KIND_VISCOUS = 5  # joint k, viscous friction coefficient
KIND_COULOMB = 6  # joint k, Coulomb friction level (smooth: tanh(v / epsilon))
KIND_ARMATURE = 7  # joint k, rotor armature (reflected inertia)

# Inertia basis: (row, column) of the non-zero entries of E_c, for c = Ixx, Ixy, Iyy, Ixz, Iyz, Izz.
INERTIA_ENTRIES = np.array([[0, 0], [0, 1], [1, 1], [0, 2], [1, 2], [2, 2]], dtype=np.int64)


SCRATCH_ROWS = 16
"""Rows of the (SCRATCH_ROWS, 3) scratch array the ``*_from_chain`` functions use."""


@njit(cache=True, inline="always")
def _cross(a, b, out):
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@njit(cache=True, inline="always")
def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True, inline="always")
def _triple(z, b, f):
    """z . (b x f)."""
    return (
        z[0] * (b[1] * f[2] - b[2] * f[1])
        + z[1] * (b[2] * f[0] - b[0] * f[2])
        + z[2] * (b[0] * f[1] - b[1] * f[0])
    )


@njit(cache=True)
def chain_rotations(q, idx_q, continuous, parent, fixed_rotation, axis, R, z):
    """World rotations ``R`` (n, 3, 3) and world joint axes ``z`` (n, 3) at configuration ``q``."""
    n = parent.shape[0]
    for i in range(n):
        if continuous[i]:
            c = q[idx_q[i]]
            s = q[idx_q[i] + 1]
        else:
            c = np.cos(q[idx_q[i]])
            s = np.sin(q[idx_q[i]])
        x, y, w = axis[i, 0], axis[i, 1], axis[i, 2]
        t = 1.0 - c
        # Rodrigues: Rot = c I + s [a]x + (1 - c) a a^T
        l00 = c + t * x * x
        l01 = t * x * y - s * w
        l02 = t * x * w + s * y
        l10 = t * x * y + s * w
        l11 = c + t * y * y
        l12 = t * y * w - s * x
        l20 = t * x * w - s * y
        l21 = t * y * w + s * x
        l22 = c + t * w * w
        p = parent[i]
        for r in range(3):
            if p < 0:
                b0 = fixed_rotation[i, r, 0]
                b1 = fixed_rotation[i, r, 1]
                b2 = fixed_rotation[i, r, 2]
            else:
                b0 = (
                    R[p, r, 0] * fixed_rotation[i, 0, 0]
                    + R[p, r, 1] * fixed_rotation[i, 1, 0]
                    + R[p, r, 2] * fixed_rotation[i, 2, 0]
                )  # noqa: E501
                b1 = (
                    R[p, r, 0] * fixed_rotation[i, 0, 1]
                    + R[p, r, 1] * fixed_rotation[i, 1, 1]
                    + R[p, r, 2] * fixed_rotation[i, 2, 1]
                )  # noqa: E501
                b2 = (
                    R[p, r, 0] * fixed_rotation[i, 0, 2]
                    + R[p, r, 1] * fixed_rotation[i, 1, 2]
                    + R[p, r, 2] * fixed_rotation[i, 2, 2]
                )  # noqa: E501
            R[i, r, 0] = b0 * l00 + b1 * l10 + b2 * l20
            R[i, r, 1] = b0 * l01 + b1 * l11 + b2 * l21
            R[i, r, 2] = b0 * l02 + b1 * l12 + b2 * l22
            z[i, r] = b0 * x + b1 * y + b2 * w


@njit(cache=True)
def chain_rates(v, a, parent, z, w, wd):
    """World angular velocities ``w`` and accelerations ``wd`` (n, 3) of every joint frame."""
    n = parent.shape[0]
    for i in range(n):
        p = parent[i]
        if p < 0:
            for r in range(3):
                w[i, r] = z[i, r] * v[i]
                wd[i, r] = z[i, r] * a[i]
        else:
            c0 = w[p, 1] * z[i, 2] - w[p, 2] * z[i, 1]
            c1 = w[p, 2] * z[i, 0] - w[p, 0] * z[i, 2]
            c2 = w[p, 0] * z[i, 1] - w[p, 1] * z[i, 0]
            w[i, 0] = w[p, 0] + z[i, 0] * v[i]
            w[i, 1] = w[p, 1] + z[i, 1] * v[i]
            w[i, 2] = w[p, 2] + z[i, 2] * v[i]
            wd[i, 0] = wd[p, 0] + z[i, 0] * a[i] + c0 * v[i]
            wd[i, 1] = wd[p, 1] + z[i, 1] * a[i] + c1 * v[i]
            wd[i, 2] = wd[p, 2] + z[i, 2] * a[i] + c2 * v[i]


@njit(cache=True)
def kinematic_columns_from_chain(R, w, slot_frame, slot_component, rows, out):
    """W_j from the chain: column s = rows of (w_{f_s} x b_s), b_s = R_{f_s} e_{c_s}."""
    for s in range(slot_frame.shape[0]):
        f = slot_frame[s]
        c = slot_component[s]
        b0, b1, b2 = R[f, 0, c], R[f, 1, c], R[f, 2, c]
        col0 = w[f, 1] * b2 - w[f, 2] * b1
        col1 = w[f, 2] * b0 - w[f, 0] * b2
        col2 = w[f, 0] * b1 - w[f, 1] * b0
        for r in range(rows.shape[0]):
            k = rows[r]
            out[r, s] = col0 if k == 0 else (col1 if k == 1 else col2)


@njit(cache=True)
def jacobian_from_chain(
    R,
    z,
    w,
    zeta,
    zeta_rate,
    support,
    slot_frame,
    slot_component,
    rows,
    jac,
    jac_rate,
    with_rate,
    scratch,
):
    """J-hat(q, zeta) and, when ``with_rate``, its time derivative along (v, zeta_rate).

    Column i of J-hat is z_i x r_i with r_i = sum over slots s moved by joint i of zeta_s b_s, so
    that J-hat v = W_j(q, v) zeta. Its derivative is (w_i x z_i) x r_i + z_i x dr_i/dt with
    dr_i/dt = sum zeta_s (w_{f_s} x b_s) + zeta_rate_s b_s. ``w`` is only read with ``with_rate``.
    """
    n = z.shape[0]
    r_i = scratch[0]
    rd_i = scratch[1]
    col = scratch[2]
    zd = scratch[3]
    tmp = scratch[4]
    for i in range(n):
        for k in range(3):
            r_i[k] = 0.0
            rd_i[k] = 0.0
        for s in range(slot_frame.shape[0]):
            f = slot_frame[s]
            if not support[f, i]:
                continue
            c = slot_component[s]
            b0, b1, b2 = R[f, 0, c], R[f, 1, c], R[f, 2, c]
            r_i[0] += zeta[s] * b0
            r_i[1] += zeta[s] * b1
            r_i[2] += zeta[s] * b2
            if with_rate:
                rd_i[0] += zeta[s] * (w[f, 1] * b2 - w[f, 2] * b1) + zeta_rate[s] * b0
                rd_i[1] += zeta[s] * (w[f, 2] * b0 - w[f, 0] * b2) + zeta_rate[s] * b1
                rd_i[2] += zeta[s] * (w[f, 0] * b1 - w[f, 1] * b0) + zeta_rate[s] * b2
        _cross(z[i], r_i, col)
        for r in range(rows.shape[0]):
            jac[r, i] = col[rows[r]]
        if with_rate:
            _cross(w[i], z[i], zd)
            _cross(zd, r_i, col)
            _cross(z[i], rd_i, tmp)
            for r in range(rows.shape[0]):
                jac_rate[r, i] = col[rows[r]] + tmp[rows[r]]


@njit(cache=True)
def _lumped_torques(
    R, z, w, wd, gravity, support, slot_frame, slot_component, slot_joint, table, sign, out, scratch
):
    """Adds sign * (columns of the lumped Newton-Euler torque regressor) to ``out`` (n, P).

    Body k (moved by joint k) with mass m, first moment h and inertia I about its joint origin,
    both in the joint frame, exerts on joint i in its support the torque
    z_i . (n_k + (p_k - p_i) x f_k), where a_k = sum_s d_s beta_s - g is the origin acceleration,
    f_k = m a_k + wd_k x h_w + w_k x (w_k x h_w), n_k = I_w wd_k + w_k x I_w w_k + h_w x a_k and
    p_k - p_i = sum over the offset slots between joints i and k of d_s b_s. Each lumped product
    (I_c, h_c, h_c d_s, m d_s, m d_s d_t) gets the coefficient that multiplies it.

    Each column belongs to one parameter kind, so the kinds are written in separate passes over
    the table, one inlined function each (the friction and armature columns are the caller's).
    A call per column instead costs 2-2.7x the whole regressor (numba increfs every array
    argument of every call); see docs/performance.md.
    """
    minus_g = scratch[13]
    for r in range(3):
        minus_g[r] = -gravity[r]
    _inertia_columns(R, z, w, wd, support, table, sign, out, scratch)
    _first_moment_columns(R, z, support, table, minus_g, sign, out, scratch)
    _offset_columns(
        R, z, w, wd, support, slot_frame, slot_component, slot_joint, table, minus_g, sign, out,
        scratch,
    )  # fmt: skip


@njit(cache=True, inline="always")
def _inertia_columns(R, z, w, wd, support, table, sign, out, scratch):
    """The KIND_INERTIA columns: z_i . R_k (E_c wd_b + w_b x E_c w_b), body-frame rates."""
    n = z.shape[0]
    wb = scratch[8]
    wdb = scratch[9]
    Ew = scratch[10]
    Ewd = scratch[11]
    nb = scratch[12]
    for p in range(table.shape[0]):
        if table[p, 0] != KIND_INERTIA:
            continue
        k = table[p, 1]
        c = table[p, 2]
        for r in range(3):
            wb[r] = R[k, 0, r] * w[k, 0] + R[k, 1, r] * w[k, 1] + R[k, 2, r] * w[k, 2]
            wdb[r] = R[k, 0, r] * wd[k, 0] + R[k, 1, r] * wd[k, 1] + R[k, 2, r] * wd[k, 2]
        ea = INERTIA_ENTRIES[c, 0]
        eb = INERTIA_ENTRIES[c, 1]
        for r in range(3):
            Ew[r] = 0.0
            Ewd[r] = 0.0
        Ew[ea] += wb[eb]
        Ewd[ea] += wdb[eb]
        if ea != eb:
            Ew[eb] += wb[ea]
            Ewd[eb] += wdb[ea]
        _cross(wb, Ew, nb)
        for r in range(3):
            nb[r] += Ewd[r]
        for i in range(n):
            if support[k, i]:
                # (R_k^T z_i) . n_b
                acc = 0.0
                for r in range(3):
                    acc += (
                        R[k, 0, r] * z[i, 0] + R[k, 1, r] * z[i, 1] + R[k, 2, r] * z[i, 2]
                    ) * nb[r]  # noqa: E501
                out[i, p] += sign * acc


@njit(cache=True, inline="always")
def _first_moment_columns(R, z, support, table, minus_g, sign, out, scratch):
    """The KIND_FIRST_MOMENT columns: z_i . (u_c x -g), u_c = R_k e_c."""
    n = z.shape[0]
    u = scratch[0]
    tmp = scratch[2]
    for p in range(table.shape[0]):
        if table[p, 0] != KIND_FIRST_MOMENT:
            continue
        k = table[p, 1]
        c = table[p, 2]
        for r in range(3):
            u[r] = R[k, r, c]
        _cross(u, minus_g, tmp)
        for i in range(n):
            if support[k, i]:
                out[i, p] += sign * _dot(z[i], tmp)


@njit(cache=True, inline="always")
def _offset_columns(
    R, z, w, wd, support, slot_frame, slot_component, slot_joint, table, minus_g, sign, out,
    scratch,
):  # fmt: skip
    """The columns with at least one offset slot s: h_c d_s, m d_s and m d_s d_t."""
    n = z.shape[0]
    u = scratch[0]
    f_c = scratch[1]
    tmp = scratch[2]
    tmp2 = scratch[3]
    bs = scratch[4]
    bt = scratch[5]
    beta_s = scratch[6]
    beta_t = scratch[7]
    for p in range(table.shape[0]):
        kind = table[p, 0]
        if kind < KIND_FIRST_MOMENT_OFFSET or kind > KIND_MASS_OFFSET_OFFSET:
            continue
        k = table[p, 1]
        c = table[p, 2]
        s = table[p, 3]
        t = table[p, 4]
        fs = slot_frame[s]
        js = slot_joint[s]
        for r in range(3):
            bs[r] = R[fs, r, slot_component[s]]
        _cross(w[fs], bs, tmp)
        _cross(w[fs], tmp, tmp2)
        _cross(wd[fs], bs, tmp)
        for r in range(3):
            beta_s[r] = tmp[r] + tmp2[r]
        if kind == KIND_FIRST_MOMENT_OFFSET:
            for r in range(3):
                u[r] = R[k, r, c]
            _cross(wd[k], u, f_c)
            _cross(w[k], u, tmp)
            _cross(w[k], tmp, tmp2)
            for r in range(3):
                f_c[r] += tmp2[r]
            _cross(u, beta_s, tmp)
            for i in range(n):
                if support[k, i]:
                    acc = _dot(z[i], tmp)
                    if not support[i, js]:
                        acc += _triple(z[i], bs, f_c)
                    out[i, p] += sign * acc
        elif kind == KIND_MASS_OFFSET:
            for i in range(n):
                if support[k, i] and not support[i, js]:
                    out[i, p] += sign * _triple(z[i], bs, minus_g)
        else:  # KIND_MASS_OFFSET_OFFSET
            ft = slot_frame[t]
            jt = slot_joint[t]
            for r in range(3):
                bt[r] = R[ft, r, slot_component[t]]
            _cross(w[ft], bt, tmp)
            _cross(w[ft], tmp, tmp2)
            _cross(wd[ft], bt, tmp)
            for r in range(3):
                beta_t[r] = tmp[r] + tmp2[r]
            for i in range(n):
                if not support[k, i]:
                    continue
                acc = 0.0
                if not support[i, js]:
                    acc += _triple(z[i], bs, beta_t)
                if s != t and not support[i, jt]:
                    acc += _triple(z[i], bt, beta_s)
                out[i, p] += sign * acc


@njit(cache=True, inline="always")
def friction_velocity(at_reference, qdot, qdot_r):
    """The velocity at which W_y's friction columns are evaluated: the measured qdot (the
    paper's law, ``controller.friction_velocity: measured``) or the reference qdot_r
    (``reference``). With f monotone per joint, (f(qdot) - f(qdot_r))^T (qdot - qdot_r) >= 0,
    so the difference the compensation leaves is passive (docs/theory.md)."""
    return qdot_r if at_reference else qdot


@njit(cache=True)
def slotine_li_from_chain(
    R, z, v, vr, ar, vf, gravity, parent, support, slot_frame, slot_component, slot_joint,
    table, coulomb_smoothing, out, w, wd, half, scratch,
):  # fmt: skip
    """W_y(q, v, vr, ar) with W_y zeta_y = M ar + C(q, v) vr + f(vf) + G (Christoffel C).

    The Newton-Euler regressor Y(q, v, a, g) = M a + h(q, v) + G is evaluated twice and
    polarized: h((v + vr)/2) - h((v - vr)/2) = C(q, v) vr for the Christoffel-consistent C, so
    W_y = Y(q, (v + vr)/2, ar, g) - Y(q, (v - vr)/2, 0, 0) + friction and armature columns.
    The friction columns (f_v,i vf_i, f_c,i tanh(vf_i / eps)) are taken at ``vf``: the
    measured v in the paper's law, or vr (``controller.friction_velocity: reference``,
    :func:`friction_velocity`). ``w``, ``wd`` (n, 3) and ``half`` (3, n) are work arrays;
    R, z come from chain_rotations.
    """
    n = parent.shape[0]
    half_sum = half[0]
    half_diff = half[1]
    zeros = half[2]
    for i in range(n):
        half_sum[i] = 0.5 * (v[i] + vr[i])
        half_diff[i] = 0.5 * (v[i] - vr[i])
        zeros[i] = 0.0
    zero_g = scratch[15]
    zero_g[0] = 0.0
    zero_g[1] = 0.0
    zero_g[2] = 0.0
    for i in range(out.shape[0]):
        for p in range(out.shape[1]):
            out[i, p] = 0.0
    chain_rates(half_sum, ar, parent, z, w, wd)
    _lumped_torques(
        R, z, w, wd, gravity, support, slot_frame, slot_component, slot_joint, table, 1.0, out,
        scratch,
    )  # fmt: skip
    chain_rates(half_diff, zeros, parent, z, w, wd)
    _lumped_torques(
        R, z, w, wd, zero_g, support, slot_frame, slot_component, slot_joint, table, -1.0, out,
        scratch,
    )  # fmt: skip
    for p in range(table.shape[0]):
        kind = table[p, 0]
        k = table[p, 1]
        if kind == KIND_VISCOUS:
            out[k, p] = vf[k]
        elif kind == KIND_COULOMB:
            out[k, p] = np.tanh(vf[k] / coulomb_smoothing)
        elif kind == KIND_ARMATURE:
            out[k, p] = ar[k]


@njit(cache=True)
def kinematic_regressor_kernel(
    q, v, idx_q, continuous, parent, fixed_rotation, axis, slot_frame, slot_component, rows, out
):
    """W_j(q, v): column s = rows of (w_{f_s} x b_s). ``out`` has shape (len(rows), S)."""
    n = parent.shape[0]
    R = np.empty((n, 3, 3))
    z = np.empty((n, 3))
    rates = np.empty((2, n, 3))
    chain_rotations(q, idx_q, continuous, parent, fixed_rotation, axis, R, z)
    chain_rates(v, v, parent, z, rates[0], rates[1])
    kinematic_columns_from_chain(R, rates[0], slot_frame, slot_component, rows, out)


@njit(cache=True)
def jacobian_estimate_kernel(
    q,
    v,
    zeta,
    zeta_rate,
    idx_q,
    continuous,
    parent,
    fixed_rotation,
    axis,
    support,
    slot_frame,
    slot_component,
    rows,
    jac,
    jac_rate,
    with_rate,
):
    """J-hat(q, zeta) and optionally its rate; see :func:`jacobian_from_chain`."""
    n = parent.shape[0]
    R = np.empty((n, 3, 3))
    z = np.empty((n, 3))
    rates = np.zeros((2, n, 3))
    scratch = np.empty((SCRATCH_ROWS, 3))
    chain_rotations(q, idx_q, continuous, parent, fixed_rotation, axis, R, z)
    if with_rate:
        chain_rates(v, v, parent, z, rates[0], rates[1])
    jacobian_from_chain(
        R,
        z,
        rates[0],
        zeta,
        zeta_rate,
        support,
        slot_frame,
        slot_component,
        rows,
        jac,
        jac_rate,
        with_rate,
        scratch,
    )


@njit(cache=True)
def slotine_li_regressor_kernel(
    q,
    v,
    vr,
    ar,
    friction_at_reference,
    gravity,
    idx_q,
    continuous,
    parent,
    fixed_rotation,
    axis,
    support,
    slot_frame,
    slot_component,
    slot_joint,
    table,
    coulomb_smoothing,
    out,
):
    """W_y(q, v, vr, ar), its friction columns at vr when ``friction_at_reference`` (else at
    v: :func:`friction_velocity`); see :func:`slotine_li_from_chain`."""
    n = parent.shape[0]
    R = np.empty((n, 3, 3))
    z = np.empty((n, 3))
    rates = np.empty((2, n, 3))
    half = np.empty((3, n))
    scratch = np.empty((SCRATCH_ROWS, 3))
    chain_rotations(q, idx_q, continuous, parent, fixed_rotation, axis, R, z)
    slotine_li_from_chain(
        R,
        z,
        v,
        vr,
        ar,
        friction_velocity(friction_at_reference, v, vr),
        gravity,
        parent,
        support,
        slot_frame,
        slot_component,
        slot_joint,
        table,
        coulomb_smoothing,
        out,
        rates[0],
        rates[1],
        half,
        scratch,
    )
