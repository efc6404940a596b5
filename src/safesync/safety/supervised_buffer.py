"""One supervised tick's result in arrays the caller owns: what
:meth:`~safesync.safety.supervisor.SafetySupervisor.step_into` writes.

A :class:`SupervisedBuffer` is the own-loop form of
:class:`~safesync.safety.supervisor_records.SupervisedOutput`: allocated once
(:meth:`SafetySupervisor.new_buffer <safesync.safety.supervisor.SafetySupervisor.new_buffer>`)
and **overwritten by the next step** into it, so a warm tick allocates no NumPy array.
:meth:`SupervisedBuffer.output` copies it into a ``SupervisedOutput`` (what ``step`` returns).
"""

from __future__ import annotations

import math

import numpy as np

from safesync.control.synchronization_controller import ControlBuffer, StepDiagnostics
from safesync.human.delay_line import HumanSampleBuffer
from safesync.human.trajectory import HumanSample
from safesync.records import FaultRecord
from safesync.safety.supervisor_records import SupervisedOutput, SupervisorCounters
from safesync.safety.supervisor_states import Mode, State, Transition
from safesync.safety.torque_guard import GuardedTorque

__all__ = ["SupervisedBuffer"]


class SupervisedBuffer:
    """The result of one :meth:`SafetySupervisor.step_into`, in the buffer's own arrays.

    Attributes:
        torque: The guarded torque to apply [N m], (n,) (``guard.torque``).
        guard: What the guard did: ``torque`` and the per-joint masks ``saturated``,
            ``rate_limited``, ``non_finite`` (the buffer's arrays).
        unguarded_torque: The torque before the guard [N m], (n,).
        control: The controller's outputs of the tick (a
            :class:`~safesync.control.synchronization_controller.ControlBuffer` the controller
            computed into); read them only when ``controlled``.
        controlled: Whether the controller ran this tick (else the stop law did).
        min_eigenvalue, stack_size: The history stack's lambda_min and size after the commit
            (when ``controlled``).
        sample: The delayed human sample the controller used, (time, position, velocity,
            acceleration) in the buffer's arrays (when ``has_reference``).
        has_reference: Whether the controller ran on a reference this tick.
        mode, state, fault, adapted, sample_age_s, used_stamp_s, transitions: As
            :class:`~safesync.safety.supervisor_records.SupervisedOutput`.
        counters: The supervisor's cumulative counters (the live object, not a copy).

    Args:
        control: A buffer of the supervised controller (``controller.new_buffer()``).
        task_dimension: m, the size of the human sample.
    """

    __slots__ = (
        "adapted", "control", "controlled", "counters", "fault", "guard", "has_reference",
        "min_eigenvalue", "mode", "sample", "sample_age_s", "stack_size", "state", "torque",
        "transitions", "unguarded_torque", "used_stamp_s",
    )  # fmt: skip

    def __init__(self, control: ControlBuffer, task_dimension: int) -> None:
        n = control.sizes[0]
        self.control = control
        self.guard = GuardedTorque(np.zeros(n), *(np.zeros(n, dtype=bool) for _ in range(3)))
        self.torque = self.guard.torque
        self.unguarded_torque = np.zeros(n)
        self.sample = HumanSampleBuffer(task_dimension)
        self.has_reference = False
        self.controlled = False
        self.min_eigenvalue = math.nan
        self.stack_size = 0
        self.mode = Mode.RUNNING
        self.state = State.STARTING
        self.fault: FaultRecord | None = None
        self.adapted = False
        self.sample_age_s = math.inf
        self.used_stamp_s: float | None = None
        self.transitions: tuple[Transition, ...] = ()
        self.counters = SupervisorCounters()

    @property
    def reference(self) -> HumanSample | None:
        """The reference the controller used, of the buffer's arrays (None when it did not run)."""
        if not self.has_reference:
            return None
        sample = self.sample
        return HumanSample(sample.times.item(0), *sample.arrays)

    def keep_reference(self, reference: HumanSample | None) -> None:
        """Copies the tick's reference into the buffer (``None``: no reference this tick)."""
        if reference is None:
            self.has_reference = False
            return
        sample = self.sample
        sample.times[0] = reference.time
        np.copyto(sample.position, reference.position)
        np.copyto(sample.velocity, reference.velocity)
        np.copyto(sample.acceleration, reference.acceleration)
        self.has_reference = True

    def diagnostics(self) -> StepDiagnostics | None:
        """The controller's step diagnostics as copies (the stack's after the commit), or None
        when the controller did not run."""
        if not self.controlled:
            return None
        return self.control.diagnostics(self.min_eigenvalue, self.stack_size)

    def output(self) -> SupervisedOutput:
        """The tick as a :class:`SupervisedOutput` of copies (it outlives the next step)."""
        guard = self.guard
        reference = self.reference
        if reference is not None:
            reference = HumanSample(
                reference.time, reference.position.copy(), reference.velocity.copy(),
                reference.acceleration.copy(),
            )  # fmt: skip
        torque = guard.torque.copy()
        return SupervisedOutput(
            torque=torque,
            mode=self.mode,
            fault=self.fault,
            diagnostics=self.diagnostics(),
            counters=self.counters.snapshot(),
            reference=reference,
            unguarded_torque=self.unguarded_torque.copy(),
            guard=GuardedTorque(torque, *(mask.copy() for mask in guard[1:])),
            adapted=self.adapted,
            sample_age_s=self.sample_age_s,
            used_stamp_s=self.used_stamp_s,
            state=self.state,
            transitions=self.transitions,
        )

    def __repr__(self) -> str:
        return f"SupervisedBuffer(dof={self.torque.shape[0]}, mode={self.mode.name})"
