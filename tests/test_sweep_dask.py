"""The Dask engine: a LocalCluster, and real ``dask scheduler`` / ``dask worker`` processes
started here on 127.0.0.1 and stopped here. Runs equal the serial engine's; the robot files
travel with each task (the worker loads them from its bundle cache, not from this checkout)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from safesync.sweep import SweepSpec, run_sweep
from safesync.sweep.runner import run_folder

ROOT = Path(__file__).resolve().parents[1]
PLANAR = ROOT / "configs" / "paper_planar2dof_tuned.yaml"
TIMING = {"wall_s", "realtime_factor", "run_wall_s"}
DASK = Path(sys.executable).parent / "dask"


@pytest.fixture(scope="module")
def spec():
    return SweepSpec.from_file(
        PLANAR, ["simulation.duration=0.3", "simulation.torque_limits=none"],  # k_r 1e5 diverges
        {"grid": {"delay.T": [0.0, 0.45], "controller.k_r": [0.1, 1e5]}},
    )  # fmt: skip


@pytest.fixture(scope="module")
def serial(spec, tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    return run_sweep(spec, out, engine="serial", figures=False).table


def _assert_same_rows(result, serial, spec):
    columns = [c for c in serial.columns if c not in TIMING]
    pd.testing.assert_frame_equal(result.table[columns], serial[columns])
    for point in spec.points:
        folder = run_folder(result.folder, point.key)
        summary = json.loads((folder / "summary.json").read_text())
        assert "safesync-bundles" in summary["robot"]  # loaded from the bundle on the worker
        resolved = (folder / "config.resolved.yaml").read_text()
        assert str(ROOT) in resolved or "robots" in resolved  # the client's paths, not the cache's
        assert (folder / "timeseries.npz").is_file()


def test_local_cluster(spec, serial, tmp_path):
    result = run_sweep(spec, tmp_path / "local", scheduler="local", workers=1, figures=False)
    _assert_same_rows(result, serial, spec)
    assert list(result.table["status"]) == ["completed", "fault", "completed", "fault"]


def _stop(process: subprocess.Popen) -> None:
    if process.poll() is None:
        os.killpg(process.pid, signal.SIGTERM)
        try:
            process.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait(timeout=20)


@pytest.mark.skipif(not DASK.exists(), reason=f"the dask command is not installed at {DASK}")
def test_real_scheduler_and_worker_processes_on_loopback(spec, serial, tmp_path):
    scheduler_file = tmp_path / "scheduler.json"
    common = dict(cwd=tmp_path, start_new_session=True, stdout=subprocess.DEVNULL,
                  stderr=subprocess.DEVNULL)  # fmt: skip
    scheduler = subprocess.Popen(
        [str(DASK), "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
         "--scheduler-file", str(scheduler_file)], **common,
    )  # fmt: skip
    worker = None
    try:
        deadline = time.monotonic() + 60
        while not scheduler_file.exists():
            assert scheduler.poll() is None, "dask scheduler exited"
            assert time.monotonic() < deadline, "dask scheduler did not start"
            time.sleep(0.1)
        time.sleep(0.2)  # the file is written whole before the scheduler listens
        address = json.loads(scheduler_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        worker = subprocess.Popen(
            [str(DASK), "worker", address, "--nthreads", "1", "--nworkers", "1",
             "--no-dashboard", "--host", "127.0.0.1", "--local-directory", str(tmp_path / "w")],
            **common,
        )  # fmt: skip
        from distributed import Client

        with Client(address, timeout=30) as client:
            client.wait_for_workers(1, timeout=60)
        result = run_sweep(spec, tmp_path / "remote", scheduler=address,
                           figures=False)  # fmt: skip
        _assert_same_rows(result, serial, spec)
    finally:
        for process in (worker, scheduler):
            if process is not None:
                _stop(process)
    assert scheduler.returncode is not None and (worker is None or worker.returncode is not None)
