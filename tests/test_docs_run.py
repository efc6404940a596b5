"""Docs that run: every fenced ``python`` and shell (``bash``, ``sh``, ``shell``, ``console``) block
of README.md and docs/*.md is executed, so a snippet that raises fails CI.

* a Python block runs as one script and must exit 0;
* a shell block runs line by line (``\\`` continues a line, ``#`` comments are ignored) with this
  venv's ``safesync`` and ``python`` first on PATH, in a scratch folder where ``configs``,
  ``robots`` and ``examples`` link to the checkout's; each command must exit 0 or 1 (1 is the
  documented status of a run that stops on a fault or a failed check) and print no traceback;
* an HTML comment on the line before the fence changes that: ``<!-- docs-test: skip (why) -->``
  never runs the block (e.g. the CI command itself), ``<!-- docs-test: slow -->`` runs it only
  with ``-m slow``.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
SHELLS = {"bash", "sh", "shell", "console"}
FENCE = re.compile(r"^```(\w+)\s*$")
MARKER = re.compile(r"<!--\s*docs-test:\s*(skip|slow)\b")


def blocks():
    """(file, line, language, code, marker) of every tagged block."""
    for path in DOCS:
        lines = path.read_text(encoding="utf-8").splitlines()
        k = 0
        while k < len(lines):
            match = FENCE.match(lines[k])
            if match and match.group(1) in SHELLS | {"python"}:
                end = next(j for j in range(k + 1, len(lines)) if lines[j].startswith("```"))
                before = lines[k - 1] if k else ""
                marker = MARKER.search(before)
                yield (path.relative_to(ROOT), k + 1, match.group(1),
                       "\n".join(lines[k + 1 : end]), marker.group(1) if marker else None)
                k = end
            k += 1


def params():
    out = []
    for path, line, language, code, marker in blocks():
        marks = []
        if marker == "skip":
            marks.append(pytest.mark.skip(reason=f"{path}:{line} is marked docs-test: skip"))
        elif marker == "slow":
            marks.append(pytest.mark.slow)
        out.append(pytest.param(language, code, id=f"{path}:{line}", marks=marks))
    return out


@pytest.fixture
def scratch(tmp_path):
    for name in ("configs", "robots", "examples"):
        (tmp_path / name).symlink_to(ROOT / name)
    return tmp_path


def environment() -> dict[str, str]:
    env = dict(os.environ)
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    env.pop("PYTHONPATH", None)
    return env


def commands(code: str) -> list[str]:
    joined = re.sub(r"\\\n\s*", " ", code)
    lines = [line.split(" #")[0].strip() for line in joined.splitlines()]
    return [line.removeprefix("$ ") for line in lines if line and not line.startswith("#")]


def test_the_docs_have_runnable_blocks():
    languages = {language for _, _, language, _, _ in blocks()}
    assert {"python", "bash"} <= languages


@pytest.mark.parametrize("language, code", params())
def test_block_runs(language, code, scratch):
    if language == "python":
        done = subprocess.run([sys.executable, "-c", code], cwd=scratch, env=environment(),
                              capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, done.stderr[-3000:]
        return
    for command in commands(code):
        done = subprocess.run(["bash", "-c", command], cwd=scratch, env=environment(),
                              capture_output=True, text=True, timeout=900)
        assert done.returncode in (0, 1), f"{command}\n{done.stderr[-3000:]}"
        assert "Traceback" not in done.stderr, f"{command}\n{done.stderr[-3000:]}"
