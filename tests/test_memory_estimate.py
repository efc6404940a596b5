"""The memory estimate against what runs really allocate, and what it refuses (run and check).

Measured independently of the estimate: ``tracemalloc`` (numpy's arrays and every Python
object) plus pyarrow's memory pool (the Arrow table of the series files, which tracemalloc does
not see). A run's fixed part (the robot model, compiled code, caches) is removed by subtracting
a very short run of the same config measured the same way, on both sides: the estimate's part
that grows with the run is compared with the allocation that grows with the run.

Stated factor: the estimate is within a factor 2 of the measured peak (either way).
"""

from __future__ import annotations

import json
import time
import tracemalloc
from pathlib import Path

import pytest

from safesync.assembly.assembly import build_experiment_robot
from safesync.experiment.runner import run_experiment
from safesync.preflight.resources import available_memory_bytes, estimate_experiment_memory
from safesync.settings import load_experiment

TUNED = Path(__file__).resolve().parents[1] / "configs" / "paper_planar2dof_tuned.yaml"
FACTOR = 2.0


def _measured_peak(config, out: Path) -> int:
    """Peak bytes allocated by a run: tracemalloc's peak plus the growth of pyarrow's pool."""
    import pyarrow as pa

    pool = pa.default_memory_pool()
    before = pool.max_memory()
    tracemalloc.start()
    try:
        run_experiment(config, out, plots=False)
        traced = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    return traced + max(pool.max_memory() - before, 0)


def _growth(tmp_path: Path, overrides: list[str], short: str, long: str) -> tuple[int, int]:
    """(estimated, measured) bytes by which a long run exceeds a short one. The short run's
    buffers hardly fill (no message arrives within its delay), so only its series are taken off
    the long run's estimate."""
    configs = [
        load_experiment(TUNED, [*overrides, f"simulation.duration={d}"]) for d in (short, long)
    ]
    run_experiment(configs[0], tmp_path / "warm", plots=False)  # compile and cache first
    first, last = (
        estimate_experiment_memory(c, build_experiment_robot(c), plots=False) for c in configs
    )
    measured = [_measured_peak(c, tmp_path / f"run{i}") for i, c in enumerate(configs)]
    estimated = last.peak_bytes - int(first.series_bytes * first.phase_factor)
    return estimated, measured[1] - measured[0]


def test_the_estimate_of_the_ideal_loop_is_within_a_factor_2_of_what_it_allocates(tmp_path):
    """12 s at 1 kHz: 12 001 rows of 34 values (3.3 MB of series)."""
    estimated, measured = _growth(
        tmp_path, ["simulation.control_rate=1000"], short="0.05", long="12"
    )
    assert measured > 3.2e6  # the series themselves, at least once
    assert measured / FACTOR <= estimated <= FACTOR * measured, (estimated, measured)
    print(f"ideal loop: estimated {estimated} B, measured {measured} B")


SUPERVISED = {
    # A 10 kHz sensor, T = 1 s: the gate's history is max(2, 2 T + 1) = 3 s; 2.5 s of data
    # (25 000 samples) arrive in a 3.5 s run.
    "gate": (["delay.T=1", "channel.sensor_rate_hz=10000"], "gate_bytes", "3.5"),
    # Up to 2 s of uniform jitter at 10 kHz: about 10 000 messages in flight (Little's law).
    # (The supervisor stops on stale data, T being far below the jitter; the channel goes on.)
    "channel": (
        ["delay.T=0.2", "channel.sensor_rate_hz=10000", "channel.jitter=uniform",
         "channel.jitter_high_s=2.0"],
        "channel_bytes",
        "2.5",
    ),
}  # fmt: skip


@pytest.mark.parametrize("case", SUPERVISED)
def test_the_estimate_of_the_supervised_loop_counts_its_gate_and_channel(case, tmp_path):
    overrides, part, duration = SUPERVISED[case]
    overrides = [*overrides, "initial.zeta_j=[0.85, 1.3]"]
    config = load_experiment(TUNED, [*overrides, f"simulation.duration={duration}"])
    estimate = estimate_experiment_memory(config, build_experiment_robot(config), plots=False)
    assert getattr(estimate, part) > 2 * estimate.series_bytes  # the part dominates
    estimated, measured = _growth(tmp_path, overrides, short="0.05", long=duration)
    assert measured / FACTOR <= estimated <= FACTOR * measured, (estimated, measured)
    print(f"{case}: estimated {estimated} B, measured {measured} B")


def _cli(argv: list[str]) -> int:
    import importlib

    return importlib.import_module("safesync.cli.app").main(argv)


@pytest.fixture
def limited_memory():
    available = available_memory_bytes()
    if available is None or available > 60 * 2**30:
        pytest.skip("needs /proc/meminfo and less than 60 GiB available")


def test_a_supervised_run_too_long_for_the_memory_is_refused_before_its_assembly(
    limited_memory, tmp_path, capsys
):
    """Before, the supervised loop's stop law followed the reference for 1e6 s (5e6 inverse
    kinematics solves) before the memory was checked: it hung for minutes."""
    start = time.perf_counter()
    out = tmp_path / "never"
    argv = ["run", str(TUNED), "--set", "simulation.duration=1e6", "--set",
            "channel.loss=bernoulli", "--out", str(out), "--quiet"]  # fmt: skip
    assert _cli(argv) == 2
    assert time.perf_counter() - start < 20.0
    err = capsys.readouterr().err
    assert "simulation.duration: the run needs about" in err and "control steps" in err
    assert not out.exists()


def test_a_gate_that_would_not_fit_is_refused_naming_the_delay(limited_memory, capsys):
    """delay.T = 1e4 s with a 100 kHz sensor: the gate's history of 2 T + 1 s is 2e9 samples."""
    argv = ["run", str(TUNED), "--set", "delay.T=1e4", "--set", "channel.sensor_rate_hz=1e5",
            "--set", "simulation.duration=1", "--quiet"]  # fmt: skip
    assert _cli(argv) == 2
    err = capsys.readouterr().err
    assert "--set delay.T=1e4: delay.T: the run needs about" in err and "gate" in err


def test_check_reports_the_estimate_and_refuses_what_the_run_refuses(limited_memory, capsys):
    assert _cli(["check", str(TUNED), "--json"]) == 0
    memory = json.loads(capsys.readouterr().out)["memory"]
    config = load_experiment(TUNED)
    expected = estimate_experiment_memory(config, build_experiment_robot(config))
    assert memory["peak_bytes"] == expected.peak_bytes and memory["problem"] is None
    assert memory["parts"]["series"] == int(expected.series_bytes * expected.phase_factor)
    assert _cli(["check", str(TUNED), "--set", "simulation.duration=1e6"]) == 1
    out = capsys.readouterr().out
    assert "memory: about" in out
    assert "FAIL --set simulation.duration=1e6: simulation.duration:" in out
    assert _cli(["check", str(TUNED), "--set", "simulation.duration=1e6", "--json"]) == 1
    data = json.loads(capsys.readouterr().out)
    assert data["refused"] is True and "the run needs about" in data["memory"]["problem"]


def _child_peak_rss(code: str) -> int:
    """Peak resident memory [B] of a Python child running ``code``: its own ``VmHWM`` (the
    high-water mark of its address space since exec; ``ru_maxrss`` would include the forked
    copy of this process)."""
    import subprocess
    import sys

    report = (
        "; print([line.split()[1] for line in open('/proc/self/status') "
        "if line.startswith('VmHWM:')][0])"
    )
    out = subprocess.run(
        [sys.executable, "-c", code + report], capture_output=True, text=True, check=True
    )
    return int(out.stdout.split()[-1]) * 1024


def test_the_raster_estimate_of_a_png_figure_is_within_a_factor_2_of_its_peak_rss():
    """Agg's buffers are C++ (tracemalloc does not see them): the peak RSS of a child that saves
    the error figure (9.5 x 5.4 in) at 600 dpi as the runner does, minus the same child that
    only draws it."""
    from safesync.preflight.resources import RASTER_PIXEL_BYTES
    from safesync.results.plots import largest_figure_inches

    dpi = 600
    code = (
        "import numpy as np, tempfile, pathlib; from safesync.results import plots; "
        "t = np.arange(101) / 100.0; e = np.column_stack([np.sin(t), np.cos(t)]); "
        "s = {'t': t, 'e_p': e, 'e_pT': e + 0.01}; "
        "c = plots.RunContext('run', 'robot', 0.45, 'SampleTimeout', 0.9); "
        "fig = plots.plot_errors(s, np.array([0.4, 1.4]), 'xy', c); "
    )
    baseline = _child_peak_rss(code + "fig.canvas.draw()")
    saved = _child_peak_rss(
        code + f"plots._save(fig, pathlib.Path(tempfile.mkdtemp()), 'e', ['png'], {dpi})"
    )
    measured = saved - baseline
    width, height = largest_figure_inches(2, 2)
    estimated = width * height * dpi**2 * RASTER_PIXEL_BYTES
    assert measured / FACTOR <= estimated <= FACTOR * measured, (estimated, measured)
    print(f"raster: estimated {estimated:.0f} B, measured {measured} B")


def test_a_dpi_whose_figures_would_not_fit_is_refused_naming_output_dpi():
    from safesync.preflight.resources import RASTER_PIXEL_BYTES, memory_problem
    from safesync.results.plots import largest_figure_inches

    config = load_experiment(TUNED, ["output.dpi=2400", "simulation.duration=1"])
    estimate = estimate_experiment_memory(config, build_experiment_robot(config))
    width, height = largest_figure_inches(2, 2)
    assert (width, height) == (9.5, 1.0 + 2.2 * 2)  # the error figure with its zoom column
    assert estimate.figure_bytes == int(width * height * 2400**2 * RASTER_PIXEL_BYTES)
    problem = memory_problem(estimate, 2**30)
    assert problem.startswith("output.dpi: the run needs about") and "[svg]" in problem
    svg = load_experiment(TUNED, ["output.dpi=2400", "output.figure_format=[svg]"])
    assert estimate_experiment_memory(svg, build_experiment_robot(svg)).figure_bytes == 0
