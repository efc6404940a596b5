"""Files and functions a reader can hold (issue 15): no module of ``src/safesync`` over
MAX_FILE_LINES lines and no function over MAX_FUNCTION_LINES (signature, docstring and body;
the house style aims at about 80)."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SOURCES = sorted((ROOT / "src" / "safesync").rglob("*.py"))
MAX_FILE_LINES = 900
MAX_FUNCTION_LINES = 100


def test_the_sources_are_found():
    assert len(SOURCES) > 100  # the measure below would pass on an empty list


def test_no_module_is_over_the_file_limit():
    long = {
        str(p.relative_to(ROOT)): n
        for p in SOURCES
        if (n := len(p.read_text(encoding="utf-8").splitlines())) > MAX_FILE_LINES
    }
    assert not long, f"modules over {MAX_FILE_LINES} lines: {long}"


def test_no_function_is_over_the_function_limit():
    long = {}
    for path in SOURCES:
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                first = min([node.lineno, *(d.lineno for d in node.decorator_list)])
                lines = (node.end_lineno or node.lineno) - first + 1
                if lines > MAX_FUNCTION_LINES:
                    long[f"{path.relative_to(ROOT)}:{node.lineno} {node.name}"] = lines
    assert not long, f"functions over {MAX_FUNCTION_LINES} lines: {long}"
