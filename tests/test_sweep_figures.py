"""Sweep figures: one series per combination of the other grid keys, faults marked."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402

from safesync.sweep import figures  # noqa: E402


def _table(delays, variants, seeds=2):
    rows = []
    for T in delays:
        for variant in variants:
            for seed in range(seeds):
                status = "fault" if (T, variant, seed) == (0.9, "paper", 1) else "completed"
                value = T + (1.0 if variant == "paper" else 0.0) + 0.01 * seed
                rows.append({"delay.T": T, "controller.variant": variant, "seed": seed,
                             "status": status, "rms_ep_last10s": value})  # fmt: skip
    return pd.DataFrame(rows)


def test_one_series_per_other_key_value_with_its_medians(tmp_path, monkeypatch):
    table = _table([0.0, 0.45, 0.9], ["paper", "predictive"])
    drawn = {}
    monkeypatch.setattr(figures, "_save", lambda fig, path: drawn.setdefault("fig", fig))
    figures.plot_metric_against_key(table, "rms_ep_last10s", "RMS", "delay.T", "t",
                                    tmp_path / "x.png", group_by=["controller.variant"])
    ax = drawn["fig"].axes[0]
    medians = {line.get_color(): line.get_ydata() for line in ax.get_lines()
               if line.get_linestyle() == "-"}  # fmt: skip
    assert len(medians) == 2
    expected = {  # the median over the completed seeds, computed here from the table's rule
        "paper": [1.005, 1.455, 1.9],  # T = 0.9: seed 1 faulted, only seed 0 counts
        "predictive": [0.005, 0.455, 0.905],
    }
    got = sorted(np.round(v, 6).tolist() for v in medians.values())
    assert got == sorted(expected.values())
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "controller.variant=paper" in labels and "controller.variant=predictive" in labels
    assert "fault" in labels
    plt.close(drawn["fig"])


@pytest.mark.parametrize("count", [1, figures.MAX_SERIES + 1])
def test_no_keys_or_too_many_combinations_draw_one_median(count):
    table = _table([0.0, 0.5], [f"v{i}" for i in range(count)], seeds=1)
    series = figures._series(table, ["controller.variant"] if count > 1 else [])
    assert len(series) == 1 and series[0][1].all()


def test_series_are_the_rows_of_each_combination():
    table = _table([0.0, 0.5], ["a", "b"], seeds=3)
    series = figures._series(table, ["controller.variant"])
    assert [name for name, _ in series] == ["controller.variant=a", "controller.variant=b"]
    for name, mask in series:
        assert set(table["controller.variant"][mask]) == {name[-1]}
        assert mask.sum() == 6
