"""What happens at a control tick between the plant's measurement and the torque.

A :class:`ControlLoop` receives (t, q, qdot, p) at every control tick and returns the torque
plus the values it wants recorded (:meth:`ControlLoop.step`), or writes them straight into row k
of the run's recorder (:meth:`ControlLoop.tick`, what the simulator calls; by default
:meth:`ControlLoop.step` plus a dictionary write). The simulator
(:func:`safesync.simulation.closed_loop.run_closed_loop`) is the same for every loop; loops
differ in how the human reaches the controller:

* :class:`IdealDelayLoop` — the paper's setting: the controller gets p_h(t - T) from an
  interpolating delay line, every tick, exactly.
* a supervised loop (lossy, jittery channel with a safety supervisor) plugs in the same way.
"""

from __future__ import annotations

import abc
import time
from collections.abc import Callable
from typing import NamedTuple

import numpy as np
from numba import njit

from safesync.compiled import entry_point
from safesync.control import step_kernel
from safesync.control.step_kernel import StepInputs, StepOutputs, StepReport
from safesync.control.synchronization_controller import (
    ControlBuffer,
    Measurement,
    StepDiagnostics,
    SynchronizationController,
)
from safesync.exceptions import InputError
from safesync.human.delay_line import DelayedSource
from safesync.human.prediction import HumanPredictor, PredictionClamp
from safesync.human.trajectory import HumanSample, HumanSamples
from safesync.safety.torque_guard import clipped

CompiledTick = Callable[..., tuple[int, int, float, float, float, float]]
"""The compiled entry point of :func:`ideal_tick`: the fields of its :class:`StepReport`."""



class ControllerRecord(NamedTuple):
    """The recorder's arrays of the series every loop around a synchronization controller
    records (one row per tick): the reference used, e_pT, eta, the estimates before the step,
    and the step diagnostics. The field names are the series names (:func:`controller_series`).
    """

    p_hT: np.ndarray  # noqa: N815 (the field names are the series names)
    e_pT: np.ndarray  # noqa: N815
    eta: np.ndarray
    zeta_j: np.ndarray
    zeta_y: np.ndarray
    lambda_min: np.ndarray
    sigma_min: np.ndarray
    damping_sq: np.ndarray
    barrier_value: np.ndarray
    barrier_margin: np.ndarray
    stack_size: np.ndarray


def controller_series(controller: SynchronizationController) -> tuple[tuple[str, int | None], ...]:
    """Names and widths of the :class:`ControllerRecord` series of a controller."""
    kinematic = controller.kinematic
    return controller_series_widths(
        kinematic.structure.dof, len(kinematic.task_axes), kinematic.size, controller.dynamic.size
    )


def controller_series_widths(
    dof: int, task_dimension: int, kinematic_size: int, dynamic_size: int
) -> tuple[tuple[str, int | None], ...]:
    """Names and widths (None: a scalar) of the :class:`ControllerRecord` series for these
    sizes: n joints, m task axes, the base-parameter counts of zeta_j and zeta_y."""
    m = task_dimension
    widths = {"p_hT": m, "e_pT": m, "eta": dof, "zeta_j": kinematic_size, "zeta_y": dynamic_size}
    return tuple((name, widths.get(name)) for name in ControllerRecord._fields)


def prediction_series(task_dimension: int) -> tuple[tuple[str, int | None], ...]:
    """The series the ideal loop adds with a predictor: the predicted human position."""
    return (("p_pred", task_dimension),)


@njit(cache=True)
def ideal_tick(row, t, j, q, qdot, position, reference, limits, structure, settings, state, out,
               adapt, record, applied) -> tuple[int, int, float, float, float, float]:  # fmt: skip
    """One tick of the ideal loop in one compiled call: the controller step on row ``j`` of the
    delayed reference block, recorded in ``row`` of ``record``, and the applied torque, the
    command clipped to the actuator limits (:func:`~safesync.safety.torque_guard.clipped`).

    The step is the controller's composition written out, as in the validated API's
    :func:`~safesync.control.checked_step.checked_step`
    (:func:`~safesync.control.step_kernel.compute_step`, then
    :func:`~safesync.control.step_kernel.commit_step` if it is ``STATUS_OK``), because every
    compiled level that receives the records, inlined or not, increfs and decrefs their ~60
    arrays (atomic operations, about 1 us per tick); ``tests/test_control_laws.py`` checks
    that a tick equals :meth:`IdealDelayLoop.step` (the controller's validated ``step``) bit for
    bit. The estimates are recorded before the step, the reference, e_pT, eta and the
    diagnostics after it (the stack's after the commit); nothing but the estimates is written
    when the step fails (its report says why).

    Args:
        row: Recorder row of the tick.
        t: Time of the tick [s] (the state's ``last_time`` after a ``STATUS_OK`` step).
        j: Row of the tick in ``reference``.
        q: Joint configuration, (nq,); qdot: joint velocity [rad/s], (n,); position: measured
            task position p(t) [m], (rows,).
        reference: The delayed human samples (:class:`~safesync.human.trajectory.HumanSamples`),
            p_h(t - T), pdot_h(t - T), pddot_h(t - T) in row ``j``.
        limits: (lower, upper) actuator limits [N m] (+-inf: none).
        structure, settings, state, out: As
            :func:`~safesync.control.step_kernel.compute_step`; adapt: as
            :func:`~safesync.control.step_kernel.commit_step`.
        record: The :class:`ControllerRecord` of the run's recorder.
        applied: Out, the applied torque [N m], (n,) (written when the step is ``STATUS_OK``).

    Returns:
        The fields of the step's :class:`~safesync.control.step_kernel.StepReport` (a plain
        tuple).
    """
    inputs = StepInputs(
        q, qdot, position, reference.position[j], reference.velocity[j], reference.acceleration[j]
    )
    record.zeta_j[row] = state.zeta_j
    record.zeta_y[row] = state.zeta_y
    report = step_kernel.compute_step(inputs, structure, settings, state, out)
    if report[0] != step_kernel.STATUS_OK:
        return report
    step_kernel.commit_step(adapt, position, settings, state, out)
    record.p_hT[row] = inputs.human_position
    record.e_pT[row] = out.error
    record.eta[row] = out.eta
    record.lambda_min[row] = state.min_eigenvalue[0]
    record.sigma_min[row] = report[4]
    record.damping_sq[row] = report[5]
    record.barrier_value[row] = report[2]
    record.barrier_margin[row] = report[3]
    record.stack_size[row] = state.stack_size[0]
    applied[:] = clipped(out.torque, limits[0], limits[1])
    state.last_time[0] = t
    return report


def diagnostics_values(
    diagnostics: StepDiagnostics | ControlBuffer,
    min_eigenvalue: float | None = None,
    stack_size: int | None = None,
) -> dict[str, object]:
    """The recorded values of one controller step's diagnostics (see :func:`controller_series`),
    from its :class:`StepDiagnostics` or straight from the :class:`ControlBuffer` it was
    computed into (its arrays, not copies); ``min_eigenvalue`` and ``stack_size``: the history
    stack's values to record instead (after a later commit), None = the diagnostics' own."""
    d = diagnostics
    return {
        "e_pT": d.error_delayed,
        "eta": d.eta,
        "lambda_min": d.min_eigenvalue if min_eigenvalue is None else min_eigenvalue,
        "sigma_min": d.sigma_min,
        "damping_sq": d.damping_squared,
        "barrier_value": d.barrier_value,
        "barrier_margin": d.barrier_margin,
        "stack_size": d.stack_size if stack_size is None else stack_size,
    }


class LoopStep(NamedTuple):
    """Result of one control tick.

    Attributes:
        torque: Torque to hold until the next tick [N m].
        values: Recorded values, keyed by the names of :attr:`ControlLoop.series`.
    """

    torque: np.ndarray
    values: dict[str, object]


class ControlLoop(abc.ABC):
    """One control tick: measurement in, torque out."""

    @property
    @abc.abstractmethod
    def series(self) -> tuple[tuple[str, int | None], ...]:
        """Names and widths (None: scalar) of the values this loop records each tick."""

    @abc.abstractmethod
    def step(self, t: float, q: np.ndarray, qdot: np.ndarray, position: np.ndarray) -> LoopStep:
        """Computes the torque at time t [s] from q, qdot and the measured task position [m].

        Raises:
            RuntimeFault: A fault that must stop the run (e.g. a barrier violation).
        """

    def prepare(self, first_row: int, times: np.ndarray) -> None:  # noqa: B027 (optional hook)
        """Announces the next block of ticks: rows ``first_row + j`` at times ``times[j]`` [s].

        The simulator calls it before the block's first tick, so a loop whose inputs do not
        depend on the robot (the ideal loop's delayed human) can evaluate them for the whole
        block at once. By default nothing; a loop must still answer a :meth:`tick` that was not
        announced (its inputs for that one tick, by the same function).
        """

    def tick(
        self,
        row: int,
        t: float,
        q: np.ndarray,
        qdot: np.ndarray,
        position: np.ndarray,
        arrays: dict[str, np.ndarray],
    ) -> np.ndarray:
        """One tick recorded in ``row`` of the recorder's ``arrays`` (name -> array, one row per
        tick); returns the torque [N m]. By default :meth:`step` and its values written by name.

        Raises:
            RuntimeFault: As :meth:`step`.
        """
        out = self.step(t, q, qdot, position)
        for name, value in out.values.items():
            arrays[name][row] = value
        return out.torque


class IdealDelayLoop(ControlLoop):
    """The paper's setting: the delayed human sample reaches the controller every tick.

    With a predictor (the ``predictive`` variant) the controller follows the clamped prediction
    of the current human state instead (:mod:`safesync.human.prediction`); the recorded
    ``p_hT`` and ``e_pT`` stay the measured delayed sample and error, and ``p_pred`` records
    what the controller followed.

    Args:
        controller: The synchronization controller (its state advances in place); with a
            predictor its bounds must be the tightened k_m - delta.
        delayed_human: Source of p_h(t - T), pdot_h(t - T), pddot_h(t - T).
        predictor: Predicts the state T after each delayed sample, or None (the paper).
        clamp: The prediction clamp (required with a predictor).
        adapt: Integrate the update laws at every step (False: the estimates never move, the
            ``known_model`` variant; see ``SynchronizationController.step``).
        torque_limits: Actuator limits [N m] the applied torque is clipped to (the URDF effort
            limits by default in a run), or None (the paper: no limit). The recorded ``tau`` is
            the applied torque.
    """

    def __init__(
        self,
        controller: SynchronizationController,
        delayed_human: DelayedSource,
        predictor: HumanPredictor | None = None,
        clamp: PredictionClamp | None = None,
        adapt: bool = True,
        torque_limits: np.ndarray | None = None,
    ) -> None:
        if (predictor is None) != (clamp is None):
            raise InputError("IdealDelayLoop: a predictor needs a clamp and a clamp a predictor")
        self.controller = controller
        self.delayed_human = delayed_human
        self.predictor = predictor
        self.clamp = clamp
        self.adapt = bool(adapt)
        limits = None if torque_limits is None else np.asarray(torque_limits, float)
        self.torque_limits = limits
        self._lower_limits = None if limits is None else -limits
        self._series = controller_series(controller)
        if predictor is not None:
            self._series = (*self._series, *prediction_series(len(controller.kinematic.task_axes)))
        self._reference_first_row = 0
        self._reference_times = np.empty(0)
        self._reference: HumanSamples | None = None
        self._outputs: StepOutputs | None = None
        self._record: ControllerRecord | None = None
        self._tick: CompiledTick | None = None
        self._applied_torque = np.empty(0)
        self._limits = (np.empty(0), np.empty(0))
        self.step_durations_ns: list[int] | None = None
        """Set to a list to collect the duration [ns] of each compiled controller call of
        :meth:`tick` (the benchmark's controller step)."""

    @property
    def series(self) -> tuple[tuple[str, int | None], ...]:
        """p_hT, e_pT, eta, the estimates (before the step), and the step diagnostics."""
        return self._series

    def prepare(self, first_row: int, times: np.ndarray) -> None:
        """Precomputes the delayed human samples of the block (``DelayedSource.delayed_samples``,
        row for row what ``DelayedSource.delayed`` gives): the human is open loop."""
        self._reference_first_row = int(first_row)
        self._reference_times = np.array(times, dtype=np.float64)
        self._reference = self.delayed_human.delayed_samples(self._reference_times)

    def _delayed_block(self, row: int, t: float) -> tuple[HumanSamples, int]:
        """The block holding p_h(t - T) of tick ``row`` at time t [s] and the tick's row in it:
        the prepared block, or (a tick that was not announced) a block of that one time, by the
        same function."""
        reference = self._reference
        j = row - self._reference_first_row
        announced = reference is not None and 0 <= j < reference.time.shape[0]
        if reference is not None and announced and self._reference_times[j] == t:
            return reference, j
        return self.delayed_human.delayed_samples(np.array([t])), 0

    def step(self, t: float, q: np.ndarray, qdot: np.ndarray, position: np.ndarray) -> LoopStep:
        """Steps the controller on the delayed human sample."""
        delayed = self.delayed_human.delayed(t)
        state = self.controller.state
        zeta_j = state.zeta_j.copy()
        zeta_y = state.zeta_y.copy()
        reference = self.reference(delayed)
        out = self.controller.step(Measurement(t, q, qdot, position, reference), self.adapt)
        values = diagnostics_values(out.diagnostics)
        if self.predictor is not None:
            values["p_pred"] = reference.position
            values["e_pT"] = delayed.position - position  # the measured delayed error
        values["p_hT"] = delayed.position
        values["zeta_j"] = zeta_j
        values["zeta_y"] = zeta_y
        return LoopStep(self._applied(out.torque), values)

    def reference(self, delayed: HumanSample) -> HumanSample:
        """What the controller follows at a tick: the delayed sample, or with a predictor the
        clamped prediction from it (a stateful predictor learns from it: call once per tick,
        in time order)."""
        if self.predictor is None or self.clamp is None:  # both or neither (__init__)
            return delayed
        return self.clamp.apply(delayed, self.predictor.predict(delayed)).sample

    def _applied(self, torque: np.ndarray) -> np.ndarray:
        """The commanded torque clipped to the actuator limits (unchanged without limits)."""
        if self.torque_limits is None or self._lower_limits is None:  # both or neither
            return torque
        return clipped(torque, self._lower_limits, self.torque_limits)

    def tick(
        self,
        row: int,
        t: float,
        q: np.ndarray,
        qdot: np.ndarray,
        position: np.ndarray,
        arrays: dict[str, np.ndarray],
    ) -> np.ndarray:
        """:meth:`step`, compiled and recorded in place: one call (:func:`ideal_tick`) runs the
        controller step on the tick's row of the prepared reference block, writes its series
        into ``row`` and clips the torque.

        The measurement comes from the simulated plant and the delay line, so the public
        boundary's check (:meth:`SynchronizationController.step`) is replaced by the float64
        conversion the compiled entry point needs; the controller's state (and its
        ``last_time``) advances exactly as through :meth:`step`.
        """
        controller = self.controller
        reference, j = self._delayed_block(row, t)
        delayed = None
        if self.predictor is not None:
            delayed = reference.row(j)
            predicted = self.reference(delayed)
            reference, j = HumanSamples(np.array([t]), *(x[np.newaxis] for x in predicted[1:])), 0
        q = np.ascontiguousarray(q, dtype=np.float64)
        qdot = np.ascontiguousarray(qdot, dtype=np.float64)
        position = np.ascontiguousarray(position, dtype=np.float64)
        record, out, compiled_tick = self._record, self._outputs, self._tick
        if (
            record is None or out is None or compiled_tick is None
            or record.p_hT is not arrays["p_hT"]  # a new recorder
        ):  # fmt: skip

            record, out, compiled_tick = self._bind(arrays, q, qdot, position, reference)
        applied = self._applied_torque
        durations = self.step_durations_ns
        start = time.perf_counter_ns() if durations is not None else 0
        report = compiled_tick(
            row, float(t), j, q, qdot, position, reference, self._limits, self._structure,
            self._settings, controller.state, out, self.adapt, record, applied,
        )  # fmt: skip
        if durations is not None:
            durations.append(time.perf_counter_ns() - start)
        if report[0] != step_kernel.STATUS_OK:
            controller.raise_step_fault(t, StepReport(*report), out)
        if delayed is not None:  # with a predictor
            arrays["p_pred"][row] = reference.position[0]
            arrays["p_hT"][row] = delayed.position
            arrays["e_pT"][row] = delayed.position - position  # the measured delayed error
        return applied.copy()

    def _bind(
        self,
        arrays: dict[str, np.ndarray],
        q: np.ndarray,
        qdot: np.ndarray,
        position: np.ndarray,
        reference: HumanSamples,
    ) -> tuple[ControllerRecord, StepOutputs, CompiledTick]:
        """Views of the recorder's arrays, the step's outputs and the compiled entry point of
        :func:`ideal_tick`, once per recorder."""
        controller = self.controller
        record = ControllerRecord(*(arrays[name] for name in ControllerRecord._fields))
        for name, array in zip(ControllerRecord._fields, record, strict=True):
            if not (array.dtype == np.float64 and array.flags.c_contiguous):
                raise InputError(f"recorder series {name}: expected a C-contiguous float64 array")
        n, rows = qdot.shape[0], position.shape[0]
        out = StepOutputs.empty(n, rows, controller.kinematic.size, controller.dynamic.size)
        self._outputs = out
        self._applied_torque = np.empty(n)
        unlimited = np.full(n, np.inf) if self.torque_limits is None else self.torque_limits
        self._limits = (-unlimited, np.array(unlimited, dtype=np.float64))
        reference = HumanSamples(*(np.ascontiguousarray(x, dtype=np.float64) for x in reference))
        self._structure = controller.step_structure  # fixed for the controller's life
        self._settings = controller.step_settings
        compiled_tick = entry_point(
            ideal_tick, 0, 0.0, 0, q, qdot, position, reference, self._limits, self._structure,
            self._settings, controller.state, out, self.adapt, record, self._applied_torque,
        )  # fmt: skip
        self._tick = compiled_tick
        self._record = record
        return record, out, compiled_tick

