"""The settings engine: one checker per value, one section per dataclass.

Every settings section is a frozen dataclass whose fields carry their rule in
``typing.Annotated`` metadata: ``k_r: Annotated[float, Number(rules.K_R)]``. That one
declaration is read three times:

* by :class:`Section` when a YAML document (or a mapping) is validated: every problem is
  reported at once, located ``file:line: dotted.key: rule, got value``, with did-you-mean for
  unknown keys and options;
* by :func:`check_fields` in the dataclass's ``__post_init__`` when a section is built in
  Python, with the same checker and the same words (``controller.k_r: must be ...``);
* by :mod:`safesync.settings.schema`, which emits the JSON Schema and the Markdown reference
  from each checker's :meth:`Checker.schema` and :meth:`Checker.words`.

A field without ``Annotated`` metadata is derived (e.g. a resolved file path): the YAML does not
set it, the section's cross checks do. A section's cross checks (``checks``) see every value by
field name and may add derived entries. Old spellings of a renamed key (``renamed``) are
accepted with a warning naming the new key and the file:line.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import math
import numbers
import re
import typing
from collections.abc import Callable, Hashable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from safesync.settings.markers import AUTO, INVALID, NOMINAL, REQUIRED, ok
from safesync.settings.rules import IntegerRule, NumberRule, is_real
from safesync.settings.section_schema import section_schema
from safesync.settings.yaml_source import KeyPath, config_error, format_key_path


def describe(value: Any) -> str:
    """How a value is shown in messages: ``the string '0.1'``, ``-1.0``, ``null``."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return f"the boolean {str(value).lower()}"
    if isinstance(value, str):
        return f"the string {short(repr(value))}"
    if type(value) in (int, float):
        return repr(value)
    if isinstance(value, numbers.Integral):
        return repr(int(value))
    if isinstance(value, numbers.Real):
        return repr(float(value))
    if isinstance(value, Mapping):
        return f"a mapping {short(repr(dict(value)))}"
    if isinstance(value, list | tuple):
        return f"a list {short(repr(list(value)))}"
    if hasattr(value, "tolist"):
        return f"a list {short(repr(value.tolist()))}"
    return f"a {type(value).__name__} {short(repr(value))}"


def short(text: str, limit: int = 60) -> str:
    """``text`` cut to ``limit`` characters (``...`` marks the cut)."""
    return text if len(text) <= limit else text[: limit - 3] + "..."


def suggestion(word: str, options: Sequence[str]) -> str:
    """``; did you mean 'x'?`` for the closest option, or empty."""
    match = difflib.get_close_matches(word, list(options), n=1, cutoff=0.6)
    if not match:
        lowered = {o.lower(): o for o in options}
        match = [lowered[word.lower()]] if word.lower() in lowered else []
    return f"; did you mean {match[0]!r}?" if match else ""


class Context:
    """Collects problems and warnings, and knows where each key path came from.

    Attributes:
        name: The document's name in messages (a file name), or None for an object built in
            Python (then a message starts with the dotted key).
        line_of: Line of a key path in the document, or None.
        base_dir: Folder relative file paths are resolved against.
        check_files: Whether referenced files must exist.
        origins: Key path -> (``--set`` text, the path it set, its index).
        aliases: New key path -> the old spelling's key path it was read from (its line).
        warnings: Located warnings (old spellings), in the order found.
    """

    def __init__(
        self,
        name: str | None,
        line_of: Callable[[KeyPath], int | None] = lambda _path: None,
        base_dir: Path | None = None,
        check_files: bool = False,
    ) -> None:
        self.name = name
        self.line_of = line_of
        self.base_dir = base_dir if base_dir is not None else Path.cwd()
        self.check_files = check_files
        self.origins: dict[KeyPath, tuple[str, KeyPath, int]] = {}
        self.aliases: dict[KeyPath, KeyPath] = {}
        self.warnings: list[str] = []
        self._problems: list[tuple[tuple[int, float], str]] = []

    def report(self, path: KeyPath, message: str) -> None:
        """Record a problem at ``path`` (a dotted key is prefixed when ``path`` is not root)."""
        order, prefix = self.locate(path)
        self._problems.append((order, f"{prefix}: {message}"))

    def warn(self, path: KeyPath, message: str) -> None:
        """Record a warning at ``path``, located like a problem."""
        self.warnings.append(f"{self.locate(path)[1]}: {message}")

    def locate(self, path: KeyPath) -> tuple[tuple[int, float], str]:
        """(sort order, ``file:line: key`` or ``--set text`` prefix) of a key path."""
        origin = self._origin(path)
        if origin is not None:
            text, override_path, index = origin
            show_path = path != override_path and bool(path)
            location, order = f"--set {text}", (1, float(index))
        else:
            line = self._line(path)
            show_path = bool(path)
            if self.name is None:
                location = ""
            else:
                location = self.name if line is None else f"{self.name}:{line}"
            order = (0, math.inf if line is None else line)
        if not location:
            return order, format_key_path(path)
        return order, f"{location}: {format_key_path(path)}" if show_path else location

    def report_raw(self, order_index: int, message: str) -> None:
        """Record a problem that is already fully formatted (e.g. a bad --set argument)."""
        self._problems.append(((1, order_index), message))

    @property
    def problems(self) -> list[str]:
        """All problems, file ones in line order first, then --set ones in argument order."""
        return [message for _, message in sorted(self._problems, key=lambda item: item[0])]

    def raise_problems(self) -> None:
        """Raise every problem found as one ConfigError (nothing when there is none)."""
        if self._problems:
            raise config_error(self.problems)

    def _origin(self, path: KeyPath) -> tuple[str, KeyPath, int] | None:
        for n in range(len(path), -1, -1):
            origin = self.origins.get(self.aliases.get(path[:n], path[:n]))
            if origin is not None:
                return origin
        return None

    def _line(self, path: KeyPath) -> int | None:
        for n in range(len(path), -1, -1):
            prefix = path[:n]
            line = self.line_of(self.aliases.get(prefix, prefix))
            if line is not None:
                return line
        return None


# ---------------------------------------------------------------------------------------------
# Checkers: validate and convert one value, describe it for the schema and the reference
# ---------------------------------------------------------------------------------------------


class Checker:
    """Validates and converts one value; reports problems and returns INVALID on failure."""

    def check(self, value: Any, ctx: Context, path: KeyPath) -> Any:  # pragma: no cover
        raise NotImplementedError

    def dump(self, value: Any) -> Any:
        """Plain-data form of a validated value."""
        return value

    def schema(self) -> dict[str, Any]:
        """The JSON Schema of the values accepted (what JSON Schema can say of the rule)."""
        doc = (type(self).__doc__ or "").strip().splitlines()
        return {"description": doc[0]} if doc else {}

    def words(self) -> tuple[str, str]:
        """(type, bounds or options) in words, for the Markdown reference."""
        doc = (type(self).__doc__ or "").strip().splitlines()
        return (doc[0].rstrip(".") if doc else "see the settings package"), ""


@dataclass(frozen=True)
class Number(Checker):
    """A finite real number satisfying a shared :class:`~safesync.settings.rules.NumberRule`."""

    rule: NumberRule = NumberRule()

    def check(self, value: Any, ctx: Context, path: KeyPath) -> Any:
        if not is_real(value):
            ctx.report(path, f"expected a number, got {describe(value)}")
            return INVALID
        try:
            number = float(value)
        except (OverflowError, ValueError):
            number = math.inf
        if not self.rule.accepts(number):
            ctx.report(path, f"must be {self.rule.describe()}, got {describe(value)}")
            return INVALID
        return number

    def schema(self) -> dict[str, Any]:
        schema: dict[str, Any] = {"type": "number"}
        if self.rule.lo is not None:
            schema["exclusiveMinimum" if self.rule.strict else "minimum"] = self.rule.lo
        if self.rule.hi is not None:
            schema["exclusiveMaximum" if self.rule.hi_strict else "maximum"] = self.rule.hi
        return schema

    def words(self) -> tuple[str, str]:
        return "number", self.rule.describe().replace("a finite number", "").strip() or "finite"


@dataclass(frozen=True)
class Integer(Checker):
    """An integer (an integral float such as ``25.0`` is accepted) of an IntegerRule."""

    rule: IntegerRule = IntegerRule()

    def check(self, value: Any, ctx: Context, path: KeyPath) -> Any:
        if self.rule.integral(value):
            number = int(value)
        elif is_real(value):
            ctx.report(path, f"must be {self.rule.describe()}, got {describe(value)}")
            return INVALID
        else:
            ctx.report(path, f"expected an integer, got {describe(value)}")
            return INVALID
        if not self.rule.accepts(number):
            ctx.report(path, f"must be {self.rule.describe()}, got {describe(value)}")
            return INVALID
        return number

    def schema(self) -> dict[str, Any]:
        schema: dict[str, Any] = {"type": "integer"}
        if self.rule.lo is not None:
            schema["minimum"] = self.rule.lo
        if self.rule.hi is not None:
            schema["maximum"] = self.rule.hi
        return schema

    def words(self) -> tuple[str, str]:
        return "integer", self.rule.describe().replace("an integer", "").strip()


@dataclass(frozen=True)
class Text(Checker):
    """A non-empty string, optionally matching ``pattern`` (described by ``rule``).

    Attributes:
        pattern: Python regular expression the whole string must match (also the JSON
            Schema's pattern, so it must be ECMA-262 compatible), or None.
        rule: The rule in words.
        max_bytes: Longest UTF-8 encoding accepted, or None.
        max_bytes_why: Why (shown after the limit).
    """

    pattern: str | None = None
    rule: str = "a non-empty string"
    max_bytes: int | None = None
    max_bytes_why: str = ""

    def check(self, value: Any, ctx: Context, path: KeyPath) -> Any:
        if not isinstance(value, str):
            ctx.report(path, f"expected a string, got {describe(value)}")
            return INVALID
        if not value.strip() or (
            self.pattern is not None and re.fullmatch(self.pattern, value) is None
        ):
            ctx.report(path, f"must be {self.rule}, got {short(repr(value))}")
            return INVALID
        size = len(value.encode())
        if self.max_bytes is not None and size > self.max_bytes:
            ctx.report(
                path,
                f"must be at most {self.max_bytes} bytes{self.max_bytes_why}, got {size}: "
                f"{short(repr(value))}",
            )
            return INVALID
        return value

    def schema(self) -> dict[str, Any]:
        schema: dict[str, Any] = {"type": "string", "minLength": 1}
        if self.pattern is not None:
            schema["pattern"] = f"^(?:{self.pattern})$"
        if self.max_bytes is not None:  # characters <= bytes: the byte count is the loader's
            schema["maxLength"] = self.max_bytes
        return schema

    def words(self) -> tuple[str, str]:
        words = "" if self.pattern is None else self.rule
        if self.max_bytes is not None:
            words += f"{'; ' if words else ''}at most {self.max_bytes} bytes"
        return "string", words


@dataclass(frozen=True)
class Flag(Checker):
    """A boolean (``true``/``false``)."""

    def check(self, value: Any, ctx: Context, path: KeyPath) -> Any:
        if not isinstance(value, bool | np.bool_):
            ctx.report(path, f"expected true or false, got {describe(value)}")
            return INVALID
        return bool(value)

    def schema(self) -> dict[str, Any]:
        return {"type": "boolean"}

    def words(self) -> tuple[str, str]:
        return "boolean", ""


@dataclass(frozen=True)
class Choice(Checker):
    """One string out of ``options``."""

    options: tuple[str, ...]

    def check(self, value: Any, ctx: Context, path: KeyPath) -> Any:
        if isinstance(value, str) and value in self.options:
            return value
        message = f"must be one of {', '.join(self.options)}; got {describe(value)}"
        if isinstance(value, str):
            message += suggestion(value, self.options)
        ctx.report(path, message)
        return INVALID

    def schema(self) -> dict[str, Any]:
        return {"enum": list(self.options)}

    def words(self) -> tuple[str, str]:
        return "one of", ", ".join(f"`{o}`" for o in self.options)


@dataclass(frozen=True)
class Vector(Checker):
    """A list of elements (numbers by default) of a given length (or one of ``lengths``)."""

    element: Checker = Number()
    lengths: tuple[int, ...] | None = None
    what: str = "numbers"

    def check(self, value: Any, ctx: Context, path: KeyPath) -> Any:
        if hasattr(value, "tolist") and not isinstance(value, str | bytes):  # numpy arrays
            value = value.tolist()
        count = "" if self.lengths is None else " or ".join(map(str, self.lengths)) + " "
        if not isinstance(value, list | tuple):
            ctx.report(path, f"expected a list of {count}{self.what}, got {describe(value)}")
            return INVALID
        if self.lengths is not None and len(value) not in self.lengths:
            ctx.report(
                path, f"must have {count.strip()} elements, got {len(value)}: {describe(value)}"
            )
            return INVALID
        if not value:
            ctx.report(path, f"must be a non-empty list of {self.what}, got an empty list")
            return INVALID
        items = tuple(self.element.check(v, ctx, (*path, i)) for i, v in enumerate(value))
        return items if ok(*items) else INVALID

    def dump(self, value: Any) -> Any:
        return [self.element.dump(v) for v in value]

    def schema(self) -> dict[str, Any]:
        schema = {"type": "array", "items": self.element.schema(), "minItems": 1}
        if self.lengths is not None:
            schema["minItems"], schema["maxItems"] = min(self.lengths), max(self.lengths)
        return schema

    def words(self) -> tuple[str, str]:
        kind, bounds = self.element.words()
        size = "" if self.lengths is None else " of " + " or ".join(map(str, self.lengths))
        return f"list{size} of {kind}", bounds


@dataclass(frozen=True)
class ScalarOrVector(Checker):
    """A number (times identity) or a list of numbers (a diagonal)."""

    element: Number

    def check(self, value: Any, ctx: Context, path: KeyPath) -> Any:
        if isinstance(value, list | tuple) or (hasattr(value, "tolist") and not is_real(value)):
            return Vector(self.element).check(value, ctx, path)
        if not is_real(value):
            ctx.report(path, f"expected a number or a list of numbers, got {describe(value)}")
            return INVALID
        return self.element.check(value, ctx, path)

    def dump(self, value: Any) -> Any:
        return list(value) if isinstance(value, tuple) else value

    def schema(self) -> dict[str, Any]:
        element = self.element.schema()
        return {"oneOf": [element, {"type": "array", "items": element, "minItems": 1}]}

    def words(self) -> tuple[str, str]:
        kind, bounds = self.element.words()
        return f"{kind} or list of {kind}", bounds


@dataclass(frozen=True)
class MappingOf(Checker):
    """A mapping from names (non-empty strings) to values accepted by ``value``."""

    value: Checker
    what: str = "names"
    non_empty: bool = False

    def check(self, value: Any, ctx: Context, path: KeyPath) -> Any:
        if not isinstance(value, Mapping):
            ctx.report(path, f"expected a mapping of {self.what}, got {describe(value)}")
            return INVALID
        if self.non_empty and not value:
            ctx.report(path, "must name at least one parameter, got an empty mapping")
            return INVALID
        result: dict[str, Any] = {}
        for key, item in value.items():
            if not isinstance(key, str) or not key.strip():
                ctx.report((*path, key), f"{self.what} must be non-empty strings, got {key!r}")
                result[str(key)] = INVALID
                continue
            result[key] = self.value.check(item, ctx, (*path, key))
        return result if ok(*result.values()) else INVALID

    def dump(self, value: Any) -> Any:
        return {k: self.value.dump(v) for k, v in value.items()}

    def schema(self) -> dict[str, Any]:
        schema = {"type": "object", "additionalProperties": self.value.schema()}
        return {**schema, "minProperties": 1} if self.non_empty else schema

    def words(self) -> tuple[str, str]:
        kind, bounds = self.value.words()
        return f"mapping {self.what} -> {kind}", bounds


@dataclass(frozen=True)
class ScalarOrMapping(Checker):
    """A number (for every name) or a mapping name -> number."""

    element: Number

    def check(self, value: Any, ctx: Context, path: KeyPath) -> Any:
        if isinstance(value, Mapping):
            return MappingOf(self.element, "names").check(value, ctx, path)
        if not is_real(value):
            ctx.report(
                path, f"expected a number or a mapping name -> number, got {describe(value)}"
            )
            return INVALID
        return self.element.check(value, ctx, path)

    def dump(self, value: Any) -> Any:
        return dict(value) if isinstance(value, Mapping) else value

    def schema(self) -> dict[str, Any]:
        element = self.element.schema()
        return {"oneOf": [element, {"type": "object", "additionalProperties": element}]}


@dataclass(frozen=True)
class Nullable(Checker):
    """``null`` or a value accepted by ``inner``."""

    inner: Checker

    def check(self, value: Any, ctx: Context, path: KeyPath) -> Any:
        return None if value is None else self.inner.check(value, ctx, path)

    def dump(self, value: Any) -> Any:
        return None if value is None else self.inner.dump(value)

    def schema(self) -> dict[str, Any]:
        return {"anyOf": [self.inner.schema(), {"type": "null"}]}

    def words(self) -> tuple[str, str]:
        kind, bounds = self.inner.words()
        return f"{kind} or null", bounds


@dataclass(frozen=True)
class AutoOr(Checker):
    """The word ``auto`` or a value accepted by ``inner``."""

    inner: Checker

    def check(self, value: Any, ctx: Context, path: KeyPath) -> Any:
        if isinstance(value, str) and value == AUTO:
            return AUTO
        if isinstance(value, str):
            ctx.report(
                path,
                f"expected a number, got {describe(value)} (or 'auto': designed from "
                "robot.nominal)",
            )
            return INVALID
        return self.inner.check(value, ctx, path)

    def dump(self, value: Any) -> Any:
        return value if isinstance(value, str) and value == AUTO else self.inner.dump(value)

    def schema(self) -> dict[str, Any]:
        return {"anyOf": [{"const": AUTO}, self.inner.schema()]}

    def words(self) -> tuple[str, str]:
        kind, bounds = self.inner.words()
        return f"`auto` or {kind}", bounds


@dataclass(frozen=True)
class WordOr(Checker):
    """The fixed word ``word`` (its meaning in ``meaning``) or a value accepted by ``inner``."""

    word: str
    meaning: str
    inner: Checker

    def check(self, value: Any, ctx: Context, path: KeyPath) -> Any:
        if isinstance(value, str) and value == self.word:
            return self.word
        if isinstance(value, str):
            kind, _ = self.inner.words()
            ctx.report(
                path,
                f"expected {kind} or '{self.word}' ({self.meaning}), got {describe(value)}"
                + suggestion(value, (self.word,)),
            )
            return INVALID
        return self.inner.check(value, ctx, path)

    def dump(self, value: Any) -> Any:
        return value if isinstance(value, str) and value == self.word else self.inner.dump(value)

    def schema(self) -> dict[str, Any]:
        return {"anyOf": [{"const": self.word}, self.inner.schema()]}

    def words(self) -> tuple[str, str]:
        kind, bounds = self.inner.words()
        return f"`{self.word}` or {kind}", bounds


@dataclass(frozen=True)
class InitialVector(Checker):
    """a list of numbers, one number, a mapping parameter name -> number, or `nominal`"""

    def check(self, value: Any, ctx: Context, path: KeyPath) -> Any:
        if isinstance(value, str) and value == NOMINAL:
            return NOMINAL
        if isinstance(value, Mapping):
            return MappingOf(Number(), "parameter names", non_empty=True).check(value, ctx, path)
        if is_real(value):
            return Number().check(value, ctx, path)
        if isinstance(value, str):
            ctx.report(
                path,
                f"must be a list of numbers, one number, a mapping parameter name -> number, or "
                f"'nominal'; got {describe(value)}",
            )
            return INVALID
        return Vector().check(value, ctx, path)

    def dump(self, value: Any) -> Any:
        if isinstance(value, tuple):
            return list(value)
        if isinstance(value, Mapping):
            return dict(value)
        return value


# ---------------------------------------------------------------------------------------------
# Sections: the dataclass is the schema
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class DumpWith:
    """``Annotated`` metadata: the plain-data form of a key computed from the whole section
    (e.g. a file written as its resolved absolute path)."""

    function: Callable[[Any], Any]


@dataclass(frozen=True)
class Key:
    """One key of a section, read from its dataclass field.

    Attributes:
        name: The key (also the dataclass attribute).
        checker: Validator / converter of the value.
        default: Value when the key is absent; :data:`REQUIRED` if it must be given.
        dump: Custom plain-data form, given the whole section object (None = checker.dump).
    """

    name: str
    checker: Checker
    default: Any = REQUIRED
    dump: Callable[[Any], Any] | None = None

    @property
    def section_default(self) -> bool:
        """The default is a whole section (documented as "(section defaults)")."""
        return dataclasses.is_dataclass(self.default) and not isinstance(self.default, type)


@functools.cache
def section_keys(cls: type) -> tuple[Key, ...]:
    """The keys of a section dataclass: its fields annotated with a checker, in field order."""
    hints = typing.get_type_hints(cls, include_extras=True)
    keys = []
    for f in dataclasses.fields(cls):
        metadata = getattr(hints[f.name], "__metadata__", ())
        checkers = [m for m in metadata if isinstance(m, Checker)]
        if not checkers:
            continue
        dump = next((m.function for m in metadata if isinstance(m, DumpWith)), None)
        default = f.default
        if default is dataclasses.MISSING:
            factory = f.default_factory
            default = REQUIRED if factory is dataclasses.MISSING else factory()
        keys.append(Key(f.name, checkers[0], default, dump))
    return tuple(keys)


# A cross-field check: (values by field name, the raw mapping, ctx, section path). It may add
# derived entries to ``values`` (passed to the dataclass) or set entries to INVALID.
CrossCheck = Callable[[dict[str, Any], Mapping[Hashable, Any], Context, KeyPath], None]


def build(cls: type, values: Mapping[str, Any]) -> Any:
    """An instance of the section ``cls`` from values the engine has validated: its
    ``__post_init__`` checks are skipped (they would repeat the engine's), derived fields are
    computed by the class's ``_derive`` if it has one."""
    if not dataclasses.is_dataclass(cls):
        return cls(**values)
    instance = object.__new__(cls)
    for f in dataclasses.fields(cls):
        if f.name in values:
            value = values[f.name]
        elif f.default is not dataclasses.MISSING:
            value = f.default
        elif f.default_factory is not dataclasses.MISSING:
            value = f.default_factory()
        else:
            raise TypeError(f"{cls.__name__}: no value for {f.name!r}")  # pragma: no cover
        object.__setattr__(instance, f.name, value)
    derive = getattr(instance, "_derive", None)
    if derive is not None:
        derive()
    return instance


@dataclass(frozen=True)
class Section(Checker):
    """A mapping with a fixed set of keys, built into the section dataclass ``cls``.

    Attributes:
        cls: The section dataclass (its annotated fields are the keys; its ``SECTION_CHECKS``
            are its cross-field checks).
        checks: Further checks the loader makes (files that must exist, paths resolved
            against the document's folder), after the class's.
        note: Text after the section's name in messages (`` (source: circle)``).

    The old spellings of renamed keys are the class's ``RENAMED`` (old -> new), accepted with a
    warning for one release.
    """

    cls: type
    checks: tuple[CrossCheck, ...] = ()
    note: str = ""

    @property
    def renamed(self) -> Mapping[str, str]:
        """Old spelling -> new key."""
        return getattr(self.cls, "RENAMED", {})

    @property
    def fields(self) -> tuple[Key, ...]:
        """The keys of the section."""
        return section_keys(self.cls)

    def keys(self) -> list[str]:
        """The key names, in order."""
        return [f.name for f in self.fields]

    def check(self, value: Any, ctx: Context, path: KeyPath) -> Any:
        where = f"{format_key_path(path)}{self.note}" if path else "the top level"
        label = f"in {where}" if path else "at the top level"
        if isinstance(value, self.cls):  # built in Python: it checked itself
            return value
        if value is None and all(f.default is not REQUIRED for f in self.fields):
            value = {}
        if not isinstance(value, Mapping):
            ctx.report(
                path,
                f"expected a mapping with keys {', '.join(self.keys())}, got {describe(value)}",
            )
            return INVALID
        value = self._renamed(value, ctx, path)
        known = {f.name: f for f in self.fields}
        valid = True
        for key in value:
            if key not in known:
                valid = False
                ctx.report(
                    (*path, key),
                    f"unknown key {key!r} {label}; valid: {', '.join(self.keys())}"
                    + suggestion(str(key), [*self.keys(), *self.renamed]),
                )
        values: dict[str, Any] = {}
        for f in self.fields:
            if f.name in value:
                values[f.name] = f.checker.check(value[f.name], ctx, (*path, f.name))
            elif f.default is REQUIRED:
                ctx.report(path, f"missing required key {f.name!r} {label}")
                values[f.name] = INVALID
            else:
                values[f.name] = f.default
        for check in (*getattr(self.cls, "SECTION_CHECKS", ()), *self.checks):
            check(values, value, ctx, path)
        if not valid or not ok(*values.values()):
            return INVALID
        return build(self.cls, values)

    def _renamed(self, value: Mapping, ctx: Context, path: KeyPath) -> Mapping:
        """``value`` with each old spelling moved to its new key (a warning each).

        An old or new spelling may be a dotted path inside the section (``RENAMED`` of the
        top level: ``"simulation.integrator": "plant.integrator"``, a key moved to another
        section); the mappings along the new path are made when the document has none.
        """
        old_keys = [old for old in self.renamed if _nested(value, old.split(".")) is not _ABSENT]
        if not old_keys:
            return value
        value = _copied_along(value, [old.split(".") for old in old_keys])
        for old in old_keys:
            new = self.renamed[old]
            old_parts, new_parts = old.split("."), new.split(".")
            old_path, new_path = (*path, *old_parts), (*path, *new_parts)
            old_set, new_set = old_path in ctx.origins, new_path in ctx.origins
            given = _nested(value, new_parts) is not _ABSENT
            if given and not (old_set or new_set):  # both spellings in the file
                ctx.report(
                    old_path,
                    f"is the old name of {format_key_path(new_path)}, which is given too; "
                    f"give {new!r} only",
                )
                _pop_nested(value, old_parts)
                continue
            ctx.warn(
                old_path,
                f"renamed to {format_key_path(new_path)} (the old name works for one release)",
            )
            item = _pop_nested(value, old_parts)
            if (not given or (old_set and not new_set)) and _set_nested(value, new_parts, item):
                ctx.aliases[new_path] = old_path  # a --set wins over the file
        return value

    def dump(self, value: Any) -> Any:
        return {
            f.name: f.dump(value) if f.dump is not None else f.checker.dump(getattr(value, f.name))
            for f in self.fields
        }

    def schema(self) -> dict[str, Any]:
        return section_schema(self)

    def words(self) -> tuple[str, str]:
        return "section", "see below"


_ABSENT = object()
"""What :func:`_nested` returns for a key path the document does not hold."""


def _nested(value: Any, parts: Sequence[str]) -> Any:
    """The entry at the key path ``parts`` of nested mappings, or ``_ABSENT``."""
    for part in parts:
        if not isinstance(value, Mapping) or part not in value:
            return _ABSENT
        value = value[part]
    return value


def _copied_along(value: Mapping, paths: Sequence[Sequence[str]]) -> dict:
    """``value`` as a dict whose mappings along each of ``paths`` are copies (the renames
    below change them, not the caller's document)."""
    top = dict(value)
    for parts in paths:
        here = top
        for part in parts[:-1]:
            here[part] = dict(here[part])
            here = here[part]
    return top


def _pop_nested(value: dict, parts: Sequence[str]) -> Any:
    """Removes and returns the entry at ``parts`` (present, along copied mappings); a mapping
    left empty by it stays (an empty section is the default one)."""
    for part in parts[:-1]:
        value = value[part]
    return value.pop(parts[-1])


def _set_nested(value: dict, parts: Sequence[str], item: Any) -> bool:
    """Sets the entry at ``parts``, making (copied) mappings along the way; False (nothing
    set) when a value on the way is not a mapping (its own check reports it)."""
    for part in parts[:-1]:
        inner = value.get(part)
        if inner is None:
            inner = {}
        elif not isinstance(inner, Mapping):
            return False
        value[part] = inner = dict(inner)
        value = inner
    value[parts[-1]] = item
    return True


@dataclass(frozen=True)
class Tagged(Checker):
    """A mapping whose ``tag`` key selects one of several sections (e.g. ``human.source``)."""

    tag: str
    variants: Mapping[str, Section]

    def check(self, value: Any, ctx: Context, path: KeyPath) -> Any:
        where = format_key_path(path)
        if any(isinstance(value, v.cls) for v in self.variants.values()):
            return value
        if not isinstance(value, Mapping):
            ctx.report(path, f"expected a mapping with a {self.tag!r} key, got {describe(value)}")
            return INVALID
        if self.tag not in value:
            ctx.report(
                path,
                f"missing required key {self.tag!r} in {where} (one of {', '.join(self.variants)})",
            )
            return INVALID
        kind = Choice(tuple(self.variants)).check(value[self.tag], ctx, (*path, self.tag))
        if kind is INVALID:
            return INVALID
        return self.variants[kind].check(value, ctx, path)

    def dump(self, value: Any) -> Any:
        return self.variants[getattr(value, self.tag)].dump(value)

    def schema(self) -> dict[str, Any]:
        return {"oneOf": [v.schema() for v in self.variants.values()]}

    def words(self) -> tuple[str, str]:
        return "section", f"by `{self.tag}`, see below"


# ---------------------------------------------------------------------------------------------
# The same rules for a section built in Python
# ---------------------------------------------------------------------------------------------


class Validated:
    """Base of every section dataclass: ``__post_init__`` checks each field with its checker
    (and the section's pure cross checks, ``SECTION_CHECKS``), converting the values as the
    YAML loader does, and raises one :class:`~safesync.exceptions.ConfigError` listing every
    problem, each ``dotted.key: rule, got value`` (``KEY`` is the section's dotted path)."""

    KEY: ClassVar[KeyPath] = ()
    SECTION_CHECKS: ClassVar[tuple[CrossCheck, ...]] = ()
    RENAMED: ClassVar[Mapping[str, str]] = {}

    def __post_init__(self) -> None:
        check_fields(self)

    def _derive(self) -> None:
        """Compute derived fields (a hook; nothing by default)."""


def check_fields(section: Any) -> None:
    """Validate and normalize a section built in Python (see :class:`Validated`).

    Raises:
        ConfigError: Listing every problem.
    """
    cls = type(section)
    ctx = Context(None)
    path = cls.KEY
    keys = section_keys(cls)
    names = {key.name for key in keys}
    values: dict[str, Any] = {
        f.name: getattr(section, f.name)
        for f in dataclasses.fields(cls)
        if f.init and f.name not in names
    }
    raw: dict[str, Any] = {}
    for key in keys:
        value = getattr(section, key.name)
        if value is None and key.default is None:
            values[key.name] = None
            continue
        if _differs(value, key.default):
            raw[key.name] = value  # what the caller gave (a default is not "given")
        values[key.name] = key.checker.check(value, ctx, (*path, key.name))
    for check in cls.SECTION_CHECKS:
        check(values, raw, ctx, path)
    ctx.raise_problems()
    for name, value in values.items():
        object.__setattr__(section, name, value)
    section._derive()


def _differs(value: Any, default: Any) -> bool:
    """``value`` is not the default (an array compared elementwise counts as different)."""
    if default is REQUIRED:
        return True
    try:
        return bool(value != default)
    except (TypeError, ValueError):
        return True
