"""The supervisor's side of its compiled steady tick
(:func:`~safesync.safety.steady_tick.steady_tick`): the call's records and scratch, built once,
and the per-tick arrays asked of the parts. :meth:`SteadyTick.run` receives the tick's messages:
one message of the step's types (:meth:`SampleGate.step_fields
<safesync.safety.sample_gate.SampleGate.step_fields>`) inside the compiled call, any other
list through ``SampleGate.receive`` before it. The supervisor does not try the steady tick on the
tick after one whose torque guard limited the command (``_guard_limited``): a run whose torque
saturates would otherwise pay the compiled attempt and the Python path on every tick; the first
tick the guard leaves alone (in the Python path) lets the next one try again.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from safesync.compiled import entry_point
from safesync.control.synchronization_controller import SynchronizationController
from safesync.human.delay_line import HumanSampleBuffer
from safesync.safety.safety_kernel import SafetyChecks, SafetyState
from safesync.safety.sample_gate import SampleGate
from safesync.safety.steady_tick import (
    LEFT_NOT_READY,
    LEFT_REASONS,
    LEFT_RING_FULL,
    STEADY,
    held_records,
    steady_tick,
    steady_tick_receiving,
)
from safesync.safety.supervised_buffer import SupervisedBuffer
from safesync.safety.torque_guard import TorqueGuard

__all__ = ["SteadyTick"]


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
        command, _, limits, lower, max_step = guard.arguments_after(np.zeros(n))
        self._fixed = (
            self.delay_s, self.max_age_s, self.margin_stop, self.nq, query.packed,
            query.position, query.velocity, query.acceleration, np.empty(m), checks.parameters,
            checks.state, checks.outputs,
            SafetyState.empty(n, checks.parameters.bounds.shape[0]), controller.step_structure,
            controller.step_settings, command, limits, lower, max_step, np.empty(n),
            gate.memory, gate.capacity_s,
        )  # fmt: skip
        """:data:`~safesync.safety.steady_tick.FIXED_FIELDS` (built once: none is replaced)."""
        self._held_of: tuple[object, ...] = (None,) * 5
        """What :attr:`_held` holds besides the fixed tuple: the buffer stepped into, the
        controller's state record, the gate's query arguments, the guard's previous torque and
        the last finite q (the objects, compared by identity per tick)."""
        self._held: object = None
        """:func:`held_records` of the fixed tuple, the buffer's :data:`WRITTEN_FIELDS`
        tuple, that state and the :data:`REPLACED_FIELDS` tuple (built again whenever one of
        :attr:`_held_of` is another object)."""
        self.steady_ticks = 0
        self.left: dict[int, int] = dict.fromkeys(LEFT_REASONS, 0)
        self._call, self._call_receiving = self._resolved(n)

    @staticmethod
    def _written_of(out: SupervisedBuffer) -> tuple[object, ...]:
        outputs, scalars = out.control.records
        return outputs, scalars, out.guard, out.unguarded_torque, out.sample.packed

    def _resolved(self, n: int):
        """:func:`steady_tick` and :func:`steady_tick_receiving` resolved for the types
        :meth:`run` passes."""
        controller, query = self.controller, self.query
        vector = np.zeros(n)
        buffer = SupervisedBuffer(controller.new_buffer(), query.dimension)
        table = query.packed
        inputs = (0.0, np.zeros(self.nq), vector, query.position)
        message = (0.0, query.position, query.position, query.position)
        replaced = (table, np.zeros(2, dtype=np.int64), table, True, vector, vector)
        rest = (
            0.0, held_records(self._fixed, self._written_of(buffer), controller.state, replaced)
        )
        return (
            entry_point(steady_tick, *inputs, *rest),
            entry_point(steady_tick_receiving, *inputs, *message, *rest),
        )

    def run(
        self,
        time: float,
        q: np.ndarray,
        qdot: np.ndarray,
        position: np.ndarray,
        messages: Sequence[object],
        last_used: float | None,
        last_finite_q: np.ndarray,
        out: SupervisedBuffer,
    ) -> tuple[int, float, float, float, float, int]:
        """The tick's ``messages`` received (whatever it returns: as ``SampleGate.receive``
        with ``now_s = time``), then one :func:`steady_tick` on the parts' current arrays.

        Returns:
            What :func:`steady_tick` returns (status, age [s], newest stamp [s], lambda^2,
            lambda_min, stack size); ``LEFT_NOT_READY`` before any sample or any guarded
            torque (nothing called).
        """
        gate = self.gate
        message = None
        if messages:
            message = gate.step_fields(messages[0]) if len(messages) == 1 else None
            if message is None:
                gate.receive(messages, now_s=time)
        arguments = gate.query_arguments()
        previous = self.guard.previous_torque
        if arguments is None or previous is None:
            if message is not None:
                gate.receive(messages, now_s=time)
            self.left[LEFT_NOT_READY] += 1
            return LEFT_NOT_READY, math.inf, math.nan, 0.0, math.nan, 0
        state = self.controller.state
        held_of = self._held_of
        if (
            held_of[0] is not out or held_of[1] is not state or held_of[2] is not arguments
            or held_of[3] is not previous or held_of[4] is not last_finite_q
        ):  # fmt: skip
            self._held = held_records(
                self._fixed, self._written_of(out), state, (*arguments, previous, last_finite_q)
            )
            self._held_of = (out, state, arguments, previous, last_finite_q)
        used = -math.inf if last_used is None else last_used
        if message is None:
            result = self._call(time, q, qdot, position, used, self._held)
        else:
            result = self._call_receiving(time, q, qdot, position, *message, used, self._held)
        status = result[0]
        if status == LEFT_RING_FULL:
            gate.receive(messages, now_s=time)
        if status == STEADY:
            self.steady_ticks += 1
        else:
            self.left[status] += 1
        return result
