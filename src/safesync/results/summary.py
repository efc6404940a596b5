"""The numbers of ``summary.json``: did the paper's claims hold on this run?

* ``max_abs_ep_over_km``: max over time of |e_p,i(t)| / k_m,i per axis, with the *true*
  (undelayed) error e_p = p_h(t) - p(t): below 1 means the safety bound held (Section III's
  objective e_p in Z). Taken over the *controlled* part of the run (before the first
  controlled stop) and the rows where p_h is known (all of a simulated run; a live run's from
  its first received sample on); ``max_abs_ep_over_km_after_stop`` is the same over the time
  after it (null when there was no stop).
* ``min_barrier_margin``: the smallest k_m,i - |e_pT,i| over the controlled part [m] (negative:
  the delayed error the barrier acts on crossed its bound).
* ``max_joint_speed_over_limit``: max over the whole run and the joints of |qdot_i| / velocity
  limit_i (null when the URDF has no velocity limits).
* ``min_joint_limit_margin_rad``: min over the whole run and the limited joints of
  min(q_i - q_min,i, q_max,i - q_i) [rad]: >= 0 while every joint is inside its URDF position
  limits (null when no joint has limits).
* ``min_jacobian_singular_value``: the smallest sigma_min(J-hat) the controller met [m/rad].
* ``max_torque_over_limit``: max over the whole run and the joints of |tau_i| / tau_max,i, with
  tau_max the torque limits the loop applies (``torque_limits``: the URDF effort limits, lowered
  to ``plant.torque_limits``, or ``safety.torque_limits`` in a supervised run); 1 where a
  command was clipped; null when the loop applies none (``simulation.torque_limits: none``).
* ``torque_saturated_rows``: the number of rows of the series where some |tau_i| is at (or
  beyond) its limit tau_max,i (null without limits). A supervised run's
  ``counters.saturated_steps`` counts the guard's clips of the *commanded* torque; this counts the
  recorded (applied) torque, in the ideal loop as in the supervised one.
* ``rms_ep_last10s`` / ``rms_epT_last10s``: sqrt(mean ||e||^2) over the last 10 s of the
  requested duration (or the whole run if shorter), the ultimate bound of e_p and the convergence
  of e_pT; null when the run stopped before reaching that window.
* ``zeta_j_rel_err``: |zeta_j-hat - zeta_j| / |zeta_j| per base parameter at the end, and
  ``zeta_j_max_rel_err`` its largest entry (inf for a parameter whose true value is 0, and large
  for one near 0: a URDF's rounding leaves base parameters of 1e-7 m).
* ``zeta_j_norm_rel_err``: ||zeta_j-hat - zeta_j|| / ||zeta_j|| (Euclidean norms [m] / [m]) at
  the end: the error measured against the parameter vector's own scale, finite whatever a single
  parameter's size (null when every true parameter is 0).

A recorded human (``human.source: recorded``) adds ``recording``: ``rows_read`` (data rows in
the file), ``rows_kept`` (rows of the trajectory: the run's window -T .. duration, its margins
and the first and last stamps), ``rows_outside_window`` (good rows read, checked and not kept),
``rows_removed`` (rows dropped by the repair, by reason: ``bad_rows``, ``duplicate_stamps``),
``rows_out_of_order`` (rows the repair put back in stamp order) and ``gaps`` (flagged);
rows_read = rows_kept + rows_removed + rows_outside_window.

Supervised runs (a ``channel`` or ``safety`` section) add ``faults`` (every controlled stop:
kind, reason, time_s), ``final_mode``, ``counters`` (the supervisor's, see
:class:`safesync.safety.supervisor.SupervisorCounters`), ``mode_fractions`` (share of control
steps running / holding / stopped) and ``channel`` (sent, lost, duplicated, ... messages). A
stop makes ``completed`` false and names the first stop in ``fault`` (when the simulation
itself did not fault); ``reached_duration`` says whether the simulation ran to its end. The
controller's diagnostics are NaN on the steps it did not run (stopped): the statistics below
skip them.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from safesync.safety.supervisor import Mode
from safesync.simulation.closed_loop import SimulationResult

LAST_WINDOW_S = 10.0
"""Length of the window of the ``*_last10s`` metrics [s]."""

END_TOLERANCE_S = 1e-6
"""A run whose last sample is this close to the requested duration reached its end [s]."""


class JointPositionLimits(NamedTuple):
    """The URDF position limits of the limited revolute joints, by their column of q.

    Attributes:
        columns: Index of each limited joint's angle in q (Pinocchio layout), int.
        lower, upper: Its limits [rad].
    """

    columns: np.ndarray
    lower: np.ndarray
    upper: np.ndarray


def _rms(errors: np.ndarray) -> float | None:
    errors = errors[np.all(np.isfinite(errors), axis=1)] if errors.ndim == 2 else errors
    if errors.size == 0:
        return None
    return float(np.sqrt(np.mean(np.sum(errors**2, axis=1))))


def _finite(values: np.ndarray) -> np.ndarray:
    return values[np.isfinite(values)]


def _controlled_part(series: dict[str, np.ndarray]) -> np.ndarray:
    """Rows before the first controlled stop (``mode`` = 2); every row without a ``mode``."""
    t = series["t"]
    mode = series.get("mode")
    controlled = np.ones(t.size, dtype=bool)
    if mode is not None and t.size:
        stopped = np.flatnonzero(np.asarray(mode) == int(Mode.STOPPED))
        if stopped.size:
            controlled[stopped[0] :] = False
    return controlled


def _bound_ratio(errors: np.ndarray, bounds: np.ndarray) -> np.ndarray:
    """max over rows of |e_i| / k_m,i per axis (NaN without rows)."""
    if errors.shape[0] == 0:
        return np.full(bounds.shape, np.nan)
    return np.max(np.abs(errors) / bounds, axis=0)


def _min_margin(errors: np.ndarray, bounds: np.ndarray) -> float | None:
    """min over rows and axes of k_m,i - |e_i| [m] (rows where the controller ran)."""
    finite = errors[np.all(np.isfinite(errors), axis=1)] if errors.size else errors
    if finite.shape[0] == 0:
        return None
    return float(np.min(bounds - np.abs(finite)))


def _speed_ratio(qdot: np.ndarray, limits: np.ndarray | None) -> float | None:
    """max over time and limited joints of |qdot_i| / limit_i (None without limits)."""
    if limits is None or qdot.shape[0] == 0:
        return None
    limits = np.asarray(limits, dtype=float)
    limited = np.isfinite(limits) & (limits > 0)
    if not np.any(limited):
        return None
    return float(np.max(np.abs(qdot[:, limited]) / limits[limited]))


def _limit_margin(q: np.ndarray, limits: JointPositionLimits | None) -> float | None:
    """min over time and limited joints of the distance to the nearer position limit [rad]."""
    if limits is None or q.shape[0] == 0 or limits.columns.size == 0:
        return None
    angles = q[:, limits.columns]
    return float(np.min(np.minimum(angles - limits.lower, limits.upper - angles)))


SATURATION_TOLERANCE = 1e-12
"""A torque within this relative distance of its limit is at the limit (a clipped value)."""


def _torque_metrics(tau: np.ndarray, limits: np.ndarray | None) -> dict[str, object]:
    """``max_torque_over_limit`` (max over rows and joints of |tau_i| / tau_max,i) and
    ``torque_saturated_rows`` (rows with some |tau_i| >= tau_max,i (1 - SATURATION_TOLERANCE)),
    rows with a non-finite torque skipped; both None without limits or rows."""
    if limits is None or tau.shape[0] == 0:
        return {"max_torque_over_limit": None, "torque_saturated_rows": None}
    finite = tau[np.all(np.isfinite(tau), axis=1)]
    ratio = np.abs(finite) / np.asarray(limits, dtype=float)
    if ratio.shape[0] == 0:
        return {"max_torque_over_limit": None, "torque_saturated_rows": None}
    at_limit = np.any(ratio >= 1.0 - SATURATION_TOLERANCE, axis=1)
    return {
        "max_torque_over_limit": float(np.max(ratio)),
        "torque_saturated_rows": int(np.count_nonzero(at_limit)),
    }


def _tracking_metrics(
    s: dict[str, np.ndarray],
    bounds: np.ndarray,
    duration_s: float,
    simulated: float,
    velocity_limits: np.ndarray | None,
) -> dict[str, object]:
    """The bound and tracking entries of the summary: max |e_p,i| / k_m,i while controlled and
    after a stop, the barrier margin, the joint speed over its limit, and the RMS of e_p and
    e_pT [m] over the last ``LAST_WINDOW_S`` of the requested run (null if not reached)."""
    t = s["t"]
    # The "last 10 s" window is the end of the *requested* run: a run that stopped before
    # reaching it has no value there (null), not a number over some other window.
    reached_end = simulated >= duration_s - END_TOLERANCE_S
    last = t >= duration_s - LAST_WINDOW_S if reached_end else np.zeros(t.size, dtype=bool)
    controlled = _controlled_part(s)
    # Rows without a known human (p_h NaN: a live run before its first sample) have no e_p; a
    # series without a p_h column (built by hand) has e_p on every row.
    p_h = s.get("p_h")
    known = np.all(np.isfinite(p_h), axis=1) if p_h is not None else np.ones(t.size, dtype=bool)
    ratio = _bound_ratio(s["e_p"][controlled & known], bounds)
    after = ~controlled & known
    after_stop = None if np.all(controlled) else _bound_ratio(s["e_p"][after], bounds)
    return {
        "max_abs_ep_over_km": ratio.tolist(),
        "max_abs_ep_over_km_after_stop": None if after_stop is None else after_stop.tolist(),
        "bounds_respected": bool(np.all(ratio < 1.0)),
        "min_barrier_margin": _min_margin(s["e_pT"][controlled], bounds),
        "max_joint_speed_over_limit": _speed_ratio(s["qdot"], velocity_limits),
        "rms_ep_last10s": _rms(s["e_p"][last]),
        "rms_epT_last10s": _rms(s["e_pT"][last]),
    }


def _estimate_metrics(
    s: dict[str, np.ndarray],
    zeta_j_true: np.ndarray,
    zeta_y_true: np.ndarray,
    names: dict[str, tuple[str, ...]],
) -> dict[str, object]:
    """The parameter entries of the summary: the final estimates, the true values and the
    relative errors of the kinematic ones, per parameter and of the vector (its norm)."""
    t = s["t"]
    zeta_j_final = s["zeta_j"][-1] if t.size else np.full(zeta_j_true.shape, np.nan)
    zeta_y_final = s["zeta_y"][-1] if t.size else np.full(zeta_y_true.shape, np.nan)
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.abs(zeta_j_final - zeta_j_true) / np.abs(zeta_j_true)
    scale = float(np.linalg.norm(zeta_j_true))
    norm_rel = float(np.linalg.norm(zeta_j_final - zeta_j_true)) / scale if scale > 0 else None
    return {
        "zeta_j_names": list(names["zeta_j"]),
        "zeta_j_final": zeta_j_final.tolist(),
        "zeta_j_true": zeta_j_true.tolist(),
        "zeta_j_rel_err": rel.tolist(),
        "zeta_j_max_rel_err": float(np.max(rel)) if rel.size else None,
        "zeta_j_norm_rel_err": norm_rel,
        "zeta_y_names": list(names["zeta_y"]),
        "zeta_y_final": zeta_y_final.tolist(),
        "zeta_y_true": zeta_y_true.tolist(),
    }


def _step_metrics(s: dict[str, np.ndarray]) -> dict[str, object]:
    """The controller's own entries: the final lambda_min(S), the smallest sigma_min(J-hat)
    [m/rad], the fraction of damped steps and the largest |tau_i| [N m]."""
    lambda_min = _finite(s["lambda_min"])
    sigma_min = _finite(s["sigma_min"])
    damping = _finite(s["damping_sq"])
    return {
        "lambda_min_final": float(lambda_min[-1]) if lambda_min.size else None,
        "min_jacobian_singular_value": float(np.min(sigma_min)) if sigma_min.size else None,
        "damped_fraction": float(np.mean(damping > 0)) if damping.size else None,
        "max_abs_tau": np.max(np.abs(s["tau"]), axis=0).tolist() if s["t"].size else None,
    }


def summarize(
    result: SimulationResult,
    bounds: np.ndarray,
    zeta_j_true: np.ndarray,
    zeta_y_true: np.ndarray,
    duration_s: float,
    names: dict[str, tuple[str, ...]],
    supervision: dict[str, Any] | None = None,
    velocity_limits: np.ndarray | None = None,
    position_limits: JointPositionLimits | None = None,
    torque_limits: np.ndarray | None = None,
) -> dict[str, object]:
    """Builds the summary dictionary of a run.

    Args:
        result: The simulation result (possibly ended by a fault).
        bounds: k_m [m].
        zeta_j_true: True kinematic base parameters (evaluation only).
        zeta_y_true: True dynamic base parameters (evaluation only).
        duration_s: Requested duration [s].
        names: ``zeta_j`` and ``zeta_y`` parameter names.
        supervision: ``SupervisedLoop.report()`` of a supervised run, else None.
        velocity_limits: The joint velocity limits [rad/s] (<= 0: none), for
            ``max_joint_speed_over_limit``.
        position_limits: The limited joints' columns of q and their limits, for
            ``min_joint_limit_margin_rad``.
        torque_limits: The torque limits the loop applies [N m] (None: none), for
            ``max_torque_over_limit`` and ``torque_saturated_rows``.
    """
    s = result.series
    t = s["t"]
    simulated = float(t[-1]) if t.size else 0.0
    fault = None
    if result.fault is not None:
        fault = {
            "kind": result.fault.kind,
            "reason": result.fault.reason,
            "time_s": result.fault.time_s,
        }
    summary: dict[str, object] = {
        "completed": bool(result.completed),
        "fault": fault,
        "duration_s": duration_s,
        "simulated_s": simulated,
        **_tracking_metrics(s, bounds, duration_s, simulated, velocity_limits),
        "min_joint_limit_margin_rad": _limit_margin(s["q"], position_limits),
        **_estimate_metrics(s, zeta_j_true, zeta_y_true, names),
        **_step_metrics(s),
        **_torque_metrics(s["tau"], torque_limits),
        "wall_s": result.wall_s,
        "realtime_factor": simulated / result.wall_s if result.wall_s > 0 else None,
    }
    if supervision is not None:
        faults = list(supervision["faults"])

        summary["reached_duration"] = bool(result.completed)
        summary["completed"] = bool(result.completed) and not faults
        if fault is None and faults:
            summary["fault"] = dict(faults[0])
        summary.update(supervision)
    return summary
