"""Joint velocity limits enforced by the torque: a brake that acts above a fraction of the limit.

The URDF's velocity limits v_max,i bound what the arm may do; the controller's law knows nothing
of them. The guard adds, on every joint whose speed exceeds ``fraction`` v_max,i, a braking
torque against the excess,

    tau_i <- tau_i - d_i (qdot_i - sign(qdot_i) fraction v_max,i)   if |qdot_i| > fraction v_max,i,

a damper of gain d_i = BRAKE_RATIO m_ii / dt on the joint's own inertia m_ii (from the nominal
model): for the sampled loop m (v+ - v) / dt = -d (v - v_c) the excess shrinks by the factor
(1 - BRAKE_RATIO) per control period, well inside the zero-order-hold limit d dt / m < 2. Below
the threshold the torque is untouched, so the guard changes nothing in a run that respects its
limits.
"""

from __future__ import annotations

import numpy as np

BRAKE_RATIO = 0.5
"""d_i dt / m_ii of the brake (the sampled damper diverges at 2)."""
ENGAGE_FRACTION = 0.8
"""The brake engages above this fraction of the velocity limit."""


def brake_gains(inertia_diagonal: np.ndarray, period_s: float) -> np.ndarray:
    """d_i = BRAKE_RATIO m_ii / dt [N m s/rad] from the nominal inertia's diagonal [kg m^2]."""
    return BRAKE_RATIO * np.asarray(inertia_diagonal, dtype=float) / period_s


def velocity_brake(
    torque: np.ndarray,
    qdot: np.ndarray,
    limits: np.ndarray,
    gains: np.ndarray,
    fraction: float = ENGAGE_FRACTION,
) -> np.ndarray:
    """The torque with the brake of the module docstring applied (a new array).

    Args:
        torque: Commanded torque [N m], (n,).
        qdot: Joint velocities [rad/s], (n,).
        limits: Velocity limits v_max,i [rad/s]; <= 0 or inf: no limit on that joint.
        gains: Brake gains d_i [N m s/rad].
        fraction: Engage threshold as a fraction of the limit.
    """
    limits = np.asarray(limits, dtype=float)
    threshold = fraction * limits
    limited = np.isfinite(limits) & (limits > 0)
    excess = np.where(limited, np.abs(qdot) - threshold, 0.0)
    brake = np.where(excess > 0, gains * excess * np.sign(qdot), 0.0)
    return np.asarray(torque, dtype=float) - brake
