"""Integrating the plant over one control period with the torque held (zero-order hold).

Two integrators:

* :class:`Rk4Hold` (and the one-shot :func:`rk4_hold`) — fixed-step classical Runge-Kutta at
  the plant rate (default 1 kHz). Each step costs four forward-dynamics (ABA) calls; the
  arithmetic between them is one compiled call per stage, on work arrays allocated once per
  run. Continuous joints (nq != nv) are handled by taking the stage configurations with
  ``pinocchio.integrate``.
* :class:`MujocoHold` — the MuJoCo plant (``plant.engine: mujoco``) stepped by MuJoCo itself
  (``mj_step``, ``plant.integrator`` at the plant step) for one control period.
* :class:`ScipyHold` (and the one-shot :func:`scipy_hold`) — tolerance-controlled
  ``scipy.integrate.solve_ivp`` (DOP853) over the period (``plant.integrator: scipy``), for
  accuracy checks of the fixed-step run.

Each hold is a :class:`PlantHold`: the closed loop calls ``hold(state, torque)`` once per
control period; without one it integrates RK4 at the plant rate.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple, Protocol

import numpy as np
import pinocchio as pin
from numba import njit

from safesync.compiled import entry_point
from safesync.exceptions import InputError
from safesync.model.plant import RigidBodyPlant
from safesync.simulation.record_batches import borrowed_row

if TYPE_CHECKING:
    from safesync.model.mujoco_plant import MujocoPlant


class PlantState(NamedTuple):
    """Joint configuration (Pinocchio layout) and velocity [rad/s]."""

    q: np.ndarray
    v: np.ndarray


class PlantHold(Protocol):
    """What advances the plant one control period with the torque held."""

    def __call__(self, state: PlantState, torque: np.ndarray) -> PlantState:
        """The state one control period after ``state`` [rad, rad/s] under ``torque`` [N m]."""
        ...


# Rows of the RK4 work array.
_Q, _V, _TAU, _QS, _VS, _TAUS, _SUM_Q, _SUM_V, _VISCOUS, _COULOMB = range(10)

@njit(cache=True, inline="always")
def _rk4_advance(stage, acceleration, work, h, smoothing):
    """Consumes the acceleration of RK4 stage ``stage`` and prepares the next stage in place.

    ``work`` rows: q, v, held torque, stage q, stage v, stage torque (held torque minus
    friction at the stage velocity), the two RK4 sums, viscous and Coulomb coefficients.
    After stage 3 the state (q, v) has advanced by one step and the next step's first stage is
    prepared. The stage configurations are Euclidean (nq == nv).
    """
    n = work.shape[1]
    weight = 1.0 if (stage == 0 or stage == 3) else 2.0
    fraction = 0.5 if stage < 2 else 1.0
    for i in range(n):
        vs = work[_VS, i]
        if stage == 0:
            work[_SUM_Q, i] = vs
            work[_SUM_V, i] = acceleration[i]
        else:
            work[_SUM_Q, i] += weight * vs
            work[_SUM_V, i] += weight * acceleration[i]
        if stage < 3:
            work[_QS, i] = work[_Q, i] + fraction * h * vs
            work[_VS, i] = work[_V, i] + fraction * h * acceleration[i]
        else:
            work[_Q, i] += h / 6.0 * work[_SUM_Q, i]
            work[_V, i] += h / 6.0 * work[_SUM_V, i]
            work[_QS, i] = work[_Q, i]
            work[_VS, i] = work[_V, i]
        v = work[_VS, i]
        friction = work[_VISCOUS, i] * v
        if work[_COULOMB, i] != 0.0:
            friction += work[_COULOMB, i] * np.tanh(v / smoothing)
        work[_TAUS, i] = work[_TAU, i] - friction


@njit(cache=True)
def state_is_finite(q, v):
    """Whether every entry of q and v is finite (one pass, no temporary arrays)."""
    for x in q:
        if not np.isfinite(x):
            return False
    for x in v:  # noqa: SIM110 (a loop numba compiles without a generator)
        if not np.isfinite(x):
            return False
    return True


def _is_vector(value: object) -> bool:
    """Whether ``value`` is a 1-D float64 C array (what :func:`_rk4_begin`'s entry takes)."""
    return (
        type(value) is np.ndarray
        and value.dtype == np.float64
        and value.ndim == 1
        and value.flags.c_contiguous
    )


@njit(cache=True)
def _rk4_begin(work, q, v, torque, smoothing):
    """Loads the state and the held torque into ``work`` and prepares the first stage."""
    n = work.shape[1]
    for i in range(n):
        work[_Q, i] = q[i]
        work[_V, i] = v[i]
        work[_TAU, i] = torque[i]
        work[_QS, i] = q[i]
        work[_VS, i] = v[i]
        work[_TAUS, i] = torque[i] - work[_VISCOUS, i] * v[i]
        if work[_COULOMB, i] != 0.0:
            work[_TAUS, i] -= work[_COULOMB, i] * np.tanh(v[i] / smoothing)


class Rk4Hold:
    """Integrates one control period of ``steps`` RK4 steps of ``step_s`` with a held torque.

    Each step costs four ``pinocchio.aba`` calls; between them one compiled stage update
    (:func:`_rk4_advance`), called through its resolved entry point (the arrays it gets are this
    object's own work rows and Pinocchio's acceleration output, checked once), so the loop stays
    close to the cost of ABA itself. The work arrays are allocated once, here.

    Args:
        plant: The true plant (Euclidean configuration, nq == nv).
        step_s: Plant step h [s].
        steps: Plant steps per control period.

    Raises:
        InputError: If the plant has continuous joints (use :func:`rk4_hold`).
    """

    def __init__(self, plant: RigidBodyPlant, step_s: float, steps: int) -> None:
        model = plant.model
        if model.nq != model.nv:
            raise InputError("Rk4Hold needs nq == nv (no continuous joints); use rk4_hold")
        self.plant = plant
        self.step_s = float(step_s)
        self.steps = int(steps)
        friction = plant.friction
        self._smoothing = float(friction.smoothing)
        work = np.zeros((10, model.nv))
        work[_VISCOUS] = friction.viscous
        work[_COULOMB] = friction.coulomb
        self._work = work
        self._stage_rows = (work[_QS], work[_VS], work[_TAUS])
        example = pin.aba(model, plant.data, work[_QS], work[_VS], work[_TAUS])
        if not (
            isinstance(example, np.ndarray)
            and example.dtype == np.float64
            and example.ndim == 1
            and example.flags.c_contiguous
        ):  # pragma: no cover - a Pinocchio build returning another array type
            self._advance = _rk4_advance
        else:
            self._advance = entry_point(_rk4_advance, 0, example, work, self.step_s, 1.0)
        self._begin = entry_point(_rk4_begin, work, work[_Q], work[_V], work[_TAU], 1.0)
        """:func:`_rk4_begin` resolved once (the state and torque are 1-D float64 C arrays:
        :meth:`__call__` converts any other)."""

    def __call__(self, state: PlantState, torque: np.ndarray) -> PlantState:
        """The state one control period later (new arrays).

        Args:
            state: State at the start of the period.
            torque: Held joint torque [N m].
        """
        work = self._work
        smoothing = self._smoothing
        q, v = state.q, state.v
        if not (_is_vector(q) and _is_vector(v) and _is_vector(torque)):
            q, v, torque = (np.ascontiguousarray(x, dtype=np.float64) for x in (q, v, torque))
        self._begin(work, q, v, torque, smoothing)
        model, data = self.plant.model, self.plant.data
        qs, vs, taus = self._stage_rows
        aba, advance, h = pin.aba, self._advance, self.step_s
        for _ in range(self.steps):
            advance(0, aba(model, data, qs, vs, taus), work, h, smoothing)
            advance(1, aba(model, data, qs, vs, taus), work, h, smoothing)
            advance(2, aba(model, data, qs, vs, taus), work, h, smoothing)
            advance(3, aba(model, data, qs, vs, taus), work, h, smoothing)
        rows = work[_Q : _V + 1].copy()  # one copy of both rows (new arrays, as before)
        return PlantState(rows[0], rows[1])


class MujocoHold:
    """Integrates one control period of ``steps`` MuJoCo steps with a held torque.

    MuJoCo's integrator (``plant.integrator``) at its timestep (the plant step h); the torque
    goes in as ``qfrc_applied`` after the plant's torque limits (``plant.torque_limits``).

    Args:
        plant: The MuJoCo plant (:class:`~safesync.model.mujoco_plant.MujocoPlant`).
        steps: Plant steps per control period.
    """

    def __init__(self, plant: MujocoPlant, steps: int) -> None:
        self.plant = plant
        self.steps = int(steps)

    def __call__(self, state: PlantState, torque: np.ndarray) -> PlantState:
        """The state one control period later (new arrays).

        Args:
            state: State at the start of the period.
            torque: Held joint torque [N m] (commanded; the plant applies it limited).
        """
        q, v = self.plant.step(state.q, state.v, torque, self.steps)
        return PlantState(q, v)


@njit(cache=True)
def _rk4_begin_batch(work, q, v, torque, smoothing):
    """:func:`_rk4_begin` of every member k of a batch: ``work`` (K, 10, n), q, v, torque
    (K, n) (C-contiguous; the members' rows are borrowed, not reference-counted)."""
    for k in range(work.shape[0]):
        _rk4_begin(
            borrowed_row(work, k), borrowed_row(q, k), borrowed_row(v, k),
            borrowed_row(torque, k), smoothing,
        )  # fmt: skip


@njit(cache=True)
def _rk4_advance_batch(stage, accelerations, work, h, smoothing):
    """:func:`_rk4_advance` of every member k of a batch: ``accelerations`` (K, n), ``work``
    (K, 10, n) (C-contiguous; the members' rows are borrowed, not reference-counted)."""
    for k in range(work.shape[0]):
        _rk4_advance(stage, borrowed_row(accelerations, k), borrowed_row(work, k), h, smoothing)


@njit(cache=True)
def _rk4_end_batch(work, q, v, finite):
    """The members' states after a period: q, v (K, n) from ``work`` (K, 10, n), and whether
    each is finite (``finite`` (K,) bool, :func:`state_is_finite`); returns whether all are."""
    for k in range(work.shape[0]):
        for i in range(work.shape[2]):
            q[k, i] = work[k, _Q, i]
            v[k, i] = work[k, _V, i]
        finite[k] = state_is_finite(borrowed_row(q, k), borrowed_row(v, k))
    return finite.all()


class BatchedRk4Hold:
    """:class:`Rk4Hold` for K plants of one robot in lockstep, each with its own held torque.

    Each RK4 stage is one ``pinocchio.abaInParallel`` call on a ``pinocchio.ModelPool`` (the K
    stage states as the columns of (n, K) matrices, transposed views of this object's work
    array) and one compiled update of the K stages (:func:`_rk4_advance` per member, on the
    member's (10, n) work rows, the one-by-one integrator's layout): two dispatches per stage,
    whatever K.

    ``abaInParallel`` computes ABA in Pinocchio's WORLD convention, ``pinocchio.aba`` from
    Python (:class:`Rk4Hold`) in the LOCAL one: the same dynamics, different rounding (about
    1e-14 relative per call; the tuned paper scenario's 50 s series differ by at most 3e-11
    relative). The one-by-one path keeps LOCAL: a stress run of the safety layer flips a
    threshold decision on a perturbation that small (see ``docs/sweeps.md``).

    Args:
        plant: The true plant shared by the K members (Euclidean configuration, nq == nv).
        step_s: Plant step h [s].
        steps: Plant steps per control period.
        members: K.
        threads: Threads of ``abaInParallel`` (its pool holds one model and data per thread).

    Raises:
        InputError: If the plant has continuous joints, or K or threads < 1.
    """

    def __init__(
        self, plant: RigidBodyPlant, step_s: float, steps: int, members: int, threads: int = 1
    ) -> None:
        model = plant.model
        if model.nq != model.nv:
            raise InputError("BatchedRk4Hold needs nq == nv (no continuous joints)")
        if members < 1 or threads < 1:
            raise InputError(f"BatchedRk4Hold: members and threads must be >= 1, got "
                             f"{members} and {threads}")  # fmt: skip
        self.plant = plant
        self.step_s = float(step_s)
        self.steps = int(steps)
        self.threads = int(threads)
        self._pool = pin.ModelPool(model, self.threads)
        self._smoothing = float(plant.friction.smoothing)
        work = np.zeros((members, 10, model.nv))
        work[:, _VISCOUS] = plant.friction.viscous
        work[:, _COULOMB] = plant.friction.coulomb
        self._work = work
        self._stages = (work[:, _QS].T, work[:, _VS].T, work[:, _TAUS].T)
        self._q = np.zeros((members, model.nv))
        self._v = np.zeros((members, model.nv))
        self._accelerations = np.zeros((members, model.nv))
        self.finite = np.ones(members, dtype=np.bool_)
        """Whether each member's state is finite after the last period, (K,) bool."""
        self._advance = entry_point(
            _rk4_advance_batch, 0, self._accelerations, work, self.step_s, 1.0
        )

    @property
    def q(self) -> np.ndarray:
        """The K configurations, (K, n), C-contiguous; every period updates it in place, and
        the next period starts from what it holds."""
        return self._q

    @property
    def v(self) -> np.ndarray:
        """The K velocities [rad/s], (K, n), as :attr:`q`."""
        return self._v

    def load(self, q: np.ndarray, v: np.ndarray) -> None:
        """Sets the K states (q, v each (K, n))."""
        self._q[:] = q
        self._v[:] = v

    def __call__(self, torque: np.ndarray) -> bool:
        """Advances the K states (:attr:`q`, :attr:`v`) one control period in place.

        Args:
            torque: The K held joint torques [N m], (K, n), C-contiguous.

        Returns:
            Whether every state is finite (:attr:`finite` says which are).
        """
        work = self._work
        smoothing = self._smoothing
        _rk4_begin_batch(work, self._q, self._v, torque, smoothing)
        qs, vs, taus = self._stages
        accelerations = self._accelerations
        out = accelerations.T
        aba, pool, threads = pin.abaInParallel, self._pool, self.threads
        advance, h = self._advance, self.step_s
        for _ in range(self.steps):
            aba(threads, pool, qs, vs, taus, out)
            advance(0, accelerations, work, h, smoothing)
            aba(threads, pool, qs, vs, taus, out)
            advance(1, accelerations, work, h, smoothing)
            aba(threads, pool, qs, vs, taus, out)
            advance(2, accelerations, work, h, smoothing)
            aba(threads, pool, qs, vs, taus, out)
            advance(3, accelerations, work, h, smoothing)
        return _rk4_end_batch(work, self._q, self._v, self.finite)


def rk4_hold(
    plant: RigidBodyPlant, state: PlantState, torque: np.ndarray, step_s: float, steps: int
) -> PlantState:
    """Integrates ``steps`` RK4 steps of length ``step_s`` [s] with constant ``torque`` [N m].

    One-shot form of :class:`Rk4Hold` (which a loop should build once); continuous joints
    (nq != nv) take their stage configurations with ``pinocchio.integrate``.

    Args:
        plant: The true plant.
        state: State at the start of the period.
        torque: Held joint torque.
        step_s: Plant step h [s].
        steps: Number of steps.

    Returns:
        The state at the end of the period.
    """
    if plant.model.nq != plant.model.nv:
        return _rk4_hold_manifold(plant, state, torque, step_s, steps)
    return Rk4Hold(plant, step_s, steps)(
        PlantState(
            np.ascontiguousarray(state.q, dtype=np.float64),
            np.ascontiguousarray(state.v, dtype=np.float64),
        ),
        np.ascontiguousarray(torque, dtype=np.float64),
    )


def _rk4_hold_manifold(
    plant: RigidBodyPlant, state: PlantState, torque: np.ndarray, step_s: float, steps: int
) -> PlantState:
    """RK4 with stage configurations on the configuration manifold (continuous joints)."""
    model = plant.model
    q, v = state.q, state.v
    half = 0.5 * step_s

    def accel(qs, vs):
        return plant.forward_dynamics(qs, vs, torque)

    for _ in range(steps):
        a1 = accel(q, v)
        v2 = v + half * a1
        a2 = accel(pin.integrate(model, q, half * v), v2)
        v3 = v + half * a2
        a3 = accel(pin.integrate(model, q, half * v2), v3)
        v4 = v + step_s * a3
        a4 = accel(pin.integrate(model, q, step_s * v3), v4)
        q = pin.integrate(model, q, step_s / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4))
        v = v + step_s / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    return PlantState(q, v)


#: The refusal of the scipy integrator for a model with continuous joints.
SCIPY_NEEDS_EUCLIDEAN = "plant.integrator: 'scipy' needs nq == nv (no continuous joints); use 'rk4'"


def scipy_hold(
    plant: RigidBodyPlant,
    state: PlantState,
    torque: np.ndarray,
    duration_s: float,
    rtol: float,
    atol: float,
) -> PlantState:
    """Integrates over ``duration_s`` with ``solve_ivp`` (DOP853) and constant ``torque``.

    Raises:
        InputError: For models with continuous joints (the state must be Euclidean).
    """
    from scipy.integrate import solve_ivp  # 0.6 s to import: only for this integrator

    model = plant.model
    if model.nq != model.nv:
        raise InputError(SCIPY_NEEDS_EUCLIDEAN)
    n = model.nv

    def rhs(_t, y):
        return np.concatenate([y[n:], plant.forward_dynamics(y[:n], y[n:], torque)])

    solution = solve_ivp(
        rhs,
        (0.0, duration_s),
        np.concatenate([state.q, state.v]),
        method="DOP853",
        rtol=rtol,
        atol=atol,
    )
    y = solution.y[:, -1]
    return PlantState(y[:n].copy(), y[n:].copy())


class ScipyHold:
    """:func:`scipy_hold` over one control period, as a :class:`PlantHold`
    (``plant.integrator: scipy``).

    Args:
        plant: The true plant (Euclidean configuration, nq == nv).
        period_s: Control period [s].
        rtol: Relative tolerance of ``solve_ivp`` (``simulation.rtol``).
        atol: Absolute tolerance (``simulation.atol``).

    Raises:
        InputError: For models with continuous joints.
    """

    def __init__(self, plant: RigidBodyPlant, period_s: float, rtol: float, atol: float) -> None:
        if plant.model.nq != plant.model.nv:
            raise InputError(SCIPY_NEEDS_EUCLIDEAN)
        self.plant, self.period_s, self.rtol, self.atol = plant, float(period_s), rtol, atol

    def __call__(self, state: PlantState, torque: np.ndarray) -> PlantState:
        """The state one control period later (see :func:`scipy_hold`)."""
        return scipy_hold(self.plant, state, torque, self.period_s, self.rtol, self.atol)
