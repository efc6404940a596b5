"""Gains that fit the robot: K_r, k_phi, k1, k, Gamma1, Gamma2 and alpha from a nominal model.

The rule (``controller.gains: auto``; every number below is a named constant of this module):

1. **Velocity loop, sampled-data limit.** Near e = 0 the torque acts on eta = qdot_r - qdot like
   a damper K_r on the inertia M(q): with a zero-order hold at period dt the loop
   M (eta+ - eta) / dt = -K_r eta, i.e. eta+ = (I - dt M^{-1} K_r) eta, is stable iff the
   spectral radius of I - dt M^{-1} K_r is below 1. For a diagonal K_r > 0, M^{-1} K_r is
   similar to K_r^{1/2} M^{-1} K_r^{1/2} (symmetric positive definite), so its eigenvalues mu
   are real and positive and the condition is

       dt max_q mu_max(M^{-1}(q) K_r) < 2,       mu = 1 / lambda(K_r^{-1/2} M K_r^{-1/2}).

   (a) **m = n** (the paper's scalar k_r, K_r = k_r I, mu_max = k_r / lambda_min(M)):

       k_r = VELOCITY_LOOP_RATIO * min_q lambda_min(M-hat(q)) / dt,

   the minimum over the nominal inverse kinematics of the reference path, so the discrete loop
   is a factor 2 / VELOCITY_LOOP_RATIO inside its limit on the nominal model (and still inside
   it when the true inertia is smaller by the nominal model's error).

   (b) **n > m** (a redundant arm: the smallest eigenvalue of the n-joint inertia belongs to a
   wrist joint, 0.0065 kg m^2 on the Panda against 2-3 kg m^2 at the shoulder, and a scalar
   k_r bounded by it leaves the shoulder's loop a thousand times slower than the control rate).
   One gain per joint, the shape D = min_q diag(M-hat(q)) (each joint's own inertia, Jacobi
   scaling), scaled to the same margin:

       K_r = VELOCITY_LOOP_RATIO / (dt mu_D) * D,     mu_D = max_q lambda_max(M-hat(q)^{-1} D),

   so dt max_q mu_max(M-hat^{-1} K_r) = VELOCITY_LOOP_RATIO exactly as in (a) (which is (b)
   with D = I). The slowest velocity-loop rate is

       omega_v = min_q mu_min(M-hat^{-1} K_r) = VELOCITY_LOOP_RATIO / dt * nu_D / mu_D,
       nu_D = min_q lambda_min(M-hat^{-1} D),

   1 / (dt cond) with the condition number of the Jacobi-scaled inertia D^{-1/2} M D^{-1/2}
   instead of that of M (within a factor n of the best diagonal scaling, van der Sluis). Jacobi
   scaling is not always better than none: the rule takes, of D = min_q diag(M-hat) and D = I
   (the scalar rule), the one whose nu_D / mu_D is larger, so that the per-joint loop is never
   slower than the scalar k_r of (a) on the same path.
   :func:`velocity_loop_spectrum` computes mu_min and mu_max. The rule keeps m = n unchanged
   (bit-identical gains): the paper's law has a scalar k_r and its square arms are
   well conditioned.
2. **Task loop, inside the velocity loop and the control rate.** qdot_r carries k1 phi(e) e;
   near e = 0, phi e ~ e / k_m^2, so the task error closes at the rate omega_e = k1 / k_m^2.
   It must not be faster than the slowest velocity-loop mode, omega_v (step 1; for m = n
   k_r / max_q lambda_max(M-hat); the cascade's linearization then has damping ratio
   sqrt(omega_v / omega_e) / 2 >= 1/2), nor than TASK_BANDWIDTH_PERIODS / dt:

       k1 = min(omega_v, TASK_BANDWIDTH_PERIODS / dt) * min_i k_m,i^2.

3. **Barrier term.** k_phi J-hat^T phi e adds the stiffness k_phi J-hat^T D(e) J-hat with
   D(e) = (k_m^2 + e^2) / (k_m^2 - e^2)^2; the velocity loop adds K_r J# k1 D(e) J-hat. In the
   metric of the inertia (the undamped zero-order-hold oscillator diverges at
   dt^2 lambda_max(M^{-1} K) = 4) their sizes are

       velocity part  k1 D(e) dt^2 r_v,   r_v = max_q mu_max(M-hat^{-1} K_r)   (= k_r / lambda_min),
       barrier part   k_phi D(e) dt^2 r_b,

   with r_b = ||J-hat||^2 / lambda_min(M-hat) for m = n (the scalar rule) and
   r_b = max_q lambda_max(J-hat M-hat^{-1} J-hat^T) (the inverse task-space inertia, never
   larger) for n > m. The design makes the barrier part a fraction BARRIER_SHARE of the
   velocity part at e = 0 (for m = n: k_phi = BARRIER_SHARE k_r k1 / max ||J-hat||^2),
   within a budget: at |e| = BARRIER_CHECK_FRACTION k_m the sum must stay
   <= STIFFNESS_LIMIT; k1 takes at most half of that budget, k_phi at most the rest.
   :func:`sampled_data_margins` computes the two ratios, and the preflight applies the same
   test with the true plant.
4. **Dynamic adaptation, a critically damped integral action.** zeta_y' = Gamma2 W_y^T eta
   acts on the torque like an integral gain K_I = W_y Gamma2 W_y^T on eta; the PI velocity loop
   M s^2 + K_r s + K_I. With a scalar Gamma2 and the NORM_PERCENTILE-th percentile of
   ||W_y||^2 along the reference (at qdot = qdot_r, qddot_r from the IK):

   (a) m = n: critically damped at K_I = k_r^2 / (4 lambda_max(M)) (the slowest mode),

       Gamma2 = INTEGRAL_SHARE * k_r^2 / (4 max lambda_max(M-hat) max ||W_y||_2^2);

   (b) n > m: the integral action's rate in the inertia metric,
       lambda_max(M^{-1} K_I) <= Gamma2 ||W_y||^2 / lambda_min(M), at most the critical value
       omega_v^2 / 4 of the slowest velocity-loop mode (so no mode is underdamped):

       Gamma2 = INTEGRAL_SHARE * omega_v^2 min lambda_min(M-hat) / (4 max ||W_y||_2^2).

   (b) is the conservative form: with the per-joint K_r, omega_v is 25 times the scalar rule's on
   the UR5 at 1 kHz, and (a)'s form omega_v^2 lambda_max / (4 ||W_y||^2) gave Gamma2 = 23 there,
   an adaptation that drove the wrist to 100 rad/s within 0.5 s (measured; (b) gives 0.15 and the
   run keeps every bound).

   (c) **The start transient** (both cases). (a) and (b) are linearizations at eta = 0 along
   the nominal reference, and (a) grows as k_r^2 ~ 1/dt^2 (49 on the UR5 with its wrist locked
   at 1 kHz, 100 times its 100 Hz value). The start's auxiliary error
   eta(0) = J-hat#(q0) (pdot_hT(0) + k1 phi(e_pT(0)) e_pT(0)) - qdot(0) (k1 ~ 1/dt too) then
   winds zeta_y-hat up: with V = eta^T M eta / 2 + zeta_y-tilde^T Gamma2^{-1} zeta_y-tilde / 2
   non-increasing, ||zeta_y-hat(t) - zeta_y-hat(0)|| <~ sqrt(Gamma2 eta(0)^T M eta(0)) (the
   kinetic part of V(0); the barrier's part and a saturated first command, during which V is
   not non-increasing, are left out). Measured on that arm: the first command 667 N m against
   the 150 N m limit, zeta_y-hat from ||5.5|| to ||470|| in 30 ms, the adapted inertia
   M-hat(zeta_y-hat) 130-470 times the true one, fed back through qddot_r's k1 D(e) J-hat qdot
   term far past the zero-order-hold limit: a torque of +-150 N m alternating on consecutive
   ticks for the whole run (with that zeta_y-hat frozen and a start on the path it chatters
   from the first tick; with zeta_y-hat adapting from a start on the path it does not). The
   rule caps the excursion at a share of the nominal parameters' size:

       Gamma2 <= EXCURSION_SHARE^2 ||zeta_y-hat nominal||^2 / (eta(0)^T M-hat(q0) eta(0)),

   (:func:`start_transient_gamma_dynamic`, with the nominal model at q(0) and the delayed human
   sample at t = 0; the null-space term of a redundant arm, zero at its default home, is left
   out). On that arm sqrt(Gamma2 eta^T M eta) / ||zeta_y|| = 0.94 (Gamma2 = 2) ran clean and
   1.49 (Gamma2 = 5) chattered; EXCURSION_SHARE = 0.5 gives Gamma2 = 0.27 there.

5. **Kinematic adaptation (ICL).** The history stack holds N windows of the path; its
   information S = sum Y_i^T Y_i is estimated as N times the mean Y^T Y of the windows of the
   nominal reference motion. The gradient term -Gamma1 W_j^T phi e is integrated explicitly;
   Gamma1 keeps dt Gamma1 ||W_j||^2 / min k_m^2 <= GRADIENT_STEP (the same percentile of
   ||W_j||; and Gamma1 <= 1). Once the stack is full, the ICL term pulls zeta_j-hat to the
   data's solution at the rate k Gamma1 lambda_min(S); at equilibrium the gradient term's bias
   on zeta_j-hat is about ||W_j^T phi e|| / (k lambda_min(S)), so the rule makes the ICL term
   fast, with the time constant tau = ICL_TIME_CONSTANT_PERIODS dt (the semi-implicit update is
   stable for any k):

       k = 1 / (tau Gamma1 lambda_min(S_estimate)).

6. **Leak.** alpha keeps the sigma-modification leak alpha Gamma2 at LEAK_RATE [1/s].

A rule that cannot be applied (a reference that does not excite zeta_j, a singular M-hat) raises
:class:`~safesync.exceptions.InputError` naming the key to give by hand.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from typing import NamedTuple

import numpy as np

from safesync.control.barrier import barrier_term_jacobian_diagonal
from safesync.exceptions import InputError

VELOCITY_LOOP_RATIO = 0.5
"""k_r dt / min lambda_min(M-hat): a quarter of the zero-order-hold limit 2."""
TASK_BANDWIDTH_PERIODS = 0.1
"""Largest omega_e dt: the task error closes in no less than ten control periods."""
BARRIER_SHARE = 0.5
"""Barrier stiffness at e = 0 as a share of k_r k1 / k_m^2."""
BARRIER_CHECK_FRACTION = 0.5
"""|e| / k_m at which the sampled-data stiffness test is applied."""
STIFFNESS_LIMIT = 1.0
"""Largest K dt^2 / lambda_min(M) accepted (the undamped ZOH oscillator diverges at 4)."""
INTEGRAL_SHARE = 1.0
"""K_I as a share of its critically damped value k_r^2 / (4 lambda_max)."""
GRADIENT_STEP = 0.01
"""Largest dt Gamma1 ||W_j||^2 / k_m^2 of the explicit gradient step."""
ICL_TIME_CONSTANT_PERIODS = 10.0
"""Time constant of the ICL term in control periods (the semi-implicit update is stable for
any k; a fast ICL term keeps the gradient term's bias on zeta_j small)."""
NORM_PERCENTILE = 90.0
"""Percentile of ||W_y|| and ||W_j|| along the path used as "the largest" (robust to the
finite-difference spikes of an IK that changes branch)."""
EXCURSION_SHARE = 0.5
"""Largest Lyapunov bound on the start transient's parameter excursion,
sqrt(Gamma2 eta(0)^T M-hat eta(0)), as a share of ||zeta_y-hat nominal|| (rule step 4c)."""
LEAK_RATE = 1e-3
"""alpha Gamma2 [1/s]: the paper's leak (alpha = 0.002, Gamma2 = 0.5)."""


class StartTransient(NamedTuple):
    """The start as the nominal model sees it: the pieces of the first auxiliary error
    eta(0) = J-hat#(q0) (pdot_hT(0) + k1 phi(e_pT(0)) e_pT(0)) - qdot(0) (rule step 4c).

    Attributes:
        mass_matrix: M-hat(q0), (n, n) [kg m^2].
        jacobian: J-hat(q0), (m, n) [m/rad].
        joint_velocity: qdot(0), (n,) [rad/s].
        human_velocity: pdot_hT(0), the delayed human velocity at t = 0, (m,) [m/s].
        error: e_pT(0) = p_h(-T) - p(0), (m,) [m] (inside the bounds).
        parameter_norm: ||zeta_y-hat|| of the nominal model (the scale of the dynamic
            parameters the adaptation moves).
    """

    mass_matrix: np.ndarray
    jacobian: np.ndarray
    joint_velocity: np.ndarray
    human_velocity: np.ndarray
    error: np.ndarray
    parameter_norm: float


def start_kinetic_term(start: StartTransient, k1: float, bounds: np.ndarray) -> float:
    """eta(0)^T M-hat(q0) eta(0) [kg m^2/s^2] with the designed k1 (rule step 4c): twice the
    kinetic part of the Lyapunov function at t = 0. The null-space term of a redundant arm is
    left out (zero at its default home, the start posture)."""
    shaped = start.error / (bounds**2 - start.error**2)  # phi(e) e of the barrier law
    eta = np.linalg.pinv(start.jacobian) @ (start.human_velocity + k1 * shaped)
    eta = eta - start.joint_velocity
    return float(eta @ start.mass_matrix @ eta)


def start_transient_gamma_dynamic(
    start: StartTransient, k1: float, bounds: np.ndarray
) -> float:
    """The largest Gamma2 of rule step 4c: EXCURSION_SHARE^2 ||zeta_y||^2 / eta(0)^T M eta(0)
    (infinite when the start has eta(0) = 0)."""
    return excursion_gamma_dynamic(start.parameter_norm, start_kinetic_term(start, k1, bounds))


def excursion_gamma_dynamic(parameter_norm: float, kinetic: float) -> float:
    """Gamma2 = EXCURSION_SHARE^2 ||zeta_y||^2 / (eta(0)^T M eta(0)), the largest the
    excursion bound of rule step 4c allows (infinite when eta(0)^T M eta(0) = 0).

    Args:
        parameter_norm: ||zeta_y-hat(0)||.
        kinetic: eta(0)^T M eta(0) [kg m^2/s^2].
    """
    if not kinetic > 0:
        return float("inf")
    return EXCURSION_SHARE**2 * parameter_norm**2 / kinetic


class PathSample(NamedTuple):
    """The nominal model along the reference path, at one instant.

    Attributes:
        mass_matrix: M-hat(q), (n, n) [kg m^2].
        jacobian: J-hat(q), (m, n) [m/rad].
        kinematic_regressor: W_j(q, qdot), (m, m_1) [rad/s], at the reference joint velocity.
        dynamic_regressor_norm: ||W_y(q, qdot, qdot, qddot)||_2 [N m per unit parameter].
    """

    mass_matrix: np.ndarray
    jacobian: np.ndarray
    kinematic_regressor: np.ndarray
    dynamic_regressor_norm: float


@dataclasses.dataclass(frozen=True)
class DesignedGains:
    """The gains of the rule with the numbers they came from.

    Attributes:
        k_r: k_r [N m s/rad]: a number (m = n) or the diagonal of K_r, one entry per joint
            (n > m). k_phi: k_phi, the barrier gain. k1: k_1 [m^2/s]. k_icl: k, the
            ICL gain. gamma_kinematic, gamma_dynamic: Gamma_1, Gamma_2, scalar adaptation
            gains. sigma: sigma, the sigma-modification.
        lambda_min: min over the path of lambda_min(M-hat) [kg m^2].
        lambda_max: max over the path of lambda_max(M-hat) [kg m^2].
        jacobian_norm_max: max ||J-hat||_2 [m/rad].
        icl_lambda_min: lambda_min of the estimated history-stack information.
        omega_v: The slowest velocity-loop rate min_q lambda_min(M-hat^{-1} K_r) [1/s].
    """

    k_r: float | tuple[float, ...]
    k_phi: float
    k1: float
    k_icl: float
    gamma_kinematic: float
    gamma_dynamic: float
    sigma: float
    lambda_min: float
    lambda_max: float
    jacobian_norm_max: float
    icl_lambda_min: float
    omega_v: float = float("nan")

    def as_config(self) -> dict[str, float | tuple[float, ...]]:
        """The gains under their config keys (``controller.*``)."""
        return {
            "k_r": self.k_r,
            "k_phi": self.k_phi,
            "k1": self.k1,
            "k_icl": self.k_icl,
            "gamma_kinematic": self.gamma_kinematic,
            "gamma_dynamic": self.gamma_dynamic,
            "sigma": self.sigma,
        }


class StiffnessMargins(NamedTuple):
    """Sampled-data numbers of the velocity and barrier terms at one inertia.

    Attributes:
        damping_ratio: k_r dt / lambda_min(M) (the ZOH loop diverges at 2).
        stiffness_ratio: K dt^2 / lambda_min(M) with K = (k_r k1 + k_phi ||J||^2) D(e) at
            |e| = BARRIER_CHECK_FRACTION k_m (diverges near 4).
    """

    damping_ratio: float
    stiffness_ratio: float


def barrier_slope(error: float, bound: float) -> float:
    """D(e) = d(phi(e) e)/de = (k_m^2 + e^2) / (k_m^2 - e^2)^2 [1/m^2], |e| < k_m, for one axis.

    The barrier law's own body (:func:`safesync.control.barrier.barrier_term_jacobian_diagonal`),
    evaluated at a scalar error e [m] and bound k_m [m].
    """
    return float(barrier_term_jacobian_diagonal(np.array([error]), np.array([bound]))[0])


def sampled_data_margins(
    k_r: float,
    k1: float,
    k_phi: float,
    lambda_min: float,
    jacobian_norm: float,
    bound_min: float,
    dt: float,
) -> StiffnessMargins:
    """The two sampled-data ratios of the rule (see the module docstring, steps 1 and 3).

    Args:
        k_r: Velocity gain [N m s/rad].
        k1: Task gain [m^2/s].
        k_phi: Barrier gain.
        lambda_min: Smallest eigenvalue of the inertia [kg m^2].
        jacobian_norm: ||J||_2 [m/rad].
        bound_min: min_i k_m,i [m].
        dt: Control period [s].
    """
    slope = barrier_slope(BARRIER_CHECK_FRACTION * bound_min, bound_min)
    stiffness = (k_r * k1 + k_phi * jacobian_norm**2) * slope
    return StiffnessMargins(k_r * dt / lambda_min, stiffness * dt**2 / lambda_min)


def icl_information(
    kinematic_regressors: np.ndarray, dt: float, window_steps: int, stack_size: int
) -> np.ndarray:
    """Estimated history-stack information S = N mean(Y^T Y) over the path's windows.

    Args:
        kinematic_regressors: W_j along the path at period dt, (K, m, m_1) [rad/s].
        dt: Sample period [s].
        window_steps: Samples per ICL window.
        stack_size: N.

    Returns:
        S, (m_1, m_1) [rad^2].
    """
    count = kinematic_regressors.shape[0] // window_steps
    if count == 0:
        return np.zeros((kinematic_regressors.shape[2],) * 2)
    windows = kinematic_regressors[: count * window_steps].reshape(
        count, window_steps, *kinematic_regressors.shape[1:]
    )
    Y = windows.sum(axis=1) * dt
    return stack_size * np.einsum("kij,kil->jl", Y, Y) / count


def velocity_loop_spectrum(mass_matrix: np.ndarray, k_r: np.ndarray) -> tuple[float, float]:
    """The smallest and largest eigenvalue of M^{-1} K_r [1/s] for a diagonal K_r > 0.

    M^{-1} K_r is similar to K_r^{1/2} M^{-1} K_r^{1/2}, symmetric positive definite, so its
    eigenvalues are real and positive: mu = 1 / lambda(K_r^{-1/2} M K_r^{-1/2}).

    Args:
        mass_matrix: M(q), (n, n) [kg m^2].
        k_r: The diagonal of K_r, (n,) [N m s/rad] (a scalar k_r as k_r * ones(n)).
    """
    scale = 1.0 / np.sqrt(np.asarray(k_r, dtype=float))
    normalized = mass_matrix * np.outer(scale, scale)
    eig = np.linalg.eigvalsh(normalized)
    return float(1.0 / eig[-1]), float(1.0 / eig[0])


class VelocityLoopShape(NamedTuple):
    """The per-joint velocity loop of a redundant arm before its scale (rule step 1b).

    Attributes:
        diagonal: D, the smallest M-hat_ii(q) of each joint along the path [kg m^2], or ones
            (the scalar rule's shape), (n,).
        mu_max: max_q lambda_max(M-hat(q)^{-1} D) (dimensionless).
        mu_min: min_q lambda_min(M-hat(q)^{-1} D) (dimensionless).
    """

    diagonal: np.ndarray
    mu_max: float
    mu_min: float

    @property
    def ratio(self) -> float:
        """omega_v dt / VELOCITY_LOOP_RATIO of the scaled design: mu_min / mu_max (for the
        scalar rule lambda_min / lambda_max)."""
        return self.mu_min / self.mu_max


def velocity_loop_shape(mass_matrices: list[np.ndarray] | np.ndarray) -> VelocityLoopShape:
    """D and the extreme eigenvalues of M-hat^{-1} D along the path: D = min_q diag(M-hat(q)),
    or D = I where that gives the slowest mode a larger share of the fastest (module
    docstring, step 1b)."""
    jacobi = np.min([np.diag(M) for M in mass_matrices], axis=0)
    shapes = []
    for diagonal in (jacobi, np.ones_like(jacobi)):  # D = I: the scalar rule's shape
        spectra = np.array([velocity_loop_spectrum(M, diagonal) for M in mass_matrices])
        shapes.append(
            VelocityLoopShape(diagonal, float(spectra[:, 1].max()), float(spectra[:, 0].min()))
        )
    return max(shapes, key=lambda shape: shape.ratio)  # the first on a tie: Jacobi


class VelocityLoop(NamedTuple):
    """K_r and the numbers the other gains take from it (module docstring, steps 1-4).

    Attributes:
        k_r: The scalar k_r (m = n) or the diagonal of K_r (n > m) [N m s/rad].
        omega_v: The slowest velocity-loop rate min_q lambda_min(M-hat^{-1} K_r) [1/s].
        damping_rate: max_q lambda_max(M-hat^{-1} K_r) [1/s] (times dt: VELOCITY_LOOP_RATIO).
        barrier_inertia: max_q of the barrier's 1/inertia, ||J-hat||^2 / lambda_min(M-hat)
            (m = n) or lambda_max(J-hat M-hat^{-1} J-hat^T) (n > m) [m^2/(kg m^2)].
    """

    k_r: float | np.ndarray
    omega_v: float
    damping_rate: float
    barrier_inertia: float


def velocity_loop(samples: list[PathSample], dt: float) -> VelocityLoop:
    """Step 1 of the rule: the scalar k_r of a square arm (1a), the diagonal K_r of a redundant
    one (1b).

    Raises:
        InputError: A nominal inertia that is not positive definite along the path.
    """
    masses = [s.mass_matrix for s in samples]
    eig = np.array([np.linalg.eigvalsh(M)[[0, -1]] for M in masses])
    lambda_min, lambda_max = float(eig[:, 0].min()), float(eig[:, 1].max())
    if not lambda_min > 0:
        raise InputError(
            "controller.k_r: 'auto' needs a positive definite nominal inertia along the path, got "
            f"lambda_min(M-hat) = {lambda_min:.3g}; give controller.k_r"
        )
    jacobian = samples[0].jacobian
    if jacobian.shape[1] <= jacobian.shape[0]:  # m = n: the scalar rule, unchanged
        k_r = VELOCITY_LOOP_RATIO * lambda_min / dt
        jac_norm = max(float(np.linalg.norm(s.jacobian, 2)) for s in samples)
        return VelocityLoop(k_r, k_r / lambda_max, k_r / lambda_min, jac_norm**2 / lambda_min)
    shape = velocity_loop_shape(masses)
    k_r_diagonal = (VELOCITY_LOOP_RATIO / (dt * shape.mu_max)) * shape.diagonal
    barrier_inertia = max(
        float(np.linalg.eigvalsh(s.jacobian @ np.linalg.solve(s.mass_matrix, s.jacobian.T))[-1])
        for s in samples
    )
    return VelocityLoop(
        k_r_diagonal,
        VELOCITY_LOOP_RATIO * shape.ratio / dt,
        VELOCITY_LOOP_RATIO / dt,
        barrier_inertia,
    )


def design_gains(
    samples: list[PathSample],
    bounds: np.ndarray,
    dt: float,
    duration_s: float,
    icl_window_s: float,
    stack_size: int,
    sample_dt: float,
    start: StartTransient | None = None,
    given: Mapping[str, float] | None = None,
) -> DesignedGains:
    """Applies the rule of this module.

    Args:
        samples: The nominal model along the reference path, every ``sample_dt`` seconds.
        bounds: k_m [m].
        dt: Control period [s].
        duration_s: Run length [s].
        icl_window_s: ICL window [s].
        stack_size: History stack size N.
        sample_dt: Spacing of ``samples`` [s].
        start: The start's first auxiliary error (step 4c); None leaves Gamma2 uncapped.
        given: Gains the config gives as numbers (``k_icl``, ``gamma_kinematic``): step 5
            takes them instead of designing them, so that giving ``controller.k_icl`` (and
            ``gamma_kinematic``) is how a path that does not excite every kinematic parameter
            still gets the other gains designed.

    Raises:
        InputError: When a rule cannot be applied (the message names the key to set by hand).
    """
    loop = velocity_loop(samples, dt)
    eig = np.array([np.linalg.eigvalsh(s.mass_matrix)[[0, -1]] for s in samples])
    lambda_min, lambda_max = float(eig[:, 0].min()), float(eig[:, 1].max())
    bound_min = float(np.min(bounds))
    jac_norm = max(float(np.linalg.norm(s.jacobian, 2)) for s in samples)
    slope = barrier_slope(BARRIER_CHECK_FRACTION * bound_min, bound_min)
    wy = max(float(np.percentile([s.dynamic_regressor_norm for s in samples], NORM_PERCENTILE)),
             1e-12)  # fmt: skip
    if np.ndim(loop.k_r) == 0:  # m = n: the scalar rule's own expressions, unchanged
        k_r = float(loop.k_r)
        allowed = STIFFNESS_LIMIT * lambda_min / (dt**2 * slope)
        k1 = min(loop.omega_v, TASK_BANDWIDTH_PERIODS / dt) * bound_min**2
        k1 = min(k1, 0.5 * allowed / k_r)
        k_phi = min(BARRIER_SHARE * k_r * k1, allowed - k_r * k1) / jac_norm**2
        gamma2 = INTEGRAL_SHARE * k_r**2 / (4.0 * lambda_max * wy**2)
    else:  # n > m: steps 2-4 in the loop's rates (equal to the scalar ones for K_r = k_r I)
        allowed = STIFFNESS_LIMIT / (dt**2 * slope)
        k1 = min(loop.omega_v, TASK_BANDWIDTH_PERIODS / dt) * bound_min**2
        k1 = min(k1, 0.5 * allowed / loop.damping_rate)
        velocity_part = loop.damping_rate * k1
        k_phi = min(BARRIER_SHARE * velocity_part, allowed - velocity_part) / loop.barrier_inertia
        gamma2 = INTEGRAL_SHARE * loop.omega_v**2 * lambda_min / (4.0 * wy**2)
    if start is not None:
        gamma2 = min(gamma2, start_transient_gamma_dynamic(start, k1, np.asarray(bounds)))
    gamma1, k = _kinematic_adaptation(
        samples, bound_min, dt, icl_window_s, stack_size, sample_dt, dict(given or {})
    )
    return DesignedGains(
        k_r=_gain_value(loop.k_r),
        k_phi=float(k_phi),
        k1=float(k1),
        k_icl=float(k[0]),
        gamma_kinematic=float(gamma1),
        gamma_dynamic=float(gamma2),
        sigma=float(LEAK_RATE / gamma2),
        lambda_min=lambda_min,
        lambda_max=lambda_max,
        jacobian_norm_max=jac_norm,
        icl_lambda_min=k[1],
        omega_v=float(loop.omega_v),
    )


def _gain_value(value: float | np.ndarray) -> float | tuple[float, ...]:
    """A designed gain as the config takes it: a number, or a tuple of per-joint numbers."""
    if isinstance(value, np.ndarray):
        return tuple(float(v) for v in value)
    return float(value)


def _kinematic_adaptation(
    samples: list[PathSample],
    bound_min: float,
    dt: float,
    icl_window_s: float,
    stack_size: int,
    sample_dt: float,
    given: dict[str, float],
) -> tuple[float, tuple[float, float]]:
    """Step 5: Gamma_1 and (k, lambda_min of the estimated stack information); a given
    ``gamma_kinematic`` or ``k_icl`` is taken as it is (k is then not designed, and a path
    that does not excite every parameter is no obstacle)."""
    wj = np.array([s.kinematic_regressor for s in samples])
    wj_norm = float(np.percentile([np.linalg.norm(w, 2) for w in wj], NORM_PERCENTILE))
    gamma1 = min(1.0, GRADIENT_STEP * bound_min**2 / (dt * max(wj_norm, 1e-12) ** 2))
    gamma1 = float(given.get("gamma_kinematic", gamma1))
    window_steps = max(1, int(round(icl_window_s / sample_dt)))
    information = icl_information(wj, sample_dt, window_steps, stack_size)
    icl_lambda = float(np.linalg.eigvalsh(information)[0]) if information.size else 0.0
    if "k_icl" in given:
        return gamma1, (float(given["k_icl"]), icl_lambda)
    scale = float(np.trace(information)) if information.size else 0.0
    if not icl_lambda > 1e-9 * max(scale, 1e-300):
        raise InputError(
            "controller.k_icl: 'auto' needs a reference path that excites every kinematic "
            f"parameter (estimated lambda_min of the history stack {icl_lambda:.3g}); give "
            "controller.k_icl a number (the other gains are still designed), or a human path "
            "that moves every joint"
        )
    tau = ICL_TIME_CONSTANT_PERIODS * dt
    return gamma1, (1.0 / (tau * gamma1 * icl_lambda), icl_lambda)


def path_samples(
    mass_matrix: Callable[[np.ndarray], np.ndarray],
    jacobian: Callable[[np.ndarray], np.ndarray],
    kinematic_regressor: Callable[[np.ndarray, np.ndarray], np.ndarray],
    dynamic_regressor: Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], np.ndarray],
    configurations: np.ndarray,
    velocities: np.ndarray,
    accelerations: np.ndarray,
) -> list[PathSample]:
    """The nominal model evaluated along a joint path (q_k, qdot_k, qddot_k).

    Args:
        mass_matrix: q -> M-hat(q).
        jacobian: q -> J-hat(q) on the task axes.
        kinematic_regressor: (q, qdot) -> W_j.
        dynamic_regressor: (q, qdot, qdot_r, qddot_r) -> W_y.
        configurations: (K, nq). velocities, accelerations: (K, n).
    """
    out = []
    for q, v, a in zip(configurations, velocities, accelerations, strict=True):
        out.append(
            PathSample(
                mass_matrix(q),
                jacobian(q),
                kinematic_regressor(q, v),
                float(np.linalg.norm(dynamic_regressor(q, v, v, a), 2)),
            )
        )
    return out
