"""Loading results back (issue 16): ``load_run`` and ``load_table`` refuse what they cannot read
with a typed error naming the file (no pyarrow, ``FileNotFoundError`` or ``ValueError``
traceback), read every series format safesync writes (an NPZ-only folder too) and refuse a
Parquet file that safesync did not write as a results table."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from safesync.exceptions import InputError
from safesync.experiment.runner import run_experiment
from safesync.results.parquet_files import (
    FORMAT_KEY,
    RESULTS_FORMAT,
    TIMESERIES_FORMAT,
    VERSION_KEY,
)
from safesync.results.series_format import load_run
from safesync.settings import load_experiment
from safesync.sweep import load_table
from safesync.sweep.table import write_table
from safesync.version import __version__


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("runs") / "short"
    run_experiment(
        load_experiment("paper_planar2dof_tuned", ["simulation.duration=0.5"]), out, plots=False
    )
    return out


def copy_with(run_folder: Path, target: Path, *names: str) -> Path:
    target.mkdir()
    for name in names:
        shutil.copy(run_folder / name, target / name)
    return target


def a_table() -> pd.DataFrame:
    """A results table as a sweep makes it (identity columns, a metric)."""
    return pd.DataFrame({
        "point": [0, 1], "delay.T": [0.1, 0.2], "seed": [1, 1],
        "config_hash": ["a" * 12, "b" * 12], "status": ["completed", "fault"],
        "safesync_version": [__version__] * 2, "rms_ep_last10s": [0.01, float("nan")],
    })  # fmt: skip


# --------------------------------------------------------------------------- load_run


def test_a_run_folder_that_does_not_exist_is_named(tmp_path):
    with pytest.raises(InputError, match=r"nowhere: no such run folder"):
        load_run(tmp_path / "nowhere")


def test_the_series_parquet_carries_the_marker(run_folder):
    metadata = pq.read_schema(run_folder / "timeseries.parquet").metadata
    assert metadata[FORMAT_KEY] == TIMESERIES_FORMAT.encode()
    assert metadata[VERSION_KEY] == __version__.encode()


def test_an_npz_only_run_folder_loads_the_same_columns_as_the_parquet(run_folder, tmp_path):
    """Was ``ValueError: Per-column arrays must each be 1-dimensional``: the NPZ holds one
    (steps, n) array per series; it is split into the named columns the summary lists."""
    full = load_run(run_folder, frame=False)
    npz_only = load_run(copy_with(run_folder, tmp_path / "npz", "summary.json", "timeseries.npz"))
    assert list(npz_only.series.columns) == list(full.series)
    for name, column in full.series.items():
        np.testing.assert_array_equal(npz_only.series[name].to_numpy(), column, err_msg=name)
    assert npz_only.units == full.units
    assert npz_only.units["tau.joint2"] == "N m"


def test_an_npz_only_folder_without_units_in_its_summary_numbers_its_columns(
    run_folder, tmp_path
):
    folder = copy_with(run_folder, tmp_path / "old", "summary.json", "timeseries.npz")
    summary = json.loads((folder / "summary.json").read_text())
    del summary["series"]
    (folder / "summary.json").write_text(json.dumps(summary))
    run = load_run(folder, frame=False)
    np.testing.assert_array_equal(
        run.vector("q"), np.load(run_folder / "timeseries.npz")["q"]
    )
    assert "q.0" in run.series and "q.1" in run.series


def test_a_truncated_series_parquet_alone_is_a_typed_error_naming_it(run_folder, tmp_path):
    folder = copy_with(run_folder, tmp_path / "cut", "summary.json", "timeseries.parquet")
    parquet = folder / "timeseries.parquet"
    parquet.write_bytes(parquet.read_bytes()[:-200])
    with pytest.raises(InputError, match=r"timeseries\.parquet: cannot be read as Parquet"):
        load_run(folder)


def test_a_series_parquet_safesync_did_not_write_is_not_read_as_the_run(run_folder, tmp_path):
    """A foreign timeseries.parquet: the CSV beside it is read; alone, it is refused by name."""
    folder = copy_with(run_folder, tmp_path / "foreign", "summary.json", "timeseries.csv")
    pd.DataFrame({"t": [0.0, 1.0], "q.joint1": [5.0, 6.0]}).to_parquet(
        folder / "timeseries.parquet"
    )
    run = load_run(folder, frame=False)
    np.testing.assert_array_equal(run.vector("q"), np.load(run_folder / "timeseries.npz")["q"])
    (folder / "timeseries.csv").unlink()
    with pytest.raises(InputError, match=r"not a run's time series written by safesync: no "
                                         r"'safesync.format' marker"):
        load_run(folder)


# --------------------------------------------------------------------------- load_table


def test_a_table_written_by_a_sweep_round_trips_with_its_marker(tmp_path):
    table = a_table()
    write_table(table, tmp_path)
    metadata = pq.read_schema(tmp_path / "results.parquet").metadata
    assert metadata[FORMAT_KEY] == RESULTS_FORMAT.encode()
    pd.testing.assert_frame_equal(load_table(tmp_path), table)
    pd.testing.assert_frame_equal(load_table(tmp_path / "results.parquet"), table)


def test_a_table_from_before_the_marker_is_known_by_its_columns(tmp_path):
    a_table().to_parquet(tmp_path / "results.parquet", index=False)
    pd.testing.assert_frame_equal(load_table(tmp_path), a_table())


def test_a_missing_sweep_folder_or_table_is_a_typed_error(tmp_path):
    """Was ``FileNotFoundError``."""
    with pytest.raises(InputError, match=r"nowhere: no such sweep folder"):
        load_table(tmp_path / "nowhere")
    with pytest.raises(InputError, match=r"no results\.parquet: not a sweep folder"):
        load_table(tmp_path)


def test_a_truncated_table_is_a_typed_error_naming_it(tmp_path):
    """Was pyarrow's ``ArrowInvalid``. In a sweep folder the message says how to rebuild it."""
    write_table(a_table(), tmp_path)
    parquet = tmp_path / "results.parquet"
    parquet.write_bytes(parquet.read_bytes()[:100])
    with pytest.raises(InputError, match=r"results\.parquet: cannot be read as Parquet"):
        load_table(tmp_path)
    (tmp_path / "sweep.json").write_text("{}")
    with pytest.raises(InputError, match=r"the same sweep run again on its folder rewrites"):
        load_table(tmp_path)


def test_a_file_that_is_not_parquet_at_all_is_a_typed_error(tmp_path):
    (tmp_path / "results.parquet").write_text("point,status\n0,completed\n")
    with pytest.raises(InputError, match=r"results\.parquet: cannot be read as Parquet"):
        load_table(tmp_path)


def test_a_parquet_file_safesync_did_not_write_is_refused_as_a_table(tmp_path):
    """Was read as a results table."""
    pd.DataFrame({"price": [1.0, 2.0]}).to_parquet(tmp_path / "results.parquet")
    with pytest.raises(
        InputError,
        match=r"not a sweep's results table written by safesync: no 'safesync.format' marker "
        r"in its schema metadata; no column 'point', 'config_hash', 'status', "
        r"'safesync_version'",
    ):
        load_table(tmp_path)


def test_a_runs_series_is_refused_as_a_table(run_folder):
    with pytest.raises(
        InputError, match=r"it is marked 'safesync.timeseries/1', not 'safesync.sweep-results/1'"
    ):
        load_table(run_folder / "timeseries.parquet")


def test_a_folder_where_the_table_should_be_is_a_typed_error(tmp_path):
    (tmp_path / "results.parquet").mkdir()
    with pytest.raises(InputError, match=r"results\.parquet: not a file"):
        load_table(tmp_path)
