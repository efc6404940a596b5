"""The supervisor's steady tick in one compiled call: a RUNNING tick on fresh data that no
guard stops, or nothing at all.

Most ticks of a supervised run are the same tick: the state RUNNING, the robot state finite,
the gate's newest sample covering t - T, the checks passing, the guard not limiting, no
transition but RUNNING -FRESH_SAMPLE-> RUNNING. :func:`steady_tick` runs that tick's compiled
parts in one call, each the function the Python path of
:meth:`SafetySupervisor.step_into <safesync.safety.supervisor.SafetySupervisor.step_into>`
calls (no second body of any rule):

0. the tick's one message, when the caller passes one of the step's types
   (:func:`~safesync.safety.sample_gate.receive_checked`, the gate's own compiled receive,
   into its :class:`~safesync.safety.sample_gate.GateMemory`: the message is received
   whatever the tick then does, as ``SampleGate.receive`` would before the tick; a ring that
   must grow returns :data:`LEFT_RING_FULL` at once, nothing received), then
   the finiteness of the robot's state q, qdot, p
   (:func:`~safesync.safety.finite_check.all_finite3`, the supervisor's own test, which its
   Python path then makes when this one fails);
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
state but the message's receipt** (the gate's ring and memory, as ``SampleGate.receive``
before the tick would have changed them): the checks' memory
(:class:`~safesync.safety.safety_kernel.SafetyState`) and the guard's previous torque are
restored from copies taken before they advanced, and nothing was committed, so the Python
path then runs the whole tick from the start (the message already received) and takes whatever
transition the tick has (the state machine and its table stay the one place transitions
happen). What is left to Python on a steady tick: the transition's row
(:meth:`SafetySupervisor._take`), the counters, the projection (a Python rule) and the
tick's scalars in the buffer. :class:`~safesync.safety.steady_path.SteadyTick` holds the call's
records and scratch (a module of its own: an edit of Python code does not invalidate the
compiled cache of this one).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, cast

from numba import njit
from numba.core import types
from numba.experimental import structref
from numba.extending import overload

from safesync.control import step_kernel
from safesync.control.checked_step import checked_compute
from safesync.human.delay_line import query_packed
from safesync.human.sample_rule import UNAVAILABLE_NONE
from safesync.safety.finite_check import all_finite3
from safesync.safety.safety_kernel import safety_check
from safesync.safety.sample_gate import NOT_PUSHED, covers, future_limit_of, receive_checked
from safesync.safety.torque_guard import any_each, guard_into

__all__ = [
    "FIXED_FIELDS", "LEFT_REASONS", "REPLACED_FIELDS", "STEADY", "WRITTEN_FIELDS",
    "steady_tick", "steady_tick_receiving",
]  # fmt: skip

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
LEFT_NON_FINITE_STATE = 12
LEFT_RING_FULL = 13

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
    LEFT_NON_FINITE_STATE: "q, qdot or p has a NaN or inf entry",
    LEFT_RING_FULL: "the message needs a larger ring (the gate's Python path receives it)",
}
"""Why :func:`steady_tick` left the tick to the Python path, by its return value."""

FIXED_FIELDS = (
    "delay_s", "max_age_s", "margin_stop", "nq", "query", "human_position", "human_velocity",
    "human_acceleration", "error", "checks_parameters", "checks_state", "checks_outputs",
    "saved_checks", "structure", "settings", "command", "limits", "lower", "max_step",
    "saved_previous", "gate_memory", "capacity_s",
)  # fmt: skip
"""The ``fixed`` tuple of :func:`steady_tick`: T [s], max_age_s plus the age rounding allowance
[s], barrier_margin_stop, nq; the supervisor's query buffer (packed) and its three views; the
checks' scratch e_pT, records and a scratch copy of their state; the controller's structure and
settings records; the guard's command scratch, limits, lower limits, rate * dt and a scratch
copy of its previous torque; the gate's :class:`~safesync.safety.sample_gate.GateMemory` and
its line's capacity_s [s]."""

WRITTEN_FIELDS = ("control", "scalars", "guarded", "unguarded", "sample")
"""The ``written`` tuple of :func:`steady_tick`: the buffer's controller outputs and scalars,
its :class:`~safesync.safety.torque_guard.GuardedTorque`, unguarded torque and packed
reference."""

REPLACED_FIELDS = ("table", "ring", "first", "hold_before_first", "previous", "last_finite_q")
"""The ``replaced`` tuple of :func:`steady_tick`: the gate's delay line
(``SampleGate.query_arguments``: a ring that grows replaces its arrays), the guard's previous
guarded torque (a reset replaces it) and the supervisor's last finite q (written): held with
the rest, and held again whenever one of them is another object."""


@njit(cache=True)
def _save_checks(state, saved):  # pragma: no cover - compiled
    saved.previous_error[:] = state.previous_error
    saved.qdot_history[:] = state.qdot_history
    saved.filled[:] = state.filled


@structref.register
class HeldType(types.StructRef):
    """The numba type of :class:`Held`: one field, ``records``, of the held tuple's type."""

    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


class Held(structref.StructRefProxy):
    """Records held on the compiled side (:func:`held_records`); Python only passes it on."""


structref.define_boxing(HeldType, Held)


_allocate = cast("Callable[[HeldType], Any]", structref.new)
"""numba's ``structref.new`` (an intrinsic: its typing context is not an argument of the call)."""


def _new_held(records: object) -> Held:  # pragma: no cover - its overload in compiled code
    """A :class:`Held` of ``records`` (compiled code only: :func:`held_records`)."""
    raise NotImplementedError("compiled code only (held_records)")


@overload(_new_held)
def _new_held_overload(records):
    held_type = HeldType(fields=(("records", records),))

    def build(records):  # pragma: no cover - compiled
        held = _allocate(held_type)
        held.records = records
        return held

    return build


@njit(cache=True)
def held_records(fixed, written, state, replaced):  # pragma: no cover - compiled
    """The ``fixed``, ``written`` and ``replaced`` tuples and the controller's ``state``
    record held on the compiled side: a :class:`Held` of the four, which :func:`steady_tick`
    receives as one pointer (about 0.4 us) instead of unboxing their ~100 arrays and numbers
    per call (about 65 ns each; a typed list of them costs 2.3 us). It holds the same arrays
    (their data is shared, not copied: a write on either side is seen by the other); build it
    again whenever an array of them is replaced (another buffer, a reset controller state, a
    grown ring, a reset guard)."""
    return _new_held((fixed, written, state, replaced))


@njit(cache=True)
def steady_tick(time, q, qdot, position, last_used, held):  # pragma: no cover - compiled
    """:func:`steady_tick_receiving` of a tick without a message (nothing received; its
    arguments but the message's, its result)."""
    fixed = held.records[0]
    return _tick(
        time, q, qdot, position, False, 0.0, fixed[5], fixed[6], fixed[7], last_used, held
    )


@njit(cache=True)
def steady_tick_receiving(time, q, qdot, position, stamp, message_position, message_velocity,
                          message_acceleration, last_used,
                          held):  # fmt: skip  # pragma: no cover - compiled
    """One steady supervised tick (module docstring) that brings one message, received first;
    or nothing changed but the message received. The one body of both entry points
    (:func:`_tick`; :func:`steady_tick` without a message)."""
    return _tick(
        time, q, qdot, position, True, stamp, message_position, message_velocity,
        message_acceleration, last_used, held,
    )  # fmt: skip


@njit(cache=True)
def _tick(time, q, qdot, position, message, stamp, message_position, message_velocity,
          message_acceleration, last_used, held):  # fmt: skip  # pragma: no cover - compiled
    """One steady supervised tick (module docstring), or nothing changed but the message
    received.

    Args:
        time, q, qdot, position: The tick's checked inputs (1-D float64 C arrays; their
            finiteness is tested after the message is received).
        message: Whether the tick brings a message of the step's types (else the next four
            are placeholders and nothing is received).
        stamp, message_position, message_velocity, message_acceleration: The message (a
            float stamp [s], 1-D float64 C arrays of the gate's dimension), unvalidated.
        last_used: The last used stamp [s] (-inf: none).
        held: :func:`held_records` of ``fixed``, what does not change over a run, one tuple
            (:data:`FIXED_FIELDS`), ``written``, the tick buffer's arrays, one tuple per
            buffer (:data:`WRITTEN_FIELDS`), the controller's state record (a reset
            replaces it) and ``replaced``, the gate's line, the guard's previous torque and
            the supervisor's last finite q (:data:`REPLACED_FIELDS`): held again whenever
            one of these is another object.

    Returns:
        (status, age, newest, damping_squared, min_eigenvalue, stack_size): :data:`STEADY`
        or a ``LEFT_*`` reason; the sample's age t - newest [s]; the gate's newest stamp [s]
        after the message; on a steady tick the controller's lambda^2 (its scalars' entry)
        and, after the commit, the history stack's lambda_min and size (else 0, NaN, 0).
    """
    fixed, written, state, replaced = held.records
    table, ring, first, hold_before_first, previous, last_finite_q = replaced
    (delay_s, max_age_s, margin_stop, nq, query, human_position, human_velocity,
     human_acceleration, error, checks_parameters, checks_state, checks_outputs, saved_checks,
     structure, settings, command, limits, lower, max_step, saved_previous, gate_memory,
     capacity_s) = fixed
    control, scalars, guarded, unguarded, sample = written
    if message:
        verdict = receive_checked(
            stamp, message_position, message_velocity, message_acceleration,
            future_limit_of(time), gate_memory, table, ring, capacity_s,
        )  # fmt: skip
        if verdict == NOT_PUSHED:
            return LEFT_RING_FULL, math.inf, math.nan, 0.0, math.nan, 0
    newest = gate_memory.stamps[0]
    age = time - newest
    if not all_finite3(q, qdot, position):
        return LEFT_NON_FINITE_STATE, age, newest, 0.0, math.nan, 0
    tau = time - delay_s
    if not covers(newest, tau):
        return LEFT_NOT_FRESH, age, newest, 0.0, math.nan, 0
    if query_packed(table, ring, first, hold_before_first, tau, query) != UNAVAILABLE_NONE:
        return LEFT_UNAVAILABLE, age, newest, 0.0, math.nan, 0
    if newest < last_used:
        return LEFT_STAMP_ORDER, age, newest, 0.0, math.nan, 0
    if not all_finite3(human_position, human_velocity, human_acceleration):
        return LEFT_NON_FINITE_SAMPLE, age, newest, 0.0, math.nan, 0
    if age > max_age_s:
        return LEFT_STALE, age, newest, 0.0, math.nan, 0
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
        return left, age, newest, 0.0, math.nan, 0
    step_kernel.commit_step(True, position, settings, state, control)
    state.last_time[0] = time
    unguarded[:] = control.torque
    sample[0, :] = query[0, :]
    last_finite_q[:] = q
    return STEADY, age, newest, scalars[3], state.min_eigenvalue[0], state.stack_size[0]
