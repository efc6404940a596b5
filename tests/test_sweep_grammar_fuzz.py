"""Hypothesis fuzzers of the sweep grammar (issue 16, item 2): whatever a user types after
``--grid``, ``--random``, ``--seeds``, ``--samples``, ``--workers`` or ``--scheduler``, the
answer is a valid section or a typed error naming the flag or key, never another exception;
an accepted section has only finite grid values and at most ``MAX_SWEEP_RUNS`` runs; and the
doors agree (``--grid``, ``--set sweep.grid...`` and the API give one answer for one value)."""

from __future__ import annotations

import math
import re
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from safesync.cli.sweep_command import grid_values
from safesync.exceptions import ConfigError, InputError
from safesync.settings import load_experiment, sweep_from_dict, sweep_rules
from safesync.sweep.points import point_count

ROOT = Path(__file__).resolve().parents[1]
PLANAR = ROOT / "configs" / "paper_planar2dof_tuned.yaml"

FUZZ = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])

#: Pieces a user's grid text is made of: numbers of every size, NaN/inf spelled as YAML and as
#: Python, brackets, commas, linspace calls, and stray characters.
NUMBER = st.one_of(
    st.integers(-(10**12), 10**12).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.sampled_from([".nan", ".inf", "-.inf", "nan", "inf", "1e309", "1e9", "-0", "0x10", "1_0"]),
)
PIECE = st.one_of(NUMBER, st.sampled_from([",", "[", "]", "{", "}", ":", " ", "'", '"', "x"]))
GRID_TEXT = st.one_of(
    st.lists(PIECE, max_size=12).map("".join),
    st.tuples(NUMBER, NUMBER, st.integers(-5, 10**10)).map(
        lambda t: f"linspace({t[0]},{t[1]},{t[2]})"
    ),
    st.text(max_size=30),
)


def _accepted_section_is_sound(section) -> None:
    for values in section.grid.values():
        assert sweep_rules.grid_values_problems(values) == []
    assert point_count(section) <= sweep_rules.MAX_SWEEP_RUNS


@FUZZ
@given(text=GRID_TEXT)
def test_any_grid_text_is_a_sound_section_or_a_typed_error(text):
    try:
        key, values = grid_values(f"delay.T={text}")
        section = sweep_from_dict({"grid": {key: values}})
    except (InputError, ConfigError) as exc:  # ConfigError is an InputError; both name it
        assert "--grid" in str(exc) or "sweep.grid" in str(exc), str(exc)
        return
    _accepted_section_is_sound(section)


@FUZZ
@given(low=NUMBER, high=NUMBER, log=st.booleans(), samples=st.integers(-3, 10**10))
def test_any_random_range_and_sample_count_is_a_sound_section_or_a_typed_error(
    low, high, log, samples
):
    text = f"{'log:' if log else ''}{low}:{high}"
    try:
        section = sweep_from_dict({"random": {"controller.k1": text}, "samples": samples})
    except ConfigError as exc:
        assert "sweep.random" in str(exc) or "sweep.samples" in str(exc) or "sweep:" in str(exc)
        return
    distribution = section.random["controller.k1"]
    assert math.isfinite(distribution.low) and math.isfinite(distribution.high)
    assert distribution.high > distribution.low
    _accepted_section_is_sound(section)


@FUZZ
@given(
    seeds=st.one_of(
        st.integers(-(10**12), 10**12),
        st.lists(st.integers(-5, 10**6), max_size=6),
        st.floats(allow_nan=True),
        st.booleans(),
    ),
    grid=st.integers(1, 2000),
)
def test_any_seeds_is_a_sound_section_or_a_typed_error(seeds, grid):
    try:
        section = sweep_from_dict({"grid": {"delay.T": list(range(grid))}, "seeds": seeds})
    except ConfigError as exc:
        assert "sweep.seeds" in str(exc) or "sweep:" in str(exc), str(exc)
        return
    _accepted_section_is_sound(section)


@FUZZ
@given(workers=st.one_of(st.integers(), st.floats(), st.booleans(), st.text(max_size=4)))
def test_a_worker_count_is_accepted_exactly_when_it_is_a_whole_number_from_one(workers):
    problem = sweep_rules.worker_count_problem(workers)
    ok = isinstance(workers, int) and not isinstance(workers, bool) and workers >= 1
    assert (problem is None) == ok


@FUZZ
@given(
    address=st.one_of(
        st.text(max_size=40),
        st.tuples(
            st.sampled_from(["", "tcp://", "tls://", "ftp://", "tcp:/"]),
            st.sampled_from(["127.0.0.1", "localhost", "[::1]", "", "a b"]),
            st.one_of(st.just(""), st.integers(-5, 10**6).map(lambda p: f":{p}")),
        ).map("".join),
    )
)
def test_a_scheduler_address_is_accepted_only_with_a_port_in_range(address):
    problem = sweep_rules.scheduler_address_problem(address)
    if problem is None and address != "local":
        port = address.rsplit(":", 1)[-1].rstrip("/")
        assert port.isdigit() and 1 <= int(port) <= 65535, address


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    values=st.lists(
        st.one_of(
            st.floats(allow_nan=True, allow_infinity=True),
            st.sampled_from([math.nan, math.inf, -math.inf]),
            st.integers(-3, 3),
        ),
        min_size=1,
        max_size=4,
    )
)
def test_the_grid_doors_agree_on_every_value(values):
    """``--grid``, ``--set sweep.grid.delay.T=[...]`` and the API refuse the same values."""
    text = ", ".join(_yaml(v) for v in values)
    answers = []
    for door in (
        lambda: sweep_from_dict({"grid": dict([grid_values(f"delay.T={text}")])}),
        lambda: load_experiment(PLANAR, [f"sweep.grid.delay.T=[{text}]"]).sweep,
        lambda: sweep_from_dict({"grid": {"delay.T": values}}),
    ):
        try:
            door()
            answers.append(None)
        except ConfigError as exc:
            problem = re.search(r"(\[\d+\])+: .*$", str(exc))  # the problem, not the door
            answers.append(str(exc) if problem is None else problem.group(0))
    assert answers[0] == answers[1] == answers[2], (values, answers)
    finite = all(math.isfinite(v) for v in values)
    assert (answers[0] is None) == finite, (values, answers)


def _yaml(value: float | int) -> str:
    if isinstance(value, float) and math.isnan(value):
        return ".nan"
    if isinstance(value, float) and math.isinf(value):
        return ".inf" if value > 0 else "-.inf"
    return repr(value)
