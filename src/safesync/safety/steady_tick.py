"""The supervisor's steady tick in one compiled call: a RUNNING tick on fresh data that no
guard stops, or nothing at all.

Most ticks of a supervised run are the same tick: the state RUNNING, the robot state finite,
the gate's newest sample covering t - T, the checks passing, the guard not limiting, no
transition but RUNNING -FRESH_SAMPLE-> RUNNING. :func:`steady_tick` runs that tick's compiled
parts in one call, each the function the Python path of
:meth:`SafetySupervisor.step_into <safesync.safety.supervisor.SafetySupervisor.step_into>`
calls (no second body of any rule):

1. the gate's freshness (:func:`~safesync.safety.sample_gate.covers`) and query
   (:func:`~safesync.human.delay_line.query_packed`, into the supervisor's query buffer);
2. the stamp order (the newest stamp not before the last used one), the sample's finiteness
   (:func:`~safesync.safety.finite_check.all_finite3`) and its age, t - newest <= max_age_s
   (plus the rounding allowance);
3. the checks (:func:`~safesync.safety.safety_kernel.safety_check`: predicted margin, joint
   speeds, brake) on e_pT = p_h(t - T) - p;
4. the controller's compute (:func:`~safesync.control.checked_step.checked_compute`), the
   guard (:func:`~safesync.safety.torque_guard.guard_into`, :func:`any_each`), the adaptive
   commit (:func:`~safesync.control.step_kernel.commit_step`, ``last_time = t``);
5. the copies the Python path makes into the tick's buffer (the unguarded torque, the
   reference) and of q (the last finite q a stop would hold).

It returns :data:`STEADY` only when every one of these is the steady case: fresh, in order,
finite, not stale, no speed stop, margin >= barrier_margin_stop, no brake, the controller OK,
the guard not limiting. Otherwise it returns the first reason (``LEFT_*``) and **changes no
state**: the checks' memory (:class:`~safesync.safety.safety_kernel.SafetyState`) and the
guard's previous torque are restored from copies taken before they advanced, and nothing was
committed, so the Python path then runs the whole tick from the start and takes whatever
transition the tick has (the state machine and its table stay the one place transitions
happen). What is left to Python on a steady tick: the transition's row
(:meth:`SafetySupervisor._take`), the counters, the projection (a Python rule) and the
tick's scalars in the buffer.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from safesync.compiled import entry_point
from safesync.control import step_kernel
from safesync.control.checked_step import checked_compute
from safesync.control.synchronization_controller import SynchronizationController
from safesync.human.delay_line import HumanSampleBuffer, query_packed
from safesync.human.sample_rule import UNAVAILABLE_NONE
from safesync.safety.finite_check import all_finite3
from safesync.safety.safety_kernel import SafetyChecks, SafetyState, safety_check
from safesync.safety.sample_gate import SampleGate, covers
from safesync.safety.supervised_buffer import SupervisedBuffer
from safesync.safety.torque_guard import TorqueGuard, any_each, guard_into

__all__ = ["LEFT_REASONS", "STEADY", "SteadyTick", "steady_tick"]

STEADY = 0
"""The steady tick was done (torque guarded, step committed, buffer written)."""
LEFT_NOT_FRESH = 1
LEFT_UNAVAILABLE = 2
LEFT_STAMP_ORDER = 3
LEFT_NON_FINITE_SAMPLE = 4
LEFT_STALE = 5
LEFT_JOINT_SPEED = 6
LEFT_MARGIN = 7
LEFT_BRAKE = 8
LEFT_CONTROLLER = 9
LEFT_GUARD = 10
LEFT_NOT_READY = 11

LEFT_REASONS = {
    LEFT_NOT_FRESH: "the newest sample does not cover t - T (a hold)",
    LEFT_UNAVAILABLE: "t - T older than the gate's retained history",
    LEFT_STAMP_ORDER: "the newest stamp is before the last used one",
    LEFT_NON_FINITE_SAMPLE: "the reference sample is not finite",
    LEFT_STALE: "the newest sample's age exceeds max_age_s",
    LEFT_JOINT_SPEED: "a predicted joint speed is over its stop fraction",
    LEFT_MARGIN: "the predicted barrier margin is below barrier_margin_stop",
    LEFT_BRAKE: "the velocity brake is engaged",
    LEFT_CONTROLLER: "the controller refused or failed the step",
    LEFT_GUARD: "the torque guard limited the command",
    LEFT_NOT_READY: "no sample yet, or no previous guarded torque",
}
"""Why :func:`steady_tick` left the tick to the Python path, by its return value."""


@njit(cache=True)
def _save_checks(state, saved):  # pragma: no cover - compiled
    saved.previous_error[:] = state.previous_error
    saved.qdot_history[:] = state.qdot_history
    saved.filled[:] = state.filled


@njit(cache=True)
def steady_tick(time, q, qdot, position, newest, last_used, delay_s, max_age_s, table, ring,
                first, hold_before_first, query, human_position, human_velocity,
                human_acceleration, error, checks_parameters, checks_state, checks_outputs,
                saved_checks, margin_stop, nq, structure, settings, state, control, scalars,
                command, previous, limits, lower, max_step, guarded, saved_previous,
                unguarded, sample, last_finite_q):  # fmt: skip  # pragma: no cover - compiled
    """One steady supervised tick (module docstring), or nothing changed.

    Args:
        time, q, qdot, position: The tick's checked inputs (finite, 1-D float64 C arrays).
        newest, last_used: The gate's newest stamp and the last used stamp [s] (-inf: none).
        delay_s, max_age_s: T and max_age_s plus the age rounding allowance [s].
        table, ring, first, hold_before_first: The gate's delay line
            (``SampleGate.query_arguments``).
        query, human_position, human_velocity, human_acceleration: The supervisor's query
            buffer (packed) and its three views.
        error, checks_parameters, checks_state, checks_outputs, saved_checks, margin_stop: The
            checks' scratch e_pT, records, a scratch copy of their state, barrier_margin_stop.
        nq, structure, settings, state, control, scalars: The controller's compiled records.
        command, previous, limits, lower, max_step: The guard's (``compiled_arguments``).
        guarded, saved_previous: The buffer's :class:`GuardedTorque`; a scratch copy of
            ``previous``.
        unguarded, sample, last_finite_q: The buffer's unguarded torque and packed reference,
            the supervisor's last finite q.

    Returns:
        (status, age): :data:`STEADY` or a ``LEFT_*`` reason; the sample's age t - newest [s].
    """
    age = time - newest
    tau = time - delay_s
    if not covers(newest, tau):
        return LEFT_NOT_FRESH, age
    if query_packed(table, ring, first, hold_before_first, tau, query) != UNAVAILABLE_NONE:
        return LEFT_UNAVAILABLE, age
    if newest < last_used:
        return LEFT_STAMP_ORDER, age
    if not all_finite3(human_position, human_velocity, human_acceleration):
        return LEFT_NON_FINITE_SAMPLE, age
    if age > max_age_s:
        return LEFT_STALE, age
    for i in range(error.shape[0]):
        error[i] = human_position[i] - position[i]
    _save_checks(checks_state, saved_checks)
    margin, speed_joint, braking = safety_check(
        error, qdot, checks_parameters, checks_state, checks_outputs
    )
    left = STEADY
    if speed_joint >= 0:
        left = LEFT_JOINT_SPEED
    elif not margin >= margin_stop:
        left = LEFT_MARGIN
    elif braking:
        left = LEFT_BRAKE
    else:
        status, _ = checked_compute(
            time, query[0, 0], q, qdot, position, human_position, human_velocity,
            human_acceleration, nq, structure, settings, state, control, scalars,
        )  # fmt: skip
        if status != step_kernel.STATUS_OK:
            left = LEFT_CONTROLLER
    if left == STEADY:
        saved_previous[:] = previous
        command[:] = control.torque
        guard_into(command, previous, True, limits, lower, max_step, guarded.torque,
                   guarded.saturated, guarded.rate_limited, guarded.non_finite)  # fmt: skip
        saturated, rate_limited, non_finite = any_each(
            guarded.saturated, guarded.rate_limited, guarded.non_finite
        )
        if saturated or rate_limited or non_finite:
            previous[:] = saved_previous
            left = LEFT_GUARD
    if left != STEADY:
        checks_state.previous_error[:] = saved_checks.previous_error
        checks_state.qdot_history[:] = saved_checks.qdot_history
        checks_state.filled[:] = saved_checks.filled
        return left, age
    step_kernel.commit_step(True, position, settings, state, control)
    state.last_time[0] = time
    unguarded[:] = control.torque
    sample[0, :] = query[0, :]
    last_finite_q[:] = q
    return STEADY, age


class SteadyTick:
    """:func:`steady_tick` for one supervisor: its scratch and the entry point resolved once.

    Args:
        controller, gate, checks, guard: The supervisor's parts (``gate`` a
            :class:`~safesync.safety.sample_gate.SampleGate`).
        query: The supervisor's own query buffer of the gate.
        max_age_s: The supervisor's max_age_s plus the age rounding allowance [s].
        margin_stop: ``safety.barrier_margin_stop``.
        nq: The configuration size.

    Attributes:
        steady_ticks: Ticks this object did (diagnostics and tests).
        left: Ticks it left to the Python path, per ``LEFT_*`` reason.
    """

    def __init__(
        self,
        controller: SynchronizationController,
        gate: SampleGate,
        checks: SafetyChecks,
        guard: TorqueGuard,
        query: HumanSampleBuffer,
        max_age_s: float,
        margin_stop: float,
        nq: int,
    ) -> None:
        self.controller, self.gate, self.checks, self.guard = controller, gate, checks, guard
        self.query = query
        self.max_age_s = float(max_age_s)
        self.margin_stop = float(margin_stop)
        self.delay_s = float(gate.delay_s)
        self.nq = int(nq)
        n, m = guard.limits.shape[0], query.dimension
        self._error = np.empty(m)
        self._saved_checks = SafetyState.empty(n, checks.parameters.bounds.shape[0])
        self._saved_previous = np.empty(n)
        self.steady_ticks = 0
        self.left: dict[int, int] = dict.fromkeys(LEFT_REASONS, 0)
        self._call = self._resolved(n)

    def _resolved(self, n: int):
        """:func:`steady_tick` resolved for the types :meth:`run` passes."""
        controller, query = self.controller, self.query
        vector = np.zeros(n)
        buffer = SupervisedBuffer(controller.new_buffer(), query.dimension)
        outputs, scalars = buffer.control.records
        table = query.packed
        return entry_point(
            steady_tick, 0.0, np.zeros(self.nq), vector, query.position, 0.0, 0.0, 0.0, 0.0,
            table, np.zeros(2, dtype=np.int64), table, True, table, query.position,
            query.velocity, query.acceleration, self._error, self.checks.parameters,
            self.checks.state, self.checks.outputs, self._saved_checks, 0.0, self.nq,
            controller.step_structure, controller.step_settings, controller.state, outputs,
            scalars, vector, vector, vector, vector, 1.0, buffer.guard, vector, vector,
            buffer.sample.packed, vector,
        )  # fmt: skip

    def run(
        self,
        time: float,
        q: np.ndarray,
        qdot: np.ndarray,
        position: np.ndarray,
        last_used: float | None,
        last_finite_q: np.ndarray,
        out: SupervisedBuffer,
    ) -> tuple[int, float, float]:
        """One :func:`steady_tick` on the parts' current arrays.

        Returns:
            (status, age [s], newest stamp [s]); ``LEFT_NOT_READY`` before any sample or
            any guarded torque (nothing called).
        """
        gate_arguments = self.gate.query_arguments()
        guard_arguments = self.guard.compiled_arguments()
        if gate_arguments is None or guard_arguments is None:
            self.left[LEFT_NOT_READY] += 1
            return LEFT_NOT_READY, math.inf, math.nan
        newest, table, ring, first, hold = gate_arguments
        command, previous, limits, lower, max_step = guard_arguments
        controller, checks, query = self.controller, self.checks, self.query
        outputs, scalars = out.control.records
        status, age = self._call(
            time, q, qdot, position, newest, -math.inf if last_used is None else last_used,
            self.delay_s, self.max_age_s, table, ring, first, hold, query.packed,
            query.position, query.velocity, query.acceleration, self._error,
            checks.parameters, checks.state, checks.outputs, self._saved_checks,
            self.margin_stop, self.nq, controller.step_structure, controller.step_settings,
            controller.state, outputs, scalars, command, previous, limits, lower, max_step,
            out.guard, self._saved_previous, out.unguarded_torque, out.sample.packed,
            last_finite_q,
        )  # fmt: skip
        if status == STEADY:
            self.steady_ticks += 1
        else:
            self.left[status] += 1
        return status, age, newest
