"""Figures that tell the truth: the fault is marked on every time plot and the last samples stay in
view, a divergence does not flatten a panel, unreachable intervals are shaded, titles name the
run, formats and dpi are honoured, supervised runs get their figure."""

from __future__ import annotations

import json
import struct
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.lines import Line2D
from matplotlib.patches import Polygon, Rectangle

from safesync.exceptions import ConfigError
from safesync.experiment.runner import run_experiment
from safesync.results import plots
from safesync.settings import load_experiment


@pytest.fixture(scope="module")
def faulted(tmp_path_factory):
    """The paper's exact run: it stops on a barrier fault at t = 6.61 s."""
    out = tmp_path_factory.mktemp("fig") / "paper"
    outcome = run_experiment(load_experiment("paper_planar2dof"), out, plots=True)
    fault = outcome.summary["fault"]
    context = plots.RunContext("paper_planar2dof", "planar_2dof", 0.45, fault["kind"],
                               fault["time_s"], ((6.0, 6.3),))
    return outcome, context


def fault_lines(ax, t_fault):
    return [line for line in ax.get_lines() if isinstance(line, Line2D)
            and list(line.get_xdata()) == [t_fault, t_fault]
            and line.get_color() == plots.FAULT_COLOR]


def test_the_run_faulted_as_the_paper_scenario_says(faulted):
    outcome, _ = faulted
    assert outcome.summary["fault"]["kind"] == "BarrierViolation"
    assert outcome.summary["fault"]["time_s"] == pytest.approx(6.61)
    assert set(outcome.summary["figures"]) == set(plots.FIGURES)


@pytest.mark.parametrize("name", ["errors", "estimate_norms", "torques", "zeta_j", "excitation"])
def test_every_time_plot_marks_the_fault(faulted, name):
    outcome, context = faulted
    s = outcome.result.series
    robot_names = ("joint1", "joint2")
    fig = {
        "errors": lambda: plots.plot_errors(s, np.array([0.4, 1.4]), "xy", context),
        "estimate_norms": lambda: plots.plot_estimate_norms(s, np.ones(2), np.ones(7), context),
        "torques": lambda: plots.plot_torques(s, robot_names, context),
        "zeta_j": lambda: plots.plot_kinematic_estimates(s, [0.85, 1.3], ["a", "b"], context),
        "excitation": lambda: plots.plot_excitation(s, context),
    }[name]()
    try:
        assert context.title in fig.get_suptitle()
        assert "paper_planar2dof" in fig.get_suptitle() and "T = 0.45 s" in fig.get_suptitle()
        for ax in [a for a in fig.axes if a.get_ylabel()]:
            assert fault_lines(ax, context.fault_time_s), (name, ax.get_ylabel())
            assert "[" in ax.get_ylabel() or "units" in ax.get_ylabel()  # a unit on every axis
            lo, hi = ax.get_xlim()
            assert hi > context.fault_time_s  # the fault line is inside the frame
    finally:
        plt.close(fig)


def test_error_axes_show_the_last_samples_before_the_fault(faulted):
    outcome, context = faulted
    s = outcome.result.series
    fig = plots.plot_errors(s, np.array([0.4, 1.4]), "xy", context)
    try:
        main = [ax for ax in fig.axes if ax.get_ylabel().endswith("error [m]")]
        zoom = [ax for ax in fig.axes if ax not in main]
        assert len(main) == 2 and len(zoom) == 2
        for i, ax in enumerate(main):
            peak = np.max(np.abs(np.concatenate([s["e_p"][:, i], s["e_pT"][:, i]])))
            assert ax.get_ylim()[1] >= peak and ax.get_ylim()[0] <= -peak
        for i, ax in enumerate(zoom):
            last = s["t"][-1]
            assert ax.get_xlim()[0] < last < ax.get_xlim()[1]
            lo, hi = ax.get_ylim()
            assert lo <= min(s["e_p"][-1, i], s["e_pT"][-1, i]) <= hi
            assert lo <= max(s["e_p"][-1, i], s["e_pT"][-1, i]) <= hi
    finally:
        plt.close(fig)


def test_a_diverging_torque_does_not_flatten_its_panel(faulted):
    outcome, context = faulted
    s = outcome.result.series
    peak = np.max(np.abs(s["tau"]), axis=0)
    assert np.all(peak > 1e3)  # the divergence in the last ticks before the fault
    before = np.max(np.abs(s["tau"][s["t"] < 6.0]), axis=0)
    fig = plots.plot_torques(s, ("joint1", "joint2"), context)
    try:
        for i, ax in enumerate([a for a in fig.axes if a.get_ylabel()]):
            hi = ax.get_ylim()[1]
            assert before[i] <= hi < 0.1 * peak[i]  # the controlled part fills the panel
            texts = " ".join(t.get_text() for t in ax.texts)
            assert "clipped" in texts
            markers = [line for line in ax.get_lines() if line.get_marker() == "^"]
            assert markers and np.all(np.abs(markers[0].get_ydata()) <= hi)
    finally:
        plt.close(fig)


def test_robust_limit_keeps_ordinary_data_whole():
    rng = np.random.default_rng(0)
    values = rng.normal(size=1000)
    limit, clipped = plots.robust_limit(values)
    assert not clipped and limit >= np.max(np.abs(values))
    values[-3:] = [1e4, -2e4, 3e4]
    limit, clipped = plots.robust_limit(values)
    assert clipped and np.max(np.abs(values[:-3])) * 0.5 < limit < 10
    assert plots.robust_limit(values, floor=50.0)[0] == 50.0


def test_unreachable_intervals_are_shaded_at_the_delayed_time(faulted):
    outcome, context = faulted
    fig = plots.plot_errors(outcome.result.series, np.array([0.4, 1.4]), "xy", context)
    try:
        ax = fig.axes[0]
        xs = [(p.get_x(), p.get_x() + p.get_width()) if isinstance(p, Rectangle)
              else tuple(np.asarray(p.get_xy())[:, 0][[0, 2]])
              for p in ax.patches if isinstance(p, Polygon | Rectangle)]
        assert any(np.isclose(lo, 6.45) and np.isclose(hi, 6.75) for lo, hi in xs), xs
    finally:
        plt.close(fig)


def test_the_runner_shades_what_the_preflight_finds(faulted):
    """The paper circle leaves the workspace (|p_h| < 0.45 m) once a cycle: the runner's context
    must carry such an interval inside the simulated span, as computed from the closed form."""
    from safesync.assembly.assembly import assemble
    from safesync.preflight.preflight import unreachable_intervals

    parts = assemble(load_experiment("paper_planar2dof"))
    found = unreachable_intervals(parts.robot.plant, parts.human, 20.0, parts.initial_state.q)
    t = np.linspace(0, 20, 20001)
    p = np.column_stack([0.55 + 0.2 * np.cos(0.5 * t), 0.25 + 0.2 * np.sin(0.5 * t)])
    outside = np.linalg.norm(p, axis=1) < 0.45
    start = t[np.argmax(outside)]
    assert found and abs(found[0].start_s - start) <= 0.11  # 10 Hz sampling


def test_formats_and_dpi(tmp_path, faulted):
    outcome, context = faulted
    written = plots.write_figures(tmp_path, outcome.result.series, np.array([0.4, 1.4]), "xy",
                                  ("joint1", "joint2"), np.ones(2), np.ones(7), ["a", "b"],
                                  context, ("png", "svg", "pdf"), 72.0)
    assert sorted(written) == sorted(plots.figure_files(("png", "svg", "pdf"), False))
    assert (tmp_path / "torques.pdf").read_bytes()[:4] == b"%PDF"
    assert b"<svg" in (tmp_path / "torques.svg").read_bytes()[:500]
    png = (tmp_path / "torques.png").read_bytes()
    width = struct.unpack(">I", png[16:20])[0]
    fig = plots.plot_torques(outcome.result.series, ("joint1", "joint2"), context)
    assert width == pytest.approx(fig.get_size_inches()[0] * 72, abs=2)
    plt.close(fig)


def test_figure_format_config_key_is_validated():
    with pytest.raises(ConfigError, match=r"output\.figure_format") as info:
        load_experiment("paper_planar2dof_tuned", ["output.figure_format=[png, jpg]"])
    assert "output.figure_format" in str(info.value) and "svg" in str(info.value)
    config = load_experiment("paper_planar2dof_tuned", ["output.figure_format=[svg]",
                                                        "output.dpi=300"])
    assert config.output.figure_format == ("svg",) and config.output.dpi == 300.0


def test_a_supervised_run_gets_a_supervisor_figure(tmp_path):
    config = load_experiment("paper_planar2dof_tuned_channel", ["simulation.duration=2"])
    outcome = run_experiment(config, tmp_path / "sup")
    assert "supervisor.png" in outcome.summary["figures"]
    manifest = json.loads((tmp_path / "sup" / "manifest.json").read_text())
    assert "figures/supervisor.png" in manifest["files"]


def _spans(ax, hatched: bool):
    """(start, end) of the axvspan patches of an axis, hatched ones or filled ones."""
    return [(p.get_x(), p.get_x() + p.get_width()) if isinstance(p, Rectangle)
            else tuple(np.asarray(p.get_xy())[:, 0][[0, 2]])
            for p in ax.patches
            if isinstance(p, Polygon | Rectangle) and bool(p.get_hatch()) == hatched]


def _stopped_series():
    """3 s at 100 Hz; a supervisor stop at 2.15 s (the run goes on to 3 s, e_pT NaN after)."""
    t = np.arange(301) / 100.0
    e = np.column_stack([0.1 * np.sin(t), 0.05 * np.cos(t)])
    e_pT = e + 0.01
    e_pT[t > 2.15] = np.nan
    return {"t": t, "e_p": e, "e_pT": e_pT}


def test_flagged_recording_gaps_are_hatched_at_the_delayed_time_on_every_time_plot(faulted):
    outcome, context = faulted
    gapped = context._replace(gaps=((1.49, 2.0), (3.0, 3.5)))
    s = outcome.result.series
    for fig in (plots.plot_errors(s, np.array([0.4, 1.4]), "xy", gapped),
                plots.plot_torques(s, ("joint1", "joint2"), gapped),
                plots.plot_excitation(s, gapped)):
        try:
            for ax in [a for a in fig.axes if a.get_ylabel()]:
                spans = _spans(ax, hatched=True)
                assert len(spans) == 2, (ax.get_ylabel(), spans)
                assert np.allclose(spans[0], (1.94, 2.45)) and np.allclose(spans[1], (3.45, 3.95))
                assert _spans(ax, hatched=False)  # the unreachable shading is still there
            labels = [t.get_text() for t in fig.legends[0].get_texts()]
            assert labels.count("flagged recording gap (at t - T)") == 1
        finally:
            plt.close(fig)


def test_the_zoom_of_a_stop_that_does_not_end_the_run_shows_the_samples_before_the_stop():
    context = plots.RunContext("run", "robot", 0.45, "SampleTimeout", 2.15)
    fig = plots.plot_errors(_stopped_series(), np.array([0.4, 1.4]), "xy", context)
    try:
        zoom = [ax for ax in fig.axes if not ax.get_ylabel()]
        for ax in zoom:
            lo, hi = ax.get_xlim()
            assert lo < hi and lo <= 2.15 - 0.2 + 1e-9 and 2.15 <= hi < 2.2
            lines = [line for line in ax.get_lines() if line.get_marker() == "."]
            assert all(np.nanmax(line.get_xdata()) <= 2.15 + 1e-9 for line in lines)
    finally:
        plt.close(fig)


def test_the_runner_passes_the_recording_s_flagged_gaps_to_the_figures(tmp_path):
    """A recording with a 0.5 s gap, repaired with gaps: flag: the figures' context carries the
    gap the repair report lists (both from the same file, checked against the stamps)."""
    import yaml

    from safesync.assembly.assembly import assemble
    from safesync.experiment.runner import _figure_context
    from safesync.simulation.closed_loop import SimulationResult

    t = np.round(np.arange(0.0, 3.0 + 1e-9, 0.01), 10)
    t = t[(t < 1.5) | (t >= 2.0)]
    p = np.column_stack([0.55 + 0.2 * np.cos(0.5 * t), 0.25 + 0.2 * np.sin(0.5 * t)])
    csv = tmp_path / "gap.csv"
    rows = zip(t.tolist(), p.tolist(), strict=True)
    csv.write_text("t,x,y\n" + "".join(f"{a!r},{b!r},{c!r}\n" for a, (b, c) in rows))
    root = Path(__file__).resolve().parents[1]
    config = yaml.safe_load((root / "configs/paper_planar2dof_tuned.yaml").read_text())
    config["robot"]["file"] = str(root / "robots/planar_2dof.yaml")
    config["human"] = {"source": "recorded", "path": str(csv),
                       "repair": {"max_gap_s": 0.1, "gaps": "flag"}}
    config["simulation"]["duration"] = 2.5
    path = tmp_path / "gap.yaml"
    path.write_text(yaml.safe_dump(config))
    cfg = load_experiment(path)
    parts = assemble(cfg)
    result = SimulationResult({"t": np.arange(3) * 0.01}, True, None, 0.0, parts.initial_state)
    context = _figure_context(cfg, parts, {"fault": None}, result)
    assert context.gaps == ((1.49, 2.0),)


@pytest.mark.parametrize("objective", ["posture", "joint_limits", "manipulability"])
def test_the_null_space_figure_shows_limit_margins_and_the_objective_s_coordinate(objective):
    """Two limited joints in columns 1 and 3 of q (column 0 and 2 are not plotted): the upper
    panel is min(q - lower, upper - q), the lower one the objective's own coordinate, each
    recomputed here from the closed form of the series."""
    t = np.linspace(0.0, 2.0, 50)
    q = np.column_stack([np.cos(t), 0.5 * np.sin(t), t, 0.2 + 0.1 * t])
    lower, upper = np.array([-1.0, -0.5]), np.array([1.0, 1.5])
    home = np.array([0.1, 0.3])
    view = plots.NullSpaceView(objective, np.array([1, 3]), ("a", "b"), lower, upper, home)
    context = plots.RunContext("run", "arm", 0.3)
    fig = plots.plot_null_space({"t": t, "q": q}, view, context)
    margin_axes, driven_axes = fig.axes[:2]
    angles = q[:, [1, 3]]
    expected_driven = {
        "posture": angles - home,
        "joint_limits": (angles - np.array([0.0, 0.5])) / np.array([1.0, 1.0]),
        "manipulability": angles - angles[0],
    }[objective]
    for i in range(2):
        margin = np.minimum(angles[:, i] - lower[i], upper[i] - angles[:, i])
        drawn_margin = margin_axes.get_lines()[i].get_ydata()
        drawn_driven = driven_axes.get_lines()[i].get_ydata()
        np.testing.assert_allclose(drawn_margin, margin, rtol=0, atol=1e-15)
        np.testing.assert_allclose(drawn_driven, expected_driven[:, i], rtol=0, atol=1e-15)
    texts = [fig.axes[0].get_title(), *(text.get_text() for text in fig.texts)]
    assert any(f"objective: {objective}" in text for text in texts), texts
    plt.close(fig)


def test_a_redundant_run_gets_the_null_space_figure_and_a_square_one_does_not(planar):
    from safesync.experiment.runner import null_space_view
    from safesync.model import load_robot

    root = Path(__file__).resolve().parents[1]
    config = load_experiment(root / "configs" / "ur5_6dof.yaml")
    robot = load_robot(root / "robots" / "ur5_6dof.yaml")
    q = np.tile(np.linspace(-0.5, 0.5, robot.loaded.model.nq), (4, 1))
    view = null_space_view(config, robot, {"t": np.arange(4.0), "q": q})
    assert view is not None and view.objective == "posture"  # the shipped config's, q_home = start
    assert view.joint_names == tuple(robot.structure.joint_names)  # all six have limits
    np.testing.assert_array_equal(view.columns, robot.structure.idx_q)
    np.testing.assert_array_equal(view.posture, q[0, view.columns])  # q_home = q(0)
    assert plots.NULL_SPACE_STEM + ".png" in plots.figure_files(("png",), False, True)
    assert plots.NULL_SPACE_STEM + ".png" not in plots.figure_files(("png",), True)
    square = load_experiment("paper_planar2dof_tuned")
    assert null_space_view(square, planar, {"t": np.arange(4.0), "q": np.zeros((4, 2))}) is None


def test_the_title_names_the_robot_once():
    """A config named after its robot file (``ur5_6dof`` on ``ur5_6dof``) is not titled twice."""
    assert plots.RunContext("paper", "planar_2dof", 0.45).title == (
        "paper \u2014 planar_2dof \u2014 T = 0.45 s"
    )
    assert plots.RunContext("ur5_6dof", "ur5_6dof", 0.1).title == "ur5_6dof \u2014 T = 0.1 s"
