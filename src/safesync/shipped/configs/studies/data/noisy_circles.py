"""Writes the recorded hands of ``configs/studies/prediction_noise_planar.yaml``.

The paper's circle p_h(t) = [0.55 + 0.2 cos 0.5t, 0.25 + 0.2 sin 0.5t] [m], sampled at 100 Hz
for 60 s (the study runs 50 s plus the delay), positions only, with white Gaussian tracker
noise of standard deviation 0, 1 and 3 mm per axis (seeded: the files are reproducible bit for
bit). A camera or a motion tracker gives positions only; what a predictor makes of their noise
is what the study measures.

Run ``python configs/studies/data/noisy_circles.py`` to regenerate them (tests check that the
files are what this script writes).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

RATE_HZ = 100.0
DURATION_S = 60.0
NOISE_STD_MM = (0, 1, 3)
SEED = 7


def noisy_circle(noise_std_m: float, seed: int = SEED) -> str:
    """The CSV text of one recording (header ``t,x,y``; times in s, positions in m)."""
    t = np.arange(round(DURATION_S * RATE_HZ) + 1) / RATE_HZ
    p = np.stack([0.55 + 0.2 * np.cos(0.5 * t), 0.25 + 0.2 * np.sin(0.5 * t)], axis=1)
    p += noise_std_m * np.random.default_rng(seed).standard_normal(p.shape)
    lines = [
        f"# the paper's circle at {RATE_HZ:g} Hz, tracker noise {noise_std_m * 1e3:g} mm per "
        f"axis (seed {seed}); written by noisy_circles.py",
        "t,x,y",
    ]
    lines += [f"{a:.2f},{b:.6f},{c:.6f}" for a, b, c in zip(t, p[:, 0], p[:, 1], strict=True)]
    return "\n".join(lines) + "\n"


def file_name(noise_std_mm: int) -> str:
    return f"circle_noise_{noise_std_mm}mm.csv"


if __name__ == "__main__":
    here = Path(__file__).resolve().parent
    for mm in NOISE_STD_MM:
        (here / file_name(mm)).write_text(noisy_circle(mm * 1e-3))
