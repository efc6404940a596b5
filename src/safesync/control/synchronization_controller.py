"""The safe synchronization controller of the paper (Section III), as an explicit-state object.

Per control step, from a measurement (t, q, qdot, p) and the delayed human sample
(p_h, pdot_h, pddot_h at t - T):

====================  ======================================================================
delayed error         e_pT = p_h(t - T) - p(t)                                  eq. (pos_coord_err_T)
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
the exact fixed point of the ICL term and stays stable whatever k lambda_max(S) dt is.

The controller never reads the plant or any true parameter: it is built from the structural
regressors and its own estimates only.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np

from safesync.control.barrier import (
    barrier_gain,
    barrier_lyapunov,
    barrier_margin,
    barrier_term_jacobian_diagonal,
)
from safesync.control.damped_inverse import InverseSettings, robust_inverse
from safesync.control.history_stack import HistoryStack
from safesync.control.integral_window import IntegralWindow
from safesync.exceptions import InputError, RuntimeFault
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
    """

    gains: ControllerGains
    bounds: np.ndarray
    control_period_s: float
    stack_size: int = 25
    icl_window_s: float = 0.2
    inverse: InverseSettings = InverseSettings()
    reference_acceleration: str = "analytic"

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
        zeta_j: Kinematic estimate zeta_j-hat [m].
        zeta_y: Dynamic estimate zeta_y-hat.
        steps: Control steps taken.
        previous_qdot_r: qdot_r of the previous step (finite-difference mode), or None.
        window: The ICL sliding window (U, Y).
        stack: The ICL history stack.
    """

    zeta_j: np.ndarray
    zeta_y: np.ndarray
    steps: int
    previous_qdot_r: np.ndarray | None
    window: IntegralWindow
    stack: HistoryStack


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
                    f"{name}: expected {size} finite numbers for this robot, got {np.asarray(value).tolist()}"
                )
        if settings.reference_acceleration not in ("analytic", "finite_difference"):
            raise InputError(
                "controller.qddot_r: must be 'analytic' or 'finite_difference', got "
                f"{settings.reference_acceleration!r}"
            )
        self._bounds = np.asarray(settings.bounds, dtype=float)
        self._gamma_j = np.asarray(gains.gamma_kinematic, dtype=float)
        self._gamma_y = np.asarray(gains.gamma_dynamic, dtype=float)
        self._zeta_j0 = np.array(zeta_j0, dtype=float)
        self._zeta_y0 = np.array(zeta_y0, dtype=float)
        self.state = self._initial_state()

    def _initial_state(self) -> ControllerState:
        rows = len(self.kinematic.task_axes)
        return ControllerState(
            zeta_j=self._zeta_j0.copy(),
            zeta_y=self._zeta_y0.copy(),
            steps=0,
            previous_qdot_r=None,
            window=IntegralWindow(
                self.settings.window_steps, self.settings.control_period_s, rows, self.kinematic.size
            ),
            stack=HistoryStack(self.settings.stack_size, self.kinematic.size),
        )

    def reset(self) -> None:
        """Returns to the initial estimates with an empty ICL window and stack."""
        self.state = self._initial_state()

    def step(self, measurement: Measurement) -> ControlOutput:
        """One control step: torque from the measurement, then the estimates are updated.

        Args:
            measurement: Time, joint state, measured task position and delayed human sample.

        Returns:
            The torque [N m] and the step diagnostics.

        Raises:
            BarrierViolation: Some |e_pT,i| >= k_m,i (the BLF is undefined there).
            RuntimeFault: A non-finite torque or estimate.
        """
        s = self.settings
        gains = s.gains
        state = self.state
        dt = s.control_period_s
        q, qdot, p = measurement.q, measurement.qdot, measurement.position
        human = measurement.human

        error = human.position - p
        phi = barrier_gain(error, self._bounds)  # raises BarrierViolation outside the domain
        phi_error = phi * error

        # ICL data: sliding-window integrals, offered to the stack once per full window.
        W_j = self.kinematic.regressor(q, qdot)
        icl_sample = state.window.push(p, W_j)
        if icl_sample is not None and (state.steps + 1) % s.window_steps == 0:
            state.stack.offer(icl_sample.Y, icl_sample.U)

        gradient_j = -(W_j.T @ phi_error)
        concurrent = state.stack.concurrent_learning_term(state.zeta_j)
        zeta_j_rate = self._gamma_j * (gradient_j + gains.k_icl * concurrent)

        estimate = self.kinematic.jacobian_and_rate(q, qdot, state.zeta_j, zeta_j_rate)
        inverse = robust_inverse(estimate.jacobian, estimate.rate, s.inverse)
        task_velocity_reference = human.velocity + gains.k1 * phi_error
        qdot_r = inverse.inverse @ task_velocity_reference
        if s.reference_acceleration == "analytic":
            error_rate = human.velocity - estimate.jacobian @ qdot
            phi_error_rate = barrier_term_jacobian_diagonal(error, self._bounds) * error_rate
            qddot_r = inverse.rate @ task_velocity_reference + inverse.inverse @ (
                human.acceleration + gains.k1 * phi_error_rate
            )
        elif state.previous_qdot_r is None:
            qddot_r = np.zeros_like(qdot_r)
        else:
            qddot_r = (qdot_r - state.previous_qdot_r) / dt
        eta = qdot_r - qdot

        W_y = self.dynamic.regressor(q, qdot, qdot_r, qddot_r)
        torque = W_y @ state.zeta_y + gains.k_r * eta + gains.k_phi * (estimate.jacobian.T @ phi_error)
        zeta_y_rate = self._gamma_y * (W_y.T @ eta - gains.sigma * state.zeta_y)

        if not (np.all(np.isfinite(torque)) and np.all(np.isfinite(zeta_y_rate))
                and np.all(np.isfinite(zeta_j_rate))):
            raise RuntimeFault(
                f"non-finite controller output at t = {measurement.time:.4f} s "
                f"(sigma_min of J-hat = {inverse.sigma_min:.3e})"
            )

        # Integrate the update laws over one control period.
        state.zeta_y = state.zeta_y + dt * zeta_y_rate
        S = state.stack.information_matrix
        rhs = state.zeta_j + dt * self._gamma_j * (gradient_j + gains.k_icl * state.stack.information_vector)
        lhs = np.eye(self.kinematic.size) + dt * gains.k_icl * (self._gamma_j[:, None] * S)
        state.zeta_j = np.linalg.solve(lhs, rhs)
        state.previous_qdot_r = qdot_r
        state.steps += 1

        diagnostics = StepDiagnostics(
            error_delayed=error,
            barrier_value=barrier_lyapunov(error, self._bounds),
            barrier_margin=barrier_margin(error, self._bounds),
            eta=eta,
            qdot_r=qdot_r,
            qddot_r=qddot_r,
            sigma_min=inverse.sigma_min,
            damping_squared=inverse.damping_squared,
            zeta_j_rate=zeta_j_rate,
            zeta_y_rate=zeta_y_rate,
            min_eigenvalue=state.stack.min_eigenvalue,
            stack_size=state.stack.size,
        )
        return ControlOutput(torque, diagnostics)
