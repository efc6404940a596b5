"""The supervisor's fast input test against its general form and against numba's own typing:
``is_step_tick`` says yes exactly when ``checked_tick_inputs`` takes the tick's inputs without
refusing them, with a float t after the last step and a list of messages, and numba types each
vector as the steady tick's compiled entry point was compiled for (a 1-D float64 C array, the
sizes checked here: the entry point skips numba's type dispatch). So the steady tick, which
skips the general form, never takes an input the general form would have converted or refused,
nor one its compiled call would misread."""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from safesync.exceptions import InputError
from safesync.safety.tick_values import checked_tick_inputs, is_step_tick

SIZES = (3, 2, 2)  # nq, n, m (a continuous joint: nq = n + 1)
SHAPES = tuple((size,) for size in SIZES)

HYP = settings(max_examples=15, deadline=None, derandomize=True)


VECTOR_KINDS = (
    "step", "float32", "int", "bool", "complex", "size", "2d", "strided", "subclass", "list",
    "read_only", "fortran_2d", "zero_d",
)  # fmt: skip


def _vector(data: st.DataObject, size: int, kind: str) -> object:
    """A candidate for one input vector of ``kind``: of the step's type ("step", "read_only")
    or close to it (another dtype, size, shape, a strided view, a subclass, a list), with
    finite or non-finite values."""
    values = data.draw(
        st.lists(
            st.floats(allow_nan=True, allow_infinity=True, width=64), min_size=size,
            max_size=size,
        )  # fmt: skip
    )
    base = np.array(values, dtype=float)
    if kind == "float32":
        return np.zeros(size, dtype=np.float32)
    if kind == "int":
        return np.arange(size, dtype=np.int64)
    if kind == "bool":
        return np.ones(size, dtype=bool)
    if kind == "complex":
        return base.astype(complex)
    if kind == "size":
        return np.zeros(size + 1)
    if kind == "2d":
        return base.reshape(1, size)
    if kind == "fortran_2d":
        return np.asfortranarray(np.repeat(base, 2).reshape(size, 2))
    if kind == "zero_d":
        return np.array(1.0)
    if kind == "strided":
        return np.repeat(base, 2)[::2]
    if kind == "subclass":
        return base.view(type("Sub", (np.ndarray,), {}))
    if kind == "list":
        return values
    if kind == "read_only":
        base.flags.writeable = False
    return base


def _compiled_type_fits(value: object, size: int) -> bool:
    """Whether the steady tick's entry point reads ``value`` as it is: an ndarray (not a
    subclass, the general form's rule) that numba types as float64[::1] (read-only or not),
    of ``size`` entries."""
    if type(value) is not np.ndarray:
        return False
    typ = numba.typeof(value)
    return (
        typ.dtype == numba.float64 and typ.ndim == 1 and typ.layout == "C"
        and value.shape[0] == size
    )  # fmt: skip


T_KINDS = ("nan", "inf", "-inf", "int", "bool", "float64_scalar", "str", "equal_to_last")
MESSAGE_KINDS = ("tuple", "str", "none", "list_of_one")
CASES = [
    ("none", "step"), ("last", "none"),
    *(("t", kind) for kind in T_KINDS), *(("messages", kind) for kind in MESSAGE_KINDS),
    *((name, kind) for name in ("q", "qdot", "position") for kind in VECTOR_KINDS),
]
"""(the input that is off, how): every kind of every input, each one at a time."""


def _off_time(kind: str, t: float, last: float) -> object:
    return {
        "nan": math.nan, "inf": math.inf, "-inf": -math.inf, "int": 2, "bool": True,
        "float64_scalar": np.float64(t), "str": str(t), "equal_to_last": last,
    }[kind]  # fmt: skip


@pytest.mark.parametrize(("off", "kind"), CASES)
@HYP
@given(data=st.data())
def test_is_step_tick_is_exactly_the_inputs_checked_tick_inputs_takes_as_they_are(
    off, kind, data
):
    last = data.draw(st.floats(-2.0, 2.0))
    t = last + data.draw(st.floats(1e-9, 1.0))
    if off == "t":
        t = _off_time(kind, t, last)
    if off == "last":
        last = None
    messages = (
        {"tuple": (), "str": "ab", "none": None, "list_of_one": [object()]}[kind]
        if off == "messages" else []
    )  # fmt: skip
    q, qdot, position = (
        _vector(data, size, kind if off == name else "step")
        for name, size in zip(("q", "qdot", "position"), SIZES, strict=True)
    )
    fast = is_step_tick(t, q, qdot, position, messages, last, SHAPES)  # type: ignore[arg-type]
    try:
        inputs = checked_tick_inputs(t, q, qdot, position, messages, last, SHAPES)  # type: ignore[arg-type]
    except InputError:
        assert not fast
        return
    vectors = zip((q, qdot, position), SIZES, strict=True)
    fits = all(_compiled_type_fits(v, size) for v, size in vectors)
    expected = fits and type(t) is float and type(messages) is list and last is not None
    assert fast == expected, (t, last, type(q), type(messages))
    if fast:  # taken as they are (the same objects), finiteness as the general form tests it
        assert inputs.t is t
        assert all(a is b for a, b in zip(inputs[1:5], (q, qdot, position, messages), strict=True))
        finite = all(math.isfinite(v) for v in (*q, *qdot, *position))  # type: ignore[misc]
        assert inputs.finite == finite


def test_is_step_tick_refuses_the_first_tick_and_time_that_does_not_increase():
    q, v = np.zeros(3), np.zeros(2)
    assert is_step_tick(1.0, q, v, v, [], 0.5, SHAPES)
    for t, last in ((1.0, None), (0.5, 0.5), (0.4, 0.5), (math.inf, 0.5), (math.nan, 0.5)):
        assert not is_step_tick(t, q, v, v, [], last, SHAPES), (t, last)
