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

The per-step arithmetic runs in one compiled call (:mod:`safesync.control.step_kernel`); this
class holds the state, validates the settings and turns status codes into typed faults.

The controller never reads the plant or any true parameter: it is built from the structural
regressors and its own estimates only.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np

from safesync import setting_rules
from safesync.control import step_kernel, validation
from safesync.control.damped_inverse import InverseSettings
from safesync.control.history_stack import DEFAULT_MIN_RELATIVE_GAIN, HistoryStack
from safesync.exceptions import BarrierViolation, InputError, RuntimeFault
from safesync.human.trajectory import HumanSample
from safesync.model.dynamic_regressor import DynamicRegressor
from safesync.model.kinematic_regressor import KinematicRegressor


@dataclasses.dataclass(frozen=True)
class ControllerGains:
    """Gains of the torque law and the update laws (paper Section III-C).

    Attributes:
        k_r: Auxiliary-error gain k_r [N m s/rad].
        k_phi: Barrier feedback gain k_phi.
        k1: Task-space error gain k_1 [m^2/s] (multiplies phi(e) e, which has units 1/m).
        k_icl: ICL gain k.
        gamma_kinematic: Diagonal of Gamma_1, shape (m_1,).
        gamma_dynamic: Diagonal of Gamma_2, shape (m_2,).
        sigma: Sigma-modification alpha_s4 of the dynamic update.
    """

    k_r: float
    k_phi: float
    k1: float
    k_icl: float
    gamma_kinematic: np.ndarray
    gamma_dynamic: np.ndarray
    sigma: float

    def __post_init__(self) -> None:
        setting_rules.check_gains(self)


@dataclasses.dataclass(frozen=True)
class ControllerSettings:
    """Everything the controller needs besides the regressors.

    Attributes:
        gains: The gains.
        bounds: k_m, the barrier bounds on each delayed task error [m], shape (n,).
        control_period_s: Control period dt [s] (the update laws are integrated with it).
        stack_size: N, the ICL history stack capacity.
        icl_window_s: Delta t, the ICL integration window [s]; a multiple of the period.
        inverse: How J-hat is inverted.
        reference_acceleration: ``"analytic"`` (default) or ``"finite_difference"`` of qdot_r.
        stack_min_relative_gain: Relative increase of lambda_min a replacement must bring.
    """

    gains: ControllerGains
    bounds: np.ndarray
    control_period_s: float
    stack_size: int = 25
    icl_window_s: float = 0.2
    inverse: InverseSettings = InverseSettings()
    reference_acceleration: str = "analytic"
    stack_min_relative_gain: float = DEFAULT_MIN_RELATIVE_GAIN

    def __post_init__(self) -> None:
        setting_rules.check_controller_settings(self)

    @property
    def window_steps(self) -> int:
        """Control steps per ICL window."""
        return max(1, int(round(self.icl_window_s / self.control_period_s)))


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
        min_eigenvalue: lambda_min(sum Y_i^T Y_i) of the history stack (Assumption 4).
        stack_size: Entries in the history stack.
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


@dataclasses.dataclass
class ControllerState:
    """The controller's explicit, mutable state.

    Attributes:
        zeta_j: Kinematic estimate zeta_j-hat [m], shape (m_1,).
        zeta_y: Dynamic estimate zeta_y-hat, shape (m_2,).
        steps: Control steps taken.
        previous_qdot_r: qdot_r of the previous step (used by the finite-difference mode).
        window_regressors: ICL ring buffer of the last L + 1 W_j samples, (L + 1, m, m_1).
        window_positions: ICL ring buffer of the last L + 1 positions, (L + 1, m).
        window_count: Pushes into the ring so far, shape (1,) (int).
        stack: The ICL history stack (S = sum Y^T Y, b = sum Y^T U).
        last_time: Time of the last accepted step [s] (-inf before the first); a measurement
            must come after it.
    """

    zeta_j: np.ndarray
    zeta_y: np.ndarray
    steps: int
    previous_qdot_r: np.ndarray
    window_regressors: np.ndarray
    window_positions: np.ndarray
    window_count: np.ndarray
    stack: HistoryStack
    last_time: float = -np.inf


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
        self.kinematic = kinematic
        self.dynamic = dynamic
        self.settings = settings
        n = kinematic.structure.dof
        gains = settings.gains
        for name, value, size in (
            ("initial.zeta_j", zeta_j0, kinematic.size),
            ("initial.zeta_y", zeta_y0, dynamic.size),
            ("controller.Gamma1", gains.gamma_kinematic, kinematic.size),
            ("controller.Gamma2", gains.gamma_dynamic, dynamic.size),
            ("bounds.k_m", settings.bounds, n),
        ):
            array = np.asarray(value, dtype=float)
            if array.shape != (size,) or not np.all(np.isfinite(array)):
                raise InputError(
                    f"{name}: expected {size} finite numbers for this robot, got "
                    f"{np.asarray(value).tolist()}"
                )
        if np.any(np.asarray(settings.bounds) <= 0):
            raise InputError(f"bounds.k_m: must be > 0, got {np.asarray(settings.bounds).tolist()}")
        if settings.reference_acceleration not in ("analytic", "finite_difference"):
            raise InputError(
                "controller.qddot_r: must be 'analytic' or 'finite_difference', got "
                f"{settings.reference_acceleration!r}"
            )
        self._bounds = np.array(settings.bounds, dtype=float)
        self._gamma_j = np.array(gains.gamma_kinematic, dtype=float)
        self._gamma_y = np.array(gains.gamma_dynamic, dtype=float)
        self._zeta_j0 = np.array(zeta_j0, dtype=float)
        self._zeta_y0 = np.array(zeta_y0, dtype=float)
        self._scalars = np.zeros(step_kernel.SCALAR_SETTINGS)
        self._scalars[step_kernel.K_R] = gains.k_r
        self._scalars[step_kernel.K_PHI] = gains.k_phi
        self._scalars[step_kernel.K1] = gains.k1
        self._scalars[step_kernel.K_ICL] = gains.k_icl
        self._scalars[step_kernel.SIGMA] = gains.sigma
        self._scalars[step_kernel.DT] = settings.control_period_s
        self._scalars[step_kernel.DAMPING] = settings.inverse.damping
        self._scalars[step_kernel.THRESHOLD] = settings.inverse.threshold
        self._scalars[step_kernel.DAMPED] = float(settings.inverse.method == "damped")
        self._scalars[step_kernel.ANALYTIC] = float(settings.reference_acceleration == "analytic")
        self._structure_arrays = kinematic.kernel_arrays + dynamic.kernel_arrays
        self._information_matrix = np.zeros((kinematic.size, kinematic.size))
        self._information_vector = np.zeros(kinematic.size)
        rows = len(kinematic.task_axes)
        self._Y = np.zeros((rows, kinematic.size))
        self._U = np.zeros(rows)
        self._report = np.zeros(step_kernel.REPORT_SIZE)
        self._sizes = (n, kinematic.size, dynamic.size)
        self._layout = validation.MeasurementLayout(kinematic.structure.nq, n, rows)
        self.state = self._initial_state()

    def _initial_state(self) -> ControllerState:
        rows = len(self.kinematic.task_axes)
        slots = self.settings.window_steps + 1
        self._information_matrix[:] = 0.0
        self._information_vector[:] = 0.0
        return ControllerState(
            zeta_j=self._zeta_j0.copy(),
            zeta_y=self._zeta_y0.copy(),
            steps=0,
            previous_qdot_r=np.zeros(self.kinematic.structure.dof),
            window_regressors=np.zeros((slots, rows, self.kinematic.size)),
            window_positions=np.zeros((slots, rows)),
            window_count=np.zeros(1, dtype=np.int64),
            stack=HistoryStack(
                self.settings.stack_size,
                self.kinematic.size,
                min_relative_gain=self.settings.stack_min_relative_gain,
            ),
        )

    def reset(self) -> None:
        """Returns to the initial estimates with an empty ICL window and stack."""
        self.state = self._initial_state()

    def reset_transients(self) -> None:
        """Forgets everything that integrates over time except the estimates and the stack.

        Empties the ICL window (so no U, Y spans a pause) and the previous reference velocity.
        Used when resuming after a stop: no wound-up integrator, no lunge.
        """
        state = self.state
        state.window_count[0] = 0
        state.window_regressors[:] = 0.0
        state.window_positions[:] = 0.0
        state.previous_qdot_r[:] = 0.0
        state.steps = 0

    def step(self, measurement: Measurement, adapt: bool = True) -> ControlOutput:
        """One control step: torque from the measurement, then the estimates are updated.

        Args:
            measurement: Time, joint state, measured task position and delayed human sample.
            adapt: Integrate the update laws (False freezes zeta_j and zeta_y for this step,
                e.g. while the torque saturates; the ICL window still records data).

        Returns:
            The torque [N m] and the step diagnostics.

        Raises:
            BarrierViolation: Some |e_pT,i| >= k_m,i (the BLF is undefined there); the state is
                left unchanged.
            RuntimeFault: A non-finite torque or update rate; the estimates are left unchanged.
            MeasurementError: A wrong type, shape or dtype, a non-finite value, a time that
                does not increase or a human stamp after it (a RuntimeFault); the state is
                left unchanged and nothing compiled is called.
        """
        state = self.state
        checked = validation.check_measurement(measurement, self._layout, state.last_time)
        n, m1, m2 = self._sizes
        torque = np.empty(n)
        error = np.empty(n)
        eta = np.empty(n)
        qdot_r = np.empty(n)
        qddot_r = np.empty(n)
        zeta_j_rate = np.empty(m1)
        zeta_y_rate = np.empty(m2)
        scalars = self._scalars
        scalars[step_kernel.ADAPT] = 1.0 if adapt else 0.0
        scalars[step_kernel.HAS_PREVIOUS] = 1.0 if state.steps > 0 else 0.0
        status = step_kernel.controller_step_kernel(
            checked.q,
            checked.qdot,
            checked.position,
            checked.human_position,
            checked.human_velocity,
            checked.human_acceleration,
            *self._structure_arrays,
            self._bounds,
            self._gamma_j,
            self._gamma_y,
            scalars,
            state.zeta_j,
            state.zeta_y,
            self._information_matrix,
            self._information_vector,
            state.previous_qdot_r,
            state.window_regressors,
            state.window_positions,
            state.window_count,
            torque,
            error,
            eta,
            qdot_r,
            qddot_r,
            zeta_j_rate,
            zeta_y_rate,
            self._report,
            self._Y,
            self._U,
        )
        report = self._report
        if status == step_kernel.STATUS_BARRIER:
            axis = int(report[step_kernel.R_VIOLATED_AXIS])
            raise BarrierViolation(
                f"barrier violated at t = {measurement.time:.4f} s on axis {axis}: "
                f"|e_pT| = {abs(error[axis]):.6g} m >= k_m = {self._bounds[axis]:.6g} m "
                f"(e_pT = {np.array2string(error, precision=6)} m)"
            )
        if status == step_kernel.STATUS_NON_FINITE:
            raise RuntimeFault(
                f"non-finite controller output at t = {measurement.time:.4f} s "
                f"(sigma_min of J-hat = {report[step_kernel.R_SIGMA_MIN]:.3e})"
            )
        state.steps += 1
        state.last_time = checked.time
        window_done = state.steps % self.settings.window_steps == 0
        ready = report[step_kernel.R_ICL_READY] > 0.5 and window_done
        if ready and state.stack.offer(self._Y, self._U).accepted:
            self._information_matrix[:] = state.stack.information_matrix
            self._information_vector[:] = state.stack.information_vector
        diagnostics = StepDiagnostics(
            error_delayed=error,
            barrier_value=float(report[step_kernel.R_BARRIER_VALUE]),
            barrier_margin=float(report[step_kernel.R_MARGIN]),
            eta=eta,
            qdot_r=qdot_r,
            qddot_r=qddot_r,
            sigma_min=float(report[step_kernel.R_SIGMA_MIN]),
            damping_squared=float(report[step_kernel.R_DAMPING_SQ]),
            zeta_j_rate=zeta_j_rate,
            zeta_y_rate=zeta_y_rate,
            min_eigenvalue=state.stack.min_eigenvalue,
            stack_size=state.stack.size,
        )
        return ControlOutput(torque, diagnostics)
