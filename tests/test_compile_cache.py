"""The numba cache is keyed by the digest of all of safesync's sources (safesync.compile_cache)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import safesync
from safesync import compile_cache
from safesync.compile_cache import FOLDER_PREFIX, FOLDERS_KEPT, cache_base, source_digest


def _copy_package(tmp_path: Path) -> Path:
    copy = tmp_path / "safesync"
    shutil.copytree(compile_cache.PACKAGE_DIR, copy, ignore=shutil.ignore_patterns("__pycache__"))
    return copy


def test_an_edit_of_any_source_file_changes_the_digest_and_nothing_else_does(tmp_path):
    package = _copy_package(tmp_path)
    digest = source_digest(package)
    assert source_digest(package) == digest
    callee = package / "safety" / "margin_prediction.py"  # compiled into the safety check
    text = callee.read_text()
    callee.write_text(text.replace("return", "return ", 1))
    assert source_digest(package) != digest
    callee.write_text(text)
    assert source_digest(package) == digest
    (package / "control" / "notes.txt").write_text("not a source")
    (package / "control" / "__pycache__").mkdir()
    (package / "control" / "__pycache__" / "stale.py").write_text("x = 1\n")
    assert source_digest(package) == digest
    (package / "control" / "new_law.py").write_text("")
    assert source_digest(package) != digest


def test_numba_caches_under_the_folder_of_these_sources():
    import numba

    if not Path(os.environ.get("NUMBA_CACHE_DIR", "")).name.startswith(FOLDER_PREFIX):
        pytest.skip("no writable cache base on this machine: numba's own cache is in use")
    folder = Path(os.environ["NUMBA_CACHE_DIR"])
    assert folder.name == FOLDER_PREFIX + source_digest()[:16]
    assert folder.is_dir()
    assert Path(numba.config.CACHE_DIR) == folder
    assert safesync.__version__  # the package imported and set it


def test_the_base_folder_follows_the_environment(tmp_path):
    assert cache_base({"SAFESYNC_CACHE_DIR": "/a", "NUMBA_CACHE_DIR": "/b"}) == Path("/a")
    assert cache_base({"NUMBA_CACHE_DIR": "/b"}) == Path("/b")
    inherited = f"/b/{FOLDER_PREFIX}0123456789abcdef"  # set by a parent process
    assert cache_base({"NUMBA_CACHE_DIR": inherited}) == Path("/b")
    assert cache_base({"XDG_CACHE_HOME": "/x"}) == Path("/x/safesync")


def test_old_folders_are_removed_and_a_subprocess_uses_the_same_folder(tmp_path):
    import time

    base = tmp_path / "cache"
    recent = [f"{FOLDER_PREFIX}recent{i}" for i in range(FOLDERS_KEPT + 1)]  # beyond the count
    ancient = [f"{FOLDER_PREFIX}ancient{i}" for i in range(3)]
    for age, name in enumerate(recent + ancient):
        (base / name).mkdir(parents=True)
        stamp = time.time() - age if name in recent else 1000.0 - age
        os.utime(base / name, (stamp, stamp))
    (base / "unrelated").mkdir()
    environ = {**os.environ, "SAFESYNC_CACHE_DIR": str(base)}
    environ.pop("NUMBA_CACHE_DIR", None)
    script = (
        "import os, safesync, numba; print(os.environ['NUMBA_CACHE_DIR'], numba.config.CACHE_DIR)"
    )
    out = subprocess.run(
        [sys.executable, "-c", script], env=environ, capture_output=True, text=True, check=True
    ).stdout.split()
    expected = str(base / f"{FOLDER_PREFIX}{source_digest()[:16]}")
    assert out == [expected, expected]
    left = sorted(p.name for p in base.iterdir())
    assert left == sorted([*recent, Path(expected).name, "unrelated"])


def test_an_unwritable_base_leaves_numbas_own_cache(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    environ = {**os.environ, "SAFESYNC_CACHE_DIR": str(blocker / "under")}
    environ.pop("NUMBA_CACHE_DIR", None)
    script = "import os, safesync; print(os.environ.get('NUMBA_CACHE_DIR'))"
    out = subprocess.run(
        [sys.executable, "-c", script], env=environ, capture_output=True, text=True, check=True
    ).stdout.strip()
    assert out == "None"
