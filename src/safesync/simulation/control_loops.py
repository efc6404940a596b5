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
from typing import NamedTuple

import numpy as np
from numba import njit

from safesync.compiled import entry_point
from safesync.control import step_kernel
from safesync.control.step_kernel import StepInputs, StepOutputs, StepReport
from safesync.control.synchronization_controller import (
    Measurement,
    StepDiagnostics,
    SynchronizationController,
)
from safesync.control.torque_guard import clipped
from safesync.exceptions import InputError
from safesync.human.delay_line import DelayedSource
from safesync.human.prediction import HumanPredictor, PredictionClamp
from safesync.human.trajectory import HumanSample, HumanSamples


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
    n = controller.kinematic.structure.dof
    m = len(controller.kinematic.task_axes)
    widths = {"p_hT": m, "e_pT": m, "eta": n, "zeta_j": controller.kinematic.size,
              "zeta_y": controller.dynamic.size}  # fmt: skip
    return tuple((name, widths.get(name)) for name in ControllerRecord._fields)


@njit(cache=True)
def recorded_controller_step(row, inputs, structure, settings, state, out, adapt, record):
    """:func:`~safesync.control.step_kernel.controller_step`, recorded in ``row`` of ``record``.

    The estimates are recorded before the step, the reference, e_pT, eta and the diagnostics
    after it (the stack's after the commit); nothing but the estimates is written when the step
    fails (its report says why).

    Returns:
        The fields of the :class:`~safesync.control.step_kernel.StepReport` (a plain tuple).
    """
    record.zeta_j[row] = state.zeta_j
    record.zeta_y[row] = state.zeta_y
    report = step_kernel.controller_step(inputs, structure, settings, state, out, adapt)
    if report[0] != step_kernel.STATUS_OK:
        return report
    record.p_hT[row] = inputs.human_position
    record.e_pT[row] = out.error
    record.eta[row] = out.eta
    record.lambda_min[row] = state.min_eigenvalue[0]
    record.sigma_min[row] = report[4]
    record.damping_sq[row] = report[5]
    record.barrier_value[row] = report[2]
    record.barrier_margin[row] = report[3]
    record.stack_size[row] = state.stack_size[0]
    return report


def diagnostics_values(diagnostics: StepDiagnostics) -> dict[str, object]:
    """The recorded values of one controller step's diagnostics (see :func:`controller_series`)."""
    d = diagnostics
    return {
        "e_pT": d.error_delayed,
        "eta": d.eta,
        "lambda_min": d.min_eigenvalue,
        "sigma_min": d.sigma_min,
        "damping_sq": d.damping_squared,
        "barrier_value": d.barrier_value,
        "barrier_margin": d.barrier_margin,
        "stack_size": d.stack_size,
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
        self.torque_limits = None if torque_limits is None else np.asarray(torque_limits, float)
        self._lower_limits = None if torque_limits is None else -self.torque_limits
        self._series = controller_series(controller)
        if predictor is not None:
            self._series = (*self._series, ("p_pred", len(controller.kinematic.task_axes)))
        self._reference_first_row = 0
        self._reference_times = np.empty(0)
        self._reference: HumanSamples | None = None
        self._outputs: StepOutputs | None = None
        self._record: ControllerRecord | None = None
        self._recorded_step = None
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

    def _delayed(self, row: int, t: float) -> HumanSample:
        """p_h(t - T) of tick ``row`` at time t [s]: the prepared block's row, or (a tick that was
        not announced) the delayed source's answer for that one time."""
        reference = self._reference
        j = row - self._reference_first_row
        announced = reference is not None and 0 <= j < reference.time.shape[0]
        if announced and self._reference_times[j] == t:
            return reference.row(j)
        return self.delayed_human.delayed(t)

    def step(self, t: float, q: np.ndarray, qdot: np.ndarray, position: np.ndarray) -> LoopStep:
        """Steps the controller on the delayed human sample."""
        delayed = self.delayed_human.delayed(t)
        state = self.controller.state
        zeta_j = state.zeta_j.copy()
        zeta_y = state.zeta_y.copy()
        reference = delayed
        if self.predictor is not None:
            reference = self.clamp.apply(delayed, self.predictor.predict(delayed)).sample
        out = self.controller.step(Measurement(t, q, qdot, position, reference), self.adapt)
        values = diagnostics_values(out.diagnostics)
        if self.predictor is not None:
            values["p_pred"] = reference.position
            values["e_pT"] = delayed.position - position  # the measured delayed error
        values["p_hT"] = delayed.position
        values["zeta_j"] = zeta_j
        values["zeta_y"] = zeta_y
        return LoopStep(self._applied(out.torque), values)

    def _applied(self, torque: np.ndarray) -> np.ndarray:
        """The commanded torque clipped to the actuator limits (unchanged without limits)."""
        if self.torque_limits is None:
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
        """:meth:`step`, compiled and recorded in place: one call runs the controller step and
        writes its series into ``row`` (:func:`recorded_controller_step`).

        The measurement comes from the simulated plant and the delay line, so the public
        boundary's check (:meth:`SynchronizationController.step`) is replaced by the float64
        conversion the compiled entry point needs; the controller's state (and its
        ``last_time``) advances exactly as through :meth:`step`.
        """
        controller = self.controller
        delayed = self._delayed(row, t)
        reference = delayed
        if self.predictor is not None:
            reference = self.clamp.apply(delayed, self.predictor.predict(delayed)).sample
        inputs = StepInputs(
            np.ascontiguousarray(q, dtype=np.float64),
            np.ascontiguousarray(qdot, dtype=np.float64),
            np.ascontiguousarray(position, dtype=np.float64),
            np.ascontiguousarray(reference.position, dtype=np.float64),
            np.ascontiguousarray(reference.velocity, dtype=np.float64),
            np.ascontiguousarray(reference.acceleration, dtype=np.float64),
        )
        record = self._record
        if record is None or record.p_hT is not arrays["p_hT"]:
            record = self._bind(arrays, inputs)
        out = self._outputs
        durations = self.step_durations_ns
        start = time.perf_counter_ns() if durations is not None else 0
        report = self._recorded_step(
            row, inputs, controller.step_structure, controller.step_settings, controller.state,
            out, self.adapt, record,
        )  # fmt: skip
        if durations is not None:
            durations.append(time.perf_counter_ns() - start)
        if report[0] != step_kernel.STATUS_OK:
            controller.raise_step_fault(t, StepReport(*report), out)
        controller.state.last_time[0] = t
        if self.predictor is not None:
            arrays["p_pred"][row] = reference.position
            arrays["p_hT"][row] = delayed.position
            arrays["e_pT"][row] = delayed.position - position  # the measured delayed error
        return self._applied(out.torque)

    def _bind(self, arrays: dict[str, np.ndarray], inputs: StepInputs) -> ControllerRecord:
        """Views of the recorder's arrays and the compiled entry point, once per recorder."""
        controller = self.controller
        record = ControllerRecord(*(arrays[name] for name in ControllerRecord._fields))
        for name, array in zip(ControllerRecord._fields, record, strict=True):
            if not (array.dtype == np.float64 and array.flags.c_contiguous):
                raise InputError(f"recorder series {name}: expected a C-contiguous float64 array")
        n, rows = inputs.qdot.shape[0], inputs.position.shape[0]
        self._outputs = StepOutputs.empty(
            n, rows, controller.kinematic.size, controller.dynamic.size
        )
        self._recorded_step = entry_point(
            recorded_controller_step, 0, inputs, controller.step_structure,
            controller.step_settings, controller.state, self._outputs, self.adapt, record,
        )  # fmt: skip
        self._record = record
        return record
