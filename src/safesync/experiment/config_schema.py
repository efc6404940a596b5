"""The experiment schema, exported: a JSON Schema for editors and the Markdown key reference.

Both are generated from the one schema of :mod:`safesync.experiment.config` (its ``_Section`` /
``_Field`` tables and their checkers), and each key's meaning and unit from the ``Attributes:``
section of its dataclass docstring ("the dataclass is the schema"). A key added to the schema
therefore appears here by itself; ``tests/test_config_reference.py`` fails when
``docs/config_reference.md`` is not the generated text or a key has no docstring entry.

* :func:`json_schema` — ``safesync schema`` prints it; a config that starts with
  ``# yaml-language-server: $schema=<path or URL of that file>`` is validated by editors (VS Code
  with the YAML extension, neovim's yamlls, ...) while it is typed. The shipped configs point to
  ``configs/experiment.schema.json``.
* :func:`markdown_reference` — ``safesync schema --markdown``, the text of
  ``docs/config_reference.md``.

The JSON Schema describes types, options, bounds and defaults; the cross-key rules (lengths that
must agree, ``k_m`` or ``human``/``robot``, files that must exist, ...) are checked by the loader,
which reports every problem with its file and line.
"""

from __future__ import annotations

import inspect
import json
import re
from typing import Any

from safesync.experiment import config as c

__all__ = ["field_docs", "json_schema", "markdown_reference", "sections"]

SCHEMA_ID = "https://safesync.invalid/experiment.schema.json"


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


def _unit(text: str) -> str:
    match = re.search(r"\[([^\]]+)\]", text)
    return match.group(1) if match else ""


# ---------------------------------------------------------------------------------------------
# One description per checker type
# ---------------------------------------------------------------------------------------------


def _number_schema(checker: c._Number) -> dict[str, Any]:
    rule = getattr(checker, "number_rule", checker)  # a shared rule (safesync.rules) or its own
    schema: dict[str, Any] = {"type": "number"}
    if rule.lo is not None:
        schema["exclusiveMinimum" if rule.strict else "minimum"] = rule.lo
    if rule.hi is not None:
        schema["exclusiveMaximum" if rule.hi_strict else "maximum"] = rule.hi
    return schema


def _integer_bounds(checker: c._Integer) -> tuple[int | None, int | None]:
    use = getattr(checker, "use", None)
    return (use.lo, getattr(use, "hi", None)) if use is not None else (checker.lo, None)


def _schema(checker: Any) -> dict[str, Any]:
    """The JSON Schema of one checker (``{}``, anything, for a checker this module does not know:
    the loader still checks it)."""
    if isinstance(checker, c._Number):
        return _number_schema(checker)
    if isinstance(checker, c._Integer):
        schema: dict[str, Any] = {"type": "integer"}
        lo, hi = _integer_bounds(checker)
        if lo is not None:
            schema["minimum"] = lo
        if hi is not None:
            schema["maximum"] = hi
        return schema
    if isinstance(checker, c._Text):
        schema = {"type": "string", "minLength": 1}
        if checker.pattern is not None:
            schema["pattern"] = f"^(?:{checker.pattern})$"
        return schema
    if isinstance(checker, c._Flag):
        return {"type": "boolean"}
    if isinstance(checker, c._Choice):
        return {"enum": list(checker.options)}
    if isinstance(checker, c._Vector):
        schema = {"type": "array", "items": _schema(checker.element), "minItems": 1}
        if checker.lengths is not None:
            schema["minItems"], schema["maxItems"] = min(checker.lengths), max(checker.lengths)
        return schema
    if isinstance(checker, c._ScalarOrVector):
        element = _schema(checker.element)
        return {"oneOf": [element, {"type": "array", "items": element, "minItems": 1}]}
    if isinstance(checker, c._Nullable):
        return {"anyOf": [_schema(checker.inner), {"type": "null"}]}
    if isinstance(checker, c._MappingOf):
        return {"type": "object", "additionalProperties": _schema(checker.value)}
    if isinstance(checker, c._Section):
        return _section_schema(checker)
    if isinstance(checker, c._Tagged):
        return {"oneOf": [_section_schema(v) for v in checker.variants.values()]}
    if type(checker).__name__ == "_AutoOr":
        return {"anyOf": [{"const": "auto"}, _schema(checker.inner)]}
    doc = inspect.getdoc(type(checker)) or ""
    return {"description": doc.splitlines()[0]} if doc else {}


def _default(value: Any) -> Any:
    if isinstance(value, tuple):
        return [_default(v) for v in value]
    return value


def _has_default(f: Any) -> bool:
    return f.default is not c._REQUIRED and f.default is not c._FROM_EMPTY


def _section_schema(section: c._Section) -> dict[str, Any]:
    docs = field_docs(section.cls) if isinstance(section.cls, type) else {}
    properties = {}
    for f in section.fields:
        schema = dict(_schema(f.checker))
        if f.name in docs:
            schema["description"] = docs[f.name]
        if _has_default(f):
            schema["default"] = _default(f.default)
        properties[f.name] = schema
    required = [f.name for f in section.fields if f.default is c._REQUIRED]
    schema = {"type": "object", "properties": properties, "additionalProperties": False}
    if required:
        schema["required"] = required
    return schema


def json_schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of an experiment file."""
    schema = _section_schema(c._EXPERIMENT)
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": SCHEMA_ID,
        "title": "safesync experiment",
        "description": "An experiment file of safesync (safesync run CONFIG). Cross-key rules "
        "are checked by the loader; see docs/config_reference.md.",
        **schema,
    }


def json_schema_text() -> str:
    """The JSON Schema as the text of ``configs/experiment.schema.json``."""
    return json.dumps(json_schema(), indent=2) + "\n"


# ---------------------------------------------------------------------------------------------
# The Markdown reference
# ---------------------------------------------------------------------------------------------


def _fmt(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, tuple | list):
        return "[" + ", ".join(_fmt(v) for v in value) + "]"
    if isinstance(value, float):
        return c._fmt_number(value)
    return str(value)


def _rule(checker: Any) -> tuple[str, str]:
    """(type, bounds or options) of a checker, in words."""
    if isinstance(checker, c._Number):
        return "number", checker.rule().replace("a finite number", "").strip() or "finite"
    if isinstance(checker, c._Integer):
        lo, hi = _integer_bounds(checker)
        words = [f">= {lo}"] * (lo is not None) + [f"<= {hi}"] * (hi is not None)
        return "integer", " and ".join(words)
    if isinstance(checker, c._Text):
        return "string", "" if checker.pattern is None else checker.rule
    if isinstance(checker, c._Flag):
        return "boolean", ""
    if isinstance(checker, c._Choice):
        return "one of", ", ".join(f"`{o}`" for o in checker.options)
    if isinstance(checker, c._Vector):
        kind, bounds = _rule(checker.element)
        size = "" if checker.lengths is None else " of " + " or ".join(map(str, checker.lengths))
        return f"list{size} of {kind}", bounds
    if isinstance(checker, c._ScalarOrVector):
        kind, bounds = _rule(checker.element)
        return f"{kind} or list of {kind}", bounds
    if isinstance(checker, c._Nullable):
        kind, bounds = _rule(checker.inner)
        return f"{kind} or null", bounds
    if isinstance(checker, c._MappingOf):
        kind, bounds = _rule(checker.value)
        return f"mapping {checker.what} -> {kind}", bounds
    if isinstance(checker, c._Section):
        return "section", "see below"
    if isinstance(checker, c._Tagged):
        return "section", f"by `{checker.tag}`, see below"
    if type(checker).__name__ == "_AutoOr":
        kind, bounds = _rule(checker.inner)
        return f"`auto` or {kind}", bounds
    doc = inspect.getdoc(type(checker)) or ""
    return (doc.splitlines()[0].rstrip(".") if doc else "see config.py"), ""


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def sections() -> list[tuple[str, c._Section]]:
    """Every section of the schema with its dotted path, in document order (tagged variants as
    ``human (source: circle)``)."""
    out: list[tuple[str, c._Section]] = []

    def visit(path: str, checker: Any) -> None:
        while isinstance(checker, c._Nullable):
            checker = checker.inner
        if isinstance(checker, c._Section):
            out.append((path, checker))
            for f in checker.fields:
                visit(f"{path}.{f.name}" if path else f.name, f.checker)
        elif isinstance(checker, c._Tagged):
            for name, variant in checker.variants.items():
                out.append((f"{path} ({checker.tag}: {name})", variant))
                for f in variant.fields:
                    visit(f"{path}.{f.name}", f.checker)

    visit("", c._EXPERIMENT)
    return out


def markdown_reference() -> str:
    """The text of ``docs/config_reference.md``."""
    lines = [
        "# Experiment file reference",
        "",
        "<!-- Generated by `safesync schema --markdown` from the schema in",
        "     src/safesync/experiment/config.py; tests/test_config_reference.py keeps it true.",
        "     Do not edit by hand: change the schema or its dataclass docstring, regenerate. -->",
        "",
        "Every key of an experiment YAML file (`safesync run CONFIG`), section by section: its "
        "type, unit, default, bounds or options, and meaning. Units: lengths in m, angles in "
        "rad, times in s, rates in Hz. A key without a default is required. Cross-key rules "
        "(vector lengths against the robot, `k_m` or `human`/`robot`, files that must exist) are "
        "checked when the file is loaded, and every problem is reported with its file and line.",
        "",
        "Editors validate a file as it is typed when its first line is",
        "`# yaml-language-server: $schema=<path>/experiment.schema.json`; `safesync schema` "
        "prints that JSON Schema (the shipped configs use `configs/experiment.schema.json`).",
        "",
    ]
    for path, section in sections():
        docs = field_docs(section.cls) if isinstance(section.cls, type) else {}
        lines += [f"## `{path or 'top level'}`", ""]
        summary = (inspect.getdoc(section.cls) or "").split("\n\n")[0].replace("\n", " ")
        if summary and path:
            lines += [summary, ""]
        lines += [
            "| key | type | unit | default | bounds / options | meaning |",
            "|---|---|---|---|---|---|",
        ]
        for f in section.fields:
            kind, bounds = _rule(f.checker)
            meaning = docs.get(f.name, "")
            default = (
                "required"
                if f.default is c._REQUIRED
                else "(section defaults)"
                if f.default is c._FROM_EMPTY
                else f"`{_fmt(f.default)}`"
            )
            lines.append(
                f"| `{f.name}` | {_cell(kind)} | {_cell(_unit(meaning))} | {default} | "
                f"{_cell(bounds)} | {_cell(meaning)} |"
            )
        lines.append("")
    return "\n".join(lines)
