"""Fault injection: one test per fault of issue 4, through the channel, gate and supervisor.

Every run is the tuned planar paper scenario (or the UR5) on a short horizon through
``load_experiment`` + ``build_control_loop`` + ``run_closed_loop``: the supervised loop with a
simulated channel. Besides what each test asserts about its fault, :func:`assert_guarded`
checks the invariants that must hold in *every* run: the torque is finite, inside the torque
limits and the rate limit, the plant state stays finite, the timestamps the controller used
never decrease, the estimates do not move on any step that did not adapt (holding, stopped,
saturated), and the counters agree with the recorded modes.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pytest

from safesync.assembly.assembly import assemble, build_control_loop
from safesync.exceptions import BarrierViolation
from safesync.experiment.runner import run_experiment
from safesync.human.messages import HumanMessage
from safesync.safety.supervisor import Mode
from safesync.settings import ExperimentConfig, load_experiment
from safesync.simulation.closed_loop import SimulationResult, run_closed_loop
from safesync.simulation.control_loops import ControlLoop, LoopStep
from safesync.simulation.supervised_loop import SupervisedLoop

ROOT = Path(__file__).resolve().parents[1]
TUNED = ROOT / "configs" / "paper_planar2dof_tuned.yaml"
UR5 = ROOT / "configs" / "ur5_3dof.yaml"
T = 0.45  # delay.T of the tuned config [s]
DT = 0.01  # control period [s]
MAX_HOLD = 20
PLANAR_TRUTH = np.array([0.85, 1.3])  # the paper's link lengths (zeta_j)


class Run(NamedTuple):
    cfg: ExperimentConfig
    parts: object
    loop: SupervisedLoop
    result: SimulationResult

    @property
    def s(self) -> dict[str, np.ndarray]:
        return self.result.series

    @property
    def report(self) -> dict:
        return self.loop.report()

    @property
    def counters(self) -> dict[str, int]:
        return self.loop.supervisor.counters.as_dict()

    @property
    def faults(self) -> list:
        return self.loop.supervisor.faults


def build(overrides=(), config=TUNED, duration=5.0):
    cfg = load_experiment(
        config, [f"simulation.duration={duration}", f"safety.max_hold={MAX_HOLD}", *overrides]
    )
    parts = assemble(cfg)
    loop = build_control_loop(cfg, parts)
    assert isinstance(loop, SupervisedLoop)
    return cfg, parts, loop


def simulate(cfg, parts, loop) -> Run:
    result = run_closed_loop(
        parts.robot.plant, loop, parts.human, parts.initial_state, parts.simulation
    )
    assert result.completed and result.fault is None, result.fault  # a stop never ends the run
    run = Run(cfg, parts, loop, result)
    assert_guarded(run)
    return run


@functools.cache
def supervised(*overrides: str, config: Path = TUNED, duration: float = 5.0) -> Run:
    """A supervised run (cached: results are read-only)."""
    return simulate(*build(overrides, config, duration))


def assert_guarded(run: Run) -> None:
    s = run.s
    supervisor = run.loop.supervisor
    limits = supervisor.guard.limits
    tau = s["tau"]
    assert (
        np.all(np.isfinite(tau)) and np.all(np.isfinite(s["q"])) and np.all(np.isfinite(s["qdot"]))
    )
    assert np.all(np.abs(tau) <= limits), np.max(np.abs(tau), axis=0)
    rate = supervisor.guard.rate_limit
    if rate is not None:
        assert np.all(np.abs(np.diff(tau, axis=0)) <= rate * DT * (1 + 1e-12) + 1e-12)
    used = s["used_stamp"][np.isfinite(s["used_stamp"])]
    assert np.all(np.diff(used) >= 0), "a sample older than one already used was used"
    frozen = np.flatnonzero(s["adapted"][:-1] == 0)
    for name in ("zeta_j", "zeta_y"):
        np.testing.assert_array_equal(s[name][frozen + 1], s[name][frozen], err_msg=name)
    mode = s["mode"]
    c = run.counters
    assert c["running_steps"] == np.sum(mode == Mode.RUNNING)
    assert c["holding_steps"] == np.sum(mode == Mode.HOLDING)
    assert c["stopped_steps"] == np.sum(mode == Mode.STOPPED)
    assert c["stops"] == len(run.faults)
    assert c["steps"] == len(mode)
    assert np.all(s["adapted"][mode != Mode.RUNNING] == 0)  # frozen while holding or stopped
    # the BLF was evaluated only strictly inside its domain, above the stop margin
    ran = np.isfinite(s["barrier_margin"])
    assert np.all(s["barrier_margin"][ran] >= supervisor.settings.barrier_margin_stop)
    assert np.all(np.isfinite(s["barrier_value"][ran]))


def runs_of(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, length) of each maximal run of True in ``mask``."""
    edges = np.diff(np.concatenate(([0], mask.astype(int), [0])))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return list(zip(starts.tolist(), (ends - starts).tolist(), strict=True))


def first_stop(run: Run) -> int:
    return int(np.flatnonzero(run.s["mode"] == Mode.STOPPED)[0])


def delayed_truth(run: Run, delay: float) -> np.ndarray:
    return np.array([run.parts.human.sample(float(t) - delay).position for t in run.s["t"]])


def assert_stop_after_exactly_max_hold(run: Run) -> int:
    """The stop began on the period after max_hold consecutive holding periods."""
    k = first_stop(run)
    mode = run.s["mode"]
    assert np.all(mode[k - MAX_HOLD : k] == Mode.HOLDING)
    assert mode[k - MAX_HOLD - 1] == Mode.RUNNING
    assert run.faults[0].kind == "SampleTimeout"
    assert run.faults[0].time_s == pytest.approx(run.s["t"][k])
    return k


# --------------------------------------------------------------------------- (a) constant delay


def test_a_constant_delay_runs_like_the_paper():
    run = supervised("channel.delay_s=0.45")
    s, c = run.s, run.counters
    assert not run.faults and np.all(s["mode"] == Mode.RUNNING)
    assert c["holding_steps"] == 0 and c["accepted"] == run.loop.channel.sent
    after = s["t"] >= T
    # the reference is exactly p_h(t - T) once data arrives; before, the start pose at rest
    np.testing.assert_allclose(s["p_hT"][after], delayed_truth(run, T)[after], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(s["p_hT"][~after], np.broadcast_to(s["p"][0], (45, 2)))
    assert c["startup_steps"] == 45
    assert np.all(np.max(np.abs(s["e_p"]), axis=0) < np.array(run.cfg.bounds.k_m))
    np.testing.assert_allclose(s["zeta_j"][-1], PLANAR_TRUTH, rtol=0.02)


# --------------------------------------------------------------------------- (b) jitter


@pytest.mark.parametrize(
    "jitter",
    [
        ("channel.jitter=uniform", "channel.jitter_high_s=0.05"),
        ("channel.jitter=gamma", "channel.jitter_shape=2", "channel.jitter_scale_s=0.005"),
    ],
    ids=["uniform", "shifted_gamma"],
)
def test_b_jitter_is_bridged_when_the_delay_covers_it_and_stops_when_it_does_not(jitter):
    # T = 0.45 s covers a true delay of 0.40 s plus up to 50 ms of jitter: data is always fresh
    covered = supervised(*jitter, "channel.delay_s=0.40")
    assert not covered.faults
    assert covered.counters["holding_steps"] <= 2  # the Gamma tail beyond 50 ms: p ~ 5e-4
    assert covered.counters["rejected_stale"] > 50  # jitter reorders messages; never used
    np.testing.assert_allclose(covered.s["zeta_j"][-1], PLANAR_TRUTH, rtol=0.02)
    # T = true delay: the sample for t - T is (almost) always still in flight -> not fresh
    late = supervised(*jitter, "channel.delay_s=0.45")
    assert_stop_after_exactly_max_hold(late)
    k = first_stop(late)
    assert np.all(np.abs(late.s["qdot"][k]) < 2.0)  # a clean stop from a slow arm


# --------------------------------------------------------------------------- (c) Bernoulli loss


def test_c_bernoulli_loss_is_held_one_period_per_lost_sample():
    run = supervised("channel.loss=bernoulli", "channel.loss_probability=0.3")
    c = run.counters
    lost = run.loop.channel.lost
    assert lost > 100 and not run.faults
    assert c["holding_steps"] == lost  # sensor rate = control rate: one hold per lost sample
    assert 1 < c["max_consecutive_holds"] <= MAX_HOLD
    assert c["accepted"] == run.loop.channel.sent - lost
    # estimates frozen on the holds, and still learned
    np.testing.assert_allclose(run.s["zeta_j"][-1], PLANAR_TRUTH, rtol=0.02)


# --------------------------------------------------------------------------- (d) Gilbert-Elliott


def test_d_gilbert_elliott_bursts_are_bridged_up_to_max_hold_then_stop():
    run = supervised(
        "channel.loss=gilbert_elliott",
        "channel.ge_p_good_to_bad=0.02",
        "channel.ge_p_bad_to_good=0.1",  # mean burst 10 samples
        "channel.seed=1",
        duration=10.0,
    )
    mode = run.s["mode"]
    k = assert_stop_after_exactly_max_hold(run)
    bursts = runs_of(mode[:k] == Mode.HOLDING)
    bridged = [length for start, length in bursts if start + length < k - MAX_HOLD]
    assert len(bridged) >= 2 and max(bridged) > MAX_HOLD // 2  # shorter bursts: bridged
    assert all(length <= MAX_HOLD for _, length in bursts)
    assert run.loop.channel.lost > 100
    assert np.all(mode[k:] == Mode.STOPPED)  # data comes back, but nobody re-armed


# --------------------------------------------------------------------------- (e) duplication


def test_e_duplicates_are_rejected_and_change_nothing():
    plain = supervised("channel.delay_s=0.45")
    doubled = supervised("channel.duplicate_probability=0.5")
    assert doubled.loop.channel.duplicated > 150
    assert doubled.counters["rejected_stale"] == doubled.loop.channel.duplicated
    np.testing.assert_array_equal(doubled.s["q"], plain.s["q"])  # bit for bit the same run
    np.testing.assert_array_equal(doubled.s["tau"], plain.s["tau"])


# --------------------------------------------------------------------------- (f) reordering


def test_f_reordered_samples_are_never_used_after_newer_ones():
    run = supervised("channel.reorder_probability=0.2", "channel.reorder_extra_delay_s=0.035")
    c, reordered = run.counters, run.loop.channel.reordered
    assert reordered > 50 and not run.faults
    # a message held back 3.5 periods is overtaken (unless its successors were held back too)
    assert 0.9 * reordered <= c["rejected_stale"] <= reordered
    assert 0 < c["holding_steps"] <= reordered
    # monotone stamps: checked by assert_guarded; here the reference is the true delayed
    # human whenever fresh (the stale messages never entered it)
    s = run.s
    fresh = (s["mode"] == Mode.RUNNING) & (s["t"] >= T)
    np.testing.assert_allclose(s["p_hT"][fresh], delayed_truth(run, T)[fresh], atol=1e-12)


# --------------------------------------------------------------------------- (g) noise


def test_g_position_noise_passes_through_unamplified_with_sent_derivatives():
    sigma = 0.002
    clean = supervised("channel.delay_s=0.45")
    noisy = supervised(f"channel.noise_std_m={sigma}")
    assert not noisy.faults
    s = noisy.s
    after = s["t"] >= T
    deviation = s["p_hT"][after] - delayed_truth(noisy, T)[after]
    assert np.std(deviation) == pytest.approx(sigma, rel=0.15)
    rms = lambda run: float(np.sqrt(np.mean(np.sum(run.s["e_pT"] ** 2, axis=1))))  # noqa: E731
    assert rms(noisy) == pytest.approx(rms(clean), rel=0.05)
    # Positions only: the gate differentiates the noise twice (about 2 sigma / dt^2 = 40 m/s^2
    # of acceleration noise); the supervisor keeps it safe (assert_guarded) and stops typed.
    positions_only = supervised(f"channel.noise_std_m={sigma}", "channel.include_derivatives=false")
    # The noise-driven motion ends on the predicted barrier margin or, first, on a joint speed
    # predicted near its velocity limit (joint1 at 7.7 rad/s, accelerating, limit 10 rad/s).
    assert all(
        f.kind in ("BarrierMarginFault", "JointSpeedFault") for f in positions_only.faults
    )


# --------------------------------------------------------------------------- (h) wrong delay


def test_h_configured_delay_differs_from_the_true_delay():
    # true 0.35 s < T: data is early, always fresh, the reference is p_h(t - T) exactly
    early = supervised("channel.delay_s=0.35")
    assert not early.faults and early.counters["holding_steps"] == 0
    s = early.s
    after = s["t"] >= T
    np.testing.assert_allclose(s["p_hT"][after], delayed_truth(early, T)[after], atol=1e-12)
    # true 0.55 s > T: the sample for t - T never arrived in time -> hold, then stop
    late = supervised("channel.delay_s=0.55")
    k = assert_stop_after_exactly_max_hold(late)
    assert late.s["t"][k] == pytest.approx(0.55 + MAX_HOLD * DT)


# --------------------------------------------------------------------------- (i) slow sensor


def test_i_sensor_slower_than_the_control_rate():
    # 20 Hz samples, 100 Hz control, T = true delay: fresh on arrival ticks, held 4 of 5
    slow = supervised("channel.sensor_rate_hz=20")
    c = slow.counters
    assert not slow.faults and c["max_consecutive_holds"] == 4
    after = slow.s["t"] >= T + 0.05
    assert np.mean(slow.s["mode"][after] == Mode.HOLDING) == pytest.approx(0.8, abs=0.01)
    # T = true delay + one sample period: t - T is always bracketed, interpolated, fresh
    bracketed = supervised("channel.sensor_rate_hz=20", "channel.delay_s=0.40")
    assert not bracketed.faults and bracketed.counters["holding_steps"] == 0
    s = bracketed.s
    after = s["t"] >= T
    error = np.abs(s["p_hT"][after] - delayed_truth(bracketed, T)[after])
    assert np.max(error) < 1e-5  # cubic Hermite between 50 ms samples
    np.testing.assert_allclose(s["zeta_j"][-1], PLANAR_TRUTH, rtol=0.02)


# --------------------------------------------------------------------------- (j) NaN / inf


def test_j_non_finite_samples_are_rejected_and_counted():
    run = supervised("channel.corrupt_probability=0.2")
    c, corrupted = run.counters, run.loop.channel.corrupted
    assert corrupted > 50 and not run.faults
    assert c["rejected_non_finite"] == corrupted
    assert c["holding_steps"] == corrupted  # each one is a missing sample, bridged
    assert np.all(np.isfinite(run.s["p_hT"])) and np.all(np.isfinite(run.s["e_pT"]))


# --------------------------------------------------------------------------- (k) wrong shape


class Mangling:
    """Wraps a channel; every 7th message arrives malformed in one of four ways."""

    def __init__(self, channel) -> None:
        self.channel = channel
        self.count = 0
        self.mangled = 0

    def deliveries(self, t_from: float, t_to: float) -> list:
        out = []
        for message in self.channel.deliveries(t_from, t_to):
            self.count += 1
            if self.count % 7 == 0:
                self.mangled += 1
                kind = (self.count // 7) % 4
                if kind == 0:
                    message = message._replace(position=np.append(message.position, 0.0))
                elif kind == 1:
                    message = message._replace(position="0.5, 0.2")
                elif kind == 2:
                    message = message._replace(velocity=np.zeros((2, 2)))
                else:
                    message = ("not", "a", "message")
            out.append(message)
        return out


def test_k_wrong_shape_samples_are_rejected_and_counted():
    cfg, parts, loop = build(("channel.delay_s=0.45",))
    loop.channel = Mangling(loop.channel)
    run = simulate(cfg, parts, loop)
    c = run.counters
    assert loop.channel.mangled > 50 and not run.faults
    assert c["rejected_shape"] == loop.channel.mangled
    assert c["holding_steps"] == loop.channel.mangled


# --------------------------------------------------------------------------- (l) long outage


def test_l_outage_longer_than_max_hold_is_a_controlled_stop():
    run = supervised("channel.outage_start_s=2.0", "channel.outage_end_s=3.0")
    s, c = run.s, run.counters
    k = assert_stop_after_exactly_max_hold(run)
    assert s["t"][k] <= 2.0 + (MAX_HOLD + 1) * DT + 1e-9  # within max_hold periods of the outage
    assert c["stops"] == 1 and c["holding_steps"] == MAX_HOLD and c["rearms"] == 0
    # frozen from the first hold on
    hold = k - MAX_HOLD
    for name in ("zeta_j", "zeta_y"):
        np.testing.assert_array_equal(
            s[name][hold + 1 :], np.broadcast_to(s[name][hold + 1], s[name][hold + 1 :].shape)
        )
    # the arm is held where the stop began, with bounded torque, and settles
    q_stop = run.loop.supervisor.q_stop
    np.testing.assert_array_equal(q_stop, s["q"][k])
    assert np.max(np.abs(s["q"][k:] - q_stop)) < 0.02
    assert np.all(np.abs(s["qdot"][-1]) < 1e-3)
    assert np.all(np.abs(s["tau"][k:]) <= run.loop.supervisor.guard.limits)
    # data is back from t = 3.0 s, but a stop is never left without an explicit re-arm
    assert np.all(s["mode"][k:] == Mode.STOPPED)
    assert run.faults[0].time_s == pytest.approx(2.0 + MAX_HOLD * DT)


# --------------------------------------------------------------------------- (m) stale age


def test_m_sample_age_beyond_max_age_is_a_fault():
    max_age = T + 0.1
    run = supervised(
        "channel.outage_start_s=2.0",
        "channel.outage_end_s=3.0",
        "safety.max_hold=1000",  # overrides MAX_HOLD: only the age can stop this run
        f"safety.max_age_s={max_age}",
        "safety.extrapolate=true",
    )
    s = run.s
    k = first_stop(run)
    assert run.faults[0].kind == "StaleSample" and len(run.faults) == 1
    assert s["sample_age"][k] > max_age >= s["sample_age"][k - 1]
    assert s["t"][k] == pytest.approx(1.54 + max_age + DT)  # newest stamp 1.54 s (at 1.99 s)
    assert np.all(s["mode"][k - 10 : k] == Mode.HOLDING)  # extrapolated until then


# --------------------------------------------------------------------------- (n) non-finite q


class CorruptState(ControlLoop):
    """Delegates to a loop but hands it a NaN joint angle at one tick."""

    def __init__(self, loop: ControlLoop, at: float) -> None:
        self.loop, self.at = loop, at

    @property
    def series(self):
        return self.loop.series

    def step(self, t, q, qdot, position) -> LoopStep:
        if abs(t - self.at) < 1e-9:
            q = q.copy()
            q[1] = np.nan
            position = np.full_like(position, np.nan)
        return self.loop.step(t, q, qdot, position)


def test_n_non_finite_joint_state_is_a_fault_and_a_stop():
    cfg, parts, loop = build(("channel.delay_s=0.45",))
    result = run_closed_loop(
        parts.robot.plant,
        CorruptState(loop, 2.0),
        parts.human,
        parts.initial_state,
        parts.simulation,
    )
    run = Run(cfg, parts, loop, result)
    assert_guarded(run)
    s = run.s
    k = first_stop(run)
    assert s["t"][k] == pytest.approx(2.0)
    assert run.faults[0].kind == "NonFiniteState" and len(run.faults) == 1
    np.testing.assert_array_equal(s["tau"][k], s["tau"][k - 1])  # the guard held its torque
    np.testing.assert_array_equal(loop.supervisor.q_stop, s["q"][k - 1])  # last finite q
    assert np.all(s["mode"][k:] == Mode.STOPPED)
    assert np.max(np.abs(s["q"][k:] - s["q"][k - 1])) < 0.02


# --------------------------------------------------------------------------- (o) barrier


def test_o_approaching_the_barrier_is_a_typed_fault_and_a_stop(monkeypatch):
    # tight bounds: the error heads for them in the first second
    run = supervised("bounds.human=null", "bounds.robot=null", "bounds.k_m=[0.1, 0.1]")
    fault = run.faults[0]
    assert fault.kind == "BarrierMarginFault" and len(run.faults) == 1
    from safesync.safety.supervisor import BarrierMarginFault

    assert issubclass(BarrierMarginFault, BarrierViolation)
    s = run.s
    k = first_stop(run)
    margin = 1 - np.abs(s["e_pT"][:k]) / 0.1
    assert np.min(margin) >= 0.02  # the stop came before the bound (and before the margin)
    assert np.all(s["mode"][k:] == Mode.STOPPED)
    # A BarrierViolation raised by the controller itself is caught the same way.
    cfg, parts, loop = build(("channel.delay_s=0.45",))
    controller = loop.supervisor.controller
    # the supervisor computes (into its own buffer), guards, then commits
    real_compute_into = controller.compute_into

    def compute_into(measurement, buffer):
        if measurement.time >= 1.0:
            raise BarrierViolation("barrier violated (injected)")
        return real_compute_into(measurement, buffer)

    monkeypatch.setattr(controller, "compute_into", compute_into)
    # the compiled steady tick calls the compiled step itself, not compute_into: from t = 1 s
    # that step refuses every measurement (a last step at t = inf), so the steady tick leaves
    # the tick to the Python path, where the injected fault is raised
    steady = loop.supervisor.steady
    real_run = steady.run

    def run(time, *args):
        if time >= 1.0:
            controller.state.last_time[0] = math.inf
        return real_run(time, *args)

    monkeypatch.setattr(steady, "run", run)
    injected = simulate(cfg, parts, loop)
    assert [f.kind for f in injected.faults] == ["BarrierViolation"]
    assert injected.faults[0].time_s == pytest.approx(1.0)


# --------------------------------------------------------------------------- (p) saturation


def test_p_adaptation_is_frozen_while_the_torque_saturates():
    limit = 5.0
    run = supervised(f"safety.torque_limits={limit}")
    s, c = run.s, run.counters
    assert not run.faults
    saturated = np.flatnonzero((s["saturated"] > 0) & (s["mode"] == Mode.RUNNING))
    assert saturated.size > 10 and c["saturated_steps"] == saturated.size
    assert np.all(np.abs(s["tau"]) <= limit)
    assert np.any(np.abs(s["tau_unguarded"]) > limit)
    assert np.all(s["adapted"][saturated] == 0)
    assert c["frozen_adaptive_steps"] == saturated.size
    for name in ("zeta_j", "zeta_y"):
        np.testing.assert_array_equal(s[name][saturated + 1], s[name][saturated])
    np.testing.assert_allclose(s["zeta_j"][-1], PLANAR_TRUTH, rtol=0.02)


# --------------------------------------------------------------------------- (q) rate limit


def test_q_the_torque_rate_limit_is_respected():
    rate = 100.0
    run = supervised(f"safety.torque_rate_limit={rate}")
    steps = np.abs(np.diff(run.s["tau"], axis=0))
    assert np.max(steps) <= rate * DT + 1e-12
    assert run.counters["rate_limited_steps"] > 5
    assert np.max(np.abs(np.diff(run.s["tau_unguarded"], axis=0))) > rate * DT
    # the default 1000 N m/s holds through a stop too (UR5, an outage)
    ur5 = supervised("channel.outage_start_s=2.0", "channel.outage_end_s=9.0", config=UR5)
    assert ur5.faults and np.max(np.abs(np.diff(ur5.s["tau"], axis=0))) <= 1000.0 * DT + 1e-9


# --------------------------------------------------------------------------- (r) re-arm


def test_r_rearm_needs_an_explicit_rearm_and_fresh_data_without_lunge_or_replay():
    run = supervised(
        "channel.outage_start_s=2.0",
        "channel.outage_end_s=2.5",
        "safety.rearm_at=[1.0, 3.0]",  # 1.0: running, ignored; 3.0: after the data is back
    )
    s, c = run.s, run.counters
    t, mode = s["t"], s["mode"]
    k = first_stop(run)
    assert t[k] == pytest.approx(2.2) and c["rearms"] == 1 and len(run.faults) == 1
    # data is back at 2.5 s: still stopped until the re-arm, and after it until fresh data
    # stamped after the re-arm arrives (stamp 3.01 s at 3.46 s): nothing queued is replayed
    resume = int(np.flatnonzero((t > 3.0) & (mode == Mode.RUNNING))[0])
    assert np.all(mode[k:resume] == Mode.STOPPED)
    assert t[resume] == pytest.approx(3.0 + DT + T)
    assert s["used_stamp"][resume] == pytest.approx(3.01)
    stale = s["count_rejected_stale"]
    assert stale[resume] - stale[resume - 50] == pytest.approx(45, abs=1)  # in flight at re-arm
    # no lunge: the first running torque is within one rate step of the hold torque
    jump = np.abs(s["tau"][resume] - s["tau"][resume - 1])
    assert np.all(jump <= 1000.0 * DT + 1e-12)
    assert np.all(np.abs(s["tau_unguarded"][resume]) < 5.0)
    assert np.all(mode[resume:] == Mode.RUNNING)
    np.testing.assert_allclose(s["zeta_j"][-1], PLANAR_TRUTH, rtol=0.02)
    # a re-arm during the outage waits max_age_s for fresh data, then stops again
    again = supervised(
        "channel.outage_start_s=2.0", "channel.outage_end_s=4.0", "safety.rearm_at=[2.3]"
    )
    assert [f.kind for f in again.faults] == ["SampleTimeout", "SampleTimeout"]
    assert again.faults[1].time_s == pytest.approx(2.3 + T + 0.2, abs=DT)
    assert np.all(again.s["mode"][first_stop(again) :] == Mode.STOPPED)


# --------------------------------------------------------------------------- the runner


def test_a_supervised_run_that_faults_writes_its_series_and_names_the_fault(tmp_path):
    import json

    cfg = load_experiment(
        TUNED,
        ["simulation.duration=4", "channel.outage_start_s=2.0", "channel.outage_end_s=9.0"],
    )
    outcome = run_experiment(cfg, tmp_path / "run", plots=False)
    summary = json.loads((outcome.folder / "summary.json").read_text())
    assert summary["completed"] is False and summary["reached_duration"] is True
    assert summary["fault"]["kind"] == "SampleTimeout"
    assert summary["fault"]["time_s"] == pytest.approx(2.2)
    assert [f["kind"] for f in summary["faults"]] == ["SampleTimeout"]
    assert summary["final_mode"] == "stopped"
    fractions = summary["mode_fractions"]
    assert sum(fractions.values()) == pytest.approx(1.0)
    assert fractions["holding"] == pytest.approx(20 / 401)
    assert summary["counters"]["stops"] == 1 and summary["channel"]["outage_dropped"] > 0
    series = np.load(outcome.folder / "timeseries.npz")
    assert series["t"].shape == (401,) and series["mode"][-1] == Mode.STOPPED
    assert {"mode", "tau_unguarded", "sample_age", "count_stops"} <= set(series.files)
    header = (outcome.folder / "timeseries.csv").read_text().splitlines()[0]
    assert "mode" in header.split(",")
    # the same seed gives the same run, bit for bit
    again = run_experiment(cfg, tmp_path / "again", plots=False)
    np.testing.assert_array_equal(again.result.series["q"], outcome.result.series["q"])


def test_a_config_without_channel_or_safety_keeps_the_ideal_loop():
    from safesync.simulation.control_loops import IdealDelayLoop

    cfg = load_experiment(TUNED, ["simulation.duration=1"])
    assert not cfg.supervised
    assert isinstance(build_control_loop(cfg, assemble(cfg)), IdealDelayLoop)


def test_message_type_is_the_helpers_namedtuple():
    assert HumanMessage(0.0, np.zeros(2)).velocity is None


def test_an_interrupted_supervised_run_still_writes_its_series_and_summary(tmp_path):
    import json

    def progress(step: int, total: int) -> None:
        if step == 150:
            raise KeyboardInterrupt

    cfg = load_experiment(
        TUNED, ["simulation.duration=4", "channel.loss=bernoulli", "channel.loss_probability=0.2"]
    )
    outcome = run_experiment(cfg, tmp_path / "interrupted", progress=progress, plots=False)
    summary = json.loads((outcome.folder / "summary.json").read_text())
    assert summary["completed"] is False and summary["reached_duration"] is False
    assert summary["fault"]["kind"] == "interrupted" and summary["faults"] == []
    assert summary["counters"]["steps"] == 151
    series = np.load(outcome.folder / "timeseries.npz")
    assert series["t"].shape == (151,) and np.all(np.isfinite(series["tau"]))
