"""The numbers of ``summary.json``: did the paper's claims hold on this run?

* ``max_abs_ep_over_km``: max over time of |e_p,i(t)| / k_m,i per axis, with the *true*
  (undelayed) error e_p = p_h(t) - p(t): below 1 means the safety bound held (Section III's
  objective e_p in Z).
* ``rms_ep_last10s`` / ``rms_epT_last10s``: sqrt(mean ||e||^2) over the last 10 s (or the whole
  run if shorter), the ultimate bound of e_p and the convergence of e_pT.
* ``zeta_j_rel_err``: |zeta_j-hat - zeta_j| / |zeta_j| per base parameter at the end.
"""

from __future__ import annotations

import numpy as np

from safesync.simulation.closed_loop import SimulationResult


def _rms(errors: np.ndarray) -> float | None:
    if errors.size == 0:
        return None
    return float(np.sqrt(np.mean(np.sum(errors**2, axis=1))))


def summarize(
    result: SimulationResult,
    bounds: np.ndarray,
    zeta_j_true: np.ndarray,
    zeta_y_true: np.ndarray,
    duration_s: float,
    names: dict[str, tuple[str, ...]],
) -> dict[str, object]:
    """Builds the summary dictionary of a run.

    Args:
        result: The simulation result (possibly ended by a fault).
        bounds: k_m [m].
        zeta_j_true: True kinematic base parameters (evaluation only).
        zeta_y_true: True dynamic base parameters (evaluation only).
        duration_s: Requested duration [s].
        names: ``zeta_j`` and ``zeta_y`` parameter names.
    """
    s = result.series
    t = s["t"]
    simulated = float(t[-1]) if t.size else 0.0
    last = t >= simulated - 10.0 if t.size else np.zeros(0, dtype=bool)
    zeta_j_final = s["zeta_j"][-1] if t.size else np.full(zeta_j_true.shape, np.nan)
    zeta_y_final = s["zeta_y"][-1] if t.size else np.full(zeta_y_true.shape, np.nan)
    ratio = np.max(np.abs(s["e_p"]) / bounds, axis=0) if t.size else np.full(bounds.shape, np.nan)
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.abs(zeta_j_final - zeta_j_true) / np.abs(zeta_j_true)
    fault = None
    if result.fault is not None:
        fault = {
            "kind": result.fault.kind,
            "reason": result.fault.reason,
            "time_s": result.fault.time_s,
        }
    return {
        "completed": bool(result.completed),
        "fault": fault,
        "duration_s": duration_s,
        "simulated_s": simulated,
        "max_abs_ep_over_km": ratio.tolist(),
        "bounds_respected": bool(np.all(ratio < 1.0)),
        "rms_ep_last10s": _rms(s["e_p"][last]),
        "rms_epT_last10s": _rms(s["e_pT"][last]),
        "zeta_j_names": list(names["zeta_j"]),
        "zeta_j_final": zeta_j_final.tolist(),
        "zeta_j_true": zeta_j_true.tolist(),
        "zeta_j_rel_err": rel.tolist(),
        "zeta_j_max_rel_err": float(np.max(rel)) if rel.size else None,
        "zeta_y_names": list(names["zeta_y"]),
        "zeta_y_final": zeta_y_final.tolist(),
        "zeta_y_true": zeta_y_true.tolist(),
        "lambda_min_final": float(s["lambda_min"][-1]) if t.size else None,
        "sigma_min_min": float(np.min(s["sigma_min"])) if t.size else None,
        "damped_fraction": float(np.mean(s["damping_sq"] > 0)) if t.size else None,
        "max_abs_tau": np.max(np.abs(s["tau"]), axis=0).tolist() if t.size else None,
        "wall_s": result.wall_s,
        "realtime_factor": simulated / result.wall_s if result.wall_s > 0 else None,
    }
