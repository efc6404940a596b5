"""The safe synchronization controller of the paper (Section III), as an explicit-state object.

Per control step, from a measurement (t, q, qdot, p) and the delayed human sample
(p_h, pdot_h, pddot_h at t - T):

====================  ======================================================================
delayed error         e_pT = p_h(t - T) - p(t)                                eq. (pos_coord_err_T)
barrier gain          phi(e) = diag(1 / (k_m,i^2 - e_i^2))                      eq. (phi)
reference velocity    qdot_r = J-hat# (pdot_hT + k1 phi(e_pT) e_pT)
auxiliary error       eta_T = qdot_r - qdot                                     eq. (eta_T)
reference accel.      qddot_r = d/dt qdot_r (analytic, see below)
torque                tau = W_yT zeta_y + k_r eta_T + k_phi J-hat^T phi e_pT     eq. (robot_input)
dynamic update        zeta_y' = Gamma2 W_yT^T eta_T - alpha Gamma2 zeta_y       eq. (zeta_y_update)
ICL update            zeta_j' = -Gamma1 W_j^T phi e_pT + k Gamma1 sum Y_i^T (U_i - Y_i zeta_j)
                                                                                eq. (ICLUpdateLaw)
====================  ======================================================================

qddot_r is computed analytically: d/dt J# from J-hat's exact time derivative (through qdot and
the current zeta_j'), see :mod:`safesync.control.damped_inverse`, and
d/dt (phi e) = D(e) edot with D_i = (k_m,i^2 + e_i^2) / (k_m,i^2 - e_i^2)^2. The controller has
no access to the true Jacobian, so edot_pT = pdot_hT - J-hat qdot: the task velocity is the one
the current kinematic estimate implies (documented in ``docs/deviations.md``).

The update laws are integrated once per control period: zeta_y by explicit Euler, zeta_j
semi-implicitly, (I + dt k Gamma1 S) zeta_j+ = zeta_j + dt Gamma1 (-W_j^T phi e + k b), which is
stable whatever k lambda_max(S) dt is. The ICL window takes (p, W_j) every step; once per window
the pair (Y, U) is offered to the history stack, and S, b take effect from the next step.

The per-step arithmetic is the compiled composition of :mod:`safesync.control.step_kernel`
(each law lives once, in its own module). The controller's whole memory is one explicit
:class:`~safesync.control.step_kernel.ControllerState` (estimates, previous qdot_r, step count,
ICL window, history stack). A step is two phases: :meth:`SynchronizationController.compute`
gives the command and changes nothing; :meth:`SynchronizationController.commit` then applies
the step (window, update laws when ``adapt``, stack), so a caller that rejects or limits the
command (anti-windup) commits with ``adapt=False`` instead of undoing anything from outside.
:meth:`SynchronizationController.step` is both in one compiled call. This class validates the
settings and turns status codes into typed faults.

The controller never reads the plant or any true parameter: it is built from the structural
regressors and its own estimates only.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple, Protocol, cast

import numpy as np

from safesync.compiled import entry_point
from safesync.control import checked_step, null_space, step_kernel, validation
from safesync.control.step_kernel import (
    ControllerState,
    StepInputs,
    StepOutputs,
    StepReport,
    StepSettings,
    StepStructure,
)
from safesync.exceptions import BarrierViolation, InputError, RuntimeFault
from safesync.human.trajectory import HumanSample
from safesync.model.dynamic_regressor import DynamicRegressor
from safesync.model.kinematic_regressor import KinematicRegressor
from safesync.model.structure import structure_difference
from safesync.settings import ControllerConfig, IclConfig, setting_rules

__all__ = [
    "CommitReport",
    "ControlBuffer",
    "ControlOutput",
    "ControllerSettings",
    "ControllerState",
    "Measurement",
    "StepDiagnostics",
    "SynchronizationController",
]


@dataclasses.dataclass(frozen=True)
class ControllerSettings:
    """Everything the controller needs besides the regressors: the ``controller`` and ``icl``
    sections of an experiment (the objects its YAML loads, or built by hand: they check
    themselves), the bounds and the control period.

    Attributes:
        controller: The gains (numbers; an ``auto`` left is refused), the inverse and qddot_r.
        icl: N, Delta t and the minimum increment of the ICL history stack.
        bounds: k_m, the barrier bounds on each delayed task error [m], shape (m,).
        control_period_s: Control period dt [s] (the update laws are integrated with it).
        lyapunov: ``"barrier"`` (the paper's BLF, phi(e) = diag(1 / (k_m,i^2 - e_i^2))) or
            ``"quadratic"`` (phi = I, the ``no_barrier`` variant: nothing keeps e_pT inside
            k_m; the bounds only measure the margin).
        posture_home: q_home of ``controller.null_space.posture`` resolved to n angles [rad]
            (``start``: q(0)); None: the ``posture`` objective refuses to start.
        joint_limits: (lower, upper) joint position limits [rad], (n,) each, for the
            ``joint_limits`` objective (an infinite pair: the joint has no weight).
    """

    controller: ControllerConfig
    icl: IclConfig
    bounds: np.ndarray
    control_period_s: float
    lyapunov: str = "barrier"
    posture_home: np.ndarray | None = None
    joint_limits: tuple[np.ndarray, np.ndarray] | None = None

    def __post_init__(self) -> None:
        _check_controller_settings(self)

    @property
    def window_steps(self) -> int:
        """Control steps per ICL window."""
        return max(1, int(round(self.icl.window / self.control_period_s)))


def _check_controller_settings(settings: ControllerSettings) -> None:
    """The rules of :class:`~safesync.control.synchronization_controller.ControllerSettings`
    (its sections check themselves; here: numbers instead of ``auto``, bounds, period).

    Raises:
        InputError: Naming the field and its rule.
    """
    s = settings
    s.controller.numbers()  # refuses a gain still ``auto``
    setting_rules.BOUND.check_each(s.bounds, "ControllerSettings.bounds")
    period = setting_rules.CONTROL_PERIOD.check(
        s.control_period_s, "ControllerSettings.control_period_s"
    )
    setting_rules.check_window_steps(s.icl.window, period, "icl.window")
    setting_rules.check_choice(
        s.lyapunov, setting_rules.LYAPUNOV_FUNCTIONS, "ControllerSettings.lyapunov"
    )


def null_space_arrays(
    settings: ControllerSettings, dof: int
) -> tuple[int, np.ndarray, np.ndarray]:
    """The null-space objective as the compiled step reads it: (code, target, weights).

    ``posture``: target q_home, weights 1. ``joint_limits``: target the middle c_i of each
    joint's range, weights w_i = (rho / r_i)^2 with r_i the half range and rho the smallest
    finite r_i (0 for a joint without limits). ``none``/``manipulability``: zeros.

    Raises:
        InputError: ``posture`` without ``posture_home`` of n angles, or ``joint_limits``
            without limits of n joints.
    """
    config = settings.controller.null_space
    code = null_space.OBJECTIVE_CODES[config.objective]
    target = np.zeros(dof)
    weights = np.zeros(dof)
    if config.objective == "posture":
        home = settings.posture_home
        if home is None or np.shape(home) != (dof,) or not np.all(np.isfinite(home)):
            given = None if home is None else np.asarray(home).tolist()
            raise InputError(
                f"controller.null_space.posture: expected {dof} finite joint angles [rad] for "
                f"this robot (or 'start'), got {given}"
            )
        target[:] = home
        weights[:] = 1.0
    elif config.objective == "joint_limits":
        if settings.joint_limits is None or np.shape(settings.joint_limits[0]) != (dof,):
            raise InputError(
                "controller.null_space.objective: 'joint_limits' needs the joint position limits "
                f"of the {dof} joints (ControllerSettings.joint_limits)"
            )
        lower, upper = (np.asarray(v, dtype=float) for v in settings.joint_limits)
        limited = np.isfinite(lower) & np.isfinite(upper) & (upper > lower)
        half = np.where(limited, 0.5 * (upper - lower), np.inf)
        target[:] = np.where(limited, 0.5 * (upper + lower), 0.0)
        if limited.any():
            weights[:] = np.where(limited, (half[limited].min() / half) ** 2, 0.0)
    return code, target, weights


def diagonal(value: float | tuple[float, ...] | np.ndarray, size: int, key: str) -> np.ndarray:
    """A diagonal gain as a vector of ``size`` entries (one number is broadcast).

    Raises:
        InputError: A vector of another length.
    """
    array = np.asarray(value, dtype=float)
    if array.ndim == 0:
        return float(array) * np.ones(size)
    if array.shape != (size,):
        raise InputError(
            f"{key}: expected {size} diagonal entries for this robot, got {array.size}"
        )
    return array.copy()


class Measurement(NamedTuple):
    """What the controller receives each step.

    Attributes:
        time: t [s].
        q: Joint configuration (Pinocchio layout).
        qdot: Joint velocities [rad/s].
        position: Measured task position p(t) [m].
        human: The delayed human sample (p_h, pdot_h, pddot_h at t - T).
    """

    time: float
    q: np.ndarray
    qdot: np.ndarray
    position: np.ndarray
    human: HumanSample


class StepDiagnostics(NamedTuple):
    """Diagnostics of one control step.

    Attributes:
        error_delayed: e_pT [m].
        barrier_value: V1(e_pT), the BLF.
        barrier_margin: min_i (1 - |e_i| / k_m,i).
        eta: eta_T [rad/s].
        qdot_r: Reference velocity [rad/s].
        qddot_r: Reference acceleration [rad/s^2].
        sigma_min: Smallest singular value of J-hat [m/rad].
        damping_squared: lambda^2 of the robust inverse (0: exact inverse).
        zeta_j_rate: d zeta_j / dt.
        zeta_y_rate: d zeta_y / dt.
        min_eigenvalue: lambda_min(sum Y_i^T Y_i) of the history stack (Assumption 4), after
            the step's commit (from :meth:`SynchronizationController.compute` alone: before it).
        stack_size: Entries in the history stack (after the commit, as ``min_eigenvalue``).
    """

    error_delayed: np.ndarray
    barrier_value: float
    barrier_margin: float
    eta: np.ndarray
    qdot_r: np.ndarray
    qddot_r: np.ndarray
    sigma_min: float
    damping_squared: float
    zeta_j_rate: np.ndarray
    zeta_y_rate: np.ndarray
    min_eigenvalue: float
    stack_size: int


class ControlOutput(NamedTuple):
    """Result of :meth:`SynchronizationController.step`.

    Attributes:
        torque: tau [N m].
        diagnostics: Step diagnostics.
    """

    torque: np.ndarray
    diagnostics: StepDiagnostics


class ControlBuffer:
    """Outputs of one controller step that the caller owns: what
    :meth:`SynchronizationController.step_into` and :meth:`~SynchronizationController.compute_into`
    write, preallocated once (:meth:`SynchronizationController.new_buffer`) and **overwritten
    by the next step** into the same buffer (copy what must outlive the tick).

    The arrays (``torque``, ``error_delayed``, ``eta``, ``qdot_r``, ``qddot_r``,
    ``zeta_j_rate``, ``zeta_y_rate``) are the buffer's own, the same array objects every tick;
    the scalars of :class:`StepDiagnostics` are read as properties (Python floats, ``int`` for
    ``stack_size``). :meth:`output` copies everything into a :class:`ControlOutput`. After a
    refused or failed step the buffer's contents are unspecified.

    Args:
        dof: n joints; rows: m task axes; kinematic_size: m_1; dynamic_size: m_2.
    """

    __slots__ = ("_outputs", "_scalars", "_sizes")

    def __init__(self, dof: int, rows: int, kinematic_size: int, dynamic_size: int) -> None:
        self._sizes = (int(dof), int(rows), int(kinematic_size), int(dynamic_size))
        self._outputs = StepOutputs.empty(*self._sizes)
        self._scalars = checked_step.empty_scalars()

    @property
    def sizes(self) -> tuple[int, int, int, int]:
        """(n, m, m_1, m_2): the controller sizes this buffer fits."""
        return self._sizes

    @property
    def records(self) -> tuple[StepOutputs, np.ndarray]:
        """The arrays the compiled step writes: its :class:`StepOutputs` and the scalars
        vector (:data:`~safesync.control.checked_step.SCALAR_FIELDS`), for a caller's own
        compiled call (the supervisor's steady tick)."""
        return self._outputs, self._scalars

    @property
    def torque(self) -> np.ndarray:
        """tau [N m], (n,)."""
        return self._outputs.torque

    @property
    def error_delayed(self) -> np.ndarray:
        """e_pT [m], (m,)."""
        return self._outputs.error

    @property
    def eta(self) -> np.ndarray:
        """eta_T [rad/s], (n,)."""
        return self._outputs.eta

    @property
    def qdot_r(self) -> np.ndarray:
        """Reference velocity [rad/s], (n,)."""
        return self._outputs.qdot_r

    @property
    def qddot_r(self) -> np.ndarray:
        """Reference acceleration [rad/s^2], (n,)."""
        return self._outputs.qddot_r

    @property
    def zeta_j_rate(self) -> np.ndarray:
        """d zeta_j / dt, (m_1,)."""
        return self._outputs.zeta_j_rate

    @property
    def zeta_y_rate(self) -> np.ndarray:
        """d zeta_y / dt, (m_2,)."""
        return self._outputs.zeta_y_rate

    @property
    def barrier_value(self) -> float:
        """V1(e_pT), the BLF."""
        return float(self._scalars[0])

    @property
    def barrier_margin(self) -> float:
        """min_i (1 - |e_i| / k_m,i)."""
        return float(self._scalars[1])

    @property
    def sigma_min(self) -> float:
        """Smallest singular value of J-hat [m/rad]."""
        return float(self._scalars[2])

    @property
    def damping_squared(self) -> float:
        """lambda^2 of the robust inverse (0: exact inverse)."""
        return float(self._scalars[3])

    @property
    def min_eigenvalue(self) -> float:
        """lambda_min of the history stack (after the commit of ``step_into``; before it for
        ``compute_into``)."""
        return float(self._scalars[4])

    @property
    def stack_size(self) -> int:
        """Entries in the history stack (as ``min_eigenvalue``)."""
        return int(self._scalars[5])

    def diagnostics(
        self, min_eigenvalue: float | None = None, stack_size: int | None = None
    ) -> StepDiagnostics:
        """The step's :class:`StepDiagnostics` as copies (they outlive the next step).

        Args:
            min_eigenvalue, stack_size: The history stack's values to report instead of the
                buffer's (the supervisor's, after its commit); None = the buffer's.
        """
        out = self._outputs
        return StepDiagnostics(
            error_delayed=out.error.copy(),
            barrier_value=self.barrier_value,
            barrier_margin=self.barrier_margin,
            eta=out.eta.copy(),
            qdot_r=out.qdot_r.copy(),
            qddot_r=out.qddot_r.copy(),
            sigma_min=self.sigma_min,
            damping_squared=self.damping_squared,
            zeta_j_rate=out.zeta_j_rate.copy(),
            zeta_y_rate=out.zeta_y_rate.copy(),
            min_eigenvalue=self.min_eigenvalue if min_eigenvalue is None else min_eigenvalue,
            stack_size=self.stack_size if stack_size is None else stack_size,
        )

    def output(self) -> ControlOutput:
        """The step as a :class:`ControlOutput` of copies (it outlives the next step)."""
        return ControlOutput(self._outputs.torque.copy(), self.diagnostics())

    def __repr__(self) -> str:
        return f"ControlBuffer(dof={self._sizes[0]}, rows={self._sizes[1]})"


class EstimateProjector(Protocol):
    """What :meth:`SynchronizationController.commit` asks of a projection (an
    :class:`~safesync.control.projection.EstimateProjection`)."""

    def apply(self, zeta_j: np.ndarray, zeta_y: np.ndarray) -> bool:
        """Projects the estimates in place; whether one changed."""
        ...


class CommitReport(NamedTuple):

    """What :meth:`SynchronizationController.commit` did.

    Attributes:
        adapted: Whether the update laws were integrated.
        projected: Whether the projection changed an estimate.
        stack_updated: Whether a (Y, U) pair was stored in the history stack.
    """

    adapted: bool
    projected: bool
    stack_updated: bool


def _check_same_robot(kinematic: KinematicRegressor, dynamic: DynamicRegressor) -> None:
    """Refuses regressors of two different arms (their sizes would not fit one step).

    Raises:
        InputError: Naming both chains (joints, DoF, parameter counts) and how they differ.
    """
    difference = structure_difference(kinematic.structure, dynamic.structure)
    if difference is None:
        return
    raise InputError(
        "dynamic: a regressor of another robot than the kinematic one "
        f"({difference}): the kinematic regressor is of {kinematic.structure.dof} joints "
        f"({', '.join(kinematic.structure.joint_names)}) with {kinematic.size} parameters, the "
        f"dynamic one of {dynamic.structure.dof} joints "
        f"({', '.join(dynamic.structure.joint_names)}) with {dynamic.size} base parameters; "
        "build both from one robot (load_robot(...).kinematic and .dynamic)"
    )


class SynchronizationController:
    """The paper's adaptive BLF synchronization controller.

    Args:
        kinematic: Structural kinematic regressor (W_j, J-hat).
        dynamic: Structural dynamic regressor (W_y).
        settings: Gains, bounds, period, ICL and inverse settings.
        zeta_j0: Initial kinematic estimate, shape (m_1,) [m].
        zeta_y0: Initial dynamic estimate, shape (m_2,).

    Raises:
        InputError: Wrong sizes or non-finite values.
    """

    def __init__(
        self,
        kinematic: KinematicRegressor,
        dynamic: DynamicRegressor,
        settings: ControllerSettings,
        zeta_j0: np.ndarray,
        zeta_y0: np.ndarray,
    ) -> None:
        _check_same_robot(kinematic, dynamic)
        self.kinematic = kinematic
        self.dynamic = dynamic
        self.settings = settings
        n = kinematic.structure.dof
        config = settings.controller
        gains = config.numbers()  # (ControllerSettings refused an ``auto`` left already)
        gamma_kinematic = diagonal(
            gains.gamma_kinematic, kinematic.size, "controller.gamma_kinematic"
        )
        gamma_dynamic = diagonal(gains.gamma_dynamic, dynamic.size, "controller.gamma_dynamic")
        rows = len(kinematic.task_axes)
        for name, value, size in (
            ("initial.zeta_j", zeta_j0, kinematic.size),
            ("initial.zeta_y", zeta_y0, dynamic.size),
            ("bounds.k_m", settings.bounds, rows),
        ):
            array = np.asarray(value, dtype=float)
            if array.shape != (size,) or not np.all(np.isfinite(array)):
                raise InputError(
                    f"{name}: expected {size} finite numbers for this robot, got "
                    f"{np.asarray(value).tolist()}"
                )
        if np.any(np.asarray(settings.bounds) <= 0):
            raise InputError(f"bounds.k_m: must be > 0, got {np.asarray(settings.bounds).tolist()}")
        self._bounds = np.array(settings.bounds, dtype=float)
        self._zeta_j0 = np.array(zeta_j0, dtype=float)
        self._zeta_y0 = np.array(zeta_y0, dtype=float)
        objective, target, weights = null_space_arrays(settings, n)
        self._step_settings = StepSettings(
            bounds=self._bounds,
            gamma_kinematic=gamma_kinematic,
            gamma_dynamic=gamma_dynamic,
            k_r=diagonal(gains.k_r, n, "controller.k_r"),
            k_phi=float(gains.k_phi),
            k1=float(gains.k1),
            k_icl=float(gains.k_icl),
            sigma=float(gains.sigma),
            period_s=float(settings.control_period_s),
            damped=config.inverse.method == "damped",
            damping=float(config.inverse.damping),
            threshold=float(config.inverse.threshold),
            analytic_acceleration=config.qddot_r == "analytic",
            window_steps=int(settings.window_steps),
            min_increment=float(settings.icl.min_increment),
            null_space_objective=objective,
            null_space_gain=float(config.null_space.gain),
            null_space_target=target,
            null_space_weights=weights,
            barrier=settings.lyapunov == "barrier",
            friction_at_reference=config.friction_velocity == "reference",
        )
        self._structure = StepStructure.from_regressors(kinematic, dynamic)
        self._sizes = (n, rows, kinematic.size, dynamic.size)
        self._layout = validation.MeasurementLayout(kinematic.structure.nq, n, rows)
        self.state = self._initial_state()
        self._pending: tuple[float, object, ControlBuffer] | None = None
        """The computed step awaiting :meth:`commit`: (t, p, its buffer)."""
        example = self.new_buffer()
        vector = np.zeros(n)
        arrays = (np.zeros(kinematic.structure.nq), vector, *(np.zeros(rows) for _ in range(4)))
        records = (self._structure, self._step_settings, self.state, example._outputs)
        self._nq = int(kinematic.structure.nq)
        self._checked_compute = entry_point(
            checked_step.checked_compute, 0.0, 0.0, *arrays, self._nq, *records,
            example._scalars,
        )  # fmt: skip
        self._checked_step = entry_point(
            checked_step.checked_step, 0.0, 0.0, *arrays, self._nq, *records, example._scalars,
            True,
        )  # fmt: skip
        self._commit_step = entry_point(
            step_kernel.commit_step, True, arrays[2], self._step_settings, self.state,
            example._outputs,
        )  # fmt: skip

    @property
    def step_settings(self) -> StepSettings:
        """The settings record the compiled step reads."""
        return self._step_settings

    @property
    def step_structure(self) -> StepStructure:
        """The structure record the compiled step reads."""
        return self._structure

    def _initial_state(self) -> ControllerState:
        n, rows, _, _ = self._sizes
        return ControllerState.initial(
            self._zeta_j0,
            self._zeta_y0,
            n,
            rows,
            self.settings.window_steps,
            self.settings.icl.stack_size,
        )

    def new_buffer(self) -> ControlBuffer:
        """A :class:`ControlBuffer` of this controller's sizes, for :meth:`step_into` and
        :meth:`compute_into` (allocate it once, outside the control loop)."""
        return ControlBuffer(*self._sizes)

    def reset(self) -> None:
        """Returns to the initial estimates with an empty ICL window and stack."""
        self.state = self._initial_state()
        self._pending = None

    def reset_transients(self) -> None:
        """Forgets everything that integrates over time except the estimates and the stack.

        Empties the ICL window (so no U, Y spans a pause) and the previous reference velocity.
        Used when resuming after a stop: no wound-up integrator, no lunge.
        """
        step_kernel.reset_transients(self.state)
        self._pending = None

    def raise_step_fault(self, time: float, report: StepReport, out: StepOutputs) -> None:
        """Raises the typed fault of a failed compiled step (the state was not changed).

        Args:
            time: The measurement time t [s].
            report: The step's report (status ``STATUS_BARRIER`` or ``STATUS_NON_FINITE``; an
                OK status returns without raising).
            out: The step's outputs (``error`` names the violated axis).

        Raises:
            BarrierViolation: For ``STATUS_BARRIER``.
            RuntimeFault: For ``STATUS_NON_FINITE``.
        """
        if report.status == step_kernel.STATUS_BARRIER:
            axis = int(report.violated_axis)
            error = out.error
            raise BarrierViolation(
                f"barrier violated at t = {time:.4f} s on axis {axis}: "
                f"|e_pT| = {abs(error[axis]):.6g} m >= k_m = {self._bounds[axis]:.6g} m "
                f"(e_pT = {np.array2string(error, precision=6)} m)"
            )
        if report.status == step_kernel.STATUS_NON_FINITE:
            raise RuntimeFault(
                f"non-finite controller output at t = {time:.4f} s "
                f"(sigma_min of J-hat = {report.sigma_min:.3e})"
            )

    def _checked_call(
        self, measurement: Measurement, buffer: ControlBuffer, commit: bool, adapt: bool
    ) -> tuple[float, object]:
        """:func:`~safesync.control.checked_step.checked_step` (``commit``) or
        :func:`~safesync.control.checked_step.checked_compute` on the measurement, into
        ``buffer``; raises the typed error of a refused or failed step (the state unchanged).

        Python checks only the compiled call's types: an exact
        :class:`ControlBuffer` of this controller's sizes, float times and 1-D float64 C
        arrays (converted when given as lists or integers; the fast path takes them as they
        are); the values are checked inside the call.

        Returns:
            The accepted measurement's time t [s] and position p (the compiled call's arrays).
        """
        if type(buffer) is not ControlBuffer or buffer._sizes != self._sizes:
            raise InputError(
                f"buffer: expected a ControlBuffer of this controller's sizes {self._sizes} "
                f"(SynchronizationController.new_buffer()), got {buffer!r}"
            )
        time = human_time = 0.0
        arrays: tuple[object, ...] = (None,) * 6
        try:
            time, q, qdot, position, human = measurement
            human_time = human.time
            arrays = (q, qdot, position, human.position, human.velocity, human.acceleration)
            trusted = type(time) is float and type(human_time) is float and _trusted(*arrays)
        except (TypeError, ValueError, AttributeError):
            trusted = False  # typed_measurement names what is wrong
        if not trusted:
            typed = validation.typed_measurement(measurement, self._layout)
            time, human_time, arrays = typed.checked.time, typed.human_time, typed.checked.inputs
        q, qdot, position, human_position, human_velocity, human_acceleration = arrays
        structure, settings, state, out = (
            self._structure, self._step_settings, self.state, buffer._outputs
        )  # fmt: skip
        if commit:
            status, detail = self._checked_step(
                time, human_time, q, qdot, position, human_position, human_velocity,
                human_acceleration, self._nq, structure, settings, state, out, buffer._scalars,
                adapt,
            )  # fmt: skip
        else:
            status, detail = self._checked_compute(
                time, human_time, q, qdot, position, human_position, human_velocity,
                human_acceleration, self._nq, structure, settings, state, out, buffer._scalars,
            )  # fmt: skip
        if status != step_kernel.STATUS_OK:
            self._refuse(status, detail, time, human_time, arrays, buffer)
        return time, position

    def _refuse(
        self, status: int, detail: int, time: float, human_time: float,
        arrays: tuple[object, ...], buffer: ControlBuffer,
    ) -> None:  # fmt: skip
        """Raises the typed error of a refused (``STATUS_REFUSED``) or failed step."""
        if status == checked_step.STATUS_REFUSED:
            checked = validation.CheckedMeasurement(
                time, StepInputs(*cast("tuple[np.ndarray, ...]", arrays))
            )
            last_time = float(self.state.last_time[0])
            raise validation.refusal_error(detail, checked, human_time, self._layout, last_time)
        scalars = buffer._scalars
        report = StepReport(status, detail, *(float(v) for v in scalars[:4]))
        self.raise_step_fault(time, report, buffer._outputs)
        raise RuntimeFault(f"controller step: unknown status {status} at t = {time:.4f} s")

    def compute_into(self, measurement: Measurement, buffer: ControlBuffer) -> ControlBuffer:
        """:meth:`compute` into a buffer the caller owns: no NumPy array is allocated (when the
        measurement's arrays are 1-D float64 C arrays, e.g. the caller's own, reused).

        Args:
            measurement: As :meth:`compute`.
            buffer: From :meth:`new_buffer`; overwritten (see :class:`ControlBuffer`).

        Returns:
            ``buffer``, holding the command and the diagnostics (the stack's before the commit).

        Raises:
            InputError: ``buffer`` not a :class:`ControlBuffer` of this controller's sizes.
            MeasurementError, BarrierViolation, RuntimeFault: As :meth:`compute`; the state is
                left unchanged.
        """
        self._pending = None
        time, position = self._checked_call(measurement, buffer, commit=False, adapt=False)
        self._pending = (time, position, buffer)
        return buffer

    def compute(self, measurement: Measurement) -> ControlOutput:
        """The torque of one step from the measurement; the state is not changed.

        The step is pending until :meth:`commit` (a new ``compute`` replaces it). A thin
        wrapper over :meth:`compute_into` with a new buffer (every output a new array).

        Args:
            measurement: Time, joint state, measured task position and delayed human sample.

        Returns:
            The torque [N m] and the step diagnostics (the stack's before the commit).

        Raises:
            MeasurementError: A wrong type, shape or dtype, a non-finite value, a time that
                does not come after the last committed step or a human stamp after it (a
                RuntimeFault); nothing compiled is called.
            BarrierViolation: Some |e_pT,i| >= k_m,i (the BLF is undefined there).
            RuntimeFault: A non-finite torque or update rate.
        """
        buffer = self.new_buffer()
        self.compute_into(measurement, buffer)
        return _buffer_output(buffer)

    def commit(
        self, adapt: bool = True, projection: EstimateProjector | None = None
    ) -> CommitReport:
        """Applies the step of the last :meth:`compute` to the state.

        Pushes (p, W_j) into the ICL window, integrates the update laws over one period when
        ``adapt``, stores qdot_r, counts the step and once per window offers (Y, U) to the
        history stack.

        Args:
            adapt: Integrate the update laws (False freezes zeta_j and zeta_y for this step,
                e.g. while the torque saturates; the ICL window still records data).
            projection: Optional object with ``apply(zeta_j, zeta_y) -> bool`` (an
                :class:`~safesync.control.projection.EstimateProjection`), applied to the new
                estimates after an adaptive commit.

        Returns:
            What was done.

        Raises:
            InputError: No computed step is pending.
        """
        if self._pending is None:
            raise InputError("commit: no computed step is pending (call compute first)")
        time, position, buffer = self._pending
        self._pending = None
        slot = self._commit_step(
            bool(adapt), position, self._step_settings, self.state, buffer._outputs
        )
        self.state.last_time[0] = time
        projected = False
        if adapt and projection is not None:
            projected = bool(projection.apply(self.state.zeta_j, self.state.zeta_y))

        return CommitReport(bool(adapt), projected, slot >= 0)

    def step_into(
        self, measurement: Measurement, buffer: ControlBuffer, adapt: bool = True
    ) -> ControlBuffer:
        """:meth:`step` into a buffer the caller owns, the own-loop form: one compiled call
        checks the measurement and steps, and no NumPy array is allocated (when the
        measurement's arrays are 1-D float64 C arrays, e.g. the caller's own, reused; lists or
        integer arrays are accepted and converted, which allocates)::

            buffer = controller.new_buffer()          # once
            for each tick:
                controller.step_into(measurement, buffer)
                send(buffer.torque)                   # overwritten by the next step

        Args:
            measurement: Time, joint state, measured task position and delayed human sample.
            buffer: From :meth:`new_buffer`; overwritten (see :class:`ControlBuffer`).
            adapt: Integrate the update laws (see :meth:`commit`).

        Returns:
            ``buffer``, holding the torque [N m] and the diagnostics (the stack's after the
            commit).

        Raises:
            InputError: ``buffer`` not a :class:`ControlBuffer` of this controller's sizes.
            MeasurementError, BarrierViolation, RuntimeFault: As :meth:`step`; the state is
                left unchanged.
        """
        self._pending = None
        self._checked_call(measurement, buffer, commit=True, adapt=bool(adapt))
        return buffer

    def step(self, measurement: Measurement, adapt: bool = True) -> ControlOutput:
        """One control step: :meth:`compute` and :meth:`commit` in one compiled call.

        A thin wrapper over :meth:`step_into` with a new buffer (every output a new array;
        the own-loop form that allocates nothing is :meth:`step_into`).

        Args:
            measurement: Time, joint state, measured task position and delayed human sample.
            adapt: Integrate the update laws (see :meth:`commit`).

        Returns:
            The torque [N m] and the step diagnostics (the stack's after the commit).

        Raises:
            MeasurementError: As for :meth:`compute`; the state is left unchanged.
            BarrierViolation: Some |e_pT,i| >= k_m,i (the BLF is undefined there); the state is
                left unchanged.
            RuntimeFault: A non-finite torque or update rate; the state is left unchanged.
        """
        buffer = self.new_buffer()
        self.step_into(measurement, buffer, adapt)
        return _buffer_output(buffer)


_FLOAT64 = np.dtype(np.float64)
_UNIT_STRIDE = (8,)


def _trusted(q: object, qdot: object, position: object, human_position: object,
             human_velocity: object, human_acceleration: object) -> bool:  # fmt: skip
    """Whether every array of a measurement is already of the compiled call's type (a 1-D
    float64 C array: its dtype, number of dimensions and contiguity are the type the entry
    point was resolved with; it trusts them)."""
    f, u = _FLOAT64, _UNIT_STRIDE
    return (
        type(q) is np.ndarray and q.dtype is f and q.strides == u
        and type(qdot) is np.ndarray and qdot.dtype is f and qdot.strides == u
        and type(position) is np.ndarray and position.dtype is f and position.strides == u
        and type(human_position) is np.ndarray and human_position.dtype is f
        and human_position.strides == u
        and type(human_velocity) is np.ndarray and human_velocity.dtype is f
        and human_velocity.strides == u
        and type(human_acceleration) is np.ndarray and human_acceleration.dtype is f
        and human_acceleration.strides == u
    )  # fmt: skip


def _buffer_output(buffer: ControlBuffer) -> ControlOutput:
    """A new buffer's step as a :class:`ControlOutput` (its arrays are the new buffer's own:
    no copy needed, nobody else writes them)."""
    out = buffer._outputs
    diagnostics = StepDiagnostics(
        error_delayed=out.error,
        barrier_value=buffer.barrier_value,
        barrier_margin=buffer.barrier_margin,
        eta=out.eta,
        qdot_r=out.qdot_r,
        qddot_r=out.qddot_r,
        sigma_min=buffer.sigma_min,
        damping_squared=buffer.damping_squared,
        zeta_j_rate=out.zeta_j_rate,
        zeta_y_rate=out.zeta_y_rate,
        min_eigenvalue=buffer.min_eigenvalue,
        stack_size=buffer.stack_size,
    )
    return ControlOutput(out.torque, diagnostics)
