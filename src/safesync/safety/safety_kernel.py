"""The safety layer's per-tick checks in one compiled call, on typed records (numba).

Per running control tick the supervisor (:class:`~safesync.safety.supervisor.SafetySupervisor`)
asks, before it steps the controller, three questions of the delayed error e_pT [m] and the
joint speeds qdot [rad/s]:

* the predicted barrier margin, min(margin(e), margin(e + h (e - e_prev) / dt))
  (``margin_prediction.predicted_margin``);
* the predicted joint speeds h_v ahead, the largest in magnitude of now, the trend
  qdot + h_v (qdot - qdot_2) / (2 dt) and, when the last three differences alternate in sign
  and grow, the extrapolation along that growing alternation, each with the speed a stop whose
  torque is rate limited still adds (the jerk J_i of :class:`SafetyParameters`); and the stop test
  |qdot_pred,i| > f v_max,i (``margin_prediction.predicted_speed_into``,
  ``velocity_guard.speed_over_limit``);
* the velocity brake b_i = d_i (qdot_i - sign(qdot_i) f_b v_max,i) above f_b v_max,i
  (``velocity_guard.brake_torque``);

and :func:`safety_check` answers them in one call: it returns the predicted margin and the
joint over its speed limit (-1 if none), writes the brake b (subtracted from whatever torque is
sent this tick: the controller's or the stop law's) and the predicted speeds into
:class:`SafetyOutputs`, and advances :class:`SafetyState` (e_prev, the three-tick qdot history).
No law has a body here: each lives once, in the module named, and its Python wrapper
(``predicted_relative_margin``, ``predicted_speed``, ``velocity_brake``,
``joint_over_speed_limit``) calls the same compiled function.

The trend's rate is taken over two control periods (qdot_2 is two ticks old): it cancels the
bounded alternating ripple of a loop near its sampled-data limit, which a one-period difference
amplifies (:mod:`safesync.safety.joint_safety`); being blind to alternation, it missed a
*growing* one by a tick (a joint reached 1.07 of its limit), which the alternation term catches
(its derivation and the measurements: :mod:`safesync.safety.margin_prediction`).

Records, as in :mod:`safesync.control.step_kernel`: :class:`SafetyParameters` (the limits and
horizons, constant over a run), :class:`SafetyState` (what the checks remember between ticks),
:class:`SafetyOutputs`. Every array can be stacked with a leading dimension K for K scenarios in
lockstep; a batched engine calls, inside its own compiled loop over k, ``safety_check(error[k],
qdot[k], parameters, SafetyState(states.previous_error[k], states.qdot_history[k],
states.filled[k]), SafetyOutputs(outputs.brake[k], outputs.predicted_speed[k]))`` (views, no
copies; ``tests/test_safety_kernel.py`` runs it). :func:`neutral_parameters` is the record
of a supervisor without a joint safety record (``safety.stop_law: fixed``): horizon 0 (the
current margin), no velocity limit (no speed stop, no brake), so the same call serves both.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from safesync.compiled import entry_point
from safesync.exceptions import InputError
from safesync.safety.margin_prediction import (
    SPEED_HISTORY,
    checked_jerk,
    predicted_margin,
    predicted_speed_into,
)
from safesync.safety.velocity_guard import ENGAGE_FRACTION, brake_torque, speed_over_limit


class SafetyParameters(NamedTuple):
    """What the checks compare against (constant over a run; float64 C arrays).

    Attributes:
        bounds: k_m [m], (m,).
        velocity_limits: v_max,i [rad/s], (n,); <= 0 or inf: no limit on that joint.
        brake_gains: d_i [N m s/rad], (n,).
        stop_jerk: J_i [rad/s^3], (n,): the slowest rate at which a stop's rate-limited torque
            changes joint i's acceleration, R / m-hat_ii (inf: no torque rate limit).
        period_s: Control period dt [s].
        margin_horizon_s: Horizon h of the predicted margin [s] (0: the current margin).
        speed_horizon_s: Horizon h_v of the predicted joint speeds [s].
        speed_stop_fraction: f: stop above this fraction of the velocity limit [-].
        brake_fraction: f_b: the brake engages above this fraction of the limit [-].
    """

    bounds: np.ndarray
    velocity_limits: np.ndarray
    brake_gains: np.ndarray
    stop_jerk: np.ndarray
    period_s: float
    margin_horizon_s: float
    speed_horizon_s: float
    speed_stop_fraction: float
    brake_fraction: float


class SafetyState(NamedTuple):
    """What the checks remember between ticks (changed in place by :func:`safety_check`).

    Attributes:
        previous_error: e_pT of the previous check [m], (m,).
        qdot_history: qdot of the previous three checks [rad/s], (SPEED_HISTORY = 3, n): row r
            r + 1 ticks ago.
        filled: (2,) int64: [whether previous_error is set, how many history rows are set].
    """

    previous_error: np.ndarray
    qdot_history: np.ndarray
    filled: np.ndarray

    @classmethod
    def empty(cls, dof: int, task_dim: int) -> SafetyState:
        """A state with no history (the first check uses the current margin and speeds)."""
        return cls(np.zeros(task_dim), np.zeros((SPEED_HISTORY, dof)), np.zeros(2, dtype=np.int64))


class SafetyOutputs(NamedTuple):
    """What one check writes.

    Attributes:
        brake: b of the velocity brake [N m], (n,): subtract it from the torque sent this tick.
        predicted_speed: qdot_pred [rad/s], (n,).
    """

    brake: np.ndarray
    predicted_speed: np.ndarray

    @classmethod
    def empty(cls, dof: int) -> SafetyOutputs:
        """Zeroed outputs for ``dof`` joints."""
        return cls(np.zeros(dof), np.zeros(dof))


def neutral_parameters(bounds: np.ndarray, dof: int, period_s: float) -> SafetyParameters:
    """The record of a supervisor with no joint safety: the current margin, no speed stop, no
    brake (every velocity limit inf, every brake gain 0)."""
    return SafetyParameters(
        np.ascontiguousarray(bounds, dtype=np.float64),
        np.full(dof, np.inf),
        np.zeros(dof),
        np.full(dof, np.inf),
        float(period_s),
        0.0,
        0.0,
        1.0,
        ENGAGE_FRACTION,
    )


@njit(cache=True)
def reset_safety_state(state):
    """Forgets the history (after a stop: the next check starts afresh)."""
    state.filled[0] = 0
    state.filled[1] = 0


@njit(cache=True)
def safety_check(error, qdot, parameters, state, out):
    """One tick's checks (module docstring); advances ``state``, writes ``out``.

    Args:
        error: e_pT now [m], (m,), float64 C-contiguous.
        qdot: Joint speeds now [rad/s], (n,), float64 C-contiguous.
        parameters: :class:`SafetyParameters`.
        state: :class:`SafetyState`.
        out: :class:`SafetyOutputs`.

    Returns:
        (margin, speed_joint, braking): the predicted margin [-], the index of the joint whose
        predicted speed is above its stop fraction (-1: none), and whether the brake is non-zero.
    """
    p = parameters
    filled = state.filled
    margin = predicted_margin(
        error, state.previous_error, filled[0] > 0, p.bounds, p.period_s, p.margin_horizon_s
    )
    state.previous_error[:] = error
    filled[0] = 1
    history = state.qdot_history
    predicted_speed_into(
        qdot, history, filled[1], p.period_s, p.speed_horizon_s, p.stop_jerk, out.predicted_speed
    )
    for row in range(SPEED_HISTORY - 1, 0, -1):
        history[row] = history[row - 1]
    history[0] = qdot
    filled[1] = min(filled[1] + 1, SPEED_HISTORY)
    joint = speed_over_limit(out.predicted_speed, p.velocity_limits, p.speed_stop_fraction)
    braking = brake_torque(qdot, p.velocity_limits, p.brake_gains, p.brake_fraction, out.brake)
    return margin, joint, braking


def _checked_parameters(parameters: SafetyParameters, dof: int) -> SafetyParameters:
    """The record as float64 C arrays, its sizes and numbers checked."""
    bounds = np.ascontiguousarray(parameters.bounds, dtype=np.float64).reshape(-1)
    limits = np.ascontiguousarray(parameters.velocity_limits, dtype=np.float64).reshape(-1)
    gains = np.ascontiguousarray(parameters.brake_gains, dtype=np.float64).reshape(-1)
    if not (bounds.size and np.all(np.isfinite(bounds)) and np.all(bounds > 0)):
        raise InputError(f"bounds.k_m: expected finite bounds > 0 [m], got {bounds.tolist()}")
    if limits.shape != (dof,) or np.any(np.isnan(limits)):
        raise InputError(
            f"velocity limits: expected {dof} numbers (<= 0 or inf: no limit), got "
            f"{limits.tolist()}"
        )
    if gains.shape != (dof,) or not (np.all(np.isfinite(gains)) and np.all(gains >= 0)):
        raise InputError(f"brake gains: expected {dof} finite numbers >= 0, got {gains.tolist()}")
    times = {
        "period_s": (parameters.period_s, False),
        "margin_horizon_s": (parameters.margin_horizon_s, True),
        "speed_horizon_s": (parameters.speed_horizon_s, True),
        "speed_stop_fraction": (parameters.speed_stop_fraction, False),
        "brake_fraction": (parameters.brake_fraction, False),
    }
    for name, (value, zero_ok) in times.items():
        if not (math.isfinite(value) and (value > 0 or (zero_ok and value == 0))):
            raise InputError(f"{name}: expected a finite number {'>=' if zero_ok else '>'} 0, "
                             f"got {value!r}")  # fmt: skip
    jerk = checked_jerk(parameters.stop_jerk, dof)
    floats = (float(value) for value, _ in times.values())
    return SafetyParameters(bounds, limits, gains, jerk, *floats)


class SafetyChecks:
    """The per-tick checks of one supervisor: validated records around :func:`safety_check`.

    Args:
        parameters: The limits and horizons (see :class:`SafetyParameters`).
        dof: Number of joints n.

    Attributes:
        parameters: The checked record.
        state: What the checks remember (:class:`SafetyState`).
        outputs: What the last check or :meth:`brake` wrote (:class:`SafetyOutputs`).

    Raises:
        InputError: Bounds, limits, gains, horizons or fractions that are not valid numbers of
            the right sizes.
    """

    def __init__(self, parameters: SafetyParameters, dof: int) -> None:
        self.parameters = _checked_parameters(parameters, dof)
        task_dim = self.parameters.bounds.size
        self.state = SafetyState.empty(dof, task_dim)
        self.outputs = SafetyOutputs.empty(dof)
        self._error_shape = (task_dim,)
        self._qdot_shape = (dof,)
        self._check = entry_point(
            safety_check, self.outputs.brake, self.outputs.brake, self.parameters, self.state,
            self.outputs,
        )  # fmt: skip

    def _qdot(self, qdot: np.ndarray) -> np.ndarray:
        qdot = np.ascontiguousarray(qdot, dtype=np.float64)
        if qdot.shape != self._qdot_shape:
            raise InputError(
                f"safety check: expected qdot of shape {self._qdot_shape} [rad/s], got {qdot.shape}"
            )
        return qdot

    def check(self, error: np.ndarray, qdot: np.ndarray) -> tuple[float, int, bool]:
        """One tick's checks (:func:`safety_check`): advances the state, writes the outputs.

        Args:
            error: e_pT now [m], (m,).
            qdot: Joint speeds now [rad/s], (n,).

        Returns:
            (predicted margin [-], joint over its speed limit or -1, whether the brake engaged).
        """
        error = np.ascontiguousarray(error, dtype=np.float64)
        if error.shape != self._error_shape:
            raise InputError(
                f"safety check: expected e_pT of shape {self._error_shape} [m], got {error.shape}"
            )
        return self._check(error, self._qdot(qdot), self.parameters, self.state, self.outputs)

    def brake(self, qdot: np.ndarray) -> bool:
        """The velocity brake alone (``velocity_guard.brake_torque``) into ``outputs.brake``,
        for a tick that runs no check (a stopped one); whether it engaged."""
        p = self.parameters
        engaged = brake_torque(
            self._qdot(qdot), p.velocity_limits, p.brake_gains, p.brake_fraction, self.outputs.brake
        )
        return bool(engaged)

    def speed_reason(self, t: float, qdot: np.ndarray, joint: int, name: str) -> str:
        """Why the last check stopped on ``joint`` (its predicted speed, in the outputs, over
        the stop fraction of its velocity limit), in words: the ``JointSpeedFault``'s reason."""
        p = self.parameters
        predicted = self.outputs.predicted_speed[joint]
        return (
            f"joint {name!r} predicted at {predicted:.4g} rad/s in "
            f"{p.speed_horizon_s:.3g} s, above {p.speed_stop_fraction:g} of its velocity limit "
            f"{p.velocity_limits[joint]:.4g} rad/s (now {qdot[joint]:.4g} rad/s) at t = {t:.4f} s"
        )

    def reset(self) -> None:
        """Forgets the history (after a stop)."""
        reset_safety_state(self.state)
