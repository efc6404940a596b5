"""Gains of the controlled stop from the nominal model: a critically damped stop at a stated
bandwidth, so that a stop from speed does not swing past the joint limits.

The stop law tau = G-hat(q) + Kp (q_stop - q) - Kd qdot acts on each joint like
m_ii x'' = -Kp x - Kd x'. With Kp_i = omega^2 m_ii and Kd_i = 2 omega m_ii (m_ii the nominal
inertia's diagonal at the stop) the joint is critically damped at the bandwidth omega: from the
speed v it comes to rest without oscillating, its largest excursion being v / (e omega) (at
t = 1 / omega), where e is Euler's number. The bandwidth is

    omega = min(STOP_BANDWIDTH_PERIODS / dt, max(MIN_BANDWIDTH, max_i v_max,i / (e * margin))),

fast enough that a stop from the velocity limit v_max moves at most ``margin`` [rad], and at most
a fraction of the control rate (the sampled PD stays well inside its stability region:
Kd dt / m = 2 omega dt <= 0.4).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from safesync.exceptions import InputError

STOP_BANDWIDTH_PERIODS = 0.2
"""Largest omega dt of the stop."""
MIN_BANDWIDTH = 2.0
"""Smallest stop bandwidth [rad/s]."""
STOP_EXCURSION_RAD = 0.2
"""Largest joint excursion of a stop from the velocity limit [rad] the bandwidth aims at."""


class StopGains(NamedTuple):
    """Gains of the controlled stop.

    Attributes:
        kp: Position gains [N m/rad], (n,).
        kd: Damping gains [N m s/rad], (n,).
        bandwidth: omega [rad/s].
    """

    kp: np.ndarray
    kd: np.ndarray
    bandwidth: float


def stop_bandwidth(
    period_s: float, velocity_limits: np.ndarray, margin_rad: float = STOP_EXCURSION_RAD
) -> float:
    """omega of the module docstring [rad/s]."""
    limits = np.asarray(velocity_limits, dtype=float)
    limited = limits[np.isfinite(limits) & (limits > 0)]
    needed = float(np.max(limited)) / (np.e * margin_rad) if limited.size else MIN_BANDWIDTH
    return min(STOP_BANDWIDTH_PERIODS / period_s, max(MIN_BANDWIDTH, needed))


def critically_damped_stop(inertia_diagonal: np.ndarray, bandwidth: float) -> StopGains:
    """Kp = omega^2 m_ii, Kd = 2 omega m_ii."""
    m = np.asarray(inertia_diagonal, dtype=float)
    return StopGains(bandwidth**2 * m, 2.0 * bandwidth * m, float(bandwidth))


def fixed_stop_gain(value: float | Sequence[float], size: int, name: str) -> np.ndarray:
    """``safety.stop_kp`` or ``safety.stop_kd`` (``name``) as ``size`` gains, finite and >= 0
    (one number: the same for every joint), the stop's gains without a nominal model.

    Raises:
        InputError: Not one number or ``size`` of them, finite and >= 0; names the key.
    """
    array = np.array(value, dtype=float).reshape(-1)
    if array.size == 1:
        array = np.full(size, float(array[0]))
    if array.shape != (size,) or not np.all(np.isfinite(array)) or np.any(array < 0):
        raise InputError(
            f"safety.{name}: expected a number or {size} finite numbers >= 0, got "
            f"{np.asarray(value).tolist()}"
        )
    return array
