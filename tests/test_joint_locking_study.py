"""The report's "all six joints of the UR5, or three" study (issue 17): its two study files
declare one experiment and two arms, the summary's torque metrics, and section 9 built from the
results table (rows made from summaries, written and read back). The studies' real (short) runs
are made by ``safesync report --quick`` in ``tests/test_report.py``."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from safesync.report.joint_locking import ARMS, joint_locking_figure, joint_locking_lines
from safesync.report.results_table import read_table, write_table
from safesync.report.studies import StudyRow, load_studies, row_metrics, study_spec
from safesync.results.summary import summarize

ROOT = Path(__file__).resolve().parents[1]
STUDIES = ROOT / "configs" / "studies"


def test_the_two_studies_run_one_experiment_and_differ_only_in_the_active_joints():
    studies = load_studies(STUDIES)
    (six,), (three,) = (study_spec(studies[name], quick=False).points for name, *_ in ARMS)
    assert six.config.robot.lock is None
    assert set(three.config.robot.lock) == {"wrist_1_joint", "wrist_2_joint", "wrist_3_joint"}
    assert len(three.config.initial.ik_seed) == 3 and len(six.config.initial.ik_seed) == 6
    for section in ("human", "delay", "bounds", "simulation", "controller", "icl", "plant"):
        assert getattr(six.config, section) == getattr(three.config, section), section
    assert six.config.initial.p == three.config.initial.p
    same = dataclasses.replace(
        three.config,
        robot=dataclasses.replace(three.config.robot, lock=None),
        initial=dataclasses.replace(three.config.initial, ik_seed=six.config.initial.ik_seed),
    )
    assert same == six.config  # nothing else differs
    assert six.key != three.key  # two runs, two folders


def _series(tau: np.ndarray) -> dict[str, np.ndarray]:
    rows = tau.shape[0]
    e = np.full((rows, 1), 0.01)
    return {
        "t": np.arange(rows) * 0.1, "e_p": e, "e_pT": e, "q": np.zeros((rows, 1)),
        "qdot": np.zeros((rows, 1)), "tau": tau, "zeta_j": np.ones((rows, 1)),
        "zeta_y": np.ones((rows, 1)), "lambda_min": np.zeros(rows), "sigma_min": np.ones(rows),
        "damping_sq": np.zeros(rows),
    }  # fmt: skip


def test_summary_torque_over_limit_and_saturated_rows():
    tau = np.array([[150.0, -3.0], [-149.0, 28.0], [10.0, 14.0], [np.nan, 0.0], [0.0, -28.0]])

    class Result:
        completed, fault, wall_s, series = True, None, 1.0, _series(tau)

    names = {"zeta_j": ("a",), "zeta_y": ("b",)}
    args = (Result, np.array([0.4]), np.ones(1), np.ones(1), 0.5, names)
    s = summarize(*args, torque_limits=np.array([150.0, 28.0]))
    assert s["max_torque_over_limit"] == pytest.approx(1.0)
    assert s["torque_saturated_rows"] == 3  # rows 0, 1 and 4; the NaN row skipped
    s = summarize(*args, torque_limits=np.array([300.0, 56.0]))
    assert s["max_torque_over_limit"] == pytest.approx(0.5) and s["torque_saturated_rows"] == 0
    s = summarize(*args)  # a loop without limits
    assert s["max_torque_over_limit"] is None and s["torque_saturated_rows"] is None


SUMMARIES = {
    "joints_ur5_all6": {
        "completed": True, "fault": None, "simulated_s": 2.0,
        "max_abs_ep_over_km": [0.11, 0.12, 0.2225], "rms_ep_last10s": 0.0227,
        "rms_epT_last10s": 1.12e-5, "zeta_j_max_rel_err": 9.3e-6,
        "max_abs_tau": [150.0, 150.0, 150.0, 28.0, 24.7, 0.63],
        "min_joint_limit_margin_rad": 0.6487, "max_joint_speed_over_limit": 0.5418,
        "max_torque_over_limit": 1.0, "torque_saturated_rows": 8,
    },
    "joints_ur5_locked3": {
        "completed": True, "fault": None, "simulated_s": 2.0,
        "max_abs_ep_over_km": [0.11, 0.11, 0.2224], "rms_ep_last10s": 0.0226,
        "rms_epT_last10s": 4.44e-6, "zeta_j_max_rel_err": 2.2e-6,
        "max_abs_tau": [150.0, 150.0, 150.0], "min_joint_limit_margin_rad": 0.6207,
        "max_joint_speed_over_limit": 0.5478, "max_torque_over_limit": 1.0,
        "torque_saturated_rows": 10,
    },
}  # fmt: skip


@pytest.fixture
def table_rows(tmp_path):
    """The two studies' rows through the results table: summaries written to run folders (with
    a short series for the figure), metrics, the CSV, read back."""
    rows = []
    for study, summary in SUMMARIES.items():
        folder = tmp_path / "runs" / study / "0000"
        folder.mkdir(parents=True)
        joints = len(summary["max_abs_tau"])
        t = np.linspace(0.0, 2.0, 201)
        tau = np.outer(np.exp(-t), summary["max_abs_tau"])
        np.savez(folder / "timeseries.npz", t=t, e_pT=np.outer(np.exp(-3 * t), [1e-3] * 3),
                 tau=tau)  # fmt: skip
        limits = [150.0] * 3 + [28.0] * (joints - 3)
        folder.joinpath("summary.json").write_text(json.dumps({**summary, "torque_limits": limits}))
        folder.joinpath("config.resolved.yaml").write_text("delay:\n  T: 0.3\n")
        rows.append(StudyRow(study, {}, None, folder, row_metrics(summary)))
    table = write_table(rows, tmp_path / "results.csv", tmp_path / "runs")
    return read_table(table)


def test_section_is_made_from_the_table(table_rows, tmp_path):
    figure = tmp_path / "page" / "results" / "figures" / "joint_locking.png"
    lines = joint_locking_lines(table_rows, figure, tmp_path / "page")
    text = "\n".join(lines)
    assert lines[0] == "## 9. All six joints of the UR5, or three"
    six, three = (r for r in lines if r.startswith("| all six") or r.startswith("| wrist"))
    assert six == ("| all six joints | 6 | completed | 0.223 | 0.0227 | 11.2 | 150 | 1 | 8 | 0.649 "
                   "| 0.542 | 0.00093 % |")  # fmt: skip
    assert three.startswith("| wrist locked (three joints) | 3 | completed | 0.222 | 0.0226 "
                            "| 4.44 | 150 | 1 | 10 | 0.621 | 0.548 |")  # fmt: skip
    assert "Both arms complete the run inside every task bound" in text
    assert "RMS e_pT is 11.2 µm against 4.44 µm, 2.5x higher" in text
    assert "the ζ̂_j error is 0.00093 % against 0.00022 %, 4.2x higher" in text
    assert "on 8 rows with six joints and 10 locked" in text
    assert "](results/figures/joint_locking.png)" in text
    figure.parent.mkdir(parents=True)
    joint_locking_figure(table_rows, tmp_path / "runs", figure)
    assert figure.stat().st_size > 10_000


def test_a_stopped_arm_is_said_so(table_rows, tmp_path):
    rows = [dict(r) for r in table_rows]
    rows[1].update(completed=False, fault_kind="JointSpeedFault", fault_time_s=0.25,
                   rms_epT=None)  # fmt: skip
    text = "\n".join(joint_locking_lines(rows, tmp_path / "f.png", tmp_path))
    assert "wrist locked: JointSpeedFault at t = 0.25 s" in text
    assert "Both arms complete" not in text
    assert "RMS e_pT is: 11.2 µm against n/a" in text


def test_a_sweep_row_takes_the_designed_per_joint_gains():
    """A redundant arm's ``gains: auto`` summary holds its per-joint k_r as a tuple in memory
    (the designed gains' dataclass); the sweep's row flattens it like a list (it raised
    TypeError, so a study of ``ur5_6dof`` could not run)."""
    from safesync.sweep.table import run_facts

    summary = {"completed": True, "fault": None, "designed_gains": {"k_r": (149.2, 296.0, 3.1)}}
    facts = run_facts(summary, 1.0, "0")
    assert [facts[f"designed_gains.k_r.{i}"] for i in range(3)] == [149.2, 296.0, 3.1]
