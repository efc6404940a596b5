"""A k_r x k1 gain grid on the planar paper arm: which gains keep the bounds and track best?

One sweep (``safesync.sweep``) over the velocity gain k_r and the barrier gain k1; writes
``sweeps/gain_grid/`` with the results table and a heat map per metric (the median over seeds
in each cell, the runs that did not complete counted in red). The same study from the shell:

    safesync sweep configs/paper_planar2dof_tuned.yaml --grid controller.k_r=0.05,0.1,0.5,2 \\
        --grid controller.k1=0.2,0.8,2,5

Run: ``python examples/gain_grid.py --duration 20``
"""

from __future__ import annotations

import argparse
from pathlib import Path

from safesync.sweep import SweepSpec, run_sweep

CONFIG = Path(__file__).resolve().parents[1] / "configs" / "paper_planar2dof_tuned.yaml"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=20.0, help="simulated time [s]")
    parser.add_argument("--k-r", type=float, nargs="+", default=[0.05, 0.1, 0.5, 2.0])
    parser.add_argument("--k1", type=float, nargs="+", default=[0.2, 0.8, 2.0, 5.0])
    parser.add_argument("--threads", type=int, default=1, help="threads of a batch of runs")
    parser.add_argument("--workers", type=int, default=None, help="processes (default: all)")
    parser.add_argument("--out", type=Path, default=Path("sweeps") / "gain_grid")
    args = parser.parse_args(argv)

    spec = SweepSpec.from_file(
        CONFIG,
        [f"simulation.duration={args.duration}"],
        {"grid": {"controller.k_r": args.k_r, "controller.k1": args.k1}},
    )
    result = run_sweep(spec, args.out, workers=args.workers, threads=args.threads, series=False)
    table = result.table
    metric = "rms_epT_last10s"
    print(f"{len(table)} runs in {result.folder}; {metric} [m] (x: did not complete)")
    print("k_r \\ k1 " + "".join(f"{k1:>9.3g}" for k1 in args.k1))
    for k_r in args.k_r:
        cells = []
        for k1 in args.k1:
            row = table[(table["controller.k_r"] == k_r) & (table["controller.k1"] == k1)].iloc[0]
            cells.append(f"{row[metric]:9.4f}" if row["status"] == "completed" else f"{'x':>9}")
        print(f"{k_r:8.3g} " + "".join(cells))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
