"""docs/equations.md is true: every function it names exists, the step runs it, and the Python
API it names reaches the same compiled body.

The call graph is read from the source (``ast``): from a function, every called name is resolved
in that function's module globals (``f(...)``, ``module.f(...)``), or on its class for
``self.f(...)``; numba dispatchers are followed through their Python source, and
``entry_point(f, ...)`` counts as a call of ``f`` (also through an attribute
``self.g = entry_point(f, ...)`` set in the class's ``__init__``).
"""

from __future__ import annotations

import ast
import dataclasses
import importlib
import inspect
import re
import textwrap
from pathlib import Path

import pytest

from safesync.control import checked_step, step_kernel
from safesync.control.synchronization_controller import SynchronizationController

ROOT = Path(__file__).resolve().parents[1]
TABLE = ROOT / "docs" / "equations.md"
PACKAGES = ("model.", "control.", "simulation.", "human.", "experiment.")
CONTROLLER_ROWS = ("control.", "model.kernels.")


def table_rows() -> list[tuple[str, str, str, str]]:
    """The 4-column rows of the table (header and separator excluded)."""
    rows = []
    for line in TABLE.read_text(encoding="utf-8").splitlines():
        if not line.startswith("| ") or line.startswith("| paper |"):
            continue
        cells = [c.strip() for c in re.split(r"(?<!\\)\|", line)[1:-1]]
        assert len(cells) == 4, line
        rows.append(tuple(cells))
    assert len(rows) >= 20
    return rows


def dotted_names(cell: str) -> list[str]:
    """Backticked names of safesync objects in a cell (``model.plant.RigidBodyPlant...``)."""
    return [n for n in re.findall(r"`([A-Za-z_][\w.]*)`", cell) if n.startswith(PACKAGES)]


def resolve(name: str) -> object:
    """The object ``safesync.<name>``: the longest importable module, then attributes."""
    parts = name.split(".")
    for split in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module("safesync." + ".".join(parts[:split]))
        except ModuleNotFoundError:
            continue
        for attribute in parts[split:]:
            if hasattr(obj, attribute):
                obj = getattr(obj, attribute)
            elif dataclasses.is_dataclass(obj) and attribute in {
                f.name for f in dataclasses.fields(obj)
            }:
                obj = dataclasses.fields(obj)  # a field without a class attribute
            else:
                raise AssertionError(f"docs/equations.md names {name}: no attribute {attribute}")
        return obj
    raise AssertionError(f"docs/equations.md names {name}: no such module")


def python_function(obj: object):
    """The plain Python function behind a dispatcher, property or method (or None)."""
    if isinstance(obj, property):
        obj = obj.fget
    obj = getattr(obj, "py_func", obj)
    return obj if inspect.isfunction(obj) else None


def entry_point_attributes(owner: type) -> dict[str, object]:
    """``self.<name> = entry_point(f, ...)`` assignments of ``owner.__init__``: name -> f."""
    init = python_function(owner.__dict__.get("__init__"))
    if init is None:
        return {}
    aliases = {}
    for node in ast.walk(ast.parse(textwrap.dedent(inspect.getsource(init)))):
        if (
            isinstance(node, ast.Assign)
            and isinstance(node.value, ast.Call)
            and isinstance(node.value.func, ast.Name)
            and node.value.func.id == "entry_point"
            and node.value.args
        ):
            target, first = node.targets[0], node.value.args[0]
            if (
                isinstance(target, ast.Attribute)
                and isinstance(first, ast.Attribute)
                and isinstance(first.value, ast.Name)
            ):
                module = init.__globals__[first.value.id]
                aliases[target.attr] = getattr(module, first.attr)
    return aliases


def callees(function, owner: type | None) -> list[tuple[object, type | None]]:
    """The resolvable objects called by ``function`` (see the module docstring)."""
    source = textwrap.dedent(inspect.getsource(function))
    namespace = function.__globals__
    found = []
    for node in ast.walk(ast.parse(source)):
        if not isinstance(node, ast.Call):
            continue
        targets = [node.func]
        if isinstance(node.func, ast.Name) and node.func.id == "entry_point" and node.args:
            targets.append(node.args[0])
        for target in targets:
            if isinstance(target, ast.Name) and target.id in namespace:
                found.append((namespace[target.id], None))
            elif isinstance(target, ast.Attribute) and isinstance(target.value, ast.Name):
                base = target.value.id
                if base == "self" and owner is not None and hasattr(owner, target.attr):
                    found.append((getattr(owner, target.attr), owner))
                elif base == "self" and owner is not None:
                    alias = entry_point_attributes(owner).get(target.attr)
                    if alias is not None:
                        found.append((alias, None))
                elif base in namespace and hasattr(namespace[base], target.attr):
                    value = namespace[base]
                    found.append(
                        (getattr(value, target.attr), value if inspect.isclass(value) else None)
                    )
    return found


def reachable(root: object, owner: type | None = None) -> set[int]:
    """ids of every function (dispatchers and their Python functions) reachable from root."""
    seen: set[int] = set()
    stack = [(root, owner)]
    while stack:
        obj, cls = stack.pop()
        function = python_function(obj)
        if function is None or id(function) in seen:
            continue
        seen.add(id(function))
        seen.add(id(obj))
        if not (function.__module__ or "").startswith("safesync"):
            continue
        if cls is None and "." in function.__qualname__:
            cls = getattr(inspect.getmodule(function), function.__qualname__.split(".")[0], None)
        stack.extend(callees(function, cls))
    return seen


STEP = reachable(checked_step.checked_step)


def test_the_step_reaches_its_laws_through_the_controller():
    """SynchronizationController.step_into (``step`` its wrapper) runs checked_step, which
    runs the step's two halves, compute and commit."""
    reached = reachable(SynchronizationController.__init__)
    assert id(checked_step.checked_step) in reached
    for half in (step_kernel.compute_step, step_kernel.commit_step):
        assert id(python_function(half)) in STEP
        assert id(python_function(half)) in reached


@pytest.mark.parametrize("row", table_rows(), ids=lambda row: row[1] + " " + row[0][:30])
def test_every_row_names_what_runs(row):
    _paper, _equation, in_step, api = row
    compiled = dotted_names(in_step)
    for name in compiled:
        function = python_function(resolve(name))
        assert function is not None, f"{name} is not a function"
        assert id(function) in STEP, f"{name} is not called by the compiled step"
    for name in dotted_names(api):
        obj = resolve(name)
        if not compiled or not name.startswith(CONTROLLER_ROWS) or inspect.isclass(obj):
            continue
        if inspect.ismodule(obj) or isinstance(obj, property) or python_function(obj) is None:
            continue
        # The Python API of a controller law reaches one of the row's compiled functions.
        reached = reachable(obj)
        assert any(id(python_function(resolve(c))) in reached for c in compiled), (
            f"{name} does not call {compiled}: a second body?"
        )


def test_the_table_names_every_compiled_law_of_the_step():
    """Conversely, every compiled function of the control laws that the step runs is in the
    table (nothing runs that the theory page does not show)."""
    named = {id(python_function(resolve(n))) for row in table_rows() for n in dotted_names(row[2])}
    law_modules = (
        "barrier",
        "damped_inverse",
        "null_space",
        "torque_law",
        "update_laws",
        "integral_window",
        "history_stack",
    )
    missing = []
    for module_name in law_modules:
        module = importlib.import_module(f"safesync.control.{module_name}")
        for attribute, value in vars(module).items():
            function = python_function(value)
            if (
                function is not None
                and function.__module__ == module.__name__
                and not attribute.startswith("_")
                and id(function) in STEP
                and id(function) not in named
            ):
                missing.append(f"control.{module_name}.{attribute}")
    assert not missing, missing
