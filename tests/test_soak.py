"""Soak: 10^6 supervised control steps with faults injected, no memory growth, no NaN.

Marked slow (excluded by default; run with ``pytest -m slow tests/test_soak.py -s``). The
channel (jitter, Bernoulli loss, duplicates, reordering, noise, NaN/inf samples), periodic
outages, malformed messages and a non-finite joint state now and then drive the sample gate and
the supervisor of the tuned planar scenario; the plant is the true planar arm, integrated with
one RK4 step per control period (a cheap stand-in for the 1 kHz simulator). A stopped
supervisor is re-armed 2 s or more after each stop, once the human is back within a quarter of
the bounds of the held arm (an operator who waits for the human to come back; after 20 s the
operator re-arms anyway), so every path (run, hold, stop, re-arm, resume) is exercised hundreds
of times.

Memory: the resident set size, the number of live Python objects (``gc.get_objects``) and the
number of memory blocks held by Python's allocator (``sys.getallocatedblocks``, a cheap stand-in
for tracemalloc, which would slow the loop fivefold) are compared between the end of the first
10 % of the steps and the end. The only data that legitimately grows is the supervisor's list
of fault records (one per stop), which is allowed for.
"""

from __future__ import annotations

import gc
import math
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from safesync.assembly.assembly import assemble
from safesync.human.channel import SimulatedChannel
from safesync.safety.sample_gate import SampleGate
from safesync.safety.supervisor import Mode, SafetySupervisor
from safesync.settings import ChannelConfig, SafetyConfig, load_experiment
from safesync.simulation.integrators import PlantState, rk4_hold

ROOT = Path(__file__).resolve().parents[1]
TUNED = ROOT / "configs" / "paper_planar2dof_tuned.yaml"
STEPS = 1_000_000
DT = 0.01
OUTAGE_PERIOD_S = 50.0  # an outage of OUTAGE_S every OUTAGE_PERIOD_S
OUTAGE_S = 1.0
NAN_STATE_PERIOD = 20_000  # one tick with a NaN joint angle every 200 s
REARM_AFTER_S = 2.0
GIVE_UP_S = 20.0


def rss_bytes() -> int:
    with open("/proc/self/status") as handle:
        for line in handle:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    return 0


def soak(steps: int = STEPS) -> dict[str, float]:
    cfg = load_experiment(TUNED, ["simulation.duration=1"])
    parts = assemble(cfg)
    plant = parts.robot.plant
    delay = cfg.delay.T
    channel = SimulatedChannel(
        parts.human,
        ChannelConfig(
            sensor_rate_hz=100.0,
            delay_s=delay - 0.03,
            jitter="uniform",
            jitter_high_s=0.03,
            loss="bernoulli",
            loss_probability=0.05,
            duplicate_probability=0.05,
            reorder_probability=0.02,
            reorder_extra_delay_s=0.02,
            noise_std_m=0.0005,
            corrupt_probability=0.01,
        ),
        seed=11,
    )
    settings = SafetyConfig()
    gate = SampleGate(2, delay, settings.resolved_max_age_s(delay), capacity_s=2.0)
    supervisor = SafetySupervisor(
        parts.controller, gate, settings, np.array(plant.model.effortLimit)
    )
    state = PlantState(parts.initial_state.q.copy(), parts.initial_state.v.copy())
    limits = supervisor.guard.limits
    bounds = supervisor.bounds
    rate_step = supervisor.guard.rate_limit * DT
    previous = np.zeros(2)
    mangled = 0
    stopped_since = None
    checkpoints: dict[str, float] = {}
    nan_torques = 0
    t_prev = -DT
    start = time.perf_counter()
    for k in range(steps):
        t = k / 100.0
        messages = channel.deliveries(t_prev, t)
        t_prev = t
        if (t % OUTAGE_PERIOD_S) < OUTAGE_S and t > OUTAGE_S:
            messages = []
        if messages and k % 997 == 0:  # a malformed message now and then
            messages[0] = messages[0]._replace(position=np.zeros(3))
            mangled += 1
        q, v = state.q, state.v
        if k % NAN_STATE_PERIOD == NAN_STATE_PERIOD // 2:
            q = q.copy()
            q[0] = math.nan
        if supervisor.mode == Mode.STOPPED and not supervisor.armed:
            if stopped_since is None:
                stopped_since = t
            elif t - stopped_since >= REARM_AFTER_S and np.isfinite(q).all():
                # the operator re-arms once the human is back near the held arm (or tries
                # anyway after a long wait)
                gap = parts.human.sample(t - delay).position - plant.task_position(q)
                if np.all(np.abs(gap) < 0.25 * bounds) or t - stopped_since > GIVE_UP_S:
                    supervisor.rearm(t)
                    stopped_since = None
        out = supervisor.step(t, q, v, plant.task_position(q), messages)
        torque = out.torque
        if not (np.isfinite(torque).all() and (np.abs(torque) <= limits).all()):
            nan_torques += 1
        assert (np.abs(torque - previous) <= rate_step * (1 + 1e-12) + 1e-12).all()
        previous = torque
        state = rk4_hold(plant, state, torque, DT, 1)
        if not (np.isfinite(state.q).all() and np.isfinite(state.v).all()):
            raise AssertionError(f"non-finite plant state at t = {t}")
        if k + 1 in (steps // 10, steps):
            gc.collect()
            label = "first" if k + 1 == steps // 10 else "last"
            checkpoints[f"{label}_rss"] = rss_bytes()
            checkpoints[f"{label}_objects"] = len(gc.get_objects())
            checkpoints[f"{label}_blocks"] = sys.getallocatedblocks()
            checkpoints[f"{label}_faults"] = len(supervisor.faults)
            checkpoints[f"{label}_wall"] = time.perf_counter() - start
    c = supervisor.counters
    return {
        **checkpoints,
        "wall_s": time.perf_counter() - start,
        "nan_torques": nan_torques,
        "mangled": mangled,
        "steps": c.steps,
        "stops": c.stops,
        "rearms": c.rearms,
        "running": c.running_steps,
        "holding": c.holding_steps,
        "stopped": c.stopped_steps,
        "rejected_non_finite": c.rejected_non_finite,
        "rejected_shape": c.rejected_shape,
        "rejected_stale": c.rejected_stale,
        "fault_kinds": dict(Counter(f.kind for f in supervisor.faults)),
        "zeta_j": supervisor.controller.state.zeta_j.tolist(),
    }


@pytest.mark.slow
def test_soak_a_million_supervised_steps_with_faults():
    r = soak()
    print("\nsoak:", r)
    assert r["steps"] == STEPS and r["nan_torques"] == 0
    assert r["stops"] >= 100 and r["rearms"] >= 100 and r["rejected_shape"] >= r["mangled"]
    assert {"SampleTimeout", "NonFiniteState"} <= set(r["fault_kinds"])
    fault_growth = r["last_faults"] - r["first_faults"]
    # no growth beyond the fault records (a few objects each, with their message strings)
    assert r["last_blocks"] - r["first_blocks"] < 2_000 + 10 * fault_growth
    assert r["last_objects"] - r["first_objects"] < 1_000 + 10 * fault_growth
    assert r["last_rss"] - r["first_rss"] < 8 * 2**20
