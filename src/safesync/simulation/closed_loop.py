"""The closed loop: true plant, delayed human, controller, on an integer tick time base.

Time is ``t_k = k / control_rate`` for integer k (no accumulated floating-point drift,
:meth:`~safesync.settings.SimulationConfig.tick_times`). At each control tick the simulator
measures q, qdot and p(q) from the plant, asks the control loop for a torque (the ideal loop
gives the controller the delayed human sample p_h(t_k - T)) and holds it over
``plant_rate / control_rate`` plant steps.
Everything the summary and plots need is recorded at the control rate into preallocated arrays,
so a run that faults or is interrupted still returns its data up to that moment.

The true human p_h(t) is open loop (it does not depend on the robot), so the simulator evaluates
it for a block of ``REFERENCE_BLOCK_TICKS`` ticks at once (``HumanTrajectory.samples``, the same
function as the per-tick ``sample``) and announces each block's times to the loop
(:meth:`~safesync.simulation.control_loops.ControlLoop.prepare`), so that the ideal loop
precomputes its delayed reference the same way; memory stays bounded for long runs.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import NamedTuple

import numpy as np
from numba import njit

from safesync.compiled import entry_point
from safesync.control.synchronization_controller import SynchronizationController
from safesync.exceptions import RuntimeFault
from safesync.human.delay_line import DelayedSource
from safesync.human.trajectory import HumanTrajectory
from safesync.model.plant import RigidBodyPlant
from safesync.records import FaultRecord, fault_record
from safesync.settings import SimulationConfig
from safesync.simulation.control_loops import ControlLoop, IdealDelayLoop
from safesync.simulation.integrators import (
    PlantHold,
    PlantState,
    Rk4Hold,
    rk4_hold,
    state_is_finite,
)

REFERENCE_BLOCK_TICKS = 1024
"""Ticks of open-loop human reference evaluated at once (see the module docstring)."""


def non_finite_state(time_s: float) -> RuntimeFault:
    """The fault of a plant state that became non-finite in the period after ``time_s`` [s]."""
    return RuntimeFault(f"non-finite plant state after t = {time_s:.4f} s")


BASE_SERIES = ("t", "q", "qdot", "tau", "p", "p_h", "e_p")
"""Series recorded by the simulator itself; a control loop adds its own (``ControlLoop.series``)."""


class BaseRecord(NamedTuple):
    """The recorder's arrays of the simulator's own series (:data:`BASE_SERIES`, one row per
    tick): time [s], q, qdot [rad/s], the applied torque [N m], the measured task position p, the
    true human p_h and e_p = p_h - p [m]."""

    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    tau: np.ndarray
    p: np.ndarray
    p_h: np.ndarray
    e_p: np.ndarray


@njit(cache=True)
def record_base_row(row, t, q, qdot, torque, position, record):
    """Writes row ``row`` of the simulator's series; p_h[row] is already there (written for the
    whole block of ticks), e_p[row] = p_h[row] - p."""
    record.t[row] = t
    record.q[row] = q
    record.qdot[row] = qdot
    record.tau[row] = torque
    record.p[row] = position
    for i in range(position.shape[0]):
        record.e_p[row, i] = record.p_h[row, i] - position[i]


class TimeSeriesRecorder:
    """Preallocated control-rate time series.

    Args:
        capacity: Maximum number of samples.
        widths: Name -> width of each series (None: scalar).
    """

    def __init__(self, capacity: int, widths: dict[str, int | None]) -> None:
        self.count = 0
        self.arrays = {
            name: np.full((capacity,) if width is None else (capacity, width), np.nan)
            for name, width in widths.items()
        }

    def record(self, values: dict[str, object]) -> None:
        """Appends one sample (series not given stay NaN)."""
        k = self.count
        arrays = self.arrays
        for name, value in values.items():
            arrays[name][k] = value
        self.count = k + 1

    def series(self) -> dict[str, np.ndarray]:
        """The recorded part of every series (copies)."""
        return {name: array[: self.count].copy() for name, array in self.arrays.items()}


class SimulationResult(NamedTuple):
    """Outcome of :func:`simulate`.

    Attributes:
        series: Recorded time series (up to the fault, if any).
        completed: True when the run reached its duration.
        fault: The fault that stopped it, or None.
        wall_s: Wall-clock time of the loop [s].
        final_state: Plant state at the end.
    """

    series: dict[str, np.ndarray]
    completed: bool
    fault: FaultRecord | None
    wall_s: float
    final_state: PlantState


def simulate(
    plant: RigidBodyPlant,
    controller: SynchronizationController,
    human: HumanTrajectory,
    delayed_human: DelayedSource,
    initial_state: PlantState,
    settings: SimulationConfig,
    progress: Callable[[int, int], None] | None = None,
    plant_hold: PlantHold | None = None,
) -> SimulationResult:
    """Runs the paper's closed loop: the controller gets p_h(t - T) every tick.

    Args:
        plant: The true plant.
        controller: The controller (its state is advanced in place).
        human: The true (undelayed) human trajectory, used only to log e_p.
        delayed_human: What reaches the controller: p_h(t - T).
        initial_state: q(0), qdot(0).
        settings: The time base (the ``simulation`` section).
        progress: Optional callback(step, total) called every control step.
        plant_hold: What integrates the plant over a control period (an assembled run's
            ``parts.plant_hold``); None: RK4 on ``plant`` at ``settings.plant_rate``.

    Returns:
        The result (see :func:`run_closed_loop`).
    """
    loop = IdealDelayLoop(controller, delayed_human)
    return run_closed_loop(plant, loop, human, initial_state, settings, progress, plant_hold)


def series_widths(plant: RigidBodyPlant, loop: ControlLoop) -> dict[str, int | None]:
    """Width of every recorded series (None: a scalar): the simulator's own, then the loop's."""
    return layout_widths(plant, loop.series)


def layout_widths(
    plant: RigidBodyPlant, loop_series: tuple[tuple[str, int | None], ...]
) -> dict[str, int | None]:
    """The simulator's own series (:data:`BASE_SERIES`) of this plant, then ``loop_series``."""
    n = plant.nv
    m = len(plant.task_axes)
    widths: dict[str, int | None] = {
        "t": None,
        "q": plant.nq,
        "qdot": n,
        "tau": n,
        "p": m,
        "p_h": m,
        "e_p": m,
    }
    widths.update(dict(loop_series))
    return widths


def run_closed_loop(
    plant: RigidBodyPlant,
    loop: ControlLoop,
    human: HumanTrajectory,
    initial_state: PlantState,
    settings: SimulationConfig,
    progress: Callable[[int, int], None] | None = None,
    plant_hold: PlantHold | None = None,
) -> SimulationResult:
    """Runs plant and control loop on the integer tick time base.

    Args:
        plant: The true plant (with ``plant_hold``: its kinematics, which measure p(q)).
        loop: What computes the torque at each control tick.
        human: The true (undelayed) human trajectory, used only to log e_p = p_h(t) - p(t).
        initial_state: q(0), qdot(0).
        settings: The time base (the ``simulation`` section: duration, plant and control rate).
        progress: Optional callback(step, total) called every control step.
        plant_hold: What advances the plant one control period with the torque held, in place
            of RK4 at ``plant_rate`` on ``plant`` (the MuJoCo plant's
            :class:`~safesync.simulation.integrators.MujocoHold`, or
            :class:`~safesync.simulation.integrators.ScipyHold` for ``plant.integrator:
            scipy``).

    Returns:
        The result; faults (barrier violation, non-finite state), Ctrl-C and unexpected errors
        end the run early with the data recorded so far and the reason.
    """
    total = settings.control_steps
    recorder = TimeSeriesRecorder(total + 1, series_widths(plant, loop))
    state = PlantState(
        np.array(initial_state.q, dtype=float), np.array(initial_state.v, dtype=float)
    )
    h = settings.plant_dt
    per_control = settings.substeps
    fault: FaultRecord | None = None
    start = time.perf_counter()
    euclidean = plant.model.nq == plant.model.nv
    hold = plant_hold
    if hold is None and euclidean:
        hold = Rk4Hold(plant, h, per_control)
    t = 0.0
    arrays = recorder.arrays
    base = BaseRecord(*(arrays[name] for name in BASE_SERIES))
    record_base = record_base_row
    finite = state_is_finite
    block_times = settings.tick_times(0, 0)
    block_first = 0
    try:
        for k in range(total + 1):
            if k - block_first >= block_times.shape[0]:
                block_first = k
                block_times = settings.tick_times(k, min(k + REFERENCE_BLOCK_TICKS, total + 1))
                base.p_h[k : k + block_times.shape[0]] = human.samples(block_times).position
                loop.prepare(k, block_times)
            t = float(block_times[k - block_first])
            p = np.ascontiguousarray(plant.task_position(state.q), dtype=np.float64)
            torque = np.ascontiguousarray(
                loop.tick(k, t, state.q, state.v, p, arrays), dtype=np.float64
            )
            if k == 0:  # the argument types are those of every tick: resolve the overloads once
                record_base = entry_point(record_base_row, k, t, state.q, state.v, torque, p, base)
                finite = entry_point(state_is_finite, state.q, state.v)
            record_base(k, t, state.q, state.v, torque, p, base)
            recorder.count = k + 1
            if progress is not None:
                progress(k, total)
            if k == total:
                break
            if hold is not None:
                state = hold(state, torque)
            else:
                state = rk4_hold(plant, state, torque, h, per_control)
            if not finite(state.q, state.v):
                raise non_finite_state(t)
    except (Exception, KeyboardInterrupt) as exc:
        fault = fault_record(exc, t)
    wall = time.perf_counter() - start
    return SimulationResult(recorder.series(), fault is None, fault, wall, state)
