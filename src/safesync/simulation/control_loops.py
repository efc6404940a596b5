"""What happens at a control tick between the plant's measurement and the torque.

A :class:`ControlLoop` receives (t, q, qdot, p) at every control tick and returns the torque
plus the values it wants recorded. The simulator (:func:`safesync.simulation.closed_loop.
run_closed_loop`) is the same for every loop; loops differ in how the human reaches the
controller:

* :class:`IdealDelayLoop` — the paper's setting: the controller gets p_h(t - T) from an
  interpolating delay line, every tick, exactly.
* a supervised loop (lossy, jittery channel with a safety supervisor) plugs in the same way.
"""

from __future__ import annotations

import abc
from typing import NamedTuple

import numpy as np

from safesync.control.synchronization_controller import (
    Measurement,
    StepDiagnostics,
    SynchronizationController,
)
from safesync.exceptions import InputError
from safesync.human.delay_line import DelayedSource
from safesync.human.prediction import HumanPredictor, PredictionClamp


def controller_series(controller: SynchronizationController) -> tuple[tuple[str, int | None], ...]:
    """The series every loop around a synchronization controller records: the reference used
    (p_hT), e_pT, eta, the estimates before the step, and the step diagnostics."""
    n = controller.kinematic.structure.dof
    m = len(controller.kinematic.task_axes)
    return (
        ("p_hT", m),
        ("e_pT", m),
        ("eta", n),
        ("zeta_j", controller.kinematic.size),
        ("zeta_y", controller.dynamic.size),
        ("lambda_min", None),
        ("sigma_min", None),
        ("damping_sq", None),
        ("barrier_value", None),
        ("barrier_margin", None),
        ("stack_size", None),
    )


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
    """

    def __init__(
        self,
        controller: SynchronizationController,
        delayed_human: DelayedSource,
        predictor: HumanPredictor | None = None,
        clamp: PredictionClamp | None = None,
        adapt: bool = True,
    ) -> None:
        if (predictor is None) != (clamp is None):
            raise InputError("IdealDelayLoop: a predictor needs a clamp and a clamp a predictor")
        self.controller = controller
        self.delayed_human = delayed_human
        self.predictor = predictor
        self.clamp = clamp
        self.adapt = bool(adapt)
        self._series = controller_series(controller)
        if predictor is not None:
            self._series = (*self._series, ("p_pred", len(controller.kinematic.task_axes)))

    @property
    def series(self) -> tuple[tuple[str, int | None], ...]:
        """p_hT, e_pT, eta, the estimates (before the step), and the step diagnostics."""
        return self._series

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
        return LoopStep(out.torque, values)
