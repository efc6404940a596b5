"""Install cost of safesync: time of ``pip install <checkout>`` into a fresh venv and its size.

Run: ``python benchmarks/bench_install.py [--extra test]`` (about 1-2 min; uses the pip
configuration of the machine, e.g. a local wheel cache). Prints one JSON object: install
seconds, venv size in MB, and the largest installed distributions.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def folder_mb(path: Path) -> float:
    files = (p for p in path.rglob("*") if p.is_file() and not p.is_symlink())
    return sum(p.stat().st_size for p in files) / 1e6


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--extra", default=None, help="install .[EXTRA] instead of .")
    args = parser.parse_args()
    target = str(ROOT) if args.extra is None else f"{ROOT}[{args.extra}]"
    with tempfile.TemporaryDirectory() as tmp:
        venv = Path(tmp) / "venv"
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
        start = time.perf_counter()
        subprocess.run([str(venv / "bin" / "pip"), "install", "--quiet", target], check=True)
        seconds = time.perf_counter() - start
        site = next((venv / "lib").glob("python3*/site-packages"))
        sizes = {p.name: folder_mb(p) for p in site.iterdir() if p.is_dir()}
        largest = dict(sorted(sizes.items(), key=lambda item: -item[1])[:8])
        print(json.dumps({
            "target": "." if args.extra is None else f".[{args.extra}]",
            "install_s": round(seconds, 1),
            "venv_mb": round(folder_mb(venv), 1),
            "largest_mb": {k: round(v, 1) for k, v in largest.items()},
        }, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
