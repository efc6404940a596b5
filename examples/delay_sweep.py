"""Sweep the human delay T on the UR5 scenario and tabulate how well the arm synchronizes.

For each T the experiment configs/ur5_3dof.yaml is loaded with ``delay.T`` and
``simulation.duration`` overridden (the same mechanism as ``safesync run --set``), assembled
and simulated. The table shows the RMS of the delayed error e_pT and of the true error e_p over
the second half of the run, and the worst max_t |e_p,i(t)| / k_m,i (below 1: the safety bound
held).

Run: ``python examples/delay_sweep.py --duration 10 --delays 0 0.3 0.6``
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from safesync.experiment.assembly import assemble
from safesync.experiment.config import load_experiment
from safesync.simulation.closed_loop import simulate

ROOT = Path(__file__).resolve().parents[1]


def rms(errors: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum(errors**2, axis=1)))) if errors.size else float("nan")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=10.0, help="simulated time [s]")
    parser.add_argument("--delays", type=float, nargs="+", default=[0.0, 0.15, 0.3, 0.6, 0.9],
                        help="delays T to try [s]")
    parser.add_argument("--config", type=Path, default=ROOT / "configs" / "ur5_3dof.yaml")
    args = parser.parse_args(argv)

    print(f"{'T [s]':>6} {'status':>18} {'rms e_pT [m]':>13} {'rms e_p [m]':>12} "
          f"{'max |e_p|/k_m':>14}")
    for delay in args.delays:
        config = load_experiment(args.config, [f"delay.T={delay}",
                                               f"simulation.duration={args.duration}"])
        parts = assemble(config)
        result = simulate(parts.robot.plant, parts.controller, parts.human, parts.delayed_human,
                          parts.initial_state, parts.simulation)
        s = result.series
        second_half = s["t"] >= s["t"][-1] / 2
        ratio = np.max(np.abs(s["e_p"]) / np.array(config.bounds.k_m))
        if result.completed:
            status = "completed"
        else:
            status = f"{result.fault.kind} @{result.fault.time_s:.1f}s"
        print(f"{delay:6.2f} {status:>18} {rms(s['e_pT'][second_half]):13.5f} "
              f"{rms(s['e_p'][second_half]):12.5f} {ratio:14.4f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
