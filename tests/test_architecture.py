"""The architecture is a contract (docs/architecture.md): layers that import only downward
(import-linter, configured in pyproject.toml) and no import cycle between any two modules.

Both checks read the same transitional exceptions (``ignored_imports`` of the contract), so an
exception is written once and removed once.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import grimp

ROOT = Path(__file__).resolve().parents[1]
LINT_IMPORTS = Path(sys.executable).with_name("lint-imports")


def _contract() -> dict:
    data = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    (layers,) = [c for c in data["tool"]["importlinter"]["contracts"] if c["id"] == "layers"]
    return layers


def _ignored_edges() -> set[tuple[str, str]]:
    edges = set()
    for text in _contract().get("ignored_imports", []):
        importer, imported = (part.strip() for part in text.split("->"))
        edges.add((importer, imported))
    return edges


def _lint_imports(source_root: Path, config: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [str(LINT_IMPORTS), str(config), "--no-cache", "--no-logo"],
        cwd=config.parent,
        env={"PYTHONPATH": str(source_root), "PATH": "/usr/bin:/bin"},
        capture_output=True,
        text=True,
        timeout=120,
    )


def _strongly_connected(adjacency: dict[str, list[str]]) -> list[list[str]]:
    """Tarjan's components of more than one module (iterative: no recursion limit)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    components: list[list[str]] = []
    counter = 0
    for start in sorted(adjacency):
        if start in index:
            continue
        work = [(start, iter(adjacency[start]))]
        index[start] = low[start] = counter
        counter += 1
        stack.append(start)
        on_stack.add(start)
        while work:
            node, successors = work[-1]
            advanced = False
            for successor in successors:
                if successor not in index:
                    index[successor] = low[successor] = counter
                    counter += 1
                    stack.append(successor)
                    on_stack.add(successor)
                    work.append((successor, iter(adjacency[successor])))
                    advanced = True
                    break
                if successor in on_stack:
                    low[node] = min(low[node], index[successor])
            if advanced:
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                if len(component) > 1:
                    components.append(sorted(component))
    return components


def test_the_layers_contract_is_kept():
    result = _lint_imports(ROOT / "src", ROOT / "pyproject.toml")
    assert result.returncode == 0, result.stdout + result.stderr
    assert "0 broken" in result.stdout


def test_an_upward_import_breaks_the_contract(tmp_path):
    """The contract has teeth: the law layer importing the CLI is refused, by name."""
    shutil.copytree(ROOT / "src" / "safesync", tmp_path / "src" / "safesync")
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    barrier = tmp_path / "src" / "safesync" / "control" / "barrier.py"
    barrier.write_text(barrier.read_text(encoding="utf-8") + "\nimport safesync.cli.app\n")
    result = _lint_imports(tmp_path / "src", tmp_path / "pyproject.toml")
    assert result.returncode != 0
    assert "safesync.control is not allowed to import safesync.cli" in result.stdout
    assert "safesync.control.barrier -> safesync.cli.app" in result.stdout


def test_no_import_cycle_between_modules():
    """No two modules (packages' ``__init__`` included) import each other, directly or not."""
    graph = grimp.build_graph("safesync")
    ignored = _ignored_edges()
    adjacency = {
        module: sorted(
            imported
            for imported in graph.find_modules_directly_imported_by(module)
            if (module, imported) not in ignored
        )
        for module in graph.modules
    }
    assert _strongly_connected(adjacency) == []


def test_the_cycle_finder_finds_a_cycle():
    adjacency = {"a": ["b"], "b": ["c"], "c": ["a"], "d": ["a"]}
    assert _strongly_connected(adjacency) == [["a", "b", "c"]]
    assert _strongly_connected({"a": ["b"], "b": []}) == []


def test_each_transitional_exception_is_still_needed():
    """An exception whose import is gone must leave the list (import-linter would only warn).
    (None is left since the settings package landed; the check stays for the next one.)"""
    graph = grimp.build_graph("safesync")
    stale = [
        (importer, imported)
        for importer, imported in sorted(_ignored_edges())
        if not graph.direct_import_exists(importer=importer, imported=imported)
    ]
    assert stale == [], f"ignored_imports that no longer exist: {stale}"


def test_the_model_package_loads_its_kernels_only_when_asked():
    """``safesync.model`` imports its names on first use: the structure (which the settings and
    tools that only read a robot's layout need) comes without numba; a regressor brings it."""
    probe = (
        "import sys; import safesync.model.structure; print('numba' in sys.modules); "
        "from safesync.model import KinematicRegressor; print('numba' in sys.modules)"
    )
    result = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, timeout=300, check=True
    )
    assert result.stdout.split() == ["False", "True"], result.stdout + result.stderr
    import safesync.model as model

    assert sorted(model.__all__) == sorted(model._HOMES)  # each exported name has its home
    assert all(getattr(model, name) is not None for name in model.__all__)
