"""The experiment schema, exported: a JSON Schema for editors and the Markdown key reference.

Both are generated from the section dataclasses of :mod:`safesync.settings` (each field's
checker in its ``Annotated`` metadata describes itself), and each key's meaning and unit from
the ``Attributes:`` section of its dataclass docstring ("the dataclass is the schema"). A key
added to the schema therefore appears here by itself; ``tests/test_config_reference.py`` fails when
``docs/config_reference.md`` is not the generated text or a key has no docstring entry.

* :func:`json_schema` — ``safesync schema`` prints it; a config that starts with
  ``# yaml-language-server: $schema=<path or URL of that file>`` is validated by editors (VS Code
  with the YAML extension, neovim's yamlls, ...) while it is typed. The shipped configs point to
  ``configs/experiment.schema.json``.
* :func:`markdown_reference` — ``safesync schema --markdown``, the text of
  ``docs/config_reference.md``.

The JSON Schema describes types, options, bounds, lengths, name patterns and defaults; the
cross-key rules JSON Schema cannot express (rates that must divide, lengths that must agree,
``k_m`` or ``human``/``robot``, files that must exist, ...) are in the section's description
and checked by the loader, which reports every problem with its file and line.
"""

from __future__ import annotations

import inspect
import json
import re
from typing import Any

from safesync.settings.control_sections import SimulationConfig
from safesync.settings.engine import REQUIRED, Key, Nullable, Section, Tagged
from safesync.settings.experiment import EXPERIMENT
from safesync.settings.rules import format_number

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
# Sections (each checker describes itself: Checker.schema and Checker.words)
# ---------------------------------------------------------------------------------------------

CROSS_KEY_RULES: dict[type, str] = {}
"""Section class -> the rules between its keys that JSON Schema cannot express (in the
section's description, so an editor shows them)."""


def _default(value: Any) -> Any:
    if isinstance(value, tuple):
        return [_default(v) for v in value]
    return value


def _has_default(f: Key) -> bool:
    return f.default is not REQUIRED and not f.section_default


def section_schema(section: Section) -> dict[str, Any]:
    """The JSON Schema of one section (its keys, defaults, and rules in words)."""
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
    rules = CROSS_KEY_RULES.get(section.cls)
    if rules:
        schema["description"] = rules
    return schema


def json_schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of an experiment file."""
    schema = section_schema(EXPERIMENT)
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": SCHEMA_ID,
        "title": "safesync experiment",
        "description": "An experiment file of safesync (safesync run CONFIG). Rules between "
        "keys that JSON Schema cannot express are in each section's description and are checked "
        "by the loader; see docs/config_reference.md.",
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
        return format_number(value)
    return str(value)


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def sections() -> list[tuple[str, Section]]:
    """Every section of the schema with its dotted path, in document order (tagged variants as
    ``human (source: circle)``)."""
    out: list[tuple[str, Section]] = []

    def visit(path: str, checker: Any) -> None:
        while isinstance(checker, Nullable):
            checker = checker.inner
        if isinstance(checker, Section):
            out.append((path, checker))
            for f in checker.fields:
                visit(f"{path}.{f.name}" if path else f.name, f.checker)
        elif isinstance(checker, Tagged):
            for name, variant in checker.variants.items():
                out.append((f"{path} ({checker.tag}: {name})", variant))
                for f in variant.fields:
                    visit(f"{path}.{f.name}", f.checker)

    visit("", EXPERIMENT)
    return out


def markdown_reference() -> str:
    """The text of ``docs/config_reference.md``."""
    lines = [
        "# Experiment file reference",
        "",
        "<!-- Generated by `safesync schema --markdown` from the schema in",
        "     src/safesync/settings/; tests/test_config_reference.py keeps it true.",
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
        docs = field_docs(section.cls)
        lines += [f"## `{path or 'top level'}`", ""]
        summary = (inspect.getdoc(section.cls) or "").split("\n\n")[0].replace("\n", " ")
        if summary and path:
            lines += [summary, ""]
        if section.cls in CROSS_KEY_RULES:
            lines += [CROSS_KEY_RULES[section.cls], ""]
        renamed = getattr(section.cls, "RENAMED", {})
        if renamed:
            old = ", ".join(f"`{o}` (now `{n}`)" for o, n in renamed.items())
            lines += [f"Old spellings, accepted with a warning for one release: {old}.", ""]
        lines += [
            "| key | type | unit | default | bounds / options | meaning |",
            "|---|---|---|---|---|---|",
        ]
        for f in section.fields:
            kind, bounds = f.checker.words()
            meaning = docs.get(f.name, "")
            default = (
                "required"
                if f.default is REQUIRED
                else "(section defaults)"
                if f.section_default
                else f"`{_fmt(f.default)}`"
            )
            lines.append(
                f"| `{f.name}` | {_cell(kind)} | {_cell(_unit(meaning))} | {default} | "
                f"{_cell(bounds)} | {_cell(meaning)} |"
            )
        lines.append("")
    return "\n".join(lines)


CROSS_KEY_RULES[SimulationConfig] = (
    "plant_rate must be an integer multiple of control_rate (within a relative 1e-9), and "
    "duration x plant_rate at most 1e9 plant steps: checked by the loader (JSON Schema cannot "
    "express divisibility of non-integers)."
)
