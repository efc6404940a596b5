"""How large a delay can the controller take? The delay T from 0 to 1 s on the planar paper arm
and on a 3-DoF spatial arm, one sweep each (``safesync.sweep``), on all cores.

Each sweep writes ``sweeps/delay_<robot>/`` (results.parquet / .csv, one folder per run,
figures of every metric against T with faults marked) and the table below: per T, the RMS of
the delayed error e_pT, the worst max_t |e_p,i| / k_m,i (below 1: the safety bound held) and
how each run ended. The same study from the shell:

    safesync sweep configs/paper_planar2dof_tuned.yaml --grid 'delay.T=linspace(0,1,11)'

Run: ``python examples/delay_sweep.py --duration 20``
"""

from __future__ import annotations

import argparse
from pathlib import Path

from safesync.sweep import SweepSpec, run_sweep

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
STUDIES = {
    "planar": CONFIGS / "paper_planar2dof_tuned.yaml",
    "spatial_3dof": CONFIGS / "spatial_3dof_lissajous.yaml",
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=20.0, help="simulated time [s]")
    parser.add_argument("--delays", type=int, default=11, help="delays from 0 to 1 s")
    parser.add_argument("--threads", type=int, default=1, help="threads of a batch of runs")
    parser.add_argument("--workers", type=int, default=None, help="processes (default: all)")
    parser.add_argument("--out", type=Path, default=Path("sweeps"))
    args = parser.parse_args(argv)

    for robot, config in STUDIES.items():
        spec = SweepSpec.from_file(
            config,
            [f"simulation.duration={args.duration}"],
            {"grid": {"delay.T": {"start": 0.0, "stop": 1.0, "num": args.delays}}},
        )
        result = run_sweep(
            spec, args.out / f"delay_{robot}", workers=args.workers, threads=args.threads
        )
        table = result.table
        print(f"{robot}: {len(table)} runs in {result.folder}")
        print(f"{'T [s]':>6} {'status':>10} {'rms e_pT [m]':>13} {'max |e_p|/k_m':>14}")
        for _, row in table.iterrows():
            status = row["status"] if row["status"] != "fault" else row["fault_kind"]
            rms = row.get("rms_epT_last10s", float("nan"))
            ratio = row.get("max_abs_ep_over_km.max", float("nan"))
            print(f"{row['delay.T']:6.2f} {status:>10} {rms:13.5f} {ratio:14.4f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
