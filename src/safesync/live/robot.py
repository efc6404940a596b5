"""The robot behind the wall-clock loop: read the state, write the torque, at its own rate.

:class:`Robot` is all the loop asks of a robot (a :class:`typing.Protocol`: any object with these
methods will do). The loop calls, per control tick: ``read_state()`` (the newest measured state),
then ``write_torque(tau)`` (held by the robot until the next one); between ticks ``idle(until)``
(the time the loop will sleep: a simulated robot computes there, a driver does nothing); at the
end ``close()``. The robot runs at its own rate: a driver's state is as new as its last
measurement, and its actuators hold the last torque for as long as no new one comes (the driver
must have its own watchdog that brakes when torques stop arriving: the loop cannot stop a robot
from a process that has died). docs/live.md shows how a UDP or a ROS 2 driver is wrapped.

:class:`SimulatedRobot` is the first implementation: the true Pinocchio plant advanced in real
time. Its state lives on the plant-step grid t_n = n h (h = 1 / plant_rate): ``read_state`` at
wall time w returns the state at the last grid time <= w (an encoder sampled at the plant rate),
and a torque written at w acts from the next grid time (a zero-order hold at the plant rate).
Integration is lazy and exact on that grid (RK4, as in the simulator): the plant is advanced to
the requested time whenever it is asked, in ``idle`` mostly, so the integration costs idle time,
not tick latency.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple, Protocol

import numpy as np

from safesync.exceptions import RuntimeFault
from safesync.model.plant import RigidBodyPlant
from safesync.simulation.integrators import PlantState, Rk4Hold, rk4_hold, state_is_finite


class RobotState(NamedTuple):
    """One measurement of the robot.

    Attributes:
        time_s: When it was measured, on the loop's clock [s].
        q: Joint positions (Pinocchio layout) [rad or m].
        qdot: Joint velocities [rad/s or m/s].
        position: The task position p(q) [m] (forward kinematics, or measured).
    """

    time_s: float
    q: np.ndarray
    qdot: np.ndarray
    position: np.ndarray


class Robot(Protocol):
    """What the wall-clock loop asks of a robot (see the module docstring)."""

    def read_state(self) -> RobotState:
        """The newest measured state."""
        ...

    def write_torque(self, torque: np.ndarray) -> None:
        """Commands a joint torque [N m], held until the next call."""
        ...

    def idle(self, until_s: float) -> None:
        """Called before the loop sleeps until ``until_s`` (its clock) [s]; may do nothing."""
        ...

    def close(self) -> None:
        """The loop has ended (the last torque written was the controlled stop's)."""
        ...


class SimulatedRobot:
    """The true plant advanced in real time (see the module docstring).

    Args:
        plant: The true plant (its ``data`` is used: one robot per plant).
        initial_state: q(0), qdot(0).
        plant_rate_hz: The integration rate [Hz].
        clock: The loop's clock: seconds since the loop's start.
    """

    def __init__(
        self,
        plant: RigidBodyPlant,
        initial_state: PlantState,
        plant_rate_hz: float,
        clock: Callable[[], float],
    ) -> None:
        self.plant = plant
        self.step_s = 1.0 / float(plant_rate_hz)
        self.clock = clock
        self.state = PlantState(
            np.array(initial_state.q, dtype=float), np.array(initial_state.v, dtype=float)
        )
        self.steps = 0  # plant steps taken: the state is at steps * step_s
        self.torque = np.zeros(plant.nv)
        euclidean = plant.model.nq == plant.model.nv
        self._step = Rk4Hold(plant, self.step_s, 1) if euclidean else None

    @property
    def time_s(self) -> float:
        """The time of the current state [s]."""
        return self.steps * self.step_s

    def advance(self, until_s: float) -> None:
        """Integrates with the held torque to the last grid time <= ``until_s``.

        Raises:
            RuntimeFault: The plant state became NaN or inf.
        """
        target = math.floor(until_s / self.step_s + 1e-9)
        state, torque = self.state, self.torque
        while self.steps < target:
            if self._step is not None:
                state = self._step(state, torque)
            else:
                state = rk4_hold(self.plant, state, torque, self.step_s, 1)
            self.steps += 1
            if not state_is_finite(state.q, state.v):
                self.state = state
                raise RuntimeFault(f"non-finite plant state after t = {self.time_s:.4f} s")
        self.state = state

    def read_state(self) -> RobotState:
        """The state at the last grid time <= now."""
        self.advance(self.clock())
        q, v = self.state
        position = np.ascontiguousarray(self.plant.task_position(q), dtype=np.float64)
        return RobotState(self.time_s, q.copy(), v.copy(), position)

    def write_torque(self, torque: np.ndarray) -> None:
        """Holds ``torque`` from the next grid time on (the old one acts until then)."""
        self.advance(self.clock())
        self.torque = np.array(torque, dtype=float)

    def idle(self, until_s: float) -> None:
        """Integrates ahead to ``until_s``: the torque is held at least until then."""
        self.advance(until_s)

    def close(self) -> None:
        """Nothing to release."""
