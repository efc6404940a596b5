"""The supervised control loop: a simulated measurement channel and the safety supervisor.

:class:`SupervisedLoop` is a :class:`~safesync.simulation.control_loops.ControlLoop`: at each
control tick t it pulls the human messages that arrived in (t_prev, t] from the channel
(:class:`~safesync.human.channel.SimulatedChannel`, or any object with the same
``deliveries``), steps the :class:`~safesync.safety.supervisor.SafetySupervisor` and records
what happened.

A controlled stop does **not** end the simulation: the supervisor keeps holding the arm with
its bounded stop torque and the plant keeps being integrated to the configured duration, so the
time series show the whole stop (that it settles, that the torque stays finite and bounded) and
any scheduled re-arm. The fault is in the series (``mode`` = 2 from then on), in
:attr:`SupervisedLoop.faults` and in the run summary. Only faults of the simulation itself
(non-finite plant state, an unexpected error, Ctrl-C) end a run early, as for every loop.

Re-arming is an operator action; in simulation it is scheduled with ``rearm_times``: at the
first tick at or after each time, a stopped supervisor is re-armed (a running one ignores it).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Protocol

import numpy as np

from safesync.human.messages import HumanMessage
from safesync.safety.supervised_buffer import SupervisedBuffer
from safesync.safety.supervisor import Mode, SafetySupervisor
from safesync.simulation.control_loops import (
    ControlLoop,
    LoopStep,
    controller_series,
    diagnostics_values,
)

#: Cumulative counters recorded as time series (``count_<name>``).
RECORDED_COUNTERS = (
    "accepted",
    "rejected_non_finite",
    "rejected_shape",
    "rejected_stale",
    "rejected_future",
    "holding_steps",
    "stops",
    "rearms",
    "saturated_steps",
    "rate_limited_steps",
    "frozen_adaptive_steps",
    "singular_steps",
)


_COUNTER_KEYS = tuple((f"count_{name}", name) for name in RECORDED_COUNTERS)
"""(series name, counter name) of :data:`RECORDED_COUNTERS` (the names formatted once)."""


def supervisor_series(dof: int) -> tuple[tuple[str, int | None], ...]:
    """The series the supervised loop adds to the controller's (widths; None: a scalar)."""
    return (
        ("mode", None),
        ("tau_unguarded", dof),
        ("saturated", None),
        ("adapted", None),
        ("sample_age", None),
        ("used_stamp", None),
        ("messages", None),
        *((key, None) for key, _ in _COUNTER_KEYS),
    )


class MessageSource(Protocol):
    """What the loop asks of a channel (a :class:`~safesync.human.channel.SimulatedChannel`)."""

    def deliveries(self, t_from: float, t_to: float) -> Sequence[HumanMessage]:
        """The messages arriving in (t_from, t_to], in arrival order."""
        ...


class SupervisedLoop(ControlLoop):
    """Channel -> gate -> supervisor -> guarded torque, every control tick.

    Args:
        supervisor: The safety supervisor (its gate receives the messages).
        channel: Source of the messages: ``deliveries(t_from, t_to)`` returns the messages
            arriving in (t_from, t_to].
        rearm_times: Times [s] at which a stopped supervisor is re-armed (sorted on use).

    Attributes:
        delivered: Messages handed to the supervisor so far.
    """

    def __init__(
        self,
        supervisor: SafetySupervisor,
        channel: MessageSource,
        rearm_times: Sequence[float] = (),
    ) -> None:
        self.supervisor = supervisor
        self.channel = channel
        self.rearm_times = sorted(float(x) for x in rearm_times)
        self._next_rearm = 0
        self.rearm_refusals: list[str] = []
        self.delivered = 0
        self._t_prev: float | None = None
        controller = supervisor.controller
        n = controller.kinematic.structure.dof
        self._series = (*controller_series(controller), *supervisor_series(n))
        self.mode_steps = {mode: 0 for mode in Mode}
        self._out: SupervisedBuffer | None = None
        self.step_durations_ns: list[int] | None = None
        """Set to a list to collect the wall time [ns] of each
        :meth:`SafetySupervisor.step_into` (the benchmark's supervisor step)."""

    @property
    def series(self) -> tuple[tuple[str, int | None], ...]:
        """The ideal loop's series plus mode, unguarded torque, sample age and counters.

        ``p_hT`` is the reference the controller used (NaN while stopped), ``e_pT`` = p_hT - p,
        the diagnostics are NaN on steps where the controller did not run, ``saturated`` is the
        number of joints at a limit (magnitude or rate), ``adapted`` 1 when the estimates were
        updated, ``used_stamp`` the newest stamp behind the reference (NaN before data),
        ``messages`` the number delivered this tick.
        """
        return self._series

    @property
    def faults(self) -> list:
        """Every fault the supervisor stopped on (FaultRecord: kind, reason, time_s)."""
        return list(self.supervisor.faults)

    def step(self, t: float, q: np.ndarray, qdot: np.ndarray, position: np.ndarray) -> LoopStep:
        """Delivers the messages of (t_prev, t], re-arms if scheduled, steps the supervisor
        (the values are copies: they outlive the tick)."""
        torque, values = self._advance(t, q, qdot, position)
        copied = {k: v.copy() if isinstance(v, np.ndarray) else v for k, v in values.items()}
        return LoopStep(torque.copy(), copied)

    def tick(
        self,
        row: int,
        t: float,
        q: np.ndarray,
        qdot: np.ndarray,
        position: np.ndarray,
        arrays: dict[str, np.ndarray],
    ) -> np.ndarray:
        """:meth:`step` recorded in ``row``: the supervisor steps into the loop's own buffer
        (:meth:`SafetySupervisor.step_into`) and its arrays are written into the rows; the
        torque returned is a copy (a driver may keep it while the next tick runs)."""
        torque, values = self._advance(t, q, qdot, position, arrays, row)
        for name, value in values.items():
            arrays[name][row] = value
        return torque.copy()

    def _advance(
        self,
        t: float,
        q: np.ndarray,
        qdot: np.ndarray,
        position: np.ndarray,
        arrays: dict[str, np.ndarray] | None = None,
        row: int = 0,
    ) -> tuple[np.ndarray, dict[str, object]]:
        """The tick: messages, scheduled re-arms, the estimates before the step (into
        ``arrays[...][row]`` when given, else copied into the values), then ``step_into``.

        Returns:
            The guarded torque and the tick's values (the buffer's arrays, not copies).
        """
        supervisor = self.supervisor
        t_prev = t - supervisor.period_s if self._t_prev is None else self._t_prev
        self._t_prev = t
        messages = self.channel.deliveries(t_prev, t)

        self.delivered += len(messages)
        times = self.rearm_times
        while self._next_rearm < len(times) and times[self._next_rearm] <= t + 1e-12:
            self._next_rearm += 1
            if supervisor.mode == Mode.STOPPED and not supervisor.armed:
                try:
                    supervisor.rearm(t)
                except Exception as exc:  # refused: keep the stop, note why
                    self.rearm_refusals.append(f"t = {t:.4f} s: {exc}")
        state = supervisor.controller.state
        values: dict[str, object] = {}
        if arrays is None:
            values["zeta_j"], values["zeta_y"] = state.zeta_j.copy(), state.zeta_y.copy()
        else:
            arrays["zeta_j"][row], arrays["zeta_y"][row] = state.zeta_j, state.zeta_y
        if self._out is None:
            self._out = supervisor.new_buffer()
        durations = self.step_durations_ns
        start = time.perf_counter_ns() if durations is not None else 0
        out = supervisor.step_into(t, q, qdot, position, messages, self._out)
        if durations is not None:
            durations.append(time.perf_counter_ns() - start)
        self.mode_steps[out.mode] += 1
        guard = out.guard
        values["mode"] = int(out.mode)
        values["tau_unguarded"] = out.unguarded_torque
        values["saturated"] = int(np.count_nonzero(guard.saturated | guard.rate_limited))
        values["adapted"] = 1.0 if out.adapted else 0.0
        values["sample_age"] = out.sample_age_s
        values["used_stamp"] = np.nan if out.used_stamp_s is None else out.used_stamp_s
        values["messages"] = len(messages)
        if out.has_reference:
            reference = out.sample.position
            values["p_hT"] = reference
            if not out.controlled:  # (else the controller's own e_pT, below)
                values["e_pT"] = reference - position
        if out.controlled:
            values.update(diagnostics_values(out.control, out.min_eigenvalue, out.stack_size))
        counters = out.counters
        for key, name in _COUNTER_KEYS:
            values[key] = getattr(counters, name)
        return out.torque, values

    def report(self) -> dict[str, object]:
        """What the run summary needs: faults, counters, mode fractions, channel counters."""
        supervisor = self.supervisor
        total = sum(self.mode_steps.values())
        fractions = {
            mode.name.lower(): (self.mode_steps[mode] / total if total else 0.0) for mode in Mode
        }
        source = getattr(self.channel, "source", None)  # sampled or recorded
        channel: dict[str, object] = {} if not isinstance(source, str) else {"source": source}
        for name in (
            "sent",
            "lost",
            "duplicated",
            "reordered",
            "corrupted",
            "delivered",
            "missed",
            "outage_dropped",
        ):
            value = getattr(self.channel, name, None)
            if value is not None:
                channel[name] = int(value)
        return {
            "faults": [
                {"kind": f.kind, "reason": f.reason, "time_s": f.time_s} for f in supervisor.faults
            ],
            "final_mode": supervisor.mode.name.lower(),
            "counters": supervisor.counters.as_dict(),
            "mode_fractions": fractions,
            "channel": channel,
            "rearm_refusals": list(self.rearm_refusals),
            "torque_limits": supervisor.guard.limits.tolist(),
            "torque_rate_limit": supervisor.guard.rate_limit,
            "max_age_s": supervisor.max_age_s,
        }
