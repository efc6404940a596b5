"""Every command of docs/tutorial.md, run from an empty folder as a reader would.

A trailing ``# ci: FLAGS[; status N]`` comment adds FLAGS to each ``safesync run`` or
``safesync sweep`` of the line (shorter horizons) and, with ``status N``, expects exit status N
instead of 0.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from PIL import Image

ROOT = Path(__file__).resolve().parents[1]
TUTORIAL = ROOT / "docs" / "tutorial.md"


def _runs_experiments(segment: str) -> bool:
    """Whether a command segment runs experiments (``safesync run`` or ``safesync sweep``)."""
    return "safesync" in segment and (" run " in segment or " sweep " in segment)


def commands() -> list[tuple[str, int]]:
    """(command line with the CI flags, expected status) for every line of every bash block."""
    blocks = re.findall(r"```bash\n(.*?)```", TUTORIAL.read_text(), re.S)
    out = []
    for block in blocks:
        for line in block.splitlines():
            if not line.strip():
                continue
            command, _, ci = line.partition("# ci:")
            flags, _, status = ci.partition("; status")
            segments = command.rstrip().split(";")
            if flags.strip():
                segments = [f"{s} {flags.strip()}" if _runs_experiments(s) else s
                            for s in segments]
            out.append((";".join(segments), int(status) if status.strip() else 0))
    return out


def test_tutorial_commands_are_found():
    found = commands()
    assert len(found) >= 8
    assert any("animate" in c and "html" in c for c, _ in found)
    assert any(status == 1 for _, status in found)


def test_every_tutorial_command_runs(tmp_path):
    pytest.importorskip("meshcat")
    env = dict(os.environ)
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    for command, status in commands():
        result = subprocess.run(["bash", "-c", command], cwd=tmp_path, env=env,
                                capture_output=True, text=True, timeout=300)
        assert result.returncode == status, (command, result.stdout[-2000:], result.stderr[-2000:])
    runs = tmp_path / "runs" / "tutorial"
    assert (runs / "paper" / "figures" / "fig1a_errors.png").is_file()
    exact = json.loads((runs / "paper_exact" / "summary.json").read_text())
    assert exact["fault"]["kind"] == "BarrierViolation"
    from safesync.sweep import load_table

    delay = load_table(runs / "delay")
    assert len(delay) == 8 and (delay["status"] == "completed").all()
    assert sorted(set(delay["delay.T"])) == [0.0, 0.3, 0.6, 0.9]
    assert len(list((runs / "delay").glob("runs/*/summary.json"))) == 8
    assert (runs / "delay" / "figures" / "rms_ep_last10s__vs__delay.T.png").is_file()
    with Image.open(runs / "paper" / "animation.gif") as gif:
        assert gif.n_frames > 1
    assert "MeshCat.Viewer" in (runs / "ur5" / "animation.html").read_text()
