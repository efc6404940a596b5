"""K records in one: the compiled step's named-tuple records stacked along a leading axis.

A batched engine runs K controllers (or plants) in lockstep with one compiled call. Each of
their records (:class:`~safesync.control.step_kernel.StepInputs`, ``StepSettings``,
``ControllerState``, ...) becomes one record of the same class whose every field has a leading
dimension K (:func:`stack_records`): an array field of shape ``s`` becomes ``(K, *s)``, a
scalar field (a gain, a flag, a count) an array of shape ``(K,)`` of its type. Inside numba,
the record of member k is the named tuple of the rows ``field[k]``, built without copying by
the function :func:`row_view` makes for the record's class: the row of a C-contiguous
``(K, *s)`` array is a C-contiguous array of shape ``s`` (:func:`borrowed_row`) and the row of a
``(K,)`` array the scalar of its type, the types the one-by-one run's records have, so the
compiled step called on a row view is the same compiled code as the one-by-one run's, with the
same arithmetic.

The rows are *borrowed*: they hold no reference to the batch's memory (their meminfo is null),
so numba's reference counting, which every compiled function does on every array of the records
it receives (an atomic increment and decrement each, about 60 arrays per controller record set),
costs a test of a null pointer instead of an atomic operation on a counter that all K members'
rows share. A borrowed row is valid while its batch array is alive: inside the compiled call
that received the batch, which holds it, and never returned from it.

The per-member Python objects can share the batch's memory: :func:`member_views` gives the
record of member k as numpy views, so a controller whose state is replaced by its view sees
the batch advance it.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any, Protocol, Self, TypeVar

import numpy as np
from numba import njit, types
from numba.core import cgutils
from numba.core.errors import TypingError
from numba.extending import intrinsic, overload
from numba.np.arrayobj import make_array, populate_array

from safesync.exceptions import InputError


class _NamedTupleRecord(Protocol):
    """What this module uses of a named-tuple record class (``typing.NamedTuple``)."""

    _fields: tuple[str, ...]  # (a class attribute; pyright models it as an instance one)

    @classmethod
    def _make(cls, iterable: Iterable[Any]) -> Self: ...

    def __iter__(self) -> Iterator[Any]: ...


Record = TypeVar("Record", bound=_NamedTupleRecord)


def _stacked_field(name: str, values: Sequence[object]) -> np.ndarray:
    first = values[0]
    if isinstance(first, np.ndarray):
        arrays = [np.asarray(v) for v in values]
        shapes = {a.shape for a in arrays}
        if len(shapes) != 1:
            raise InputError(
                f"cannot batch field {name!r}: its arrays have different shapes {sorted(shapes)}"
            )
        return np.ascontiguousarray(np.stack(arrays), dtype=first.dtype)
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
    return kind._make(
        _stacked_field(name, [getattr(r, name) for r in records]) for name in kind._fields
    )


def member_views(batch: Record, k: int) -> Record:
    """The record of member ``k`` of ``batch`` as numpy views (writes reach the batch).

    A scalar field is returned as a 0-d view only for arrays; a (K,) field gives its element
    (a numpy scalar), which the records treat as the scalar it stacked.
    """
    return type(batch)._make(field[k] for field in batch)


def _borrowed_view_codegen(axis: int):
    """Code of ``array[k]`` (axis 0) or ``array[:, k]`` (axis 1) with a null meminfo."""

    def codegen(context, builder, signature, args):
        array_type, index_type = signature.args
        value, index = args
        source = make_array(array_type)(context, builder, value)
        shape = cgutils.unpack_tuple(builder, source.shape)
        strides = cgutils.unpack_tuple(builder, source.strides)
        offset = builder.mul(context.cast(builder, index, index_type, types.intp), strides[axis])
        start = builder.gep(builder.bitcast(source.data, cgutils.voidptr_t), [offset])
        view = make_array(signature.return_type)(context, builder)
        populate_array(
            view,
            data=builder.bitcast(start, source.data.type),
            shape=cgutils.pack_array(builder, shape[:axis] + shape[axis + 1 :]),
            strides=cgutils.pack_array(builder, strides[:axis] + strides[axis + 1 :]),
            itemsize=source.itemsize,
            meminfo=None,
        )
        return view._getvalue()

    return codegen


def _check_borrowed(array, k, what: str) -> None:
    if not (isinstance(array, types.Array) and array.layout == "C" and array.ndim >= 2):
        raise TypingError(f"a borrowed {what} needs a C-contiguous array of ndim >= 2, not {array}")
    if not isinstance(k, types.Integer):
        raise TypingError(f"a borrowed {what}'s index must be an integer, not {k}")


@intrinsic
def _borrowed_subarray(typingctx, array, k):
    """``array[k]`` of a C-contiguous array of ndim >= 2, with a null meminfo (see the module
    docstring): a view that no reference count keeps, or is kept by."""
    _check_borrowed(array, k, "row")
    return array.copy(ndim=array.ndim - 1, layout="C")(array, k), _borrowed_view_codegen(0)


@intrinsic
def _borrowed_subcolumn(typingctx, array, k):
    """``array[:, k]`` of a C-contiguous array of ndim >= 2, with a null meminfo (a strided
    view: layout 'A')."""
    _check_borrowed(array, k, "column")
    return array.copy(ndim=array.ndim - 1, layout="A")(array, k), _borrowed_view_codegen(1)


def borrowed_row(array: np.ndarray, k: int) -> object:
    """Row ``k`` of a batch field: ``array[k]``, borrowed (see the module docstring) when it is
    an array; the element of a (K,) array. In Python it is plain ``array[k]``."""
    return array[k]


@overload(borrowed_row)
def _borrowed_row(array, k):
    if isinstance(array, types.Array) and array.ndim == 1:
        return lambda array, k: array[k]
    return lambda array, k: _borrowed_subarray(array, k)  # type: ignore[call-arg]  # numba's @intrinsic stub keeps typingctx in the call


def borrowed_column(array: np.ndarray, k: int) -> object:
    """Column ``k`` of a time-major batch field (T, K, ...): ``array[:, k]``, borrowed (see the
    module docstring). In Python it is plain ``array[:, k]``."""
    return array[:, k]


@overload(borrowed_column)
def _borrowed_column(array, k):
    return lambda array, k: _borrowed_subcolumn(array, k)  # type: ignore[call-arg]  # as above



def _view_function(
    record_type: type[Record], accessor: Callable[[np.ndarray, int], object], kind: str
) -> Callable[[Record, int], Record]:
    fields = record_type._fields
    body = ", ".join(f"accessor(batch.{name}, k)" for name in fields)
    name = f"{record_type.__name__.lower()}_{kind}"
    source = f"def {name}(batch, k):\n    return record_type({body})\n"
    namespace: dict[str, Any] = {"record_type": record_type, "accessor": accessor}
    exec(compile(source, f"<{kind}_view {record_type.__name__}>", "exec"), namespace)  # noqa: S102
    view: Callable[[Record, int], Record] = namespace[name]  # the function the source defines
    return njit(view)


@functools.cache
def row_view(record_type: type[Record]) -> Callable[[Record, int], Record]:
    """A compiled function ``view(batch, k)``: the ``record_type`` of the borrowed rows
    ``field[k]`` (:func:`borrowed_row`) of a batch stacked along its first axis.

    Generated from ``record_type._fields`` (a field added to a record is picked up without an
    edit here); compiled on first use, not cached on disk (it has no source file), which costs
    well under a second.
    """
    return _view_function(record_type, borrowed_row, "row")


@functools.cache
def column_view(record_type: type[Record]) -> Callable[[Record, int], Record]:
    """As :func:`row_view`, for a time-major batch of series (every field (T, K, ...)): the
    ``record_type`` of the borrowed columns ``field[:, k]`` (:func:`borrowed_column`), member
    k's series, strided. A tick of K members then writes K adjacent rows of each series, not
    K rows a series' length apart (one cache line and page each)."""
    return _view_function(record_type, borrowed_column, "column")
