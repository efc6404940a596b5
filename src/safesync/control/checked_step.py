"""The public controller step in one compiled call: the measurement's values checked, then the
step (:func:`~safesync.control.step_kernel.compute_step` and
:func:`~safesync.control.step_kernel.commit_step`), its diagnostics written into outputs the
caller owns.

:meth:`~safesync.control.synchronization_controller.SynchronizationController.step_into` (and
``step``, ``compute``, ``compute_into``, thin wrappers over the same functions) checks in
Python only what the compiled call's types need (float times; 1-D float64 C arrays, converted
from lists or integer arrays when given so), then calls :func:`checked_step` (or
:func:`checked_compute`) once: the rule :func:`~safesync.control.validation.measurement_refusal`
(lengths, finiteness, time order, the human stamp), then the laws. A refused or failed step
changes no state: the refusal comes before anything is computed, and the step's own failures
(``STATUS_BARRIER``, ``STATUS_NON_FINITE``) come before the commit. Nothing is allocated by
NumPy: the outputs are the caller's :class:`~safesync.control.step_kernel.StepOutputs` and one
vector of the step's scalars (:data:`SCALAR_FIELDS`).

Why not the dispatcher: a numba dispatcher finds the overload from the type of every argument,
about 60 ns per field of the records (3 to 4 us per step); the controller resolves the overload
once (:func:`safesync.compiled.entry_point`) and the Python checks above make its arguments the
types it was resolved with.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from safesync.control import step_kernel
from safesync.control.validation import REFUSAL_NONE, StepInputs, measurement_refusal

STATUS_REFUSED = 3
"""A status of :func:`checked_step`: the measurement was refused (its detail: the refusal of
:func:`~safesync.control.validation.measurement_refusal`); nothing was computed."""

SCALAR_FIELDS = (
    "barrier_value",
    "barrier_margin",
    "sigma_min",
    "damping_squared",
    "min_eigenvalue",
    "stack_size",
)
"""The step's scalars, in the order of the ``scalars`` vector the compiled calls write (the
names of :class:`~safesync.control.synchronization_controller.StepDiagnostics`' fields)."""


@njit(cache=True)
def _write_scalars(report, state, scalars):  # pragma: no cover - compiled
    """The report's four scalars and the history stack's lambda_min and size into ``scalars``."""
    scalars[0] = report[2]
    scalars[1] = report[3]
    scalars[2] = report[4]
    scalars[3] = report[5]
    scalars[4] = state.min_eigenvalue[0]
    scalars[5] = state.stack_size[0]


@njit(cache=True)
def checked_compute(time, human_time, q, qdot, position, human_position, human_velocity,
                    human_acceleration, nq, structure, settings, state, out,
                    scalars):  # fmt: skip
    """The measurement checked, then :func:`~safesync.control.step_kernel.compute_step`; no
    state changes.

    Args:
        time: t [s]; human_time: the human sample's stamp [s].
        q, qdot, position, human_position, human_velocity, human_acceleration: The
            measurement's arrays (1-D float64 C arrays, lengths unchecked).
        nq: The configuration size (``qdot``'s is the state's n, the task arrays' the bounds').
        structure, settings, state, out: As :func:`~safesync.control.step_kernel.compute_step`.
        scalars: Out, (6,): :data:`SCALAR_FIELDS` (the stack's before any commit).

    Returns:
        (status, detail): ``STATUS_REFUSED`` and the refusal; ``STATUS_BARRIER`` and the
        violated axis; ``STATUS_NON_FINITE`` or ``STATUS_OK`` and -1.
    """
    refusal = measurement_refusal(
        time, human_time, state.last_time[0], q, qdot, position, human_position, human_velocity,
        human_acceleration, nq, state.previous_qdot_r.shape[0], settings.bounds.shape[0],
    )  # fmt: skip
    if refusal != REFUSAL_NONE:
        return (STATUS_REFUSED, refusal)
    inputs = StepInputs(q, qdot, position, human_position, human_velocity, human_acceleration)
    report = step_kernel.compute_step(inputs, structure, settings, state, out)
    _write_scalars(report, state, scalars)
    return (report[0], report[1])


@njit(cache=True)
def checked_step(time, human_time, q, qdot, position, human_position, human_velocity,
                 human_acceleration, nq, structure, settings, state, out, scalars,
                 adapt):  # fmt: skip
    """:func:`checked_compute`, then, for a ``STATUS_OK`` step,
    :func:`~safesync.control.step_kernel.commit_step` (``adapt``: integrate the update laws)
    and ``state.last_time = time``; ``scalars`` holds the stack's values after the commit.

    The step's composition (compute, then commit if ``STATUS_OK``) written out, as in the ideal
    loop's tick (:func:`~safesync.simulation.control_loops.ideal_tick`): every compiled level
    that receives the records increfs and decrefs their arrays.

    Returns:
        (status, detail) as :func:`checked_compute`.
    """
    refusal = measurement_refusal(
        time, human_time, state.last_time[0], q, qdot, position, human_position, human_velocity,
        human_acceleration, nq, state.previous_qdot_r.shape[0], settings.bounds.shape[0],
    )  # fmt: skip
    if refusal != REFUSAL_NONE:
        return (STATUS_REFUSED, refusal)
    inputs = StepInputs(q, qdot, position, human_position, human_velocity, human_acceleration)
    report = step_kernel.compute_step(inputs, structure, settings, state, out)
    if report[0] == step_kernel.STATUS_OK:
        step_kernel.commit_step(adapt, position, settings, state, out)
        state.last_time[0] = time
    _write_scalars(report, state, scalars)
    return (report[0], report[1])


def empty_scalars() -> np.ndarray:
    """The ``scalars`` vector of one step (:data:`SCALAR_FIELDS`), NaN until written."""
    return np.full(len(SCALAR_FIELDS), np.nan)
