"""Joint velocity limits enforced by the torque: a brake that acts above a fraction of the limit,
and the test that stops the arm before a joint reaches its limit.

The URDF's velocity limits v_max,i bound what the arm may do; the controller's law knows nothing
of them. The guard adds, on every joint whose speed exceeds ``fraction`` v_max,i, a braking
torque against the excess,

    tau_i <- tau_i - b_i,   b_i = d_i (qdot_i - sign(qdot_i) fraction v_max,i)
                            if |qdot_i| > fraction v_max,i, else 0,

a damper of gain d_i = BRAKE_RATIO m_ii / dt on the joint's own inertia m_ii (from the nominal
model): for the sampled loop m (v+ - v) / dt = -d (v - v_c) the excess shrinks by the factor
(1 - BRAKE_RATIO) per control period, well inside the zero-order-hold limit d dt / m < 2. Below
the threshold the torque is untouched, so the guard changes nothing in a run that respects its
limits. The brake b depends on qdot only, so it is computed before the command it is subtracted
from.

The stop test (:func:`speed_over_limit`): the supervisor stops when some joint's predicted speed
|qdot_pred,i| (:mod:`safesync.safety.margin_prediction`) exceeds ``stop_fraction`` v_max,i.

One body per law: :func:`brake_torque` and :func:`speed_over_limit` are compiled and are what
the supervisor's per-tick kernel (:mod:`safesync.safety.safety_kernel`) calls; the Python
functions validate their inputs and call them. A limit <= 0 or not finite means "no limit on
that joint" everywhere.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from safesync.control.validation import float_vector
from safesync.exceptions import InputError

BRAKE_RATIO = 0.5
"""d_i dt / m_ii of the brake (the sampled damper diverges at 2)."""
ENGAGE_FRACTION = 0.8
"""The brake engages above this fraction of the velocity limit."""


def brake_gains(inertia_diagonal: np.ndarray, period_s: float) -> np.ndarray:
    """d_i = BRAKE_RATIO m_ii / dt [N m s/rad] from the nominal inertia's diagonal [kg m^2]."""
    return BRAKE_RATIO * np.asarray(inertia_diagonal, dtype=float) / period_s


@njit(cache=True, inline="always")
def is_limited(limit):
    """Whether a velocity limit v_max,i [rad/s] is one (finite and > 0)."""
    return limit > 0.0 and limit < np.inf


@njit(cache=True)
def brake_torque(qdot, limits, gains, fraction, brake):
    """The brake b of the module docstring, written into ``brake``.

    Args:
        qdot: Joint velocities [rad/s], (n,).
        limits: Velocity limits v_max,i [rad/s], (n,); <= 0 or inf: no limit on that joint.
        gains: Brake gains d_i [N m s/rad], (n,).
        fraction: Engage threshold as a fraction of the limit [-].
        brake: Out, b [N m], (n,) (0 on joints below their threshold).

    Returns:
        Whether any b_i is non-zero (the brake engaged).
    """
    engaged = False
    for i in range(qdot.shape[0]):
        brake[i] = 0.0
        limit = limits[i]
        if not is_limited(limit):
            continue
        excess = abs(qdot[i]) - fraction * limit
        if excess > 0.0:
            brake[i] = gains[i] * excess * np.sign(qdot[i])
            engaged = engaged or brake[i] != 0.0
    return engaged


@njit(cache=True)
def speed_over_limit(speed, limits, stop_fraction):
    """The joint most above ``stop_fraction`` of its velocity limit, if any.

    Args:
        speed: (Predicted) joint speeds [rad/s], (n,).
        limits: Velocity limits v_max,i [rad/s], (n,); <= 0 or inf: no limit on that joint.
        stop_fraction: The fraction of the limit that triggers [-] (> 0).

    Returns:
        The index of the largest |speed_i| / (stop_fraction v_max,i) above 1 among the limited
        joints (the first on a tie), or -1 when none is above.
    """
    worst = -1
    largest = 1.0
    for i in range(speed.shape[0]):
        limit = limits[i]
        if not is_limited(limit):
            continue
        ratio = abs(speed[i]) / (stop_fraction * limit)
        if ratio > largest:
            worst = i
            largest = ratio
    return worst


def _fraction(value: float, name: str) -> float:
    if not (math.isfinite(value) and value > 0):
        raise InputError(f"{name}: expected a finite fraction > 0, got {value!r}")
    return float(value)


def velocity_brake(
    torque: np.ndarray,
    qdot: np.ndarray,
    limits: np.ndarray,
    gains: np.ndarray,
    fraction: float = ENGAGE_FRACTION,
) -> np.ndarray:
    """The torque with the brake of the module docstring applied, tau - b (a new array).

    Args:
        torque: Commanded torque [N m], (n,).
        qdot: Joint velocities [rad/s], (n,).
        limits: Velocity limits v_max,i [rad/s]; <= 0 or inf: no limit on that joint.
        gains: Brake gains d_i [N m s/rad].
        fraction: Engage threshold as a fraction of the limit.

    Raises:
        InputError: Vectors of different sizes, or a fraction that is not > 0.
    """
    tau = float_vector(torque, "torque")
    n = tau.shape[0]
    brake = np.empty(n)
    brake_torque(
        float_vector(qdot, "qdot", n),
        float_vector(limits, "velocity limits", n),
        float_vector(gains, "brake gains", n),
        _fraction(fraction, "fraction"),
        brake,
    )
    return tau - brake


def joint_over_speed_limit(
    speed: np.ndarray, limits: np.ndarray, stop_fraction: float
) -> int | None:
    """:func:`speed_over_limit` on validated vectors: the joint index, or None.

    Raises:
        InputError: Vectors of different sizes, or a fraction that is not > 0.
    """
    s = float_vector(speed, "speed")
    joint = speed_over_limit(
        s, float_vector(limits, "velocity limits", s.shape[0]), _fraction(stop_fraction, "fraction")
    )
    return None if joint < 0 else int(joint)
