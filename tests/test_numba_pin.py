"""numba is pinned to the range the borrowed-row views were tested with (issue 15, item 4).

:mod:`safesync.simulation.record_batches` builds its borrowed rows and columns from numba
internals (``numba.np.arrayobj.make_array``, ``populate_array`` with a null meminfo,
``numba.core.cgutils``), which numba does not promise to keep. A numba outside the range of
``pyproject.toml`` must fail this test loudly, naming what to re-test, rather than the batched
engine failing (or corrupting memory) somewhere later.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import numba
from packaging.requirements import Requirement
from packaging.version import Version

PYPROJECT = Path(__file__).resolve().parents[1] / "pyproject.toml"

RE_TEST = (
    "the borrowed-row views of src/safesync/simulation/record_batches.py "
    "(_borrowed_subarray, _borrowed_subcolumn: make_array, populate_array, null meminfo) "
    "were tested with the pinned range only; on this numba, run tests/test_sweep_batched.py "
    "(test_borrowed_rows_*, test_borrowed_columns_*, test_the_batched_engine_equals_*) and "
    "the soak test (pytest -m slow), check the views still hold no reference, then widen the "
    "numba pin in pyproject.toml"
)


def numba_requirement() -> Requirement:
    """The numba requirement of pyproject.toml's [project] dependencies."""
    dependencies = tomllib.loads(PYPROJECT.read_text())["project"]["dependencies"]
    (numba_line,) = [d for d in dependencies if Requirement(d).name == "numba"]
    return Requirement(numba_line)


def test_the_numba_pin_is_a_bounded_range():
    specifier = numba_requirement().specifier
    operators = {spec.operator for spec in specifier}
    assert ">=" in operators and "<" in operators, (
        f"numba{specifier}: the pin needs a lower and an upper bound ({RE_TEST})"
    )


def test_the_installed_numba_is_inside_the_tested_range():
    installed = Version(numba.__version__)
    specifier = numba_requirement().specifier
    assert specifier.contains(installed, prereleases=True), (
        f"numba {installed} is outside the tested range numba{specifier} of pyproject.toml: "
        f"{RE_TEST}"
    )


def test_the_pin_check_refuses_a_numba_outside_the_range():
    """The check above can fail: the next minor release and the last untested one are refused."""
    specifier = numba_requirement().specifier
    upper = next(Version(s.version) for s in specifier if s.operator == "<")
    lower = next(Version(s.version) for s in specifier if s.operator == ">=")
    assert not specifier.contains(upper)
    assert not specifier.contains(Version(f"{upper.major}.{upper.minor + 1}.0"))
    assert not specifier.contains(Version(f"{lower.major}.{lower.minor - 1}.0"))
