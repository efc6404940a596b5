"""Value rules: one definition of each rule, used by the YAML schema and by the Python API.

A rule says which numbers a setting accepts (``k_r`` is a finite number > 0) and how to say so.
The settings engine (:mod:`safesync.settings.engine`) reports a violation with the file,
line and key; the section dataclasses raise it from ``__post_init__`` naming the key. Both
ask the same rule object, so a value the YAML refuses cannot slip in through the API, and the
messages agree word for word.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import SupportsInt, TypeGuard

import numpy as np

from safesync.exceptions import InputError


def format_number(x: float) -> str:
    """``25`` for an integral value, else ``repr(float(x))``."""
    return str(int(x)) if float(x).is_integer() and abs(x) < 1e15 else repr(float(x))


def is_real(value: object) -> TypeGuard[numbers.Real]:
    """A real number, not a boolean."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool | np.bool_)


def shown(value: object) -> str:
    """A value as messages show it: ``nan``, ``-1.0``, ``'abc'`` (never ``np.float64(nan)``)."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, np.ndarray):
        return repr(value.tolist())
    return repr(value)


@dataclass(frozen=True)
class NumberRule:
    """A finite real number, optionally bounded (``> lo`` if ``strict``, else ``>= lo``; ``< hi``
    if ``hi_strict``, else ``<= hi``).

    Attributes:
        lo: Lower bound, or None.
        strict: The lower bound is excluded.
        hi: Upper bound, or None.
        hi_strict: The upper bound is excluded.
        unit: Unit shown after the bounds (e.g. ``Hz``), or empty.
    """

    lo: float | None = None
    strict: bool = False
    hi: float | None = None
    hi_strict: bool = False
    unit: str = ""

    def describe(self) -> str:
        """``a finite number > 0 and <= 1000000 Hz``."""
        parts = []
        if self.lo is not None:
            parts.append(f"{'>' if self.strict else '>='} {format_number(self.lo)}")
        if self.hi is not None:
            parts.append(f"{'<' if self.hi_strict else '<='} {format_number(self.hi)}")
        text = "a finite number" + ("" if not parts else " " + " and ".join(parts))
        return f"{text} {self.unit}" if self.unit and parts else text

    def accepts(self, number: float) -> bool:
        """True when the float ``number`` satisfies the rule."""
        if not math.isfinite(number):
            return False
        if self.lo is not None and (number <= self.lo if self.strict else number < self.lo):
            return False
        return not (
            self.hi is not None and (number >= self.hi if self.hi_strict else number > self.hi)
        )

    def check(self, value: object, key: str) -> float:
        """``value`` as a float.

        Raises:
            InputError: ``key: must be <rule>, got <value>``.
        """
        if not is_real(value):
            raise InputError(f"{key}: must be {self.describe()}, got {shown(value)}")
        try:
            number = float(value)
        except (OverflowError, ValueError):
            number = math.inf
        if not self.accepts(number):
            raise InputError(f"{key}: must be {self.describe()}, got {shown(value)}")
        return number

    def check_each(self, values: object, key: str, size: int | None = None) -> np.ndarray:
        """A vector whose every entry satisfies the rule, as a float array.

        Args:
            values: A sequence or array (a scalar is refused: broadcast it before).
            key: Name in messages.
            size: Required length, or None.

        Raises:
            InputError: Not a 1-D sequence of real numbers, wrong length, or an entry breaks
                the rule (``key[i]: must be ...``).
        """
        array = np.asarray(values)
        wrong_size = size is not None and array.size != size
        if array.ndim != 1 or array.dtype.kind not in "iuf" or wrong_size:
            expected = "numbers" if size is None else f"{size} numbers"
            raise InputError(f"{key}: expected {expected}, got {shown(values)}")
        for i, number in enumerate(array.astype(float).tolist()):
            if not self.accepts(number):
                raise InputError(f"{key}[{i}]: must be {self.describe()}, got {shown(number)}")
        return array.astype(float)


@dataclass(frozen=True)
class IntegerRule:
    """An integer (an integral float such as ``25.0`` is accepted), optionally in [lo, hi].

    Attributes:
        lo: Smallest value, or None.
        hi: Largest value, or None.
    """

    lo: int | None = None
    hi: int | None = None

    def describe(self) -> str:
        """``an integer >= 1 and <= 100000``."""
        parts = []
        if self.lo is not None:
            parts.append(f">= {self.lo}")
        if self.hi is not None:
            parts.append(f"<= {self.hi}")
        return "an integer" + ("" if not parts else " " + " and ".join(parts))

    def integral(self, value: object) -> TypeGuard[SupportsInt]:
        """True when ``value`` is an integer or an integral finite float (not a boolean)."""
        if isinstance(value, bool | np.bool_):
            return False
        if isinstance(value, numbers.Integral):
            return True
        return is_real(value) and math.isfinite(float(value)) and float(value).is_integer()

    def accepts(self, number: int) -> bool:
        """True when the integer ``number`` is inside the bounds."""
        return (self.lo is None or number >= self.lo) and (self.hi is None or number <= self.hi)

    def check(self, value: object, key: str) -> int:
        """``value`` as an int.

        Raises:
            InputError: ``key: must be <rule>, got <value>``.
        """
        if not self.integral(value) or not self.accepts(int(value)):
            raise InputError(f"{key}: must be {self.describe()}, got {shown(value)}")
        return int(value)


FINITE = NumberRule()
"""Any finite number."""

POSITIVE = NumberRule(0.0, strict=True)
"""A finite number > 0."""

NON_NEGATIVE = NumberRule(0.0)
"""A finite number >= 0."""

FRACTION = NumberRule(0.0, hi=1.0)
"""A probability: a finite number in [0, 1]."""

OPEN_FRACTION = NumberRule(0.0, hi=1.0, hi_strict=True)
"""A finite number in [0, 1)."""
