"""Entries of nested mappings at dotted key paths (``plant.integrator``), for the renames of
:class:`safesync.settings.engine.Section` that move a key to another section."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

ABSENT = object()
"""What :func:`entry_at` returns for a key path the document does not hold."""


def entry_at(value: Any, parts: Sequence[str]) -> Any:
    """The entry at the key path ``parts`` of nested mappings, or ``ABSENT``."""
    for part in parts:
        if not isinstance(value, Mapping) or part not in value:
            return ABSENT
        value = value[part]
    return value


def copied_along(value: Mapping, paths: Sequence[Sequence[str]]) -> dict:
    """``value`` as a dict whose mappings along each of ``paths`` are copies (the renames
    below change them, not the caller's document)."""
    top = dict(value)
    for parts in paths:
        here = top
        for part in parts[:-1]:
            here[part] = dict(here[part])
            here = here[part]
    return top


def pop_entry(value: dict, parts: Sequence[str]) -> Any:
    """Removes and returns the entry at ``parts`` (present, along copied mappings); a mapping
    left empty by it stays (an empty section is the default one)."""
    for part in parts[:-1]:
        value = value[part]
    return value.pop(parts[-1])


def set_entry(value: dict, parts: Sequence[str], item: Any) -> bool:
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
