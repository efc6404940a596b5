"""``safesync export`` refuses, exit 2 and nothing written: a folder that is not a run, an
output that is a folder, the ``ros`` extra missing (named with its pip command)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

from safesync.cli import main
from safesync.exceptions import InputError, MissingExtraError
from safesync.results import mcap_export
from safesync.results.mcap_export import export_mcap


def test_a_folder_that_is_not_a_run_is_refused(tmp_path: Path, capsys):
    with pytest.raises(InputError, match=r"no summary.json; is it a run folder"):
        export_mcap(tmp_path, tmp_path / "x.mcap")
    assert main(["export", str(tmp_path), "--out", str(tmp_path / "x.mcap")]) == 2
    assert "no summary.json; is it a run folder" in capsys.readouterr().err
    assert not (tmp_path / "x.mcap").exists()


def test_a_run_without_series_is_refused_naming_the_series(tmp_path: Path):
    (tmp_path / "summary.json").write_text(json.dumps({"series": {"files": [], "units": {}}}))
    with pytest.raises(InputError, match=r"the run has no series 'e_p' \(needed for the MCAP"):
        export_mcap(tmp_path, tmp_path / "x.mcap")
    assert not (tmp_path / "x.mcap").exists()


def test_an_output_that_is_a_folder_is_refused_before_the_run_is_read(tmp_path: Path, capsys):
    assert main(["export", str(tmp_path / "no_run"), "--out", str(tmp_path)]) == 2
    assert f"--out {tmp_path} is a folder; give a file name" in capsys.readouterr().err


def test_a_missing_extra_is_named_with_its_pip_command(tmp_path: Path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "mcap.writer", None)  # the import fails as if absent
    monkeypatch.setattr(mcap_export, "_ros_packages", mcap_export._ros_packages.__wrapped__)
    with pytest.raises(MissingExtraError, match=r"needs the mcap and rosbags packages: pip "
                       r"install 'safesync\[ros\]'"):
        export_mcap(tmp_path, tmp_path / "y.mcap")
    assert main(["export", str(tmp_path), "--out", str(tmp_path / "y.mcap")]) == 2
    assert "pip install 'safesync[ros]'" in capsys.readouterr().err
    assert not (tmp_path / "y.mcap").exists()
