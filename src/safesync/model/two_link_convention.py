"""The paper's planar 2-link parametrization, and its map to safesync's base parameters.

The paper (Section IV) gives zeta_y(0) with 7 entries but no order; its values read as
[a1, a2, a3, f_v1, g a4, g a5, f_v2] of the classic 2-link set

    a1 = I1 + I2 + m1 lc1^2 + m2 (l1^2 + lc2^2),  a2 = I2 + m2 lc2^2,  a3 = m2 l1 lc2,
    a4 = m1 lc1 + m2 l1,  a5 = m2 lc2,

with I_i about the centre of mass, q1 from the world x axis, q2 relative, gravity g along -y.
In that set M = [[a1 + 2 a3 c2, a2 + a3 c2], [a2 + a3 c2, a2]], C = a3 s2 [[-q2dot, -(q1dot +
q2dot)], [q1dot, 0]], G = [g a4 c1 + g a5 c12, g a5 c12], f = [f_v1 q1dot, f_v2 q2dot].

safesync's base parameters for the same arm are [link1.Izz + m2 l1^2, m1 lc1 + m2 l1, link2.Izz,
m2 lc2, m2 lc2 l1, f_v1, f_v2] (inertias about the joint origins). Rather than hard-coding that
correspondence, :func:`two_link_to_base_matrix` finds the invertible A with
W_y(x) A = Y_2link(x) over random states and checks it reproduces every state, so
zeta_base = A zeta_2link holds for any robot whose structure is the planar 2-link arm.
"""

from __future__ import annotations

import numpy as np

from safesync.exceptions import InputError
from safesync.model.dynamic_regressor import DynamicRegressor
from safesync.model.structure import random_configurations

TWO_LINK_NAMES = ("a1", "a2", "a3", "f_v1", "g*a4", "g*a5", "f_v2")


def two_link_regressor(q, qdot, qdot_r, qddot_r, gravity: float = 9.81) -> np.ndarray:
    """Closed-form Slotine-Li regressor of the planar 2-link arm in the paper's order.

    Args:
        q: Joint angles [rad], shape (2,).
        qdot: Joint velocities [rad/s].
        qdot_r: Reference velocities [rad/s].
        qddot_r: Reference accelerations [rad/s^2].
        gravity: |g| along -y [m/s^2]; unused, since the paper's gravity parameters carry g.

    Returns:
        Y, shape (2, 7), with Y [a1, a2, a3, f_v1, g a4, g a5, f_v2] = M qddot_r + C qdot_r + G + f.
    """
    del gravity  # the paper's gravity parameters carry g
    c1, c2, c12 = np.cos(q[0]), np.cos(q[1]), np.cos(q[0] + q[1])
    s2 = np.sin(q[1])
    v1, v2 = qdot
    r1, r2 = qdot_r
    a1, a2 = qddot_r
    Y = np.zeros((2, 7))
    Y[0, 0] = a1
    Y[0, 1] = a2
    Y[1, 1] = a1 + a2
    Y[0, 2] = c2 * (2 * a1 + a2) - s2 * (v2 * r1 + (v1 + v2) * r2)
    Y[1, 2] = c2 * a1 + s2 * v1 * r1
    Y[0, 3] = v1
    Y[0, 4] = c1
    Y[0, 5] = c12
    Y[1, 5] = c12
    Y[1, 6] = v2
    return Y


def two_link_to_base_matrix(dynamic: DynamicRegressor, samples: int = 40) -> np.ndarray:
    """The matrix A with zeta_base = A zeta_2link for a robot of planar 2-link structure.

    Args:
        dynamic: The robot's dynamic regressor (7 base parameters, gravity along -y).
        samples: Random states used to fit and check A.

    Returns:
        A, shape (7, 7).

    Raises:
        InputError: The robot does not have the structure of the paper's planar 2-link arm.
    """
    structure = dynamic.structure
    if structure.dof != 2 or dynamic.size != 7 or np.any(structure.continuous):
        continuous = [
            name for name, c in zip(structure.joint_names, structure.continuous, strict=True) if c
        ]
        reason = (
            f"joint(s) {', '.join(map(repr, continuous))} are continuous (unbounded angles); the "
            "paper's arm has revolute joints"
            if continuous and structure.dof == 2 and dynamic.size == 7
            else f"this robot has {structure.dof} joints and {dynamic.size} base parameters"
        )
        raise InputError(
            "initial.zeta_y_convention: the paper_2link convention needs a planar 2-link arm "
            f"with revolute joints and 7 dynamic base parameters; {reason} (use "
            "initial.zeta_y_convention: base)"
        )
    rng = np.random.default_rng(7)
    qs = random_configurations(structure, samples, rng)
    g = float(np.linalg.norm(dynamic.gravity))
    W_rows, Y_rows = [], []
    for q in qs:
        v, vr, ar = rng.standard_normal((3, 2))
        W_rows.append(dynamic.regressor(q, v, vr, ar))
        Y_rows.append(two_link_regressor(q, v, vr, ar, g))
    W = np.vstack(W_rows)
    Y = np.vstack(Y_rows)
    A, *_ = np.linalg.lstsq(W, Y, rcond=None)
    misfit = np.abs(W @ A - Y).max()
    if misfit > 1e-8 * max(1.0, np.abs(Y).max()) or np.linalg.cond(A) > 1e8:
        raise InputError(
            "the paper_2link convention does not fit this robot's dynamics (misfit "
            f"{misfit:.2e}): it needs the planar 2-link structure with gravity along -y"
        )
    return A
