"""Preflight of an experiment: will the reference be feasible for this robot?

Uses the true model (the user checking their own robot), never the controller:

* **start inside the bounds** — |e_p,i(0)| < k_m,i and |e_pT,i(0)| < k_m,i; the barrier is
  undefined otherwise, so a run is refused;
* **human bounds** — |p_h,i(t)| < k_h,i (the paper's Assumption 2), when k_h is given;
* **reachability** — inverse kinematics by continuation along p_h(t) (damped Newton from the
  previous solution, restarts on failure); a point whose best residual exceeds
  ``reach_tolerance`` is outside the workspace; the unreachable intervals are reported with
  their worst distance;
* **conditioning** — sigma_min and the condition number of J_p along the IK solution; points
  with sigma_min below ``singular_threshold`` are flagged as near-singular;
* **predicted failures** — sampled-data stability of the velocity and barrier terms, the
  first-tick torque, joint limits along the IK, missing limits
  (:mod:`safesync.preflight.failure_prediction`); each finding names the key to change and a
  value that would pass; a ``diverges`` finding predicts a failed run.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from safesync.assembly.assembly import ExperimentParts, build_controller, start_errors
from safesync.model.robot_model import RobotModel
from safesync.preflight import failure_prediction
from safesync.preflight.failure_prediction import DIVERGES, Finding
from safesync.preflight.friction_chatter import friction_chatter_findings
from safesync.preflight.plant_findings import plant_findings
from safesync.simulation.reference_ik import REACH_TOLERANCE_M, follow_reference


@dataclasses.dataclass(frozen=True)
class Interval:
    """A time interval [s] with the worst value of a quantity inside it."""

    start_s: float
    end_s: float
    worst: float


@dataclasses.dataclass(frozen=True)
class PreflightReport:
    """Result of :func:`preflight`.

    Attributes:
        start_error: e_p(0) [m].
        start_error_delayed: e_pT(0) [m].
        start_inside_bounds: Both start errors strictly inside k_m.
        human_within_bounds: |p_h| < k_h throughout (None when k_h is not given).
        human_bound_ratio: max over time of |p_h,i| / k_h,i per axis (None without k_h).
        unreachable_fraction: Fraction of reference samples outside the workspace.
        unreachable_intervals: Where, with the worst distance to the workspace [m].
        sigma_min_min: Smallest sigma_min(J_p) along the reference [m/rad].
        condition_max: Largest condition number of J_p along the reference.
        near_singular_intervals: Where sigma_min < threshold, with the smallest sigma_min.
        samples: Number of reference samples checked.
        findings: Predicted problems, each with the key to change and a passing value.
        min_joint_limit_margin_rad: Smallest distance of any joint to its URDF position limit
            along the reference's inverse kinematics [rad] (negative: the IK leaves a limit;
            None: no joint has limits). For a redundant arm this is the reference path's
            margin, along the minimum-norm IK continuation from q(0), not a prediction of the
            run's: the closed loop's self-motion is set by the null-space objective through the
            velocity loop, q_i - q_home,i ~ (torque model error)_i / (k_r,i k_nu) in steady
            state, which no kinematic check sees (docs/theory.md, "What check cannot predict
            on a redundant arm").
        min_joint_limit_margin_joint: The joint of that margin (None with it).
        self_motion_joints: Joints whose task-Jacobian column is zero at every reached sample
            (the task point on their axes): they move only by self-motion, held only by the
            null-space objective, and the reference IK never moves them.
    """

    start_error: list[float]
    start_error_delayed: list[float]
    start_inside_bounds: bool
    human_within_bounds: bool | None
    human_bound_ratio: list[float] | None
    unreachable_fraction: float
    unreachable_intervals: list[Interval]
    sigma_min_min: float
    condition_max: float
    near_singular_intervals: list[Interval]
    samples: int
    findings: list[Finding] = dataclasses.field(default_factory=list)
    min_joint_limit_margin_rad: float | None = None
    min_joint_limit_margin_joint: str | None = None
    self_motion_joints: list[str] = dataclasses.field(default_factory=list)

    @property
    def diverges(self) -> bool:
        """Whether a finding predicts that the run diverges."""
        return any(f.severity == DIVERGES for f in self.findings)

    @property
    def warnings(self) -> list[str]:
        """Readable warnings (empty when everything is fine)."""
        out = []
        if not self.start_inside_bounds:
            out.append(
                f"the start error e_p(0) = {self.start_error}, e_pT(0) = "
                f"{self.start_error_delayed} is not inside the bounds: the run is refused"
            )
        if self.human_within_bounds is False:
            ratio = ", ".join(f"{r:.4f}" for r in self.human_bound_ratio or [])
            out.append(
                "the human trajectory reaches or leaves its bounds k_h (Assumption 2 asks "
                f"|p_h,i| < k_h,i): max |p_h,i| / k_h,i = [{ratio}]"
            )
        for iv in self.unreachable_intervals:
            out.append(
                f"reference unreachable for t in [{iv.start_s:.2f}, {iv.end_s:.2f}] s "
                f"(up to {iv.worst:.4f} m outside the workspace)"
            )
        margin = self.min_joint_limit_margin_rad
        if margin is not None and margin < 0:
            out.append(
                f"the reference's inverse kinematics leaves a joint position limit by "
                f"{-margin:.4f} rad"
            )
        for iv in self.near_singular_intervals:
            out.append(
                f"near-singular Jacobian for t in [{iv.start_s:.2f}, {iv.end_s:.2f}] s "
                f"(sigma_min down to {iv.worst:.4f} m/rad)"
            )
        out.extend(
            f"{'predicted divergence: ' if f.severity == DIVERGES else ''}{f}"
            for f in self.findings
        )
        return out


def _intervals(t: np.ndarray, flags: np.ndarray, values: np.ndarray, worst) -> list[Interval]:
    out = []
    k = 0
    while k < flags.size:
        if flags[k]:
            j = k
            while j + 1 < flags.size and flags[j + 1]:
                j += 1
            out.append(Interval(float(t[k]), float(t[j]), float(worst(values[k : j + 1]))))
            k = j + 1
        else:
            k += 1
    return out


def unreachable_intervals(
    plant, human, end_s: float, q0: np.ndarray, seed: int = 0, sample_rate_hz: float = 10.0
) -> list[Interval]:
    """Where the reference p_h(t), t in [0, end_s], lies outside the reachable workspace.

    The same test as the preflight (the IK residual above ``REACH_TOLERANCE_M``), at a coarser
    rate and with one restart, cheap enough to shade every run's figures.

    Args:
        plant: The true plant.
        human: The human trajectory p_h(t).
        end_s: Last time checked [s].
        q0: Initial configuration the IK continues from [rad].
        seed: Seed of the IK restart.
        sample_rate_hz: Reference samples per second.
    """
    t = np.linspace(0.0, end_s, max(2, int(end_s * sample_rate_hz) + 1))
    motion = follow_reference(plant, human, t, q0, seed, restarts=1)
    return _intervals(t, motion.residual > REACH_TOLERANCE_M, motion.residual, np.max)


def _findings(parts: ExperimentParts, motion, start_error: np.ndarray) -> list[Finding]:
    config = parts.config
    if config is None:
        return []
    plant = parts.robot.plant
    q0 = parts.initial_state.q
    reached = motion.q[motion.residual <= REACH_TOLERANCE_M]
    configurations = np.vstack([q0[None, :], reached])
    start_key = "initial.q" if config.initial.q is not None else "initial.p"
    return [
        *failure_prediction.velocity_loop_findings(config, plant, configurations),
        *failure_prediction.barrier_stiffness_findings(config, plant, configurations, start_error),
        *failure_prediction.plant_integrator_findings(config, plant, configurations),
        *friction_chatter_findings(config, plant, configurations, parts.human, motion.t),
        *failure_prediction.gravity_hold_findings(config, plant, configurations),
        *failure_prediction.first_tick_findings(
            config, parts, lambda: build_controller(config, parts.robot, parts.initial_state.q)
        ),
        *failure_prediction.adaptation_transient_findings(
            config, parts, lambda: build_controller(config, parts.robot, parts.initial_state.q)
        ),
        *failure_prediction.joint_limit_findings(plant, motion, q0, start_key),
        *failure_prediction.missing_limit_findings(plant, motion),
        *failure_prediction.idle_gains_auto_findings(config),
        *plant_findings(parts, configurations),
        *failure_prediction.task_bandwidth_findings(config, parts.human, motion.t),
    ]


def preflight(
    parts: ExperimentParts,
    bounds: np.ndarray,
    human_bounds: np.ndarray | None,
    sample_rate_hz: float = 20.0,
    singular_threshold: float = 0.05,
    seed: int = 0,
) -> PreflightReport:
    """Checks the reference against the robot before anything runs.

    Args:
        parts: The assembled experiment.
        bounds: k_m [m].
        human_bounds: k_h [m] or None.
        sample_rate_hz: Reference samples per second checked.
        singular_threshold: sigma_min [m/rad] below which J_p counts as near-singular.
        seed: Seed of the IK restarts.
    """
    plant = parts.robot.plant
    state = parts.initial_state
    e0, eT0 = start_errors(parts)
    inside = bool(np.all(np.abs(e0) < bounds) and np.all(np.abs(eT0) < bounds))
    duration = parts.simulation.duration
    t = np.linspace(0.0, duration, int(duration * sample_rate_hz) + 1)
    motion = follow_reference(plant, parts.human, t, state.q, seed)
    residual = motion.residual
    sigma = np.zeros(t.size)
    condition = np.zeros(t.size)
    human_peak = np.zeros(bounds.size)
    for k, tk in enumerate(t):
        human_peak = np.maximum(human_peak, np.abs(parts.human.sample(float(tk)).position))
        s = np.linalg.svd(plant.task_kinematics(motion.q[k]).jacobian, compute_uv=False)
        sigma[k] = s[-1]
        condition[k] = s[0] / s[-1] if s[-1] > 0 else np.inf
    unreachable = residual > REACH_TOLERANCE_M
    singular = (sigma < singular_threshold) & ~unreachable
    findings = _findings(parts, motion, np.asarray(eT0))
    margin, margin_joint = _limit_margin(parts.robot, motion.q)
    return PreflightReport(
        findings=findings,
        start_error=e0.tolist(),
        start_error_delayed=np.asarray(eT0).tolist(),
        start_inside_bounds=inside,
        human_within_bounds=None
        if human_bounds is None
        else bool(np.all(human_peak < human_bounds)),
        human_bound_ratio=None if human_bounds is None else (human_peak / human_bounds).tolist(),
        unreachable_fraction=float(np.mean(unreachable)),
        unreachable_intervals=_intervals(t, unreachable, residual, np.max),
        sigma_min_min=float(sigma.min()),
        condition_max=float(condition.max()),
        near_singular_intervals=_intervals(t, singular, sigma, np.min),
        samples=int(t.size),
        min_joint_limit_margin_rad=margin,
        min_joint_limit_margin_joint=margin_joint,
        self_motion_joints=_self_motion_joints(parts.robot, motion.q[~unreachable]),
    )


def _limit_margin(robot: RobotModel, configurations: np.ndarray) -> tuple[float | None, str | None]:
    """min over the configurations and the limited joints of the distance to the nearer URDF
    position limit [rad], and that joint's name ((None, None) when no joint has limits)."""
    lower, upper = robot.joint_position_limits()
    limited = np.flatnonzero(np.isfinite(lower) & np.isfinite(upper))
    if not limited.size or configurations.shape[0] == 0:
        return None, None
    angles = np.array([robot.joint_angles(q) for q in configurations])[:, limited]
    margins = np.minimum(angles - lower[limited], upper[limited] - angles)
    joint = limited[int(np.argmin(margins.min(axis=0)))]
    return float(margins.min()), robot.plant.model.names[int(joint) + 1]


def _self_motion_joints(robot: RobotModel, configurations: np.ndarray) -> list[str]:
    """The joints whose column of J_p is zero (norm below 1e-9 m/rad) at every configuration
    (none for a square arm, whose J_p is invertible along a checked path)."""
    if not robot.redundant or configurations.shape[0] == 0:
        return []
    columns = np.max(
        [np.linalg.norm(robot.plant.task_kinematics(q).jacobian, axis=0) for q in configurations],
        axis=0,
    )
    return [robot.plant.model.names[int(i) + 1] for i in np.flatnonzero(columns < 1e-9)]
