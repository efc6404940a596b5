"""The compiled control step: the composition of the paper's laws, on typed records (numba).

One control step of paper Section III is the composition, in this order, of

=====================  ==========================================  ============================
delayed error, barrier  e_pT = p_hT - p; phi, phi e, D, V_1, margin  ``barrier.barrier_terms``
chain, W_j              joint frames at (q, qdot), W_j(q, qdot)     ``model.kernels``
kinematic rate          zeta_j' (ICL; n > m: the step's own rate)   ``update_laws.kinematic_rate``
J-hat and its rate      along (qdot, zeta_j')                       ``model.kernels``
robust inverse          J#, d/dt J# (right inverse when n > m)     ``damped_inverse``
reference motion        qdot_r, qddot_r, eta_T                      ``torque_law``
null-space term         + P nu, + Pdot nu + P nudot (n > m only)    ``null_space``
W_yT, torque            tau (friction at qdot or qdot_r)            ``torque_law.control_torque``
dynamic rate            zeta_y'                                     ``update_laws.dynamic_rate``
=====================  ==========================================  ============================

(:func:`compute_step`, which changes no state), then the commit (:func:`commit_step`): the ICL
window push (``integral_window.window_push``), the integration of the update laws when
adapting (``update_laws.integrate_dynamic``, ``update_laws.integrate_kinematic``), the step
counter, and once per window the offer of (Y, U) to the history stack
(``history_stack.stack_offer``). The step is the two, the commit only after a ``STATUS_OK``
computation; each compiled caller writes that composition out (the validated API in
:func:`~safesync.control.checked_step.checked_step`, the ideal loop's tick in
:func:`~safesync.simulation.control_loops.ideal_tick`), because every compiled level that
receives the records, inlined or not, increfs and decrefs their arrays. No law has a body
here: each lives once, in the module named, and its Python wrapper (``Barrier`` functions,
``robust_inverse``, ``IntegralWindow``, ``HistoryStack``) calls the same compiled function.

Records. Every input travels as a :class:`typing.NamedTuple` of arrays and scalars
(:class:`StepInputs`, :class:`StepStructure`, :class:`StepSettings`, :class:`ControllerState`,
:class:`StepOutputs`). Chosen over numba structured records (their subarray shapes would be part
of the dtype, so every robot would compile its own kernels) and jitclasses (not cacheable, and
boxed objects are opaque to numpy): named tuples are read by field name in Python and in numba
alike, their field types do not depend on the robot (one compiled signature for every arm),
adding a gain adds a field instead of shifting an index, and a controller variant is a field of
:class:`StepSettings` (a flag read by this same code path), not a copy of it.

Batches. Every array of :class:`ControllerState` (and of the other records) can be stacked
with a leading dimension K for K controllers in lockstep; a batched engine calls the composition
for controller k on the views ``ControllerState(*(field[k] for field in batch))`` inside its own
compiled loop (numba builds such a named tuple of views without copying), for example

    for k in range(K):
        report = compute_step(StepInputs(*(f[k] for f in inputs)), structure, settings,
                              ControllerState(*(f[k] for f in states)),
                              StepOutputs(*(f[k] for f in outputs)))

Status codes: ``STATUS_OK``, ``STATUS_BARRIER`` (some |e_i| >= k_m,i; nothing is changed),
``STATUS_NON_FINITE`` (a non-finite torque or rate; nothing is changed).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from safesync.control.barrier import barrier_terms, quadratic_terms
from safesync.control.damped_inverse import damped_inverse
from safesync.control.history_stack import stack_offer
from safesync.control.integral_window import window_push
from safesync.control.null_space import (
    OBJECTIVE_MANIPULABILITY,
    OBJECTIVE_NONE,
    add_null_space_term,
    jacobian_partials,
    joint_angles,
    manipulability_gradient,
    posture_objective,
)
from safesync.control.torque_law import control_torque, reference_acceleration, reference_velocity
from safesync.control.update_laws import (
    dynamic_rate,
    integrate_dynamic,
    integrate_kinematic,
    kinematic_rate,
    semi_implicit_rate,
)
from safesync.control.validation import StepInputs as StepInputs  # the step's input record
from safesync.model.kernels import (
    SCRATCH_ROWS,
    chain_rates,
    chain_rotations,
    friction_velocity,
    jacobian_from_chain,
    kinematic_columns_from_chain,
    slotine_li_from_chain,
)

STATUS_OK = 0
STATUS_BARRIER = 1
STATUS_NON_FINITE = 2

NO_OFFER = -2
"""What :func:`commit_step` returns when no (Y, U) pair was due for the history stack."""


class StepStructure(NamedTuple):
    """The robot's structure as the compiled regressors read it (no length, mass or inertia).

    The fields of :class:`~safesync.model.kinematic_regressor.KinematicKernelArrays` and of
    :class:`~safesync.model.dynamic_regressor.DynamicKernelArrays` (see their attributes and
    :mod:`safesync.model.kernels`), joined by name in :meth:`from_regressors`. Flat rather than
    the two records nested: a batch stacks each field with a leading dimension K and
    :func:`~safesync.simulation.record_batches.row_view` borrows row k of every field.
    """

    idx_q: np.ndarray
    continuous: np.ndarray
    parent: np.ndarray
    fixed_rotation: np.ndarray
    axis: np.ndarray
    support: np.ndarray
    kinematic_slot_frame: np.ndarray
    kinematic_slot_component: np.ndarray
    task_rows: np.ndarray
    gravity: np.ndarray
    dynamic_slot_frame: np.ndarray
    dynamic_slot_component: np.ndarray
    dynamic_slot_joint: np.ndarray
    dynamic_parameter_rows: np.ndarray
    coulomb_smoothing: float

    @classmethod
    def from_regressors(cls, kinematic, dynamic) -> StepStructure:
        """The record of a kinematic and a dynamic regressor of the same structure, field by
        field by name (a field of either record that this one lacks, or the reverse, is a
        ``TypeError`` here, not a shifted argument in a compiled kernel)."""
        return cls(**kinematic.kernel_arrays._asdict(), **dynamic.kernel_arrays._asdict())


class StepSettings(NamedTuple):
    """Gains and settings of the step (see ``ControllerSettings`` for their meaning and units).

    Attributes:
        bounds: k_m [m], (m,) (m task axes; n joints below).
        gamma_kinematic: Diagonal of Gamma_1, (m_1,).
        gamma_dynamic: Diagonal of Gamma_2, (m_2,).
        k_r: Diagonal of K_r, the auxiliary-error gain [N m s/rad], (n,) (a scalar k_r of the
            config is broadcast: K_r = k_r I).
        k_phi: Barrier feedback gain.
        k1: Task-space error gain [m^2/s].
        k_icl: ICL gain k.
        sigma: Sigma-modification alpha.
        period_s: Control period dt [s].
        damped: Singularity-robust inverse (True) or exact inverse (False).
        damping: lambda_max [m/rad].
        threshold: epsilon [m/rad].
        analytic_acceleration: qddot_r analytic (True) or finite difference of qdot_r (False).
        window_steps: Control steps per ICL window.
        min_increment: Relative lambda_min gain a stack replacement must exceed (icl.min_increment).
        null_space_objective: ``null_space.OBJECTIVE_*`` (0: none, the paper's law; the term is
            used only when n > m).
        null_space_gain: k_nu [1/s] (posture, joint limits; manipulability: [rad^2/(m^m s)]).
        null_space_target: q_home (posture) or the middle of each joint's range (joint limits)
            [rad], (n,).
        null_space_weights: w_i of the objective (1 for posture), (n,).
        barrier: The BLF's phi(e) (True, the paper) or phi = I, a quadratic Lyapunov function
            (False, the ``no_barrier`` variant: :func:`~safesync.control.barrier.quadratic_terms`).
        friction_at_reference: W_y's friction columns at qdot_r (True,
            ``controller.friction_velocity: reference``) or at the measured qdot (False, the
            paper): :func:`~safesync.model.kernels.friction_velocity`.
    """

    bounds: np.ndarray
    gamma_kinematic: np.ndarray
    gamma_dynamic: np.ndarray
    k_r: np.ndarray
    k_phi: float
    k1: float
    k_icl: float
    sigma: float
    period_s: float
    damped: bool
    damping: float
    threshold: float
    analytic_acceleration: bool
    window_steps: int
    min_increment: float
    null_space_objective: int
    null_space_gain: float
    null_space_target: np.ndarray
    null_space_weights: np.ndarray
    barrier: bool = True
    friction_at_reference: bool = False


class ControllerState(NamedTuple):
    """Everything the controller remembers between steps (the arrays' contents change).

    Attributes:
        zeta_j: Kinematic estimate zeta_j-hat [m], (m_1,).
        zeta_y: Dynamic estimate zeta_y-hat, (m_2,).
        previous_qdot_r: qdot_r of the previous step [rad/s] (finite-difference mode), (n,).
        steps: Control steps committed since the start or the last transient reset, int64 (1,).
        window_regressors: ICL ring of the last L + 1 W_j samples, (L + 1, rows, m_1).
        window_positions: ICL ring of the last L + 1 positions [m], (L + 1, rows).
        window_count: Pushes into the ring, int64 (1,).
        window_integral: Y, the integral of W_j over the current window, (rows, m_1).
        window_difference: U = p_newest - p_oldest of the current window [m], (rows,).
        stack_grams: Y_i^T Y_i of the stored pairs, (N, m_1, m_1).
        stack_moments: Y_i^T U_i of the stored pairs, (N, m_1).
        information_matrix: S = sum Y_i^T Y_i, (m_1, m_1).
        information_vector: b = sum Y_i^T U_i, (m_1,).
        stack_size: Stored pairs, int64 (1,).
        min_eigenvalue: lambda_min(S), (1,).
        last_time: Time of the last committed step [s], (1,) (-inf before the first); a
            measurement must come after it.
    """

    zeta_j: np.ndarray
    zeta_y: np.ndarray
    previous_qdot_r: np.ndarray
    steps: np.ndarray
    window_regressors: np.ndarray
    window_positions: np.ndarray
    window_count: np.ndarray
    window_integral: np.ndarray
    window_difference: np.ndarray
    stack_grams: np.ndarray
    stack_moments: np.ndarray
    information_matrix: np.ndarray
    information_vector: np.ndarray
    stack_size: np.ndarray
    min_eigenvalue: np.ndarray
    last_time: np.ndarray

    @classmethod
    def initial(
        cls,
        zeta_j: np.ndarray,
        zeta_y: np.ndarray,
        dof: int,
        rows: int,
        window_steps: int,
        stack_capacity: int,
    ) -> ControllerState:
        """A fresh state: the given estimates (copied), empty ICL window and history stack."""
        m1 = int(np.size(zeta_j))
        return cls(
            zeta_j=np.array(zeta_j, dtype=np.float64),
            zeta_y=np.array(zeta_y, dtype=np.float64),
            previous_qdot_r=np.zeros(dof),
            steps=np.zeros(1, dtype=np.int64),
            window_regressors=np.zeros((window_steps + 1, rows, m1)),
            window_positions=np.zeros((window_steps + 1, rows)),
            window_count=np.zeros(1, dtype=np.int64),
            window_integral=np.zeros((rows, m1)),
            window_difference=np.zeros(rows),
            stack_grams=np.zeros((stack_capacity, m1, m1)),
            stack_moments=np.zeros((stack_capacity, m1)),
            information_matrix=np.zeros((m1, m1)),
            information_vector=np.zeros(m1),
            stack_size=np.zeros(1, dtype=np.int64),
            min_eigenvalue=np.zeros(1),
            last_time=np.full(1, -np.inf),
        )

    def copy(self) -> ControllerState:
        """A deep copy (every array copied)."""
        return ControllerState(*(np.array(field) for field in self))


class StepOutputs(NamedTuple):
    """What :func:`compute_step` writes (and :func:`commit_step` reads back).

    Attributes:
        torque: tau [N m], (n,) (n joints, m task axes = rows).
        error: e_pT [m], (rows,).
        eta: eta_T [rad/s], (n,).
        qdot_r: Reference velocity [rad/s], (n,).
        qddot_r: Reference acceleration [rad/s^2], (n,).
        zeta_j_rate: d zeta_j / dt, (m_1,).
        zeta_y_rate: d zeta_y / dt, (m_2,).
        kinematic_gradient: -W_j^T phi e_pT, (m_1,).
        kinematic_regressor: W_j(q, qdot), (rows, m_1).
    """

    torque: np.ndarray
    error: np.ndarray
    eta: np.ndarray
    qdot_r: np.ndarray
    qddot_r: np.ndarray
    zeta_j_rate: np.ndarray
    zeta_y_rate: np.ndarray
    kinematic_gradient: np.ndarray
    kinematic_regressor: np.ndarray

    @classmethod
    def empty(cls, dof: int, rows: int, m1: int, m2: int) -> StepOutputs:
        """Uninitialized outputs for one step."""
        return cls(
            np.empty(dof), np.empty(rows), np.empty(dof), np.empty(dof), np.empty(dof),
            np.empty(m1), np.empty(m2), np.empty(m1), np.empty((rows, m1)),
        )  # fmt: skip


class StepReport(NamedTuple):
    """The scalars of one :func:`compute_step`.

    Attributes:
        status: ``STATUS_OK``, ``STATUS_BARRIER`` or ``STATUS_NON_FINITE``.
        violated_axis: The first axis with |e_i| >= k_m,i (-1 if none).
        barrier_value: V_1(e_pT).
        barrier_margin: min_i (1 - |e_i| / k_m,i).
        sigma_min: Smallest singular value of J-hat [m/rad] (NaN if not reached).
        damping_squared: lambda^2 of the robust inverse (0: exact inverse).
    """

    status: int
    violated_axis: int
    barrier_value: float
    barrier_margin: float
    sigma_min: float
    damping_squared: float


@njit(cache=True)
def compute_step(
    inputs, structure, settings, state, out
) -> tuple[int, int, float, float, float, float]:  # StepReport's fields
    """The command of one step from the measurement and the state; changes no state.

    The composition of the module docstring's table, in its order. The named steps below are
    inlined and take arrays, not the records: a record handed to a function, inlined or not,
    costs a reference count per array in it (about 1 us per step for the five records).

    Args:
        inputs: :class:`StepInputs`.
        structure: :class:`StepStructure`.
        settings: :class:`StepSettings`.
        state: :class:`ControllerState` (read only).
        out: :class:`StepOutputs` (written).

    Returns:
        The fields of a :class:`StepReport`, as a plain tuple: a plain tuple is boxed without
        running Python code, so a signal handler that raises (``SIGTERM`` in the runner)
        cannot interrupt the boxing (the named tuple's constructor is Python code).
    """
    n = inputs.qdot.shape[0]
    m = inputs.position.shape[0]
    s = structure
    vectors = np.empty((3, m))  # phi, phi e, D
    term, slope = vectors[1], vectors[2]
    axis, value, margin = _error_and_barrier(
        inputs.human_position, inputs.position, settings.barrier, settings.bounds, out.error,
        vectors,
    )  # fmt: skip
    if axis >= 0:
        return (STATUS_BARRIER, axis, value, margin, np.nan, 0.0)
    # The chain at (q, qdot) (rotations R, axes z, rates w), once for W_j, J-hat and W_y.
    R = np.empty((n, 3, 3))
    chain = np.empty((4, n, 3))
    z, w = chain[0], chain[1]
    scratch = np.empty((SCRATCH_ROWS, 3))
    chain_rotations(inputs.q, s.idx_q, s.continuous, s.parent, s.fixed_rotation, s.axis, R, z)
    chain_rates(inputs.qdot, inputs.qdot, s.parent, z, w, chain[3])
    W_j = out.kinematic_regressor
    kinematic_columns_from_chain(
        R, w, s.kinematic_slot_frame, s.kinematic_slot_component, s.task_rows, W_j
    )
    # ICL rate, eq. (ICLUpdateLaw).
    kinematic_rate(
        W_j, term, state.information_matrix, state.information_vector, state.zeta_j,
        settings.gamma_kinematic, settings.k_icl, out.kinematic_gradient,
        np.empty(state.zeta_j.shape[0]), out.zeta_j_rate,
    )  # fmt: skip
    if n > m:  # J-hat's rate along the step's own motion of zeta_j (docs/theory.md)
        semi_implicit_rate(out.zeta_j_rate, state.information_matrix,
                           settings.gamma_kinematic, settings.k_icl, settings.period_s)  # fmt: skip
    # J-hat and its rate along (qdot, zeta_j'), the singularity-robust inverse J# and its rate.
    task_by_joint = np.empty((2, m, n))
    joint_by_task = np.empty((2, n, m))
    J, J_rate = task_by_joint[0], task_by_joint[1]
    inverse, inverse_rate = joint_by_task[0], joint_by_task[1]
    jacobian_from_chain(
        R, z, w, state.zeta_j, out.zeta_j_rate, s.support, s.kinematic_slot_frame,
        s.kinematic_slot_component, s.task_rows, J, J_rate, True, scratch,
    )  # fmt: skip
    sigma_min, damping_sq = damped_inverse(
        J, J_rate, settings.damped, settings.damping, settings.threshold, inverse, inverse_rate
    )
    # qdot_r, qddot_r (with a redundant arm's null-space term) and eta_T, eq. (eta_T).
    qdot_r, qddot_r = out.qdot_r, out.qddot_r
    _task_reference(
        J, inverse, inverse_rate, inputs.qdot, inputs.human_velocity, inputs.human_acceleration,
        term, slope, settings.k1, settings.analytic_acceleration, qdot_r, qddot_r,
    )  # fmt: skip
    if n > m and settings.null_space_objective != OBJECTIVE_NONE:
        null_space_reference(inputs, s, settings, state, R, z, J, J_rate, inverse,
                             inverse_rate, scratch, qdot_r, qddot_r)  # fmt: skip
    _finish_reference(
        inputs.qdot, settings.analytic_acceleration, state.steps[0], state.previous_qdot_r,
        settings.period_s, qdot_r, qddot_r, out.eta,
    )  # fmt: skip
    # W_y(q, qdot, qdot_r, qddot_r) (its friction at qdot or qdot_r), the torque,
    # eq. (robot_input), the rate, eq. (zeta_y_update).
    W_y = np.empty((n, state.zeta_y.shape[0]))
    slotine_li_from_chain(
        R, z, inputs.qdot, qdot_r, qddot_r,
        friction_velocity(settings.friction_at_reference, inputs.qdot, qdot_r),
        s.gravity, s.parent, s.support,
        s.dynamic_slot_frame, s.dynamic_slot_component, s.dynamic_slot_joint,
        s.dynamic_parameter_rows, s.coulomb_smoothing, W_y, w, chain[2], np.empty((3, n)),
        scratch,
    )  # fmt: skip
    finite = control_torque(
        W_y, state.zeta_y, out.eta, J, term, settings.k_r, settings.k_phi, out.torque
    )
    dynamic_rate(
        W_y, out.eta, state.zeta_y, settings.gamma_dynamic, settings.sigma, out.zeta_y_rate
    )
    finite = finite and _all_finite(out.zeta_y_rate) and _all_finite(out.zeta_j_rate)
    status = STATUS_OK if finite else STATUS_NON_FINITE
    return (status, -1, value, margin, sigma_min, damping_sq)


@njit(cache=True, inline="always")
def _error_and_barrier(human_position, position, barrier, bounds, error, vectors):
    """e_pT = p_hT - p (into ``error``) and the barrier terms phi, phi e, D (rows of
    ``vectors``), eqs. (phi), (BLF), or the quadratic ones without ``barrier``; returns
    (violated axis or -1, V_1, margin)."""
    for i in range(error.shape[0]):
        error[i] = human_position[i] - position[i]
    gain, term, slope = vectors[0], vectors[1], vectors[2]
    if barrier:
        return barrier_terms(error, bounds, gain, term, slope)
    return quadratic_terms(error, bounds, gain, term, slope)


@njit(cache=True, inline="always")
def _task_reference(J, inverse, inverse_rate, qdot, human_velocity, human_acceleration, term,
                    slope, k1, analytic, qdot_r, qddot_r):  # fmt: skip
    """qdot_r = J# (pdot_hT + k_1 phi e), eq. (qdot_r), into ``qdot_r``, and with ``analytic``
    its derivative into ``qddot_r`` (:mod:`safesync.control.torque_law`)."""
    u = np.empty(human_velocity.shape[0])
    reference_velocity(inverse, human_velocity, term, k1, u, qdot_r)
    if analytic:
        reference_acceleration(
            J, inverse, inverse_rate, qdot, human_velocity, human_acceleration, slope, u, k1,
            qddot_r,
        )  # fmt: skip


@njit(cache=True, inline="always")
def _finish_reference(qdot, analytic, steps, previous_qdot_r, period_s, qdot_r, qddot_r, eta):
    """Without ``analytic``, qddot_r as the finite difference of qdot_r over ``period_s``
    (0 at the first step); then eta_T = qdot_r - qdot, eq. (eta_T), into ``eta``."""
    n = qdot.shape[0]
    if not analytic:
        for i in range(n):
            qddot_r[i] = 0.0
            if steps > 0:
                qddot_r[i] = (qdot_r[i] - previous_qdot_r[i]) / period_s
    for i in range(n):
        eta[i] = qdot_r[i] - qdot[i]


@njit(cache=True, inline="always")
def _all_finite(values):
    """Whether every entry of ``values`` is finite (a loop: numba compiles no generator)."""
    for a in range(values.shape[0]):  # noqa: SIM110
        if not np.isfinite(values[a]):
            return False
    return True


@njit(cache=True)
def null_space_reference(inputs, structure, settings, state, R, z, J, J_rate, inverse,
                         inverse_rate, scratch, qdot_r, qddot_r):  # fmt: skip
    """Adds the null-space term of a redundant arm to qdot_r (and to qddot_r when analytic):
    nu of ``settings.null_space_objective`` (:mod:`safesync.control.null_space`), projected by
    P = I - J# J-hat."""
    n = J.shape[1]
    joint = np.empty((3, n))
    angles, nu, nu_rate = joint[0], joint[1], joint[2]
    if settings.null_space_objective == OBJECTIVE_MANIPULABILITY:
        partials = np.empty((n, J.shape[0], n))
        jacobian_partials(R, z, state.zeta_j, structure, partials, scratch)
        manipulability_gradient(J, partials, settings.null_space_gain, nu, nu_rate)
    else:
        joint_angles(inputs.q, structure.idx_q, structure.continuous, angles)
        posture_objective(
            angles, inputs.qdot, settings.null_space_target, settings.null_space_weights,
            structure.continuous, settings.null_space_gain, nu, nu_rate,
        )  # fmt: skip
    add_null_space_term(
        J, J_rate, inverse, inverse_rate, nu, nu_rate, qdot_r, qddot_r,
        settings.analytic_acceleration,
    )  # fmt: skip


@njit(cache=True)
def commit_step(adapt, position, settings, state, out):
    """Commits a computed step (``STATUS_OK``) to the state.

    Pushes (p, W_j) into the ICL window, integrates the update laws over one period when
    ``adapt`` (otherwise the estimates stay as they are), stores qdot_r, counts the step and,
    once per window, offers the window's (Y, U) to the history stack (S and b then take effect
    from the next step).

    Args:
        adapt: Integrate the update laws.
        position: The measured task position p of the step [m] (``StepInputs.position``).
        settings: :class:`StepSettings`.
        state: :class:`ControllerState` (updated in place).
        out: The :class:`StepOutputs` of the :func:`compute_step` being committed.

    Returns:
        The stack slot written by the offer, -1 if the offered pair was rejected, ``NO_OFFER``
        if no pair was due this step.
    """
    ready = window_push(
        position, out.kinematic_regressor, state.window_regressors, state.window_positions,
        state.window_count, settings.period_s, state.window_integral, state.window_difference,
    )  # fmt: skip
    if adapt:
        integrate_dynamic(state.zeta_y, out.zeta_y_rate, settings.period_s)
        integrate_kinematic(
            state.zeta_j, out.kinematic_gradient, state.information_matrix,
            state.information_vector, settings.gamma_kinematic, settings.k_icl, settings.period_s,
        )  # fmt: skip
    for i in range(out.qdot_r.shape[0]):
        state.previous_qdot_r[i] = out.qdot_r[i]
    state.steps[0] += 1
    if not (ready and state.steps[0] % settings.window_steps == 0):
        return NO_OFFER
    return stack_offer(
        state.window_integral, state.window_difference, state.stack_grams, state.stack_moments,
        state.information_matrix, state.information_vector, state.stack_size,
        state.min_eigenvalue, settings.min_increment,
    )  # fmt: skip


def reset_transients(state: ControllerState) -> None:
    """Empties the ICL window and forgets qdot_r and the step count (keeps estimates, stack)."""
    state.window_count[0] = 0
    state.window_regressors[:] = 0.0
    state.window_positions[:] = 0.0
    state.previous_qdot_r[:] = 0.0
    state.steps[0] = 0
