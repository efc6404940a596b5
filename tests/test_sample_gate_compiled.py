"""The gate's compiled receive (``sample_gate.receive_checked``) against its Python path.

A :class:`~safesync.safety.sample_gate.SampleGate` takes one compiled call per message of the
step's types (a :class:`~safesync.human.messages.HumanMessage`, a float stamp, three 1-D float64
C vectors) once its delay line holds a sample, and the Python path for every other message or
when the ring must grow. Here the same message sequences go to a gate taking that path and to
one forced onto the Python path: every report, counter, retained sample and answer must be the
same bit for bit.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from safesync.human.messages import HumanMessage
from safesync.safety import sample_gate
from safesync.safety.sample_gate import SampleGate

HYP = settings(max_examples=40, deadline=None, derandomize=True)
DIMENSION = 2

KINDS = (
    "valid", "valid", "valid", "valid", "valid", "no_velocity", "no_acceleration",
    "nan", "inf", "nan_stamp", "wrong_shape", "two_d", "strided", "list", "int_array",
    "numpy_stamp", "duck", "huge", "duplicate", "near_duplicate", "older", "future",
)  # fmt: skip
"""What one message of a drawn sequence is ("valid" weighted: most messages are)."""


def python_only(gate: SampleGate) -> SampleGate:
    """The gate with its compiled receive switched off (every message takes the Python path)."""
    setattr(gate, "_receive_compiled", lambda message, future_limit: None)  # noqa: B010
    return gate


def gates(capacity_s: float, extrapolate: bool) -> tuple[SampleGate, SampleGate]:
    """(a gate with the compiled receive, the same gate forced onto the Python path)."""
    make = lambda: SampleGate(  # noqa: E731
        DIMENSION, 0.05, max_age_s=1.0, capacity_s=capacity_s, extrapolate=extrapolate
    )
    return make(), python_only(make())


def build(kind: str, stamp: float, newest: float, now: float, values: np.ndarray) -> object:
    """One message of ``kind`` (see ``KINDS``) near ``stamp`` [s] from six drawn values."""
    p, v, a = (values[2 * i : 2 * i + 2].copy() for i in range(3))
    if kind == "duplicate":
        stamp = newest
    elif kind == "near_duplicate":  # within the stamp tolerance of the newest: stale
        stamp = newest + 0.5e-12 * max(1.0, abs(newest))
    elif kind == "older":
        stamp = newest - 0.003
    elif kind == "future":
        stamp = now + 0.5
    elif kind == "nan_stamp":
        stamp = math.nan
    elif kind == "nan":
        v[1] = math.nan
    elif kind == "inf":
        a[0] = -math.inf
    elif kind == "huge":  # a backward difference overflows: non-finite
        p = np.full(DIMENSION, 1e308 if stamp * 1e3 % 2 < 1 else -1e308)
        return HumanMessage(stamp, p)
    if kind == "no_velocity":
        return HumanMessage(stamp, p, None, a)
    if kind == "no_acceleration":
        return HumanMessage(stamp, p, v)
    if kind == "wrong_shape":
        return HumanMessage(stamp, p, np.append(v, 1.0), a)
    if kind == "two_d":
        return HumanMessage(stamp, p.reshape(1, DIMENSION), v, a)
    if kind == "strided":
        return HumanMessage(stamp, np.repeat(p, 2)[::2], v, a)
    if kind == "list":
        return HumanMessage(stamp, p.tolist(), v, a)
    if kind == "int_array":
        return HumanMessage(stamp, np.round(p * 10).astype(np.int64), v, a)
    if kind == "numpy_stamp":
        return HumanMessage(np.float64(stamp), p, v, a)
    if kind == "duck":
        return SimpleNamespace(stamp_s=stamp, position=p, velocity=v, acceleration=a)
    return HumanMessage(stamp, p, v, a)


def retained(gate: SampleGate) -> list[bytes]:
    """The delay line's retained samples, oldest first, each row's bytes."""
    line = gate._line
    head, count = (int(value) for value in line._ring)
    slots = line._packed.shape[0]
    return [line._packed[(head + i) % slots].tobytes() for i in range(count)]


def memory(gate: SampleGate) -> tuple:
    """Everything of the gate's state a later message or query reads."""
    line = gate._line
    kept = gate.memory
    last = (  # the newest sample's position, velocity and flag: meaningful with a newest stamp
        ()
        if gate.newest_stamp_s is None
        else (kept.last_position.tobytes(), kept.last_velocity.tobytes(), kept.informative[0])
    )
    return (
        gate.accepted, gate.rejected_non_finite, gate.rejected_shape, gate.rejected_stale,
        gate.rejected_future, gate.newest_stamp_s, gate.stale_threshold_s, gate.size,
        line.first_time, line.oldest_time, line.newest_time, line._packed.shape,
        kept.counts.tobytes(), *last, retained(gate),
    )  # fmt: skip


def answers(gate: SampleGate, times: list[float]) -> list[tuple]:
    """The gate's references at ``times``, each with its sample's bytes."""
    result = []
    for t in times:
        reference = gate.reference(t)
        sample = reference.sample
        arrays = () if sample is None else (
            sample.time, sample.position.tobytes(), sample.velocity.tobytes(),
            sample.acceleration.tobytes(),
        )  # fmt: skip
        result.append((reference.fresh, reference.age_s, reference.newest_stamp_s, arrays))
    return result


def assert_same(compiled: SampleGate, python: SampleGate, t: float) -> None:
    assert memory(compiled) == memory(python)
    newest = python.newest_stamp_s
    times = [t, t + 0.5] if newest is None else [t, t + 0.5, newest + 0.05, newest + 0.0517]
    assert answers(compiled, times) == answers(python, times)


@st.composite
def sequences(draw):
    """Ticks of (time [s], messages as (kind, stamp step [s], six values), pass now_s, clear)."""
    values = st.lists(
        st.floats(-5.0, 5.0, allow_nan=False, width=32), min_size=6, max_size=6
    ).map(np.array)
    message = st.tuples(st.sampled_from(KINDS), st.sampled_from([0.001, 0.002, 0.01]), values)
    tick = st.tuples(
        st.lists(message, max_size=4), st.booleans(), st.integers(0, 30).map(lambda k: k == 0)
    )
    return draw(st.lists(tick, min_size=1, max_size=60))


@HYP
@given(sequences(), st.sampled_from([0.05, 0.3, 10.0]), st.booleans())
def test_the_compiled_receive_equals_the_python_path(ticks, capacity_s, extrapolate):
    compiled, python = gates(capacity_s, extrapolate)
    t = stamp = 0.0
    for messages, pass_now, clear in ticks:
        t += 0.01
        arrivals = []
        for kind, step, values in messages:
            stamp = min(stamp + step, t)
            newest = python.newest_stamp_s
            arrivals.append(build(kind, stamp, stamp if newest is None else newest, t, values))
        now = t if pass_now else None
        assert compiled.receive(arrivals, now_s=now) == python.receive(arrivals, now_s=now)
        if clear:
            compiled.clear(t - 0.005)
            python.clear(t - 0.005)
        assert_same(compiled, python, t)


FAULTS = ("valid",) * 4 + ("nan", "inf", "future", "duplicate", "older", "nan_stamp")


def test_the_compiled_receive_takes_every_verdict_and_the_ring_growth(monkeypatch):
    """A long stream (the ring grows from 64 slots) with every fault the compiled call judges:
    each verdict is reached on the compiled path, and the gates stay equal throughout."""
    verdicts = []
    entry = sample_gate._receive_checked()

    def spy(*arguments):
        verdict = entry(*arguments)
        verdicts.append(verdict)
        return verdict

    monkeypatch.setattr(sample_gate, "_receive_checked", lambda: spy)
    compiled, python = gates(capacity_s=10.0, extrapolate=False)
    rng = np.random.default_rng(7)
    for j in range(1, 301):
        t = j * 0.005
        kind = FAULTS[j % len(FAULTS)]
        newest = python.newest_stamp_s
        values = rng.uniform(-1.0, 1.0, 6)
        message = build(kind, t, t if newest is None else newest, t, values)
        assert compiled.receive([message], now_s=t) == python.receive([message], now_s=t)
        assert_same(compiled, python, t)
    assert compiled._line._packed.shape[0] > 64  # the ring grew, through the Python path
    taken = set(verdicts)
    assert {
        sample_gate._OK, sample_gate._NON_FINITE, sample_gate._FUTURE, sample_gate._STALE,
        sample_gate.NOT_PUSHED,
    } <= taken  # fmt: skip
    assert verdicts.count(sample_gate._OK) >= 40


@pytest.mark.parametrize(
    ("kind", "compiled"),
    [("valid", True), ("duck", False), ("numpy_stamp", False), ("strided", False),
     ("no_velocity", False), ("list", False)],
)  # fmt: skip
def test_only_a_message_of_the_step_types_takes_the_compiled_call(kind, compiled, monkeypatch):
    calls = []
    entry = sample_gate._receive_checked()
    monkeypatch.setattr(sample_gate, "_receive_checked", lambda: calls.append(kind) or entry)
    gate = SampleGate(DIMENSION, 0.05, max_age_s=1.0)
    first = gate.receive([build("valid", 0.0, 0.0, 0.0, np.zeros(6))], now_s=0.0)
    assert first.accepted == 1 and calls == []  # the line's first sample: the Python path
    report = gate.receive([build(kind, 0.01, 0.0, 0.01, np.arange(6.0))], now_s=0.01)
    assert report.accepted == 1
    assert calls == ([kind] if compiled else [])
