
"""Tests of the experiment configuration layer (yaml_source + config)."""

from __future__ import annotations

import json
import math
import re
import string
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from safesync.control.history_stack import DEFAULT_MIN_INCREMENT
from safesync.exceptions import ConfigError, RenamedSettingWarning
from safesync.settings import (
    BoundsConfig,
    ExperimentConfig,
    HumanCircle,
    HumanLissajous,
    HumanRecorded,
    experiment_from_dict,
    load_experiment,
)
from safesync.settings.yaml_source import load_yaml, load_yaml_string

FULL = """\
# A full experiment with every optional key given.
name: paper_planar2dof
seed: 3
robot:
  file: ../robots/planar_2dof.yaml
  task_frame: tool
  task_offset: [0.0, 0.0, 0.0]
  task_axes: xy
  lock: {wrist: 0.5, other: null}
  gravity: [0.0, -9.81, 0.0]
  friction:
    viscous: [0.05, 0.05]
    coulomb: [0.0, 0.1]
    coulomb_smoothing: 0.01
human:
  source: lissajous
  center: [0.5, 0.5]
  amplitude: [0.2, 0.1]
  angular_frequency: [0.5, 1.0]
  phase: [0.0, 1.5]
delay:
  T: 0.45
  before_first_sample: first_sample
  sample_rate: 50
controller:
  k_r: 0.1
  k_phi: 1.0
  k1: 0.8
  k_icl: 100.0
  gamma_kinematic: 1.0
  gamma_dynamic: [0.5, 0.25]
  sigma: 2e-3
  inverse:
    method: damped
    damping: 0.02
    threshold: 0.1
  qddot_r: finite_difference
icl:
  stack_size: 25
  window: 0.2
  min_increment: 1E-10
bounds:
  human: [0.75, 0.45]
  robot: [1.15, 1.85]
initial:
  p: [0.78, 0.23]
  ik_branch: nearest
  ik_seed: [0.1, 0.2]
  zeta_j: [0.5, 0.25]
  zeta_y:
    - 1.0
    - 2.0
    - 3.0
  zeta_y_convention: paper_2link
simulation:
  duration: 50.0
  plant_rate: 1000
  control_rate: 100
  rtol: 1.0e-9
  atol: 1.0e-11
plant:
  integrator: scipy
output:
  dir: runs/custom
  plots: false
  overwrite: true
"""


@pytest.fixture
def workspace(tmp_path: Path) -> Path:
    """A folder with configs/ and robots/planar_2dof.yaml (so robot.file resolves)."""
    (tmp_path / "configs").mkdir()
    (tmp_path / "robots").mkdir()
    (tmp_path / "robots" / "planar_2dof.yaml").write_text("urdf: planar_2dof.urdf\n")
    return tmp_path


def write(workspace: Path, text: str, name: str = "x.yaml") -> Path:
    path = workspace / "configs" / name
    path.write_text(text)
    return path


def line_no(text: str, needle: str, occurrence: int = 1) -> int:
    """1-based line of the ``occurrence``-th line containing ``needle``."""
    hits = [i + 1 for i, line in enumerate(text.splitlines()) if needle in line]
    return hits[occurrence - 1]


def edit(text: str, old: str, new: str) -> str:
    assert text.count(old) == 1, old
    return text.replace(old, new)


def errors_of(path: Path, overrides: tuple[str, ...] = ()) -> ConfigError:
    with pytest.raises(ConfigError, match=re.escape(path.name) + "|--set ") as info:
        load_experiment(path, overrides)
    return info.value


def single_problem(path: Path, overrides: tuple[str, ...] = ()) -> str:
    error = errors_of(path, overrides)
    assert len(error.problems) == 1, error.problems
    assert str(error) == error.problems[0]
    return error.problems[0]


def assert_at(message: str, path: Path, line: int, key: str) -> None:
    assert message.startswith(f"{path}:{line}: {key}: "), message


# --------------------------------------------------------------------------- valid configs


def test_full_config_loads_with_the_right_values(workspace: Path) -> None:
    path = write(workspace, FULL)
    cfg = load_experiment(path)
    assert isinstance(cfg, ExperimentConfig)
    assert cfg.name == "paper_planar2dof" and cfg.seed == 3
    assert cfg.source_path == path.absolute()
    robot = cfg.robot
    assert robot.file == "../robots/planar_2dof.yaml"
    assert robot.file_path == (workspace / "robots" / "planar_2dof.yaml").resolve()
    assert robot.file_path.is_absolute() and robot.kind == "robot_file"
    assert robot.task_frame == "tool" and robot.task_axes == "xy" and robot.task_dim == 2
    assert robot.task_offset == (0.0, 0.0, 0.0) and robot.gravity == (0.0, -9.81, 0.0)
    assert robot.lock == {"wrist": 0.5, "other": None}
    assert robot.friction is not None and robot.friction.coulomb == (0.0, 0.1)
    assert robot.friction.coulomb_smoothing == 0.01
    assert isinstance(cfg.human, HumanLissajous) and cfg.human.source == "lissajous"
    assert cfg.human.phase == (0.0, 1.5) and cfg.human.dim == 2
    assert cfg.delay.T == 0.45 and cfg.delay.before_first_sample == "first_sample"
    assert cfg.delay.sample_rate == 50.0
    c = cfg.controller
    assert (c.k_r, c.k_phi, c.k1, c.k_icl, c.sigma) == (0.1, 1.0, 0.8, 100.0, 0.002)
    assert c.gamma_kinematic == 1.0 and c.gamma_dynamic == (0.5, 0.25)
    assert (c.inverse.method, c.inverse.damping, c.inverse.threshold) == ("damped", 0.02, 0.1)
    assert c.qddot_r == "finite_difference"
    assert (cfg.icl.stack_size, cfg.icl.window, cfg.icl.min_increment) == (25, 0.2, 1e-10)
    assert cfg.bounds.human == (0.75, 0.45) and cfg.bounds.robot == (1.15, 1.85)
    assert cfg.bounds.k_m == pytest.approx((0.4, 1.4))
    assert cfg.initial.p == (0.78, 0.23) and cfg.initial.q is None
    assert cfg.initial.ik_branch == "nearest" and cfg.initial.ik_seed == (0.1, 0.2)
    assert cfg.initial.zeta_y == (1.0, 2.0, 3.0)
    assert cfg.initial.zeta_y_convention == "paper_2link"
    s = cfg.simulation
    assert (s.duration, s.plant_rate, s.control_rate, s.substeps) == (50.0, 1000.0, 100.0, 10)
    assert (cfg.plant.integrator, s.rtol, s.atol) == ("scipy", 1e-9, 1e-11)
    assert s.control_dt == pytest.approx(0.01) and s.plant_dt == pytest.approx(0.001)
    assert cfg.output.dir == "runs/custom" and not cfg.output.plots and cfg.output.overwrite
    assert cfg.output_dir == Path("runs/custom")
    assert all(isinstance(x, float) for x in (c.k_r, s.plant_rate, cfg.delay.sample_rate))
    assert isinstance(cfg.icl.stack_size, int)
    assert cfg.warnings == ()


def test_minimal_config_gets_the_defaults(workspace: Path) -> None:
    text = """\
name: minimal
robot: {file: ur5}
human: {source: paper_circle}
delay: {T: 0}
controller: {k_r: 0.1, k_phi: 0, k1: 0.8, k_icl: 0, gamma_kinematic: 1, gamma_dynamic: 0.5,
  sigma: 0}
icl: {stack_size: 1, window: 0.2}
bounds: {k_m: [0.4, 1.4]}
initial: {q: [0.1, 0.2], zeta_j: [0.5], zeta_y: [1.0]}
simulation: {duration: 1}
"""
    cfg = load_experiment(write(workspace, text))
    assert cfg.seed == 0
    assert cfg.robot.kind == "example_robot_data" and cfg.robot.file_path is None
    assert cfg.robot.task_axes is None and cfg.robot.friction is None
    assert cfg.human.source == "paper_circle"
    assert cfg.delay.before_first_sample == "hold" and cfg.delay.sample_rate is None
    assert cfg.controller.inverse.method == "damped"
    assert cfg.controller.inverse.damping == 0.01 and cfg.controller.inverse.threshold == 0.05
    assert cfg.controller.qddot_r == "analytic"
    assert cfg.icl.min_increment == DEFAULT_MIN_INCREMENT  # the history stack's default
    assert cfg.bounds == BoundsConfig(k_m=(0.4, 1.4)) and cfg.bounds.k_h is None
    assert cfg.initial.qdot is None and cfg.initial.ik_branch == "elbow_up"
    assert cfg.initial.zeta_y_convention == "base"
    s = cfg.simulation
    assert (s.plant_rate, s.control_rate, cfg.plant.integrator) == (1000.0, 100.0, "rk4")
    assert cfg.output.dir is None and cfg.output.plots and not cfg.output.overwrite
    assert cfg.output_dir == Path("runs") / "minimal"


def test_to_dict_round_trips_through_yaml_and_json(workspace: Path, tmp_path: Path) -> None:
    cfg = load_experiment(write(workspace, FULL))
    data = cfg.to_dict()
    json.dumps(data)  # plain data only
    assert data["robot"]["file"] == str(cfg.robot.file_path)  # absolute: loadable anywhere
    assert data["bounds"] == {"human": [0.75, 0.45], "robot": [1.15, 1.85], "k_m": None}
    elsewhere = tmp_path / "resolved.yaml"
    elsewhere.write_text(yaml.safe_dump(data, sort_keys=False))
    again = load_experiment(elsewhere)
    assert again.to_dict() == data
    assert again == experiment_from_dict(data) == experiment_from_dict(again.to_dict())


def test_circle_and_recorded_sources(workspace: Path) -> None:
    (workspace / "configs" / "hand.csv").write_text("t,x,y\n")
    circle = edit(
        FULL,
        """  source: lissajous
  center: [0.5, 0.5]
  amplitude: [0.2, 0.1]
  angular_frequency: [0.5, 1.0]
  phase: [0.0, 1.5]
""",
        "  source: circle\n  center: [0.5, 0.5]\n  radius: 0.2\n  angular_frequency: -1.0\n",
    )
    cfg = load_experiment(write(workspace, circle))
    assert cfg.human == HumanCircle(center=(0.5, 0.5), radius=0.2, angular_frequency=-1.0)
    recorded = edit(circle, "  radius: 0.2\n  angular_frequency: -1.0\n", "")
    recorded = edit(
        recorded,
        "  source: circle\n  center: [0.5, 0.5]\n",
        "  source: recorded\n  path: hand.csv\n  smoothing: 0.05\n",
    )
    cfg = load_experiment(write(workspace, recorded))
    assert isinstance(cfg.human, HumanRecorded)
    assert cfg.human.path == "hand.csv"
    assert cfg.human.file_path == (workspace / "configs" / "hand.csv").resolve()
    assert cfg.to_dict()["human"]["path"] == str(cfg.human.file_path)


# --------------------------------------------------------------------------- YAML level


def test_yaml_12_floats() -> None:
    doc = load_yaml_string("a: 1e-3\nb: [1E5, -2.5e-4, +3e2, 1.5e3, 5, '1e-3', .inf, -.inf, .nan]")
    assert doc.data["a"] == 0.001 and isinstance(doc.data["a"], float)
    b = doc.data["b"]
    assert b[:4] == [1e5, -2.5e-4, 300.0, 1500.0]
    assert b[4] == 5 and isinstance(b[4], int)
    assert b[5] == "1e-3"
    assert b[6] == math.inf and b[7] == -math.inf and math.isnan(b[8])


def test_yaml_lines_of_keys_and_items() -> None:
    text = "a:\n  b: 1\n  c:\n    - 1\n    - 2\nd: x\n"
    doc = load_yaml_string(text, name="t.yaml")
    assert doc.line_of(("a",)) == 1 and doc.line_of(("a", "b")) == 2
    assert doc.line_of(("a", "c")) == 3 and doc.line_of(("a", "c", 1)) == 5
    assert doc.line_of(("d",)) == 6 and doc.line_of(("nope",)) is None
    assert doc.path is None and doc.name == "t.yaml"


def test_1e_minus_3_loads_as_float_in_config(workspace: Path) -> None:
    cfg = load_experiment(write(workspace, edit(FULL, "sigma: 2e-3", "sigma: 1e-3")))
    assert cfg.controller.sigma == 0.001


OLD_SPELLINGS = {  # old -> new, in FULL's order
    "k": "k_icl",
    "Gamma1": "gamma_kinematic",
    "Gamma2": "gamma_dynamic",
    "alpha": "sigma",
    "N": "stack_size",
}


def old_spelling(text: str) -> str:
    """``text`` with the five renamed keys in their old spelling."""
    for old, new in OLD_SPELLINGS.items():
        text = edit(text, f"  {new}: ", f"  {old}: ")
    return text


def test_old_spellings_load_as_the_new_keys_with_a_warning_naming_file_line_and_new_key(
    workspace: Path,
) -> None:
    text = old_spelling(FULL)
    path = write(workspace, text)
    with pytest.warns(RenamedSettingWarning) as caught:
        cfg = load_experiment(path)
    new = load_experiment(write(workspace, FULL, "new.yaml"))
    assert (cfg.controller, cfg.icl) == (new.controller, new.icl)
    expected = []
    for old, new in OLD_SPELLINGS.items():
        section = "icl" if old == "N" else "controller"
        expected.append(
            f"{path}:{line_no(text, f'  {old}: ')}: {section}.{old}: renamed to "
            f"{section}.{new} (the old name works for one release)"
        )
    assert list(cfg.warnings) == expected
    assert [str(w.message) for w in caught] == expected


def test_an_old_spelling_with_a_bad_value_names_the_new_key_at_the_old_line(
    workspace: Path,
) -> None:
    text = edit(old_spelling(FULL), "  alpha: 2e-3", "  alpha: -1")
    path = write(workspace, text)
    with pytest.warns(RenamedSettingWarning, match="controller.alpha: renamed to controller.sigma"):
        message = single_problem(path)
    assert_at(message, path, line_no(text, "alpha:"), "controller.sigma")
    assert "must be a finite number >= 0, got -1" in message


def test_an_old_and_a_new_spelling_together_are_refused(workspace: Path) -> None:
    text = edit(FULL, "  sigma: 2e-3\n", "  sigma: 2e-3\n  alpha: 1e-3\n")
    path = write(workspace, text)
    message = single_problem(path)
    assert_at(message, path, line_no(text, "alpha:"), "controller.alpha")
    assert "is the old name of controller.sigma, which is given too" in message


def test_an_old_spelling_in_set_is_read_as_the_new_key(workspace: Path) -> None:
    with pytest.warns(
        RenamedSettingWarning, match=r"--set controller.alpha=1e-3: renamed to controller.sigma"
    ):
        cfg = load_experiment(write(workspace, FULL), ["controller.alpha=1e-3"])
    assert cfg.controller.sigma == 0.001


def moved_integrator(text: str) -> str:
    """``text`` with ``plant.integrator`` in its old spelling, ``simulation.integrator``."""
    text = edit(text, "plant:\n  integrator: scipy\n", "")
    return edit(text, "  control_rate: 100\n", "  control_rate: 100\n  integrator: scipy\n")


def test_simulation_integrator_is_read_as_plant_integrator_with_a_warning(
    workspace: Path,
) -> None:
    """A key moved to another section (simulation.integrator -> plant.integrator) is an old
    spelling like a renamed one: read as the new key, located at its own line."""
    text = moved_integrator(FULL)
    path = write(workspace, text)
    with pytest.warns(RenamedSettingWarning) as caught:
        cfg = load_experiment(path)
    expected = [
        f"{path}:{line_no(text, '  integrator: scipy')}: simulation.integrator: renamed to "
        "plant.integrator (the old name works for one release)"
    ]
    assert [str(w.message) for w in caught] == expected == list(cfg.warnings)
    assert cfg.plant == load_experiment(write(workspace, FULL, "new.yaml")).plant
    assert cfg.plant.integrator == "scipy"


def test_simulation_integrator_refusals_name_the_new_key_at_the_old_line(
    workspace: Path,
) -> None:
    bad = edit(moved_integrator(FULL), "  integrator: scipy", "  integrator: rk45")
    path = write(workspace, bad)
    with pytest.warns(RenamedSettingWarning, match="renamed to plant.integrator"):
        message = single_problem(path)
    assert_at(message, path, line_no(bad, "integrator: rk45"), "plant.integrator")
    both = edit(FULL, "  control_rate: 100\n", "  control_rate: 100\n  integrator: rk4\n")
    path = write(workspace, both, "both.yaml")
    message = single_problem(path)
    assert_at(message, path, line_no(both, "integrator: rk4"), "simulation.integrator")
    assert "is the old name of plant.integrator, which is given too" in message
    with pytest.warns(RenamedSettingWarning, match=r"--set simulation.integrator=rk4: renamed"):
        cfg = load_experiment(write(workspace, FULL), ["simulation.integrator=rk4"])
    assert cfg.plant.integrator == "rk4"  # a --set wins over the file's new spelling


def test_duplicate_key_names_both_lines(workspace: Path) -> None:
    text = edit(FULL, "  k1: 0.8\n", "  k1: 0.8\n  k_r: 0.2\n")
    path = write(workspace, text)
    first, second = line_no(text, "k_r:"), line_no(text, "k_r:", 2)
    message = single_problem(path)
    assert_at(message, path, second, "controller.k_r")
    assert "duplicate key 'k_r'" in message
    assert f"line {first}" in message and f"line {second}" in message


def test_duplicate_top_level_key(workspace: Path) -> None:
    text = FULL + "seed: 4\n"
    path = write(workspace, text)
    message = single_problem(path)
    assert_at(message, path, line_no(text, "seed: 4"), "seed")
    assert f"line {line_no(text, 'seed: 3')}" in message


def test_syntax_error_names_file_and_line(workspace: Path) -> None:
    text = edit(FULL, "  k1: 0.8\n", "  k1: [0.8\n")
    path = write(workspace, text)
    message = single_problem(path)
    assert message.startswith(f"{path}:")
    assert "YAML syntax error" in message
    line = int(message[len(str(path)) + 1 :].split(":")[0])
    assert line_no(text, "k1: [0.8") <= line <= line_no(text, "k1: [0.8") + 2


def test_missing_file() -> None:
    with pytest.raises(ConfigError, match="nope.yaml: file not found"):
        load_yaml("nope.yaml")


def test_unsafe_tag_is_a_config_error(workspace: Path) -> None:
    text = edit(FULL, "k1: 0.8", "k1: !!python/object/apply:os.getcwd []")
    path = write(workspace, text)
    message = single_problem(path)
    assert message.startswith(f"{path}:{line_no(text, 'k1:')}:")


# --------------------------------------------------------------------------- schema errors


def test_unknown_key_lists_valid_keys_and_suggests(workspace: Path) -> None:
    text = edit(FULL, "  k_r: 0.1\n", "  k_r: 0.1\n  kphi: 2.0\n")
    path = write(workspace, text)
    message = single_problem(path)
    assert_at(message, path, line_no(text, "kphi"), "controller.kphi")
    assert "unknown key 'kphi' in controller" in message
    assert (
        "valid: k_r, k_phi, k1, k_icl, gamma_kinematic, gamma_dynamic, sigma, inverse, qddot_r"
        in message
    )
    assert "did you mean 'k_phi'?" in message


def test_unknown_top_level_key(workspace: Path) -> None:
    text = FULL + "simulaton: {}\n"
    path = write(workspace, text)
    message = single_problem(path)
    assert_at(message, path, line_no(text, "simulaton"), "simulaton")
    assert "did you mean 'simulation'?" in message


def test_unknown_key_for_the_human_source(workspace: Path) -> None:
    text = edit(FULL, "  phase: [0.0, 1.5]\n", "  phase: [0.0, 1.5]\n  radius: 0.3\n")
    path = write(workspace, text)
    message = single_problem(path)
    assert_at(message, path, line_no(text, "radius"), "human.radius")
    assert "(source: lissajous)" in message and "valid: source, center, amplitude" in message


@pytest.mark.parametrize(
    ("old", "new", "key", "expected"),
    [
        ("k_r: 0.1", 'k_r: "0.1"', "controller.k_r", "expected a number, got the string '0.1'"),
        (
            "k_r: 0.1",
            "k_r: true",
            "controller.k_r",
            "expected a number or a list of numbers, got the boolean true",
        ),
        (
            "k_r: 0.1",
            "k_r: null",
            "controller.k_r",
            "expected a number or a list of numbers, got null",
        ),
        (
            "k_r: 0.1",
            "k_r: [0.1, -1.0]",
            "controller.k_r[1]",
            "must be a finite number > 0, got -1.0",
        ),
        ("k_r: 0.1", "k_r: -1.0", "controller.k_r", "must be a finite number > 0, got -1.0"),
        ("k_r: 0.1", "k_r: 0", "controller.k_r", "must be a finite number > 0, got 0"),
        ("k_phi: 1.0", "k_phi: -0.5", "controller.k_phi", "must be a finite number >= 0, got -0.5"),
        ("k_r: 0.1", "k_r: .inf", "controller.k_r", "must be a finite number > 0, got inf"),
        (
            "k_icl: 100.0",
            "k_icl: .nan",
            "controller.k_icl",
            "must be a finite number >= 0, got nan",
        ),
        ("T: 0.45", "T: -0.1", "delay.T", "must be a finite number >= 0 and <= 10000 s, got -0.1"),
        ("T: 0.45", "T: -.inf", "delay.T", "must be a finite number >= 0 and <= 10000 s, got -inf"),
        (
            "stack_size: 25",
            "stack_size: 0",
            "icl.stack_size",
            "must be an integer >= 1 and <= 10000, got 0",
        ),
        (
            "stack_size: 25",
            "stack_size: 2.5",
            "icl.stack_size",
            "must be an integer >= 1 and <= 10000, got 2.5",
        ),
        ("seed: 3", "seed: -1", "seed", "must be an integer >= 0, got -1"),
        ("plots: false", "plots: 0", "output.plots", "expected true or false, got 0"),
        (
            "gamma_kinematic: 1.0",
            "gamma_kinematic: [1.0, -2]",
            "controller.gamma_kinematic[1]",
            "> 0, got -2",
        ),
        (
            "gamma_kinematic: 1.0",
            "gamma_kinematic: fast",
            "controller.gamma_kinematic",
            "got the string 'fast'",
        ),
        ("task_axes: xy", "task_axes: yx", "robot.task_axes", "subset of 'xyz' in that order"),
        ("task_axes: xy", "task_axes: xxy", "robot.task_axes", "without repeats"),
        (
            "gravity: [0.0, -9.81, 0.0]",
            "gravity: [0.0, -9.81]",
            "robot.gravity",
            "must have 3 elements, got 2",
        ),
        (
            "lock: {wrist: 0.5, other: null}",
            "lock: {wrist: fixed}",
            "robot.lock.wrist",
            "expected a number, got the string 'fixed'",
        ),
        ("coulomb: [0.0, 0.1]", "coulomb: [0.0, -0.1]", "robot.friction.coulomb[1]", ">= 0"),
        ("damping: 0.02", "damping: -1", "controller.inverse.damping", ">= 0, got -1"),
        ("threshold: 0.1", "threshold: 0", "controller.inverse.threshold", "> 0, got 0"),
        ("duration: 50.0", "duration: 0", "simulation.duration", "> 0 and <= 100000000 s, got 0"),
        ("rtol: 1.0e-9", "rtol: -1.0e-9", "simulation.rtol", "> 0, got -1e-09"),
        ("name: paper_planar2dof", "name: a/b", "name", "folder name"),
        ("name: paper_planar2dof", "name: 12", "name", "expected a string, got 12"),
        ("zeta_j: [0.5, 0.25]", "zeta_j: []", "initial.zeta_j", "non-empty list"),
        ("zeta_j: [0.5, 0.25]", "zeta_j: true", "initial.zeta_j", "expected a list of numbers"),
        ("sample_rate: 50", "sample_rate: 0", "delay.sample_rate", "> 0 and <= 100000 Hz, got 0"),
    ],
)
def test_value_errors_name_file_line_and_key(
    workspace: Path, old: str, new: str, key: str, expected: str
) -> None:
    text = edit(FULL, old, new)
    path = write(workspace, text)
    message = single_problem(path)
    assert_at(message, path, line_no(text, new), key)
    assert expected in message


def test_error_in_block_list_points_at_the_element_line(workspace: Path) -> None:
    text = edit(FULL, "    - 2.0\n", "    - two\n")
    path = write(workspace, text)
    message = single_problem(path)
    assert_at(message, path, line_no(text, "- two"), "initial.zeta_y[1]")


@pytest.mark.parametrize(
    ("old", "new", "key", "expected"),
    [
        (
            "qddot_r: finite_difference",
            "qddot_r: finite_diff",
            "controller.qddot_r",
            "must be one of analytic, finite_difference; got the string 'finite_diff'; "
            "did you mean 'finite_difference'?",
        ),
        (
            "source: lissajous",
            "source: lisajous",
            "human.source",
            "must be one of circle, ellipse, lissajous, recorded, paper_circle",
        ),
        (
            "integrator: scipy",
            "integrator: rk45",
            "plant.integrator",
            "must be one of rk4, scipy, euler, implicit, implicitfast; got the string 'rk45'",
        ),
        ("method: damped", "method: pinv", "controller.inverse.method", "one of damped, exact"),
        (
            "before_first_sample: first_sample",
            "before_first_sample: zero",
            "delay.before_first_sample",
            "one of hold, first_sample",
        ),
        (
            "ik_branch: nearest",
            "ik_branch: up",
            "initial.ik_branch",
            "one of elbow_up, elbow_down, nearest",
        ),
    ],
)
def test_unknown_enum_value_lists_options(
    workspace: Path, old: str, new: str, key: str, expected: str
) -> None:
    text = edit(FULL, old, new)
    if "ik_branch: up" in new:
        text = edit(text, "  ik_seed: [0.1, 0.2]\n", "")
    path = write(workspace, text)
    message = single_problem(path)
    assert_at(message, path, line_no(text, new), key)
    assert expected in message


def test_friction_velocity_is_measured_by_default_and_refuses_another_value(
    workspace: Path,
) -> None:
    """``controller.friction_velocity``: the paper's ``measured`` unless given; ``reference``
    loads; another word names the key, its line and the two choices."""
    assert load_experiment(write(workspace, FULL)).controller.friction_velocity == "measured"
    given = edit(FULL, "  qddot_r: finite_difference\n",
                 "  qddot_r: finite_difference\n  friction_velocity: reference\n")  # fmt: skip
    loaded = load_experiment(write(workspace, given, "given.yaml"))
    assert loaded.controller.friction_velocity == "reference"
    text = given.replace("friction_velocity: reference", "friction_velocity: desired")
    path = write(workspace, text, "bad.yaml")
    message = single_problem(path)
    assert_at(message, path, line_no(text, "friction_velocity:"), "controller.friction_velocity")
    assert "must be one of measured, reference; got the string 'desired'" in message


def test_missing_required_key_names_the_section_and_its_line(workspace: Path) -> None:
    text = edit(FULL, "  k1: 0.8\n", "")
    path = write(workspace, text)
    message = single_problem(path)
    assert (
        message == f"{path}:{line_no(text, 'controller:')}: controller: missing required "
        "key 'k1' in controller (give a number or 'auto', or set controller.gains: auto)"
    )


def test_missing_required_section(workspace: Path) -> None:
    start = FULL.index("delay:")
    text = FULL[:start] + FULL[FULL.index("controller:") :]
    path = write(workspace, text)
    message = single_problem(path)
    assert message.startswith(f"{path}:")
    assert "missing required key 'delay' at the top level" in message


def test_missing_human_source(workspace: Path) -> None:
    text = edit(FULL, "  source: lissajous\n", "")
    path = write(workspace, text)
    message = single_problem(path)
    assert_at(message, path, line_no(text, "human:"), "human")
    assert "missing required key 'source'" in message and "paper_circle" in message


def test_plant_rate_must_be_a_multiple_of_control_rate(workspace: Path) -> None:
    text = edit(FULL, "plant_rate: 1000", "plant_rate: 1050")
    path = write(workspace, text)
    message = single_problem(path)
    assert_at(message, path, line_no(text, "plant_rate"), "simulation.plant_rate")
    assert "integer multiple of simulation.control_rate" in message and "10.5" in message
    # within tolerance is fine; below the control rate is not
    cfg = load_experiment(write(workspace, edit(FULL, "plant_rate: 1000", "plant_rate: 1e3")))
    assert cfg.simulation.substeps == 10
    path = write(workspace, edit(FULL, "plant_rate: 1000", "plant_rate: 50"))
    assert "integer multiple" in single_problem(path)


def test_bounds_robot_must_exceed_human(workspace: Path) -> None:
    text = edit(FULL, "robot: [1.15, 1.85]", "robot: [1.15, 0.45]")
    path = write(workspace, text)
    message = single_problem(path)
    assert_at(message, path, line_no(text, "robot: [1.15, 0.45]"), "bounds.robot")
    assert "k_m = robot - human must be > 0" in message
    assert "robot[1]=0.45 <= human[1]=0.45" in message


def test_bounds_both_forms_rejected(workspace: Path) -> None:
    text = edit(FULL, "  robot: [1.15, 1.85]\n", "  robot: [1.15, 1.85]\n  k_m: [0.4, 1.4]\n")
    path = write(workspace, text)
    message = single_problem(path)
    assert_at(message, path, line_no(text, "k_m:"), "bounds.k_m")
    assert "either human and robot, or k_m, not both" in message


def test_bounds_need_one_form(workspace: Path) -> None:
    text = edit(FULL, "  human: [0.75, 0.45]\n  robot: [1.15, 1.85]\n", "  k_m: null\n")
    path = write(workspace, text)
    message = single_problem(path)
    assert_at(message, path, line_no(text, "bounds:"), "bounds")
    text = edit(FULL, "  robot: [1.15, 1.85]\n", "")
    message = single_problem(write(workspace, text))
    assert "missing required key 'robot' in bounds" in message


def test_vector_lengths_agree(workspace: Path) -> None:
    text = edit(FULL, "robot: [1.15, 1.85]", "robot: [1.15, 1.85, 2.0]")
    path = write(workspace, text)
    message = single_problem(path)
    assert_at(message, path, line_no(text, "robot: [1.15"), "bounds.robot")
    assert "same length as bounds.human" in message
    text = edit(FULL, "phase: [0.0, 1.5]", "phase: [0.0, 1.5, 2.0]")
    message = single_problem(write(workspace, text))
    assert "human.phase: must have the same length as human.center (2), got 3" in message


def test_task_dimension_from_task_axes(workspace: Path) -> None:
    text = edit(FULL, "task_axes: xy", "task_axes: xyz")
    problems = errors_of(write(workspace, text)).problems
    joined = "\n".join(problems)
    for key in ("bounds.human", "bounds.robot", "human.center", "initial.p"):
        assert f"{key}: must have 3 elements (the task dimension, from robot.task_axes" in joined
    assert len(problems) == 4


def test_p_xor_q_and_ik_options(workspace: Path) -> None:
    text = edit(FULL, "  p: [0.78, 0.23]\n", "  p: [0.78, 0.23]\n  q: [0.1, 0.2]\n")
    message = single_problem(write(workspace, text))
    assert "initial: give exactly one of p (task space) and q (joint space), not both" in message
    text = edit(FULL, "  p: [0.78, 0.23]\n", "  q: [0.1, 0.2]\n  qdot: [0.0]\n")
    problems = errors_of(write(workspace, text)).problems
    joined = "\n".join(problems)
    assert "initial.ik_branch: is used only with p" in joined
    assert "initial.ik_seed: is used only with p" in joined
    assert "initial.qdot: must have the same length as initial.q (2), got 1" in joined
    text = edit(FULL, "ik_branch: nearest", "ik_branch: elbow_down")
    assert "is used only with ik_branch: nearest" in single_problem(write(workspace, text))


def test_robot_file_checks(workspace: Path) -> None:
    text = edit(FULL, "file: ../robots/planar_2dof.yaml", "file: ../robots/missing.urdf")
    path = write(workspace, text)
    message = single_problem(path)
    assert_at(message, path, line_no(text, "missing.urdf"), "robot.file")
    assert "file not found" in message and "relative to the config file" in message
    assert load_experiment(path, (), check_files=False).robot.kind == "urdf"
    text = edit(FULL, "file: ../robots/planar_2dof.yaml", "file: robots/arm.xml")
    assert "example-robot-data name" in single_problem(write(workspace, text))


def test_circle_plane_checks(workspace: Path) -> None:
    circle = edit(
        FULL,
        "  amplitude: [0.2, 0.1]\n  angular_frequency: [0.5, 1.0]\n  phase: [0.0, 1.5]\n",
        "  radius: 0.2\n  angular_frequency: 1.0\n  plane: [1, 1]\n",
    )
    circle = edit(circle, "source: lissajous", "source: circle")
    assert "two distinct axis indices" in single_problem(write(workspace, circle))
    bad = edit(circle, "plane: [1, 1]", "plane: [0, 2]")
    assert "must be < 2 (the length of center)" in single_problem(write(workspace, bad))


def test_empty_file(workspace: Path) -> None:
    path = write(workspace, "# nothing\n")
    message = single_problem(path)
    assert message.startswith(f"{path}: expected a mapping with keys name, seed, robot")


def test_multiple_errors_are_collected(workspace: Path) -> None:
    text = edit(FULL, "k_r: 0.1", "k_r: -1.0")
    text = edit(text, "T: 0.45", "T: -0.45")
    text = edit(text, "  k1: 0.8\n", "  k1: 0.8\n  kk: 1\n")
    text = edit(text, "plant_rate: 1000", "plant_rate: 1001")
    text = edit(text, "  duration: 50.0\n", "")
    path = write(workspace, text)
    error = errors_of(path)
    assert len(error.problems) == 5
    lines = str(error).splitlines()
    assert lines[0] == "5 problems:"
    assert [p.strip() for p in lines[1:]] == error.problems
    expected = [
        (line_no(text, "T: -0.45"), "delay.T"),
        (line_no(text, "k_r: -1.0"), "controller.k_r"),
        (line_no(text, "kk: 1"), "controller.kk"),
        (line_no(text, "simulation:"), "simulation"),
        (line_no(text, "plant_rate"), "simulation.plant_rate"),
    ]
    for problem, (line, key) in zip(error.problems, expected, strict=True):
        assert_at(problem, path, line, key)
    assert isinstance(error, ValueError)


def test_experiment_from_dict_reports_with_the_source_name() -> None:
    with pytest.raises(ConfigError, match="<test>: missing required key") as info:
        experiment_from_dict({"name": "x"}, source="<test>")
    assert all(p.startswith("<test>: missing required key") for p in info.value.problems)
    assert len(info.value.problems) == 8


# --------------------------------------------------------------------------- overrides


def test_valid_overrides(workspace: Path) -> None:
    path = write(workspace, FULL)
    cfg = load_experiment(
        path,
        [
            "controller.k_r=0.5",
            "initial.zeta_j=[0.85,1.3]",
            "output.dir=null",
            "controller.sigma=1e-3",
            "initial.zeta_y.1=5",
            "controller.inverse={method: exact}",
            "bounds={k_m: [0.3, 0.3]}",
            "controller.k_r=0.7",
        ],
    )
    assert cfg.controller.k_r == 0.7
    assert cfg.initial.zeta_j == (0.85, 1.3)
    assert cfg.output.dir is None and cfg.output_dir == Path("runs/paper_planar2dof")
    assert cfg.controller.sigma == 0.001
    assert cfg.initial.zeta_y == (1.0, 5.0, 3.0)
    assert cfg.controller.inverse.method == "exact" and cfg.controller.inverse.damping == 0.01
    assert cfg.bounds.k_m == (0.3, 0.3) and cfg.bounds.human is None
    # the file itself is untouched by overrides
    assert load_experiment(path).controller.k_r == 0.1


def test_override_creates_missing_optional_section(workspace: Path) -> None:
    text = FULL[: FULL.index("output:")]
    cfg = load_experiment(write(workspace, text), ["output.plots=false", "robot.lock.j1=0.3"])
    assert cfg.output.plots is False and cfg.robot.lock == {"wrist": 0.5, "other": None, "j1": 0.3}


def test_unknown_override_key(workspace: Path) -> None:
    message = single_problem(write(workspace, FULL), ("controller.kr=0.5",))
    assert message.startswith("--set controller.kr=0.5: unknown key 'kr' in controller; valid: ")
    assert "did you mean 'k_r'?" in message
    message = single_problem(write(workspace, FULL), ("foo.bar=1",))
    assert message.startswith("--set foo.bar=1: foo: unknown key 'foo' at the top level")


@pytest.mark.parametrize(
    ("override", "expected"),
    [
        ("controller.k_r=-2", "--set controller.k_r=-2: must be a finite number > 0, got -2"),
        ("controller.k_r='0.1'", "--set controller.k_r='0.1': expected a number, got the string"),
        ("controller.k_r=[1", "--set controller.k_r=[1: YAML syntax error"),
        ("controller.k_r", "--set controller.k_r: expected key.path=value"),
        ("=3", "--set =3: expected key.path=value"),
        ("controller..k_r=3", "expected key.path=value"),
        ("controller.k_r.x=3", "cannot set 'x': controller.k_r holds 0.1, not a mapping"),
        ("initial.zeta_j.7=3", "initial.zeta_j is a list of 2 elements"),
        ("plant.integrator=rk45", "must be one of rk4, scipy, euler, implicit, implicitfast"),
        (
            "delay.T=.inf",
            "--set delay.T=.inf: must be a finite number >= 0 and <= 10000 s, got inf",
        ),
    ],
)
def test_bad_override_value(workspace: Path, override: str, expected: str) -> None:
    message = single_problem(write(workspace, FULL), (override,))
    assert expected in message


def test_override_errors_come_with_file_errors(workspace: Path) -> None:
    text = edit(FULL, "k1: 0.8", "k1: -0.8")
    path = write(workspace, text)
    error = errors_of(path, ("controller.k_icl=-1", "icl.window=0"))
    assert len(error.problems) == 3
    assert_at(error.problems[0], path, line_no(text, "k1:"), "controller.k1")
    assert error.problems[1].startswith("--set controller.k_icl=-1: ")
    assert error.problems[2].startswith("--set icl.window=0: ")


def test_overrides_must_be_a_sequence_of_strings(workspace: Path) -> None:
    with pytest.raises(TypeError, match="overrides must be a sequence"):
        load_experiment(write(workspace, FULL), "controller.k_r=1")  # type: ignore[arg-type]


def _schema_paths(data: object, prefix: tuple[str, ...] = ()) -> set[str]:
    paths: set[str] = set()
    if isinstance(data, dict):
        for key, value in data.items():
            path = (*prefix, str(key))
            paths.add(".".join(path))
            paths |= _schema_paths(value, path)
    return paths


_segment = st.text(string.ascii_letters + string.digits + "_-", min_size=1, max_size=8).filter(
    lambda s: s[0].isalpha()
)


@settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    segments=st.lists(_segment, min_size=1, max_size=4),
    value=st.sampled_from(["1", "0.5", "null", "[1, 2]", "abc", "{a: 1}", "true", ""]),
)
def test_override_of_a_path_outside_the_schema_is_a_config_error(
    workspace: Path, segments: list[str], value: str
) -> None:
    path = workspace / "configs" / "x.yaml"
    if not path.exists():
        write(workspace, FULL)
    known = _schema_paths(load_experiment(path).to_dict())
    dotted = ".".join(segments)
    assume(dotted not in known and not dotted.startswith("robot.lock."))
    with pytest.raises(ConfigError, match=re.escape(f"--set {dotted}=")) as info:
        load_experiment(path, [f"{dotted}={value}"])
    assert info.value.problems and all(isinstance(p, str) for p in info.value.problems)
    assert any(p.startswith(f"--set {dotted}=") for p in info.value.problems)


@settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(override=st.text(max_size=40))
def test_any_override_string_loads_or_raises_config_error(workspace: Path, override: str) -> None:
    path = workspace / "configs" / "x.yaml"
    if not path.exists():
        write(workspace, FULL)
    try:
        cfg = load_experiment(path, [override])
    except ConfigError as error:
        assert error.problems
    else:
        assert isinstance(cfg, ExperimentConfig)


# --------------------------------------------------------------------------- channel and safety

SUPERVISED = (
    FULL
    + """\
channel:
  sensor_rate_hz: 50
  delay_s: 0.4
  jitter: gamma
  jitter_shape: 2.0
  jitter_scale_s: 0.01
  jitter_shift_s: 0.005
  loss: gilbert_elliott
  ge_p_good_to_bad: 0.01
  ge_p_bad_to_good: 0.2
  duplicate_probability: 0.1
  reorder_probability: 0.05
  reorder_extra_delay_s: 0.03
  noise_std_m: 1e-3
  include_derivatives: false
  corrupt_probability: 0.01
  outage_start_s: 10.0
  outage_end_s: 12.5
  seed: 7
safety:
  max_hold: 10
  max_age_s: 0.7
  extrapolate: true
  torque_limits: [40, 30]
  torque_rate_limit: 500
  barrier_margin_stop: 0.05
  stop_kp: [40.0, 20.0]
  stop_kd: 2.0
  projection:
    zeta_j: {lower: [0.1, 0.1], upper: [2.0, null]}
  rearm_at: [13.0, 20.0]
"""
)


def test_channel_and_safety_sections_load(workspace: Path) -> None:
    cfg = load_experiment(write(workspace, SUPERVISED))
    assert cfg.supervised
    c, s = cfg.channel, cfg.safety
    assert c.sensor_rate_hz == 50.0 and c.delay_s == 0.4 and c.jitter == "gamma"
    assert c.noise_std_m == 0.001 and isinstance(c.noise_std_m, float)  # 1e-3 is a float
    assert c.include_derivatives is False and c.seed == 7
    assert (c.outage_start_s, c.outage_end_s) == (10.0, 12.5)
    assert s.max_hold == 10 and s.torque_limits == (40.0, 30.0) and s.stop_kd == 2.0
    assert s.projection.zeta_j.upper == (2.0, None) and s.projection.zeta_y is None
    assert s.rearm_at == (13.0, 20.0)
    again = experiment_from_dict(cfg.to_dict())
    assert again.channel == c and again.safety == s


def test_channel_and_safety_are_optional_with_defaults(workspace: Path) -> None:
    cfg = load_experiment(write(workspace, FULL))
    assert cfg.channel is None and cfg.safety is None and not cfg.supervised
    assert cfg.to_dict()["channel"] is None
    cfg = load_experiment(write(workspace, FULL + "safety: {}\nchannel: {}\n"))
    assert cfg.safety.max_hold == 20 and cfg.safety.max_age_s is None
    assert cfg.safety.torque_rate_limit == 1000.0 and cfg.safety.barrier_margin_stop == 0.02
    assert cfg.channel.delay_s is None and cfg.channel.loss == "none"


@pytest.mark.parametrize(
    ("old", "new", "key", "expected"),
    [
        ("  delay_s: 0.4", "  delay_s: -0.1", "channel.delay_s", ">= 0 and <= 10000 s, got -0.1"),
        (
            "  noise_std_m: 1e-3",
            "  noise_std_m: '1e-3'",
            "channel.noise_std_m",
            "expected a number, got the string '1e-3'",
        ),
        (
            "  ge_p_bad_to_good: 0.2",
            "  ge_p_bad_to_good: 1.5",
            "channel.ge_p_bad_to_good",
            "<= 1, got 1.5",
        ),
        ("  jitter: gamma", "  jitter: normal", "channel.jitter", "one of none, uniform, gamma"),
        ("  jitter_shape: 2.0", "  jitter_shape: 0", "channel.jitter_shape", "> 0, got 0"),
        (
            "  outage_end_s: 12.5",
            "  outage_end_s: 9.0",
            "channel.outage_end_s",
            ">= channel.outage_start_s (10)",
        ),
        (
            "  include_derivatives: false",
            "  include_derivatives: 0",
            "channel.include_derivatives",
            "expected true or false",
        ),
        ("  seed: 7", "  seed: -1", "channel.seed", ">= 0"),
        ("  max_hold: 10", "  max_hold: 2.5", "safety.max_hold", "an integer >= 0, got 2.5"),
        ("  max_age_s: 0.7", "  max_age_s: 0.3", "safety.max_age_s", ">= delay.T (0.45 s)"),
        (
            "  torque_rate_limit: 500",
            "  torque_rate_limit: -5",
            "safety.torque_rate_limit",
            "> 0, got -5",
        ),
        (
            "  barrier_margin_stop: 0.05",
            "  barrier_margin_stop: 1",
            "safety.barrier_margin_stop",
            "< 1, got 1",
        ),
        ("  stop_kd: 2.0", "  stop_kd: .nan", "safety.stop_kd", "a finite number >= 0"),
        ("  stop_kp: [40.0, 20.0]", "  stop_kp: [40.0, -1]", "safety.stop_kp[1]", ">= 0"),
        (
            "  torque_limits: [40, 30]",
            "  torque_limits: [40, 0]",
            "safety.torque_limits[1]",
            "> 0, got 0",
        ),
        (
            "zeta_j: {lower: [0.1, 0.1], upper: [2.0, null]}",
            "zeta_j: {lower: [0.1, 0.1], upper: [0.05, null]}",
            "safety.projection.zeta_j.upper",
            "lower[0]=0.1 > upper[0]=0.05",
        ),
        (
            "  rearm_at: [13.0, 20.0]",
            "  rearm_at: [20.0, 13.0]",
            "safety.rearm_at",
            "increasing order",
        ),
    ],
)
def test_channel_and_safety_errors_name_file_line_and_key(
    workspace: Path, old: str, new: str, key: str, expected: str
) -> None:
    text = edit(SUPERVISED, old, new)
    path = write(workspace, text)
    message = single_problem(path)
    assert_at(message, path, line_no(text, new), key)
    assert expected in message


def test_channel_and_safety_unknown_and_duplicate_keys(workspace: Path) -> None:
    text = edit(SUPERVISED, "  max_hold: 10\n", "  max_hold: 10\n  max_holds: 3\n")
    path = write(workspace, text)
    message = single_problem(path)
    assert_at(message, path, line_no(text, "max_holds:"), "safety.max_holds")
    assert "did you mean 'max_hold'?" in message
    text = edit(SUPERVISED, "  loss: gilbert_elliott\n", "  loss: gilbert_elliott\n  loss: none\n")
    path = write(workspace, text)
    message = single_problem(path)
    assert "duplicate key 'loss'" in message
    assert_at(message, path, line_no(text, "  loss: none"), "channel.loss")


def test_outage_needs_both_ends(workspace: Path) -> None:
    text = edit(SUPERVISED, "  outage_end_s: 12.5\n", "")
    path = write(workspace, text)
    message = single_problem(path)
    assert_at(message, path, line_no(text, "outage_start_s"), "channel.outage_start_s")
    assert "needs outage_end_s too" in message


def test_the_run_key_hashes_the_integrator_where_it_was_before_the_move() -> None:
    """plant.integrator of the Pinocchio plant is hashed as simulation.integrator (the default
    plant section left out), the MuJoCo plant's in its own section beside simulation.integrator
    rk4: the canonical data of every config is what it was with the two keys, so runs made before
    the move keep their keys."""
    from safesync.results.hashing import canonical_config

    scipy = canonical_config(load_experiment("paper_planar2dof_tuned", ["plant.integrator=scipy"]))
    assert scipy["simulation"]["integrator"] == "scipy" and "plant" not in scipy
    euler = canonical_config(
        load_experiment("paper_planar2dof_tuned", ["plant.engine=mujoco", "plant.integrator=euler"])
    )
    assert euler["simulation"]["integrator"] == "rk4" and euler["plant"]["integrator"] == "euler"
