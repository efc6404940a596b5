"""K runs of the ideal loop in lockstep: one robot, one time base, K controllers and plants.

Members share the robot (the true plant), the rates and the duration; each has its own
controller (gains, estimates, nominal model, variant), delay, human reference, torque limits
and initial state. Per control tick the batch makes

* one compiled call (:func:`batched_tick`) that runs, for each member, the one-by-one loop's
  compiled tick (:func:`~safesync.simulation.control_loops.ideal_tick`: the controller step,
  its recording, the clip to the torque limits) and the simulator's own recording
  (:func:`~safesync.simulation.closed_loop.record_base_row`) on the row views of the stacked
  records (:mod:`~safesync.simulation.record_batches`): no law or rule has a second body;
* per RK4 stage one ``pinocchio.abaInParallel`` call and one compiled stage update for the K
  plants (:class:`~safesync.simulation.integrators.BatchedRk4Hold`).

The Python and dispatch calls per tick do not grow with K, except the true task position, one
``pinocchio`` forward-kinematics call per member (Pinocchio has no batched one).

The human is open loop in the ideal loop (nothing the robot does changes what it sees), so each
member's reference (the true human, the delayed sample and what the controller follows) is
computed a block of ticks ahead (:func:`human_block`, ``REFERENCE_BLOCK_TICKS`` at a time)
by the block functions the one-by-one loop uses on the member's own trajectory, delay source
and predictor; members with equal ``reference_key`` share it.

Each member's result is the one-by-one :func:`~safesync.simulation.closed_loop.run_closed_loop`
of its plant and loop: the same compiled step, the same RK4 updates, the same clip and
recording, the same human; only the ABA differs in rounding (``abaInParallel`` computes in
Pinocchio's WORLD convention, ``pinocchio.aba`` in the LOCAL one; about 1e-14 relative per call,
at most 3e-11 relative over the tuned paper scenario's 50 s). A member that faults (a barrier
violation, a non-finite controller output or plant state, an error in its reference) stops at
its time with the one-by-one run's fault record and series; the others go on. Its wall time is
the batch's divided by K.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Hashable, Sequence
from typing import NamedTuple

import numba
import numpy as np
from numba import njit, prange
from numba.core import config as numba_config

from safesync.compiled import entry_point
from safesync.control.step_kernel import (
    STATUS_OK,
    ControllerState,
    StepOutputs,
    StepReport,
    StepSettings,
    StepStructure,
)
from safesync.exceptions import InputError, RuntimeFault
from safesync.human.trajectory import HumanSamples, HumanTrajectory
from safesync.model.plant import RigidBodyPlant
from safesync.records import FaultRecord, fault_record
from safesync.settings import SimulationConfig
from safesync.simulation.closed_loop import (
    BASE_SERIES,
    REFERENCE_BLOCK_TICKS,
    BaseRecord,
    SimulationResult,
    non_finite_state,
    record_base_row,
    series_widths,
)
from safesync.simulation.control_loops import (
    ControllerRecord,
    IdealDelayLoop,
    ideal_tick,
)
from safesync.simulation.integrators import BatchedRk4Hold, PlantState
from safesync.simulation.record_batches import (
    borrowed_row,
    column_view,
    member_views,
    row_view,
    stack_records,
)

_structure_row = row_view(StepStructure)
_settings_row = row_view(StepSettings)
_state_row = row_view(ControllerState)
_outputs_row = row_view(StepOutputs)
_record_column = column_view(ControllerRecord)
_reference_row = row_view(HumanSamples)
_base_column = column_view(BaseRecord)

#: Columns of the per-member report array, the fields of a StepReport.
_REPORT_FIELDS = len(StepReport._fields)


@njit(cache=True, parallel=True)
def batched_tick(row, j, t, active, q, qdot, position, references, lower, upper, structure,
                 settings, states, outputs, adapt, records, applied, bases, reports):  # fmt: skip
    """Tick ``row`` of every active member k: the one-by-one loop's compiled tick
    (:func:`~safesync.simulation.control_loops.ideal_tick`: the controller step on row ``j`` of
    the member's reference block, its recording, the clip to its limits) and, when the step
    succeeds, the simulator's own series (:func:`~safesync.simulation.closed_loop.
    record_base_row`), as the one-by-one loop does.

    ``q``, ``qdot``, ``position``, ``lower``, ``upper``, ``applied`` are (K, n) or (K, m)
    arrays; the other arguments after ``position`` are records stacked along K
    (:func:`~safesync.simulation.record_batches.stack_records`), but ``records`` and
    ``bases``, whose series are time-major, (T + 1, K, ...); ``adapt`` is (K,) bool and
    ``reports`` (K, 6) receives each member's :class:`StepReport` fields; returns how many
    steps did not succeed (their members' reports say why). The members are
    independent (each writes only its own rows), so they run on numba's threads
    (``numba.set_num_threads``; one thread runs them in order).
    """
    failed = 0
    for k in prange(active.shape[0]):
        if not active[k]:
            continue
        q_k, qdot_k = borrowed_row(q, k), borrowed_row(qdot, k)
        position_k, applied_k = borrowed_row(position, k), borrowed_row(applied, k)
        report = ideal_tick(
            row, t, j, q_k, qdot_k, position_k, _reference_row(references, k),
            (borrowed_row(lower, k), borrowed_row(upper, k)), _structure_row(structure, k),
            _settings_row(settings, k), _state_row(states, k), _outputs_row(outputs, k), adapt[k],
            _record_column(records, k), applied_k,
        )  # fmt: skip
        reports[k, 0] = report[0]
        reports[k, 1] = report[1]
        reports[k, 2] = report[2]
        reports[k, 3] = report[3]
        reports[k, 4] = report[4]
        reports[k, 5] = report[5]
        if report[0] == STATUS_OK:
            record_base_row(row, t, q_k, qdot_k, applied_k, position_k, _base_column(bases, k))
        else:
            failed += 1
    return failed


class BatchMember(NamedTuple):
    """One run of a batch: what :func:`~safesync.simulation.closed_loop.run_closed_loop` takes.

    Attributes:
        plant: The true plant (equal, in every number, to the other members').
        loop: Its ideal delay loop (controller, delay line, predictor, torque limits).
        human: The true human trajectory (for e_p).
        initial_state: q(0), qdot(0).
        reference_key: Members with equal keys (not None) have the same human, delay and
            predictor settings and share one reference (:func:`human_block`).
    """

    plant: RigidBodyPlant
    loop: IdealDelayLoop
    human: HumanTrajectory
    initial_state: PlantState
    reference_key: Hashable | None = None


class HumanBlock(NamedTuple):
    """The K members' human at the ticks of one block (rows j = ticks ``first + j``).

    Attributes:
        first: The block's first tick.
        times: t_k [s], (B,).
        truth: p_h(t_k) [m], (K, B, m).
        delayed: p_h(t_k - T) [m], (K, B, m).
        followed: What each controller follows, stacked
            :class:`~safesync.human.trajectory.HumanSamples` ((K, B) times, (K, B, m) position,
            velocity, acceleration): the delayed samples, or the clamped predictions.
        failures: Member -> (tick, fault): computing the member's reference raised there (it
            faults at that tick, as its one-by-one run would).
    """

    first: int
    times: np.ndarray
    truth: np.ndarray
    delayed: np.ndarray
    followed: HumanSamples
    failures: dict[int, tuple[int, FaultRecord]]


def human_block(
    members: Sequence[BatchMember], first: int, times: np.ndarray, previous_time: float
) -> HumanBlock:
    """The members' human at ``times`` (ticks ``first``, ``first + 1``, ...), by the block
    functions the one-by-one loop uses (``HumanTrajectory.samples``,
    ``DelayedSource.delayed_samples``) and, for a predictor, ``IdealDelayLoop.reference`` tick
    by tick; members with equal ``reference_key`` are computed once.

    ``previous_time`` is the time of the tick before the block: a block that raises faults its
    members then, as in the one-by-one loop (which computes the block before the first tick).
    """
    size, rows = len(members), times.shape[0]
    m = members[0].human.dimension
    truth, delayed = np.full((size, rows, m), np.nan), np.full((size, rows, m), np.nan)
    followed = HumanSamples(
        np.full((size, rows), np.nan), *(np.full((size, rows, m), np.nan) for _ in range(3))
    )
    failures: dict[int, tuple[int, FaultRecord]] = {}
    computed: dict[Hashable, int] = {}
    for i, member in enumerate(members):
        key = member.reference_key
        if key is not None and key in computed:
            source = computed[key]
            for array in (truth, delayed, *followed):
                array[i] = array[source]
            if source in failures:
                failures[i] = failures[source]
            continue
        if key is not None:
            computed[key] = i
        try:
            truth[i] = member.human.samples(times).position
            samples = member.loop.delayed_human.delayed_samples(times)
        except Exception as exc:
            failures[i] = (first, fault_record(exc, previous_time))
            continue
        delayed[i] = samples.position
        if member.loop.predictor is None:
            for array, value in zip(followed, samples, strict=True):
                array[i] = value
            continue
        j = 0
        try:
            for j in range(rows):
                predicted = member.loop.reference(samples.row(j))
                for array, value in zip(followed, predicted, strict=True):
                    array[i, j] = value
        except Exception as exc:
            failures[i] = (first + j, fault_record(exc, float(times[j])))
    return HumanBlock(first, times, truth, delayed, followed, failures)


def same_plant(a: RigidBodyPlant, b: RigidBodyPlant) -> bool:
    """Whether two plants have the same model numbers, task point and friction (the batch
    integrates every member with the first member's model)."""
    if a is b:
        return True
    ma, mb = a.model, b.model
    if (ma.nq, ma.nv, ma.njoints) != (mb.nq, mb.nv, mb.njoints):
        return False
    same = (
        a.task_frame_id == b.task_frame_id
        and np.array_equal(a.task_axes, b.task_axes)
        and np.array_equal(ma.gravity.linear, mb.gravity.linear)
        and np.array_equal(ma.armature, mb.armature)
        and np.array_equal(a.friction.viscous, b.friction.viscous)
        and np.array_equal(a.friction.coulomb, b.friction.coulomb)
        and a.friction.smoothing == b.friction.smoothing
        and np.array_equal(a.data.oMf[0].homogeneous, b.data.oMf[0].homogeneous)
    )
    if not same:
        return False
    for j in range(ma.njoints):
        if ma.joints[j].shortname() != mb.joints[j].shortname() or ma.parents[j] != mb.parents[j]:
            return False
        if not (
            np.array_equal(ma.jointPlacements[j].homogeneous, mb.jointPlacements[j].homogeneous)
            and np.array_equal(ma.inertias[j].toDynamicParameters(),
                               mb.inertias[j].toDynamicParameters())
        ):  # fmt: skip
            return False
    fa, fb = ma.frames[a.task_frame_id], mb.frames[b.task_frame_id]
    return fa.parentJoint == fb.parentJoint and np.array_equal(
        fa.placement.homogeneous, fb.placement.homogeneous
    )


def check_batch(members: Sequence[BatchMember], settings: SimulationConfig) -> None:
    """Raises InputError unless ``members`` can run as one batch with ``settings``."""
    if not members:
        raise InputError("a batch needs at least one member")
    first = members[0]
    if first.plant.model.nq != first.plant.model.nv:
        raise InputError("a batch needs a Euclidean configuration (no continuous joints)")
    widths = series_widths(first.plant, first.loop)
    for i, member in enumerate(members):
        if not isinstance(member.loop, IdealDelayLoop):
            raise InputError(f"batch member {i}: only the ideal delay loop runs in a batch")
        if not same_plant(first.plant, member.plant):
            raise InputError(f"batch member {i}: its plant differs from member 0's")
        if series_widths(member.plant, member.loop) != widths:
            raise InputError(f"batch member {i}: it records other series than member 0")


class _LockstepRun:
    """The mutable state of one batched run between ticks.

    The stacked records and series of the K members, the K plants' integrator ``hold``, the
    current human ``block``, which members are still ``active``, each member's recorded row
    count, fault and final state, and ``t`` [s], ``recorded`` of the last tick.
    """

    def __init__(self, members: Sequence[BatchMember], settings: SimulationConfig, threads):
        size = len(members)
        first = members[0]
        self.members, self.settings, self.plant = members, settings, first.plant
        self.arrays = {  # time-major: a tick writes the K members' rows of a series side by side
            name: np.full(
                (settings.control_steps + 1, size)
                if w is None
                else (settings.control_steps + 1, size, w),
                np.nan,
            )
            for name, w in series_widths(self.plant, first.loop).items()
        }
        self.controllers = [m.loop.controller for m in members]
        m_rows, n = first.human.dimension, self.plant.nv
        self.hold = BatchedRk4Hold(
            self.plant, settings.plant_dt, settings.substeps, size,
            threads,
        )  # fmt: skip
        self.hold.load(
            np.stack([np.asarray(m.initial_state.q, dtype=float) for m in members]),
            np.stack([np.asarray(m.initial_state.v, dtype=float) for m in members]),
        )
        self.task_position = np.empty((size, m_rows))
        self._stack_controllers(n, m_rows)
        self.records = ControllerRecord(*(self.arrays[f] for f in ControllerRecord._fields))
        self.bases = BaseRecord(*(self.arrays[name] for name in BASE_SERIES))
        self.adapt = np.array([m.loop.adapt for m in members], dtype=np.bool_)
        self.upper = np.stack([
            np.full(n, np.inf) if m.loop.torque_limits is None else m.loop.torque_limits
            for m in members
        ]).astype(np.float64)  # fmt: skip
        self.lower = -self.upper
        self.applied = np.zeros((size, n))
        self.predictive = np.flatnonzero([m.loop.predictor is not None for m in members])
        self.reports = np.zeros((size, _REPORT_FIELDS))
        self.active = np.ones(size, dtype=np.bool_)
        self.counts = np.zeros(size, dtype=np.int64)
        self.faults: list[FaultRecord | None] = [None] * size
        self.final_q = np.full((size, self.plant.nq), np.nan)
        self.final_v = np.full((size, n), np.nan)
        empty = np.empty((size, 0, m_rows))
        self.block = HumanBlock(
            0, settings.tick_times(0, 0), empty, empty,
            HumanSamples(np.empty((size, 1)), *(np.zeros((size, 1, m_rows)) for _ in range(3))),
            {},
        )  # fmt: skip
        self.tick = entry_point(batched_tick, 0, 0, 0.0, *self._tick_arguments())
        self.t = 0.0
        self.recorded = 0  # ticks whose rows the active members have recorded

    def _stack_controllers(self, n: int, m_rows: int) -> None:
        """Stacks the controllers' records; each controller's state becomes a view of the
        batch's (it advances in place, as in a one-by-one run)."""
        controllers = self.controllers
        self.structure = stack_records([c.step_structure for c in controllers])
        self.step_settings = stack_records([c.step_settings for c in controllers])
        self.states = stack_records([c.state for c in controllers])
        for k, controller in enumerate(controllers):
            controller.state = member_views(self.states, k)
        sizes = (n, m_rows, controllers[0].kinematic.size, controllers[0].dynamic.size)
        self.outputs = stack_records([StepOutputs.empty(*sizes) for _ in self.members])

    def _tick_arguments(self) -> tuple:
        """The arguments of :func:`batched_tick` after (row, j, t)."""
        return (
            self.active, self.hold.q, self.hold.v, self.task_position, self.block.followed,
            self.lower, self.upper, self.structure, self.step_settings, self.states,
            self.outputs, self.adapt, self.records, self.applied, self.bases, self.reports,
        )  # fmt: skip

    def stop(self, k: int, fault: FaultRecord) -> None:
        """Member k faults: its state and rows are kept, its plant set at rest at the origin
        with no torque."""
        self.faults[k] = fault
        self.active[k] = False
        self.counts[k] = self.recorded
        self.final_q[k] = self.hold.q[k]
        self.final_v[k] = self.hold.v[k]
        self.hold.q[k] = 0.0
        self.hold.v[k] = 0.0
        self.applied[k] = 0.0

    def control_tick(self, k: int) -> None:
        """Control tick k of every active member: the human block when due, the members whose
        reference failed at k stopped, the compiled tick, the members whose step failed
        stopped with their controller's fault, the predictor's series."""
        block, settings = self.block, self.settings
        j = k - block.first
        if j >= block.times.shape[0]:  # the next block of the open-loop reference
            total = settings.control_steps
            times = settings.tick_times(k, min(k + REFERENCE_BLOCK_TICKS, total + 1))
            block = self.block = human_block(self.members, k, times, self.t)
            self.bases.p_h[k : k + times.shape[0]] = np.swapaxes(block.truth, 0, 1)
            j = 0
        for i, (failed_tick, fault) in block.failures.items():
            if failed_tick == k and self.active[i]:
                self.stop(i, fault)
        t = self.t = float(block.times[j])
        self.plant.task_positions(self.hold.q, self.task_position)
        failed = self.tick(k, j, t, *self._tick_arguments())
        reports = self.reports
        faulted = self.active & (reports[:, 0] != STATUS_OK) if failed else ()
        for i in np.flatnonzero(faulted).tolist():
            report = StepReport(int(reports[i, 0]), int(reports[i, 1]), *reports[i, 2:])
            try:
                self.controllers[i].raise_step_fault(t, report, member_views(self.outputs, i))
                raise RuntimeFault(f"controller step status {report.status} at t = {t:.4f} s")
            except RuntimeFault as exc:
                self.stop(i, fault_record(exc, t))
        predictive = self.predictive
        if predictive.size:  # what the one-by-one tick records after its compiled call
            arrays = self.arrays
            arrays["p_pred"][k, predictive] = block.followed.position[predictive, j]
            arrays["p_hT"][k, predictive] = block.delayed[predictive, j]
            arrays["e_pT"][k, predictive] = (
                block.delayed[predictive, j] - self.task_position[predictive]
            )
        self.recorded = k + 1

    def plant_interval(self) -> None:
        """The plants over one control period under the applied torques; a member whose state
        became non-finite stops (a stopped member is at rest: finite)."""
        if not self.hold(self.applied):
            for i in np.flatnonzero(~self.hold.finite).tolist():
                self.stop(i, fault_record(non_finite_state(self.t), self.t))

    def results(self, wall_s: float) -> list[SimulationResult]:
        """Each member's result (the still active ones end now); ``wall_s`` is shared."""
        for i in np.flatnonzero(self.active):
            self.counts[i] = self.recorded
            self.final_q[i] = self.hold.q[i]
            self.final_v[i] = self.hold.v[i]
        share = wall_s / len(self.members)
        return [
            SimulationResult(
                {name: array[: self.counts[i], i].copy() for name, array in self.arrays.items()},
                self.faults[i] is None,
                self.faults[i],
                share,
                PlantState(self.final_q[i].copy(), self.final_v[i].copy()),
            )
            for i in range(len(self.members))
        ]


def run_batched_closed_loop(
    members: Sequence[BatchMember],
    settings: SimulationConfig,
    threads: int = 1,
    progress: Callable[[int, int], None] | None = None,
) -> list[SimulationResult]:
    """Runs the members' closed loops in lockstep (see the module docstring).

    Args:
        members: The runs (:func:`check_batch`); their controllers' states become views of the
            batch's and advance in place, as in one-by-one runs.
        settings: The common time base (rk4).
        threads: Threads of ``pinocchio.abaInParallel``.
        progress: Optional callback(step, total) called every control step.

    Returns:
        One result per member, in order, as its one-by-one run's.

    Raises:
        InputError: The members cannot share a batch.
    """
    check_batch(members, settings)
    start = time.perf_counter()
    run = _LockstepRun(members, settings, threads)
    total = settings.control_steps
    numba_threads = numba.get_num_threads()
    most = vars(numba_config)["NUMBA_NUM_THREADS"]  # set from the environment at import
    numba.set_num_threads(max(1, min(threads, most)))

    try:
        for k in range(total + 1):
            run.control_tick(k)
            if progress is not None:
                progress(k, total)
            if k == total:
                break
            run.plant_interval()
    except (Exception, KeyboardInterrupt) as exc:
        for i in np.flatnonzero(run.active).tolist():
            run.stop(i, fault_record(exc, run.t))
    finally:
        numba.set_num_threads(numba_threads)
    return run.results(time.perf_counter() - start)
