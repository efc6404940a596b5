"""What the supervisor needs to act before the bound and within the joint limits.

A :class:`JointSafety` record bundles the three pieces of the safety layer that come from the
robot's limits and its nominal model (never from the plant):

* the prediction horizon of the barrier margin and of the joint speeds
  (:mod:`safesync.safety.margin_prediction`): two control periods (the next one, and the one
  in which the stop takes over), so a stop begins while the margin is still positive and before
  a joint reaches its velocity limit (a longer horizon, e.g. adding the stop's time constant,
  stopped the shipped spatial scenario on its start transient);
* the velocity brake (:mod:`safesync.safety.velocity_guard`) on the URDF velocity limits, with
  gains from the nominal inertia's diagonal (its smallest value along the path);
* the stop's jerk J_i = R / max m-hat_ii for the speed prediction: the torque rate limit R
  [N m/s] lets a stop change joint i's torque by at most R dt per period, so it cancels an
  acceleration a no faster than J_i (a torque step accelerates joint i by (M^-1)_ii >= 1 / m_ii
  per N m; the largest m-hat_ii along the path, the slowest), and the joint gains up to
  a^2 / (2 J_i) meanwhile (``margin_prediction.ramp_excess``);
* the critically damped stop (:mod:`safesync.safety.stop_law_design`): at the stop the nominal
  inertia's diagonal at q_stop gives Kp = omega^2 m_ii, Kd = 2 omega m_ii, and the nominal
  gravity G-hat(q) is its feed-forward (instead of the controller's estimate W_y(q, 0, 0, 0)
  zeta_y-hat, which is zero when nothing was known and has not been learned: measured on the UR5
  with zeta_y(0) = 0 and 0.4 rad/s limits, the arm then slid at 1.56 of its limit through the
  brake and the weak stop, whose damping gives way to the unmodelled gravity torque).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from safesync.safety.safety_kernel import SafetyParameters
from safesync.safety.stop_law_design import StopGains, critically_damped_stop, stop_bandwidth
from safesync.safety.velocity_guard import ENGAGE_FRACTION, brake_gains

SPEED_HORIZON_PERIODS = 2.0
"""Look-ahead of the barrier-margin prediction, in control periods."""
SPEED_STOP_FRACTION = 0.9
"""The supervisor stops when a joint's predicted speed exceeds this fraction of its limit."""


@dataclasses.dataclass(frozen=True, eq=False)
class JointSafety:
    """Velocity limits, brake, stop law and margin horizon of the supervisor.

    Attributes:
        velocity_limits: v_max,i [rad/s]; <= 0 or inf: that joint is not braked.
        brake_gains: d_i of the velocity brake [N m s/rad].
        inertia_diagonal: q -> diag M-hat(q) of the nominal model [kg m^2], for the stop gains;
            None: the stop keeps the fixed ``safety.stop_kp`` / ``stop_kd``.
        gravity_torque: q -> G-hat(q) of the nominal model [N m], the stop's feed-forward;
            None: the controller's estimate W_y(q, 0, 0, 0) zeta_y-hat.
        largest_inertia: max over the path of diag M-hat [kg m^2], (n,), for the stop's jerk
            bound (inf: unknown; then J_i = inf, the ramp is not predicted).
        stop_bandwidth: omega of the critically damped stop [rad/s].
        margin_horizon_s: Horizon of the predicted barrier margin [s].
        speed_horizon_s: Horizon of the predicted joint speeds [s] (SPEED_HORIZON_PERIODS
            control periods; the trend's rate is taken over two periods, which cancels the
            bounded alternating ripple of a loop near its sampled-data limit: a one-period
            difference stopped the shipped spatial scenario on it at t = 0.3 s; a *growing*
            alternation has its own term, :mod:`safesync.safety.margin_prediction`).
        speed_stop_fraction: Stop above this fraction of the velocity limit.
    """

    velocity_limits: np.ndarray
    brake_gains: np.ndarray
    inertia_diagonal: Callable[[np.ndarray], np.ndarray] | None
    gravity_torque: Callable[[np.ndarray], np.ndarray] | None
    largest_inertia: np.ndarray
    stop_bandwidth: float
    margin_horizon_s: float
    speed_horizon_s: float
    speed_stop_fraction: float = SPEED_STOP_FRACTION

    def stop_jerk(self, torque_rate_limit: float | None) -> np.ndarray:
        """J_i = R / max m-hat_ii [rad/s^3] (module docstring); inf without a rate limit or
        without a nominal inertia."""
        inertia = np.asarray(self.largest_inertia, dtype=float)
        if torque_rate_limit is None:
            return np.full(inertia.size, np.inf)
        known = np.isfinite(inertia) & (inertia > 0)
        return np.where(known, float(torque_rate_limit) / np.where(known, inertia, 1.0), np.inf)

    def check_parameters(
        self, bounds: np.ndarray, period_s: float, torque_rate_limit: float | None
    ) -> SafetyParameters:
        """The record of the per-tick checks (:mod:`safesync.safety.safety_kernel`).

        Args:
            bounds: k_m [m], (m,).
            period_s: Control period dt [s].
            torque_rate_limit: R [N m/s] of the torque guard (None: no rate limit).
        """
        return SafetyParameters(
            np.asarray(bounds, dtype=float),
            self.velocity_limits,
            self.brake_gains,
            self.stop_jerk(torque_rate_limit),
            float(period_s),
            self.margin_horizon_s,
            self.speed_horizon_s,
            self.speed_stop_fraction,
            ENGAGE_FRACTION,
        )

    def stop_gains(self, q_stop: np.ndarray) -> StopGains | None:
        """The critically damped stop at q_stop (None without a nominal inertia)."""
        if self.inertia_diagonal is None:
            return None
        return critically_damped_stop(self.inertia_diagonal(q_stop), self.stop_bandwidth)


def joint_safety(
    velocity_limits: np.ndarray,
    inertia_diagonal: Callable[[np.ndarray], np.ndarray] | None,
    path_configurations: np.ndarray,
    period_s: float,
    margin_horizon_s: float | None = None,
    gravity_torque: Callable[[np.ndarray], np.ndarray] | None = None,
) -> JointSafety:
    """Builds the record from the limits and the nominal inertia along the path.

    Args:
        velocity_limits: URDF velocity limits [rad/s].
        inertia_diagonal: q -> diag M-hat(q), or None (no brake, fixed stop gains).
        path_configurations: Configurations the run visits (the start at least), (K, nq).
        period_s: Control period [s].
        margin_horizon_s: Horizon of the margin prediction [s]; None = SPEED_HORIZON_PERIODS
            control periods (the next period, and the one in which the stop takes over).
        gravity_torque: q -> G-hat(q) of the nominal model, the stop's feed-forward, or None
            (the controller's gravity estimate).
    """
    limits = np.asarray(velocity_limits, dtype=float)
    omega = stop_bandwidth(period_s, limits)
    if inertia_diagonal is None:
        gains = np.zeros(limits.size)
        largest = np.full(limits.size, np.inf)
    else:
        diagonals = [inertia_diagonal(q) for q in path_configurations]
        gains = brake_gains(np.min(diagonals, axis=0), period_s)
        largest = np.max(diagonals, axis=0)
    horizon = (
        SPEED_HORIZON_PERIODS * period_s if margin_horizon_s is None else float(margin_horizon_s)
    )
    return JointSafety(
        limits,
        gains,
        inertia_diagonal,
        gravity_torque,
        largest,
        omega,
        horizon,
        SPEED_HORIZON_PERIODS * period_s,
    )
