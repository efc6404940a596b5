"""How often does the design fail over many plausible plants? 100 seeds of a nominal model
perturbed by +-20 % (masses, inertias, centres of mass, lengths) on the planar paper arm.

The controller starts from the nominal model's estimates (``initial.zeta_j: nominal``,
``initial.zeta_y: nominal``), as an engineer with the manufacturer's URDF would; each seed draws
a different nominal model (``robot.nominal.spread``, seeded by the experiment's ``seed``). One
sweep (``safesync.sweep``, summaries only); prints the fraction of runs that completed with the
bounds kept, the worst bound ratio and the spread of the final kinematic estimate error.

Run: ``python examples/nominal_monte_carlo.py --duration 20 --seeds 100``
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from safesync.sweep import SweepSpec, run_sweep

CONFIG = Path(__file__).resolve().parents[1] / "configs" / "paper_planar2dof_tuned.yaml"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=20.0, help="simulated time [s]")
    parser.add_argument("--seeds", type=int, default=100, help="perturbed nominal models")
    parser.add_argument("--spread", type=float, default=0.2, help="relative perturbation")
    parser.add_argument("--threads", type=int, default=1, help="threads of a batch of runs")
    parser.add_argument("--workers", type=int, default=None, help="processes (default: all)")
    parser.add_argument("--out", type=Path, default=Path("sweeps") / "nominal_monte_carlo")
    args = parser.parse_args(argv)

    spec = SweepSpec.from_file(
        CONFIG,
        [
            f"simulation.duration={args.duration}",
            f"robot.nominal={{spread: {args.spread}}}",
            "initial.zeta_j=nominal",
            "initial.zeta_y=nominal",
            "initial.zeta_y_convention=base",
        ],
        {"seeds": args.seeds},
    )
    result = run_sweep(
        spec, args.out, workers=args.workers, threads=args.threads, series=False, figures=False
    )
    table = result.table
    kept = (table["status"] == "completed") & table["bounds_respected"].fillna(False).astype(bool)
    ratio = table["max_abs_ep_over_km.max"].to_numpy(dtype=float)
    error = table["zeta_j_max_rel_err"].to_numpy(dtype=float)
    print(f"{len(table)} perturbed nominal models (+-{100 * args.spread:.0f} %) in {result.folder}")
    print(f"completed with the bounds kept: {kept.mean():.0%}")
    print(f"worst max |e_p,i| / k_m,i: {np.nanmax(ratio):.3f}")
    print(
        "final zeta_j error (max over parameters): median "
        f"{np.nanmedian(error):.3%}, 95th percentile {np.nanpercentile(error, 95):.3%}"
    )
    return 0 if len(table) == args.seeds else 1


if __name__ == "__main__":
    raise SystemExit(main())
