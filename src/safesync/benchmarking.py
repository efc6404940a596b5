"""Closed-loop benchmark: a scenario's wall time against the floor any simulator of it pays.

The *plant floor* of a run is the time of the bare Pinocchio calls that any simulator of this
plant must make, measured in the same process right after the run: four ``aba`` per RK4 step
plus one frame Jacobian (FK + J) per control step. The ratio wall / floor says how much the
rest (controller, delay line, recording, Python) costs on top.

A scenario runs on the plant its config names (``plant.engine``, ``plant.integrator``), as
``safesync run`` would; the floor is defined for safesync's RK4 on the Pinocchio plant only, so
on MuJoCo or ``solve_ivp`` the floor and the ratio are NaN (the wall time and the controller's
step are still measured, on that plant).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from safesync.assembly.assembly import (
    ExperimentParts,
    assemble,
    build_control_loop,
    build_controller,
)
from safesync.control.synchronization_controller import Measurement
from safesync.exceptions import InputError, SafesyncError
from safesync.settings import ExperimentConfig, load_experiment
from safesync.simulation.closed_loop import REFERENCE_BLOCK_TICKS, run_closed_loop
from safesync.simulation.control_loops import IdealDelayLoop
from safesync.simulation.integrators import PlantState, Rk4Hold
from safesync.simulation.supervised_loop import SupervisedLoop


class ScenarioTiming(NamedTuple):
    """Timing of one scenario.

    Attributes:
        name: Experiment name.
        plant: What integrated the plant, ``"<plant.engine>/<plant.integrator>"`` (e.g.
            ``"pinocchio/rk4"``, ``"mujoco/implicitfast"``).
        dof: Degrees of freedom.
        simulated_s: Simulated time [s].
        wall_s: Wall time of the closed loop [s].
        floor_s: Plant floor [s] (see module docstring); NaN on a plant other than
            Pinocchio's RK4.
        ratio: wall_s / floor_s (NaN without a floor).
        controller_step_us: Median compiled controller call inside the ideal loop (the step and
            its recording) [us]; NaN for a supervised loop.
        completed: Whether the run reached its end.
        api_step_us: Median public :meth:`SynchronizationController.step_into` (inputs
            validated, typed errors, state unchanged on error; outputs in the caller's buffer)
            called from Python on the run's recorded states, by a fresh controller of the same
            config [us] (see :func:`time_public_api`).
        api_reference_us: Median public ``DelayedSource.delayed_into(t, buffer)`` (the delayed
            human for one tick, fed as the run goes) on a fresh source [us].
        supervisor_step_us: Median public :meth:`SafetySupervisor.step_into
            <safesync.safety.supervisor.SafetySupervisor.step_into>` inside the supervised
            loop, every tick (inputs validated, the gate's receive, the checks, the state
            machine; wall clock) [us]; NaN for an ideal loop. Its reference is the
            ``controller_step_us`` of the same robot and gains without supervision (e.g.
            ``paper_planar2dof_tuned`` for ``paper_planar2dof_tuned_channel``).
    """

    name: str
    plant: str
    dof: int
    simulated_s: float
    wall_s: float
    floor_s: float
    ratio: float
    controller_step_us: float
    completed: bool
    api_step_us: float = float("nan")
    api_reference_us: float = float("nan")
    supervisor_step_us: float = float("nan")


def plant_floor_s(parts, series: dict[str, np.ndarray]) -> float:
    """Times 4 ``aba`` per plant step and one FK+J per control step over the recorded states."""
    plant = parts.robot.plant
    model, data = plant.model, plant.data
    per_control = parts.simulation.substeps
    frame = plant.task_frame_id
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    qs, vs, taus = series["q"], series["qdot"], series["tau"]
    start = time.perf_counter()
    for k in range(qs.shape[0] - 1):
        q, v, tau = qs[k], vs[k], taus[k]
        pin.computeFrameJacobian(model, data, q, frame, lwa)
        for _ in range(per_control):
            pin.aba(model, data, q, v, tau)
            pin.aba(model, data, q, v, tau)
            pin.aba(model, data, q, v, tau)
            pin.aba(model, data, q, v, tau)
    return time.perf_counter() - start


def time_scenario(
    config_path: Path | str, overrides: tuple[str, ...] = (), repeat: int = 1
) -> ScenarioTiming:
    """Runs a scenario ``repeat`` times without writing files; medians of each measure.

    Wall time and floor are measured in the same repetition, so their ratio is taken per
    repetition before the median (machines here are noisy).
    """
    runs = [_time_once(config_path, overrides) for _ in range(max(1, repeat))]
    if len(runs) == 1:
        return runs[0]
    first = runs[0]
    return first._replace(
        wall_s=float(np.median([r.wall_s for r in runs])),
        floor_s=float(np.median([r.floor_s for r in runs])),
        ratio=float(np.median([r.ratio for r in runs])),
        controller_step_us=float(np.median([r.controller_step_us for r in runs])),
        completed=all(r.completed for r in runs),
        api_step_us=float(np.median([r.api_step_us for r in runs])),
        api_reference_us=float(np.median([r.api_reference_us for r in runs])),
        supervisor_step_us=float(np.median([r.supervisor_step_us for r in runs])),
    )


def _time_once(config_path: Path | str, overrides: tuple[str, ...]) -> ScenarioTiming:
    config = load_experiment(config_path, overrides)
    parts = assemble(config)
    loop = build_control_loop(config, parts)
    durations: list[int] = []
    if isinstance(loop, IdealDelayLoop | SupervisedLoop):
        loop.step_durations_ns = durations
    result = run_closed_loop(
        parts.robot.plant,
        loop,
        parts.human,
        parts.initial_state,
        parts.simulation,
        plant_hold=parts.plant_hold,
    )
    # the floor is four aba per RK4 step: defined for the plant the loop integrates itself
    nan = float("nan")
    floor = plant_floor_s(parts, result.series) if parts.plant_hold is None else nan
    api = time_public_api(config, parts, result.series)
    return ScenarioTiming(
        name=config.name,
        plant=f"{config.plant.engine}/{config.plant.integrator}",
        dof=parts.robot.dof,
        simulated_s=float(result.series["t"][-1]) if result.series["t"].size else 0.0,
        wall_s=result.wall_s,
        floor_s=floor,
        ratio=result.wall_s / floor if floor > 0 else nan,  # NaN > 0 is False
        controller_step_us=_median_us(durations) if isinstance(loop, IdealDelayLoop) else nan,
        completed=result.completed,
        api_step_us=api.step_us,
        api_reference_us=api.reference_us,
        supervisor_step_us=_median_us(durations) if isinstance(loop, SupervisedLoop) else nan,
    )


def _median_us(durations_ns: list[int]) -> float:
    """The median of durations [ns] in us (NaN for none)."""
    return float(np.median(durations_ns)) / 1000.0 if durations_ns else float("nan")


class ApiTiming(NamedTuple):
    """Median cost of one call of the public own-loop API [us] over ``ticks`` ticks (see
    :func:`time_public_api`)."""

    step_us: float
    reference_us: float
    ticks: int


def time_public_api(
    config: ExperimentConfig, parts: ExperimentParts, series: dict[str, np.ndarray]
) -> ApiTiming:
    """Times what a user's own control loop calls each tick, on a run's recorded ticks, in the
    own-loop forms that write into buffers the caller owns: the delayed human
    ``DelayedSource.delayed_into(t, buffer)`` of a fresh source, and the public
    ``SynchronizationController.step_into(measurement, buffer)`` (validated, typed errors,
    the state unchanged on error) of a fresh controller of the same config on the recorded
    (t, q, qdot, p). The fresh controller sees what the run's did, so it takes the same steps
    (the allocating ``step`` and ``delayed`` are thin wrappers over the same functions); a step
    it refuses (a run that left its bounds) ends the timing there. The controller is built
    from the resolved config (``parts.config``: ``gains: auto`` designed, as the run's).
    """
    resolved = parts.config if parts.config is not None else config
    controller = build_controller(resolved, parts.robot, parts.initial_state.q)
    source = parts.delayed_human.fresh()
    buffer, reference = controller.new_buffer(), source.new_buffer()
    t, q, qdot, p = series["t"], series["q"], series["qdot"], series["p"]
    step_ns: list[int] = []
    reference_ns: list[int] = []
    clock = time.perf_counter_ns
    for k in range(t.shape[0]):
        tick, q_k, qdot_k, p_k = float(t[k]), q[k], qdot[k], p[k]
        start = clock()
        human = source.delayed_into(tick, reference)
        middle = clock()
        try:
            controller.step_into(Measurement(tick, q_k, qdot_k, p_k, human), buffer)
        except SafesyncError:
            break
        end = clock()
        reference_ns.append(middle - start)
        step_ns.append(end - middle)
    return ApiTiming(
        step_us=_median_us(step_ns),
        reference_us=_median_us(reference_ns),
        ticks=len(step_ns),
    )


class TickBreakdown(NamedTuple):
    """Where the wall time of one ideal-loop run goes, each part re-timed alone on the run's
    own data right after it (so the parts are comparable with the wall time and the floor of
    the same process). All in seconds over the whole run.

    Attributes:
        name: Experiment name.
        wall_s: The closed loop's wall time.
        floor_s: The plant floor (see the module docstring).
        integrator_s: The RK4 holds (:class:`~safesync.simulation.integrators.Rk4Hold`) over
            the recorded states and torques: the floor's ABA calls plus the compiled stage
            updates between them.
        controller_s: The compiled controller calls inside the loop (step and recording).
        delay_line_s: The delayed human samples p_h(t - T), evaluated in the loop's blocks of
            ticks (``DelayedSource.delayed_samples``).
        truth_s: The true human samples for p_h and e_p (logging only), in the same blocks.
        measurement_s: The forward kinematics of the measured task position.
        rest_s: wall - the parts above: the loop's own Python (inputs, records, checks).
    """

    name: str
    wall_s: float
    floor_s: float
    integrator_s: float
    controller_s: float
    delay_line_s: float
    truth_s: float
    measurement_s: float
    rest_s: float


def breakdown_scenario(config_path: Path | str, overrides: tuple[str, ...] = ()) -> TickBreakdown:
    """Runs an ideal-loop scenario once and re-times each part of its tick (see
    :class:`TickBreakdown`)."""
    config = load_experiment(config_path, overrides)
    parts = assemble(config)
    loop = build_control_loop(config, parts)
    if not isinstance(loop, IdealDelayLoop):
        raise InputError(f"{config.name}: the breakdown covers the ideal loop only")
    durations: list[int] = []
    loop.step_durations_ns = durations
    result = run_closed_loop(
        parts.robot.plant, loop, parts.human, parts.initial_state, parts.simulation
    )
    series = result.series
    floor = plant_floor_s(parts, series)
    plant, simulation = parts.robot.plant, parts.simulation
    times, qs, vs, taus = series["t"], series["q"], series["qdot"], series["tau"]
    hold = Rk4Hold(plant, simulation.plant_dt, simulation.substeps)
    start = time.perf_counter()
    for k in range(times.size - 1):
        hold(PlantState(qs[k], vs[k]), taus[k])
    integrator = time.perf_counter() - start
    blocks = [
        simulation.tick_times(first, min(first + REFERENCE_BLOCK_TICKS, times.size))
        for first in range(0, times.size, REFERENCE_BLOCK_TICKS)
    ]
    source = parts.delayed_human
    start = time.perf_counter()
    for block in blocks:
        source.delayed_samples(block)
    delay_line = time.perf_counter() - start
    start = time.perf_counter()
    for block in blocks:
        parts.human.samples(block)
    truth = time.perf_counter() - start
    start = time.perf_counter()
    for q in qs:
        plant.task_position(q)
    measurement = time.perf_counter() - start
    controller = float(np.sum(durations)) * 1e-9
    rest = result.wall_s - integrator - controller - delay_line - truth - measurement
    return TickBreakdown(
        config.name, result.wall_s, floor, integrator, controller, delay_line, truth,
        measurement, rest,
    )  # fmt: skip
