"""The safety supervisor's states and the transitions between them, as data.

Like ros2_control's lifecycle, the :class:`~safesync.safety.supervisor.SafetySupervisor` is an
explicit state machine: named states (:class:`State`), named events each with its guard
(:class:`Event`), and one table of the allowed transitions (:data:`TRANSITIONS`, rows
``Transition(source, event, target, action)``). The supervisor takes every state change through
:meth:`TransitionTable.take`, which refuses any (state, event) pair that is not a row, so the
table is the whole machine: the docs print it (:func:`transition_table_markdown`) and the
tests iterate it.

States, and the :class:`Mode` (the integer the time series record) each one reports:

* ``STARTING`` (mode running): no human sample yet; the reference is the robot's own task
  position at the first tick, at rest, regulated adaptively (bounded by ``max_age_s``).
* ``RUNNING`` (mode running): a fresh sample covers t - T; the controller adapts.
* ``HOLDING`` (mode holding): no fresh sample; the last one is held (or extrapolated) and the
  controller steps with adaptation frozen (at most ``max_hold`` consecutive periods).
* ``STOPPED`` (mode stopped): a controlled stop holds q_stop; the controller is not stepped.
* ``ARMED`` (mode stopped): stopped, re-armed by the operator, waiting for a fresh sample.

Per tick the supervisor evaluates the events in a fixed order (the order of :class:`Event`
below, :meth:`SafetySupervisor.step`): first the ones of a stopped or non-finite state, then
the choice of the reference (first sample, fresh, hold), then the safety checks of the
reference about to be used (sample age, joint speed, barrier margin) and the controller itself.
One tick can take more than one row (e.g. RUNNING -FRESH_SAMPLE-> RUNNING -BARRIER_MARGIN->
STOPPED); each taken row is reported in ``SupervisedOutput.transitions``.
"""

from __future__ import annotations

import enum
from collections.abc import Iterable
from typing import NamedTuple

from safesync.exceptions import SafesyncError


class Mode(enum.IntEnum):
    """Supervisor mode (the integer is what the time series record)."""

    RUNNING = 0
    HOLDING = 1
    STOPPED = 2


_MODE_OF_STATE_VALUE = {
    "starting": Mode.RUNNING,
    "running": Mode.RUNNING,
    "holding": Mode.HOLDING,
    "stopped": Mode.STOPPED,
    "armed": Mode.STOPPED,
}
"""The mode each state reports, by the state's value (STARTING runs, ARMED is still stopped)."""


class State(enum.Enum):
    """A named state of the supervisor (its value is the lower-case name).

    Attributes:
        mode: The :class:`Mode` this state reports (STARTING runs, ARMED is still stopped).
        stopped: Whether the controlled stop holds the arm (STOPPED or ARMED).
    """

    __hash__ = object.__hash__  # (members compare by identity; Enum's hash is Python code)

    STARTING = "starting"
    RUNNING = "running"
    HOLDING = "holding"
    STOPPED = "stopped"
    ARMED = "armed"

    def __init__(self, value: str) -> None:
        # plain attributes of each member, set once (a property per read costs ~0.1-0.2 us a
        # tick in the supervisor's step: an Enum class attribute lookup is Python code)
        self.mode: Mode = _MODE_OF_STATE_VALUE[value]
        self.stopped: bool = self.mode is Mode.STOPPED


class Event(enum.Enum):
    """What can happen to the supervisor; the value is the guard, in words (t: the tick's time
    [s], T: the configured delay [s], q, qdot, p: the robot's measured state)."""

    __hash__ = object.__hash__  # (as State's: the table's look-up per tick)

    NON_FINITE_STATE = "q, qdot or p has a NaN or inf entry"
    REARM = "the operator calls rearm(t), t >= the last step's, with a finite q_stop to hold"
    OPERATOR_STOP = "the operator calls stop(t, reason), t >= the last step's (a signal to live)"
    RESUME = "re-armed, the robot state finite and a fresh sample stamped after the re-arm"
    REARM_TIMEOUT = "re-armed, no fresh sample and t - t_rearm > max_age_s"
    SAMPLE_LOST = "the gate has no sample although data arrived before (it was cleared)"
    STARTUP_TIMEOUT = "no sample yet and t - t_start > max_age_s"
    AWAITING_FIRST_SAMPLE = "no sample yet and t - t_start <= max_age_s"
    FRESH_SAMPLE = "the newest sample covers t - T (interpolated data, not a hold)"
    HOLD_TIMEOUT = "no fresh sample for more than max_hold consecutive periods"
    NO_FRESH_SAMPLE = "no fresh sample for at most max_hold consecutive periods"
    STALE_SAMPLE = "the newest sample's age t - stamp exceeds max_age_s"
    JOINT_SPEED = "a joint speed predicted a horizon ahead exceeds its velocity limit"
    BARRIER_MARGIN = "the (predicted) barrier margin falls below barrier_margin_stop"
    CONTROLLER_FAULT = "the controller raises a RuntimeFault (BarrierViolation included)"

    @property
    def guard(self) -> str:
        """The condition under which the event happens."""
        return self.value


class Action(enum.Enum):
    """What the supervisor does on a transition (one method each, see the value)."""

    __hash__ = object.__hash__  # (as State's)

    STOP = "begin the controlled stop: record the fault, hold q_stop (the last finite q)"
    REARM = "clear the gate (stamps <= t stale), reset the controller's transients"
    RESUME = "forget q_stop and the fault, count no hold"
    WAIT = "regulate the start pose; count a start-up step"
    RUN = "use the fresh sample; count no hold"
    HOLD = "hold (or extrapolate) the last sample; count one more hold"

    @property
    def description(self) -> str:
        """What the action does, in words."""
        return self.value


class Transition(NamedTuple):
    """One row of the transition table.

    Attributes:
        source: The state the row applies in.
        event: The event (its guard) that takes it.
        target: The state afterwards.
        action: What the supervisor does on it.
    """

    source: State
    event: Event
    target: State
    action: Action


#: States the supervisor steps the controller in.
CONTROLLED_STATES = (State.STARTING, State.RUNNING, State.HOLDING)

_STARTING, _RUNNING, _HOLDING = CONTROLLED_STATES
_STOPPED, _ARMED = State.STOPPED, State.ARMED


def _stops(event: Event, sources: Iterable[State]) -> tuple[Transition, ...]:
    return tuple(Transition(source, event, _STOPPED, Action.STOP) for source in sources)


#: Every transition the supervisor can take, in the order it evaluates the events.
TRANSITIONS: tuple[Transition, ...] = (
    *_stops(Event.NON_FINITE_STATE, CONTROLLED_STATES),
    Transition(_STOPPED, Event.REARM, _ARMED, Action.REARM),
    Transition(_ARMED, Event.REARM, _ARMED, Action.REARM),
    *_stops(Event.OPERATOR_STOP, CONTROLLED_STATES),
    Transition(_ARMED, Event.RESUME, _RUNNING, Action.RESUME),
    Transition(_ARMED, Event.REARM_TIMEOUT, _STOPPED, Action.STOP),
    *_stops(Event.SAMPLE_LOST, (_RUNNING, _HOLDING)),
    Transition(_STARTING, Event.STARTUP_TIMEOUT, _STOPPED, Action.STOP),
    Transition(_STARTING, Event.AWAITING_FIRST_SAMPLE, _STARTING, Action.WAIT),
    *(Transition(source, Event.FRESH_SAMPLE, _RUNNING, Action.RUN) for source in CONTROLLED_STATES),
    *_stops(Event.HOLD_TIMEOUT, CONTROLLED_STATES),
    *(
        Transition(source, Event.NO_FRESH_SAMPLE, _HOLDING, Action.HOLD)
        for source in CONTROLLED_STATES
    ),
    *_stops(Event.STALE_SAMPLE, (_RUNNING, _HOLDING)),
    *_stops(Event.JOINT_SPEED, CONTROLLED_STATES),
    *_stops(Event.BARRIER_MARGIN, CONTROLLED_STATES),
    *_stops(Event.CONTROLLER_FAULT, CONTROLLED_STATES),
)


class IllegalTransition(SafesyncError):
    """A (state, event) pair that is not a row of the transition table: a defect of the
    supervisor itself, never of its input."""


class TransitionTable:
    """The rows of a transition table, looked up by (source, event).

    Args:
        rows: The transitions; each (source, event) at most once.

    Raises:
        IllegalTransition: Two rows with the same (source, event).
    """

    def __init__(self, rows: Iterable[Transition]) -> None:
        self.rows: tuple[Transition, ...] = tuple(rows)
        self._by_key: dict[tuple[State, Event], Transition] = {}
        for row in self.rows:
            key = (row.source, row.event)
            if key in self._by_key:
                raise IllegalTransition(
                    f"two rows from {row.source.name} on {row.event.name}: a transition table "
                    "has one row per (source, event)"
                )
            self._by_key[key] = row

    def take(self, source: State, event: Event) -> Transition:
        """The row of ``event`` in ``source``.

        Raises:
            IllegalTransition: No such row.
        """
        row = self._by_key.get((source, event))
        if row is None:
            raise IllegalTransition(f"no transition from {source.name} on {event.name}")
        return row


#: The supervisor's table.
SUPERVISOR_TABLE = TransitionTable(TRANSITIONS)


def transition_table_markdown(rows: Iterable[Transition] = TRANSITIONS) -> str:
    """The transitions as a Markdown table (docs/reliability.md prints this one)."""
    lines = [
        "| from | event | guard | to | action |",
        "|---|---|---|---|---|",
    ]
    for row in rows:
        lines.append(
            f"| {row.source.name} | {row.event.name} | {row.event.guard} | {row.target.name} "
            f"| {row.action.name.lower()}: {row.action.description} |"
        )
    return "\n".join(lines) + "\n"


def state_table_markdown() -> str:
    """The states with the mode each reports, as a Markdown table."""
    lines = ["| state | mode (series `mode`) |", "|---|---|"]
    for state in State:
        lines.append(f"| {state.name} | {int(state.mode)} {state.mode.name.lower()} |")
    return "\n".join(lines) + "\n"
