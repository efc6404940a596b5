"""Direct entry points of compiled (numba) functions, for the hot loops of a simulation.

Calling a numba dispatcher costs, besides the call, the type-of of every argument to find the
compiled overload: about 0.2 us for a few arrays and 60 ns per field of a named tuple (3 to 4 us
for the controller step's records). A loop that calls one function millions of times with
arguments of the same types can look the overload up once and call its entry point, which only
unboxes the arguments.

The entry point trusts its arguments: they must have exactly the types of the example arguments
it was resolved with (dtype, number of dimensions, C-contiguity, named-tuple class). Use it only
on arrays the caller allocated itself or converted and checked, never on user input as given.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import ParamSpec, TypeVar

import numba
from numba.core.dispatcher import Dispatcher

Parameters = ParamSpec("Parameters")
Result = TypeVar("Result")


def entry_point(
    dispatcher: Dispatcher[Callable[Parameters, Result]], *example_args: object
) -> Callable[Parameters, Result]:

    """The compiled overload of ``dispatcher`` for the types of ``example_args``.

    Compiles (or loads from numba's cache) the overload without running it.

    Args:
        dispatcher: A ``numba.njit`` function.
        example_args: Arguments of the types the entry point will be called with.

    Returns:
        A callable with the dispatcher's signature that skips the type dispatch.
    """
    signature = tuple(numba.typeof(arg) for arg in example_args)
    return dispatcher.compile(signature)
