"""The batched engine: runs in lockstep equal the runs made one by one (every series, summary
metric and row), a faulting run is masked at its time while the others go on, runs that cannot
batch go to the process pool, and an interrupted batched sweep resumes."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from numba import njit
from numba.core.errors import TypingError

from safesync.control.step_kernel import StepSettings
from safesync.exceptions import InputError
from safesync.experiment.runner import prepare_run
from safesync.settings import load_experiment
from safesync.simulation import batched_loop, closed_loop
from safesync.simulation.batched_loop import BatchMember, check_batch, run_batched_closed_loop
from safesync.simulation.closed_loop import run_closed_loop
from safesync.simulation.record_batches import (
    borrowed_column,
    borrowed_row,
    member_views,
    row_view,
    stack_records,
)
from safesync.sweep import SweepSpec, load_table, run_sweep
from safesync.sweep.batching import batch_capacity, batch_key
from safesync.sweep.engines import BatchedEngine, batch_chunks

ROOT = Path(__file__).resolve().parents[1]
PLANAR = ROOT / "configs" / "paper_planar2dof_tuned.yaml"
CHANNEL = ROOT / "configs" / "paper_planar2dof_tuned_channel.yaml"

#: What measures the machine (or when and where a run was made), not the run.
TIMING = {"wall_s", "realtime_factor", "run_wall_s"}

#: A delay grid, a gain grid (k_r = 40 without torque limits diverges: a non-finite state at
#: 0.14 s at T = 0; k_r = 100 leaves the bound at about 0.05 s) and seeds that perturb the
#: nominal model the controller starts from.
FIXED = ["simulation.duration=0.4", "simulation.torque_limits=none", "robot.nominal.spread=0.1"]
GRID = {"grid": {"delay.T": [0.0, 0.3], "controller.k_r": [0.1, 40.0, 100.0]}, "seeds": 2}


def _close(a, b) -> bool:
    """Equal to 1e-9 (the batch's ABA rounds differently from the one-by-one run's)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape == b.shape and np.allclose(a, b, rtol=1e-9, atol=1e-12, equal_nan=True)


def _assert_same_value(name, a, b):
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), name
        for key in a:
            _assert_same_value(f"{name}.{key}", a[key], b[key])
    elif isinstance(a, (int, float)) and not isinstance(a, bool) and a is not None:
        assert b is not None and _close(a, b), (name, a, b)
    elif isinstance(a, list) and a and all(isinstance(x, (int, float)) for x in a):
        assert _close(a, b), (name, a, b)
    else:
        assert a == b, (name, a, b)


def _summary(folder: Path) -> dict:
    summary = json.loads((folder / "summary.json").read_text())
    for name in ("provenance", *TIMING):
        summary.pop(name, None)
    return summary


def test_the_batched_engine_equals_the_serial_engine_run_by_run(tmp_path):
    spec = SweepSpec.from_file(PLANAR, FIXED, GRID)
    assert len({batch_key(p.config) for p in spec.points}) == 1  # one batch
    serial = run_sweep(spec, tmp_path / "serial", engine="serial", figures=False)
    # Three uneven batches in this process (the worker-pool path: the interruption test below).
    in_process = BatchedEngine(workers=1, batch_size=5)
    batched = run_sweep(spec, tmp_path / "batched", engine=in_process, figures=False)
    a, b = serial.table, batched.table
    assert len(a) == len(spec.points) == 12 and list(a.columns) == list(b.columns)
    assert list(a["config_hash"]) == list(b["config_hash"])
    faults = a[a["status"] == "fault"]
    assert set(faults["controller.k_r"]) == {40.0, 100.0}
    assert (faults["fault_time_s"] > 0.0).all() and (faults["fault_time_s"] < 0.4).all()
    assert (a[a["controller.k_r"] == 0.1]["status"] == "completed").all()
    for column in a.columns:
        if column in TIMING:
            continue
        x, y = a[column], b[column]
        if pd.api.types.is_numeric_dtype(x) and not pd.api.types.is_bool_dtype(x):
            assert _close(x, y), column
        else:
            assert [None if pd.isna(v) else v for v in x] == [
                None if pd.isna(v) else v for v in y
            ], column
    for key in a["config_hash"]:
        one, batch = serial.folder / "runs" / key, batched.folder / "runs" / key
        _assert_same_value("summary", _summary(one), _summary(batch))
        with np.load(one / "timeseries.npz") as x, np.load(batch / "timeseries.npz") as y:
            assert set(x.files) == set(y.files)
            for name in x.files:
                assert _close(x[name], y[name]), (key, name)
        listed = json.loads((one / "manifest.json").read_text())
        assert listed == json.loads((batch / "manifest.json").read_text())


def _prepared(overrides):
    return prepare_run(load_experiment(PLANAR, ["simulation.duration=0.3", *overrides]))


def _member(prepared, reference_key=None):
    parts = prepared.parts
    return BatchMember(
        parts.robot.plant, prepared.loop, parts.human, parts.initial_state, reference_key
    )


def test_a_batch_runs_variants_and_torque_limits_as_their_one_by_one_runs(monkeypatch):
    # Reference blocks of other sizes than the one-by-one loop's (both stateless per block).
    monkeypatch.setattr(batched_loop, "REFERENCE_BLOCK_TICKS", 7)
    monkeypatch.setattr(closed_loop, "REFERENCE_BLOCK_TICKS", 5)
    cases = [
        ["controller.variant=predictive", "delay.T=0.3"],
        ["controller.variant=known_model"],
        ["controller.k_r=40"],  # the URDF's torque limits hold it
        ["controller.variant=no_icl", "delay.T=0.1"],
    ]
    for group in (
        [c for c in cases if "predictive" in c[0]],
        [c for c in cases if "predictive" not in c[0]],
    ):
        one = []
        for overrides in group:
            prepared = _prepared(overrides)
            parts = prepared.parts
            one.append(run_closed_loop(parts.robot.plant, prepared.loop, parts.human,
                                       parts.initial_state, parts.simulation))  # fmt: skip
        members = [_member(_prepared(o)) for o in group]
        results = run_batched_closed_loop(members, _prepared(group[0]).parts.simulation)
        for a, b in zip(one, results, strict=True):
            assert a.completed and b.completed
            assert a.series.keys() == b.series.keys()
            for name in a.series:
                assert _close(a.series[name], b.series[name]), name
            assert _close(a.final_state.q, b.final_state.q)


def test_members_sharing_a_reference_equal_those_computing_their_own():
    overrides = [["controller.k_r=0.05"], ["controller.k_r=0.2"]]
    shared = run_batched_closed_loop(
        [_member(_prepared(o), "same human") for o in overrides],
        _prepared(overrides[0]).parts.simulation,
    )
    own = run_batched_closed_loop(
        [_member(_prepared(o)) for o in overrides], _prepared(overrides[0]).parts.simulation
    )
    for a, b in zip(shared, own, strict=True):
        for name in a.series:
            assert np.array_equal(a.series[name], b.series[name], equal_nan=True), name


def test_a_batch_compensates_friction_at_each_members_own_velocity():
    """controller.friction_velocity is a member's setting: with Coulomb and viscous friction on
    the planar arm, members at ``measured`` and at ``reference`` run side by side as they run
    one by one, and the two differ (the setting reaches the batch's compiled step)."""
    friction = [
        "robot.friction.viscous=[0.2, 0.1]", "robot.friction.coulomb=[0.5, 0.3]",
        "robot.nominal.spread=0.1", "initial.zeta_y=nominal", "initial.zeta_y_convention=base",
    ]  # fmt: skip (the paper's 7-parameter zeta_y has no friction column)
    group = [[*friction, f"controller.friction_velocity={v}"] for v in ("measured", "reference")]
    one = []
    for overrides in group:
        parts = _prepared(overrides).parts
        one.append(run_closed_loop(parts.robot.plant, _prepared(overrides).loop, parts.human,
                                   parts.initial_state, parts.simulation))  # fmt: skip
    results = run_batched_closed_loop(
        [_member(_prepared(o)) for o in group], _prepared(group[0]).parts.simulation
    )
    for a, b in zip(one, results, strict=True):
        assert a.completed and b.completed
        for name in a.series:
            assert _close(a.series[name], b.series[name]), name
    assert not np.allclose(one[0].series["tau"], one[1].series["tau"], rtol=1e-6)


def test_a_batch_refuses_members_of_another_plant_or_loop():
    planar = _prepared([])
    other = prepare_run(load_experiment(ROOT / "configs" / "ur5_3dof.yaml",
                                        ["simulation.duration=0.3"]))  # fmt: skip
    with pytest.raises(InputError, match="plant differs"):
        check_batch([_member(planar), _member(other)], planar.parts.simulation)
    supervised = prepare_run(load_experiment(CHANNEL, ["simulation.duration=0.3"]))
    with pytest.raises(InputError, match="ideal delay loop"):
        check_batch([_member(planar), _member(supervised)], planar.parts.simulation)


def test_stacked_records_keep_types_and_members_view_the_batch():
    settings = [_prepared([f"controller.k_r={k}"]).loop.controller.step_settings
                for k in (0.1, 0.2)]  # fmt: skip
    batch = stack_records(settings)
    assert isinstance(batch, StepSettings)
    # k_r is the per-joint diagonal (n,): K of them stack to (K, n); a scalar field to (K,)
    assert batch.k_r.dtype == np.float64 and batch.k_r.tolist() == [[0.1, 0.1], [0.2, 0.2]]
    assert batch.k1.dtype == np.float64 and batch.k1.shape == (2,)
    assert batch.damped.dtype == np.bool_ and batch.window_steps.dtype == np.int64
    assert batch.bounds.shape == (2, 2) and batch.bounds.flags.c_contiguous
    view = member_views(batch, 1)
    view.bounds[0] = 7.0
    assert batch.bounds[1, 0] == 7.0
    with pytest.raises(InputError, match="different shapes"):
        stack_records([settings[0], settings[0]._replace(bounds=np.ones(3))])
    with pytest.raises(InputError, match="zero records"):
        stack_records([])


@njit
def _borrowed_rows_written(batch, k):
    view = _settings_row(batch, k)
    view.bounds[1] = -view.bounds[0]
    row = borrowed_row(batch.bounds, k)
    return view.k_r[1], view.window_steps, row[0], row.shape[0], row.flags.c_contiguous


_settings_row = row_view(StepSettings)


def test_borrowed_rows_read_and_write_the_members_rows_and_leave_the_batch_alive():
    settings = [_prepared([f"controller.k_r={k}"]).loop.controller.step_settings
                for k in (0.1, 0.2, 0.3)]  # fmt: skip
    batch = stack_records(settings)
    _borrowed_rows_written(stack_records(settings), 0)  # compiled
    before = sys.getrefcount(batch.bounds)
    for k in range(3):
        k_r, window, first, size, contiguous = _borrowed_rows_written(batch, k)
        assert (k_r, window, size, contiguous) == (settings[k].k_r[1], settings[k].window_steps,
                                                   2, True)  # fmt: skip
        assert first == settings[k].bounds[0]
    after = sys.getrefcount(batch.bounds)
    assert after == before  # no reference taken or dropped
    assert np.array_equal(batch.bounds[:, 1], -batch.bounds[:, 0])  # the writes reached it
    assert np.array_equal(batch.bounds[:, 0], [s.bounds[0] for s in settings])
    with pytest.raises(TypingError, match="C-contiguous"):
        njit(lambda a: borrowed_row(a, 0))(np.zeros((3, 4))[:, ::2])


@njit
def _column_written(series, k, row, values):
    column = borrowed_column(series, k)
    column[row] = values
    return column.shape


def test_borrowed_columns_are_a_members_series_of_a_time_major_batch():
    series = np.zeros((5, 3, 2))  # (T, K, width)
    shape = _column_written(series, 1, 4, np.array([1.0, 2.0]))
    assert shape == (5, 2)
    expected = np.zeros((5, 3, 2))
    expected[4, 1] = [1.0, 2.0]
    assert np.array_equal(series, expected)


def test_batch_keys_group_by_robot_and_time_base_not_by_gains_or_nominal_model():
    def key(path, *overrides):
        return batch_key(load_experiment(path, ["simulation.duration=1", *overrides]))

    base = key(PLANAR)
    assert base == key(PLANAR, "controller.k_r=3", "delay.T=0.4", "seed=5")
    assert base == key(PLANAR, "robot.nominal.spread=0.2", "controller.variant=no_icl")
    assert base != key(PLANAR, "simulation.duration=2")
    assert base != key(PLANAR, "simulation.control_rate=200")
    assert base != key(PLANAR, "controller.variant=predictive")
    assert base != key(ROOT / "configs" / "ur5_3dof.yaml")
    assert key(PLANAR, "plant.integrator=scipy") is None
    assert key(CHANNEL) is None


def test_runs_that_cannot_batch_go_to_the_process_pool(tmp_path):
    spec = SweepSpec.from_file(CHANNEL, ["simulation.duration=0.3"],
                               {"grid": {"delay.T": [0.1, 0.2]}})  # fmt: skip
    serial = run_sweep(spec, tmp_path / "serial", engine="serial", figures=False)
    batched = run_sweep(spec, tmp_path / "auto", engine=BatchedEngine(workers=1), figures=False)
    assert list(serial.table["config_hash"]) == list(batched.table["config_hash"])
    for column in ("rms_epT_last10s", "max_abs_ep_over_km.max"):
        assert _close(serial.table[column], batched.table[column])


_INTERRUPTIBLE = """
import sys
from safesync.sweep import SweepSpec, run_sweep
from safesync.sweep.engines import BatchedEngine, batch_chunks
spec = SweepSpec.from_file(sys.argv[1], ["simulation.duration=1.5"],
                           {"grid": {"delay.T": [0.0, 0.1, 0.2, 0.3, 0.4, 0.5]}, "seeds": 2})
run_sweep(spec, sys.argv[2], engine=BatchedEngine(batch_size=2), figures=False)
"""


def test_an_interrupted_batched_sweep_keeps_its_rows_and_resumes(tmp_path):
    out = tmp_path / "sweep"
    process = subprocess.Popen(
        [sys.executable, "-c", _INTERRUPTIBLE, str(PLANAR), str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
    )  # fmt: skip
    deadline = time.monotonic() + 120
    while len(list(out.glob("runs/*/row.json"))) < 2:
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < deadline, "no row written"
        time.sleep(0.02)
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode != 0, stderr
    rows = list(out.glob("runs/*/row.json"))
    finished = len(rows)
    assert 2 <= finished < 12, finished
    for row in rows:
        json.loads(row.read_text())
    assert len(load_table(out)) == finished
    spec = SweepSpec.from_file(
        PLANAR,
        ["simulation.duration=1.5"],
        {"grid": {"delay.T": [0.0, 0.1, 0.2, 0.3, 0.4, 0.5]}, "seeds": 2},
    )
    resumed = run_sweep(spec, out, engine="batched", figures=False)
    assert resumed.skipped == finished and resumed.made == 12 - finished
    table = resumed.table
    assert len(table) == 12 and table["config_hash"].is_unique
    assert (table["status"] == "completed").all()


def test_batches_split_evenly_within_their_size_and_over_the_workers():
    tasks = list(range(10))
    for workers, size in ((1, 128), (2, 128), (3, 4), (4, 3), (16, 128)):
        chunks = batch_chunks(tasks, workers, size)
        assert [t for c in chunks for t in c] == tasks  # every run once, in order
        assert all(len(c) <= size for c in chunks)
        assert len(chunks) >= min(workers, len(tasks))
        assert max(map(len, chunks)) - min(map(len, chunks)) <= 1
    assert batch_chunks([], 2, 5) == []


def test_a_batch_holds_no_more_runs_than_the_memory_does():
    config = load_experiment(PLANAR, ["simulation.duration=100"])
    roomy = batch_capacity(config, 8 << 30, 1)
    assert batch_capacity(config, 8 << 30, 2) < roomy  # two batches share the memory
    assert batch_capacity(config, 1 << 20, 1) == 1  # at least one run, which its check refuses
    assert batch_capacity(config, None, 1) >= 128
    # 10001 rows of at least t, q, qdot, tau, p, p_h, e_p (13 floats) per member:
    assert roomy <= (8 << 30) // (10001 * 13 * 8)


def test_a_bad_thread_count_is_refused_before_anything_is_written(tmp_path):
    spec = SweepSpec.from_file(PLANAR, ["simulation.duration=0.1"])
    for bad in (0, -1, 1.5, True):
        with pytest.raises(InputError, match="--threads"):
            run_sweep(spec, tmp_path / "sweep", threads=bad)
    assert not (tmp_path / "sweep").exists()
