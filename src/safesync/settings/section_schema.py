"""The JSON Schema of one settings section, and the meaning of each key from its docstring.

Each field's checker describes itself (``Checker.schema``); this module adds the key's meaning
and unit, read from the ``Attributes:`` section of the dataclass docstring, and its default.
It imports only :mod:`safesync.settings.markers`, so that the engine can call it.
"""

from __future__ import annotations

import inspect
import re
from typing import Any

from safesync.settings.markers import REQUIRED

# ---------------------------------------------------------------------------------------------
# Docstrings: meaning and unit of each key
# ---------------------------------------------------------------------------------------------


def field_docs(cls: type) -> dict[str, str]:
    """``name -> text`` from the ``Attributes:`` section of a dataclass docstring."""
    doc = inspect.getdoc(cls) or ""
    lines = doc.splitlines()
    docs: dict[str, str] = {}
    inside = False
    current = None
    for line in lines:
        if line.strip() == "Attributes:":
            inside = True
            continue
        if not inside:
            continue
        if line and not line.startswith(" "):
            break
        match = re.match(r"^    (\w+(?:, \w+)*): (.*)$", line)
        if match:  # "name: text", or "a, b, c: text" for keys sharing one description
            current = match.group(1).split(", ")
            for name in current:
                docs[name] = match.group(2).strip()
        elif current is not None and line.strip():
            for name in current:
                docs[name] += " " + line.strip()
    return docs


def unit_of(text: str) -> str:
    match = re.search(r"\[([^\]]+)\]", text)
    return match.group(1) if match else ""


# ---------------------------------------------------------------------------------------------
# Sections (each checker describes itself: Checker.schema and Checker.words)
# ---------------------------------------------------------------------------------------------


def _default(value: Any) -> Any:
    if isinstance(value, tuple):
        return [_default(v) for v in value]
    return value


def _has_default(f: Any) -> bool:
    return f.default is not REQUIRED and not f.section_default


def section_schema(section: Any) -> dict[str, Any]:
    """The JSON Schema of one :class:`~safesync.settings.engine.Section` (its keys, defaults,
    and in its description the rules between keys that JSON Schema cannot express: the
    class's ``CROSS_KEY_RULES``, so an editor shows them)."""
    docs = field_docs(section.cls)
    properties = {}
    for f in section.fields:
        schema = dict(f.checker.schema())
        if f.name in docs:
            schema["description"] = docs[f.name]
        if _has_default(f):
            schema["default"] = _default(f.default)
        properties[f.name] = schema
    required = [f.name for f in section.fields if f.default is REQUIRED]
    schema: dict[str, Any] = {
        "type": "object",
        "properties": properties,
        "additionalProperties": False,
    }
    if required:
        schema["required"] = required
    rules = getattr(section.cls, "CROSS_KEY_RULES", "")
    if rules:
        schema["description"] = rules
    return schema
