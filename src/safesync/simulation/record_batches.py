"""K records in one: the compiled step's named-tuple records stacked along a leading axis.

A batched engine runs K controllers (or plants) in lockstep with one compiled call. Each of
their records (:class:`~safesync.control.step_kernel.StepInputs`, ``StepSettings``,
``ControllerState``, ...) becomes one record of the same class whose every field has a leading
dimension K (:func:`stack_records`): an array field of shape ``s`` becomes ``(K, *s)``, a
scalar field (a gain, a flag, a count) an array of shape ``(K,)`` of its type. Inside numba,
the record of member k is the named tuple of the views ``field[k]``, built without copying by
the function :func:`row_view` makes for the record's class; numba types ``field[k]`` of a
C-contiguous ``(K, *s)`` array as a C-contiguous array of shape ``s`` and an element of a
``(K,)`` array as the scalar's own type, so the compiled step called on a row view is the same
compiled code as the one-by-one run's, with the same arithmetic.

The per-member Python objects can share the batch's memory: :func:`member_views` gives the
record of member k as numpy views, so a controller whose state is replaced by its view sees
the batch advance it.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from typing import NamedTuple, TypeVar

import numpy as np
from numba import njit

from safesync.exceptions import InputError

Record = TypeVar("Record", bound=NamedTuple)


def _stacked_field(name: str, values: Sequence[object]) -> np.ndarray:
    first = values[0]
    if isinstance(first, np.ndarray):
        shapes = {np.shape(v) for v in values}
        if len(shapes) != 1:
            raise InputError(
                f"cannot batch field {name!r}: its arrays have different shapes {sorted(shapes)}"
            )
        return np.ascontiguousarray(np.stack(values), dtype=first.dtype)
    if isinstance(first, (bool, np.bool_)):
        return np.array(values, dtype=np.bool_)
    if isinstance(first, (int, np.integer)):
        return np.array(values, dtype=np.int64)
    return np.array(values, dtype=np.float64)


def stack_records(records: Sequence[Record]) -> Record:
    """One record of the same class whose fields stack ``records``' along a leading axis K.

    Args:
        records: K >= 1 records of one named-tuple class; array fields of equal shapes.

    Returns:
        The batch (new, C-contiguous arrays; scalars become (K,) arrays of bool, int64 or
        float64, the types numba gives the Python scalars).

    Raises:
        InputError: No records, records of different classes, or array fields whose shapes
            differ (the members cannot share one batch).
    """
    if not records:
        raise InputError("cannot batch zero records")
    kind = type(records[0])
    if any(type(r) is not kind for r in records):
        raise InputError(f"cannot batch records of different classes with {kind.__name__}")
    return kind(
        *(_stacked_field(name, [getattr(r, name) for r in records]) for name in kind._fields)
    )


def member_views(batch: Record, k: int) -> Record:
    """The record of member ``k`` of ``batch`` as numpy views (writes reach the batch).

    A scalar field is returned as a 0-d view only for arrays; a (K,) field gives its element
    (a numpy scalar), which the records treat as the scalar it stacked.
    """
    return type(batch)(*(field[k] for field in batch))


@functools.cache
def row_view(record_type: type) -> object:
    """A compiled function ``view(batch, k)``: the ``record_type`` of the views ``field[k]``.

    Generated from ``record_type._fields`` (a field added to a record is picked up without an
    edit here); compiled on first use, not cached on disk (it has no source file), which costs
    well under a second.
    """
    fields = record_type._fields
    body = ", ".join(f"batch.{name}[k]" for name in fields)
    name = f"{record_type.__name__.lower()}_row"
    source = f"def {name}(batch, k):\n    return record_type({body})\n"
    namespace: dict[str, object] = {"record_type": record_type}
    exec(compile(source, f"<row_view {record_type.__name__}>", "exec"), namespace)  # noqa: S102
    return njit(namespace[name])
