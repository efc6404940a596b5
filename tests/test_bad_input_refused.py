
"""Every bad input refused with its key and line: resource bounds before allocation, errors
found while the run is assembled (with file:line), robot files and URDFs, CLI flags, JSON."""

from __future__ import annotations

import importlib
import json
import re
import tracemalloc
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml

from safesync.assembly.assembly import assemble
from safesync.exceptions import (
    ConfigError,
    InputError,
    InvalidInertiaError,
    UnknownFrameError,
    UnsupportedJointError,
    UrdfParseError,
)
from safesync.model import load_robot
from safesync.results.run_folder import json_text
from safesync.settings import load_experiment

ROOT = Path(__file__).resolve().parents[1]
TUNED = ROOT / "configs" / "paper_planar2dof_tuned.yaml"
PLANAR_FILE = ROOT / "robots" / "planar_2dof.yaml"


def cli(argv: list[str]) -> int:
    return importlib.import_module("safesync.cli.app").main(argv)


REFUSAL_PEAK_BYTES = 16 * 2**20
"""A refusal allocates at most this much (a bomb would allocate its series, its samples or
the file it reads: gigabytes); a bound on work, not on time."""


def refused_without_allocating(argv: list[str], capsys: pytest.CaptureFixture[str]) -> int:
    """``cli(argv)``, asserting its Python allocations peaked under REFUSAL_PEAK_BYTES (measured
    on a second call: the first one imports the modules the command needs, which is not the
    refusal's work; its output is discarded)."""
    cli(argv)
    capsys.readouterr()
    tracemalloc.start()
    try:
        code = cli(argv)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < REFUSAL_PEAK_BYTES, f"{argv}: refused after allocating {peak / 2**20:.1f} MiB"
    return code


# --------------------------------------------------------------------------- resource bounds

BOMBS = [
    ("delay.sample_rate=1e9", "delay.sample_rate", "<= 100000 Hz"),
    ("channel.sensor_rate_hz=1e8", "channel.sensor_rate_hz", "<= 100000 Hz"),
    ("simulation.plant_rate=1e9", "simulation.plant_rate", "<= 1000000 Hz"),
    ("simulation.duration=1e7", "simulation.duration", "1e+10 plant steps"),
    ("simulation.duration=1e308", "simulation.duration", "<= 100000000 s"),
    ("delay.T=1e308", "delay.T", "<= 10000 s"),
    ("icl.stack_size=1e9", "icl.stack_size", "<= 10000"),
    ("icl.window=1e9", "icl.window", "<= 60 s"),
]


@pytest.mark.parametrize(("setting", "key", "bound"), BOMBS, ids=[b[0] for b in BOMBS])
def test_memory_and_time_bombs_are_refused_at_once(setting, key, bound, tmp_path, capsys):
    """Each used to hang or die with MemoryError/OverflowError; now one line, exit 2, in well
    under the time a run needs, and no folder."""
    out = tmp_path / "never"
    argv = ["run", str(TUNED), "--set", setting, "--out", str(out), "--quiet"]
    assert refused_without_allocating(argv, capsys) == 2
    err = capsys.readouterr().err
    assert f"--set {setting}" in err and bound in err, err
    assert len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_an_old_spelling_bomb_is_refused_the_same_with_a_warning_naming_the_new_key(
    tmp_path, capsys
):
    """``icl.N`` (the old name of icl.stack_size) is read as the new key: the same refusal,
    plus one warning line that names the new key."""
    out = tmp_path / "never"
    assert cli(["run", str(TUNED), "--set", "icl.N=1e9", "--out", str(out), "--quiet"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert lines[0] == (
        "safesync: --set icl.N=1e9: renamed to icl.stack_size (the old name works for "
        "one release)"
    )
    assert len(lines) == 2 and "--set icl.N=1e9: icl.stack_size: " in lines[1]
    assert "<= 10000" in lines[1]
    assert not out.exists()


def test_the_step_bound_names_both_keys_and_an_estimate():
    with pytest.raises(ConfigError, match=r"simulation\.plant_rate") as info:
        load_experiment(TUNED, ["simulation.duration=2e6"])  # 2e9 plant steps at 1 kHz
    text = str(info.value)
    assert "2e+09 plant steps" in text and "simulation.plant_rate" in text and " h" in text
    load_experiment(TUNED, ["simulation.duration=1e6"])  # exactly 1e9 steps is allowed


def test_cli_flags_are_validated(capsys):
    for argv, expected in (
        (["check", str(TUNED), "--rate", "1e9"], "--rate: must be a finite number > 0 and <= 1000"),
        (["check", str(TUNED), "--rate", "nan"], "--rate: must be a finite number > 0"),
        (["check", str(TUNED), "--singular-threshold", "nan"], "--singular-threshold: must be"),
        (["check", str(TUNED), "--singular-threshold", "-1"], "got -1.0"),
        (["inspect", str(PLANAR_FILE), "--samples", "1e9"], "--samples: expected an integer"),
        (["inspect", str(PLANAR_FILE), "--samples", "1000000000"], "<= 100000"),
        (["check", "/dev/zero"], "/dev/zero: not a regular file"),
    ):
        assert refused_without_allocating(argv, capsys) == 2, argv
        err = capsys.readouterr().err
        assert expected in err, (argv, err)
    assert cli(["check", str(TUNED), "--rate", "1000", "--set", "simulation.duration=2000"]) == 2
    assert "2e+06 reference samples" in capsys.readouterr().err


def test_an_oversized_config_file_is_refused_without_reading_it_all(tmp_path: Path):
    big = tmp_path / "big.yaml"
    big.write_bytes(b"# " + b"x" * (5 * 2**20) + b"\n")
    with pytest.raises(ConfigError, match="larger than 4 MiB"):
        load_experiment(big)


def test_json_output_never_holds_nan_or_inf(capsys):
    assert json.loads(json_text({"a": float("nan"), "b": [1.0, float("-inf")]})) == {
        "a": None, "b": [1.0, None]}
    assert cli(["check", str(TUNED), "--json", "--set", "simulation.duration=10"]) in (0, 1)

    def refuse(constant):
        raise AssertionError(f"non-finite {constant} in JSON output")

    json.loads(capsys.readouterr().out, parse_constant=refuse)


# --------------------------------------------------------------------------- file:line


@pytest.fixture()
def config_file(tmp_path: Path):
    """The tuned config with an absolute robot path, and a helper: line of a text."""
    text = TUNED.read_text().replace("../robots/planar_2dof.yaml", str(PLANAR_FILE))
    path = tmp_path / "experiment.yaml"
    path.write_text(text)

    def line_of(fragment: str) -> int:
        return next(i for i, line in enumerate(text.splitlines(), 1) if fragment in line)

    return path, line_of


@pytest.mark.parametrize(
    ("override", "key", "line_key", "expected"),
    [
        ("initial.zeta_j=[1, 2, 3]", "initial.zeta_j", "zeta_j:", "got 3 values"),
        ("controller.gamma_kinematic=[1, 2, 3]", "controller.gamma_kinematic", "gamma_kinematic:",
         "expected 2 diagonal"),
        ("initial.p=[5, 5]", "initial.p", "  p: [", "not reachable"),
        ("initial.p=[1.2, 0.23]", "initial.p", "  p: [", "not inside the bounds"),
        ("robot.task_frame=nowhere", "robot.task_frame", "file: ", "task frame 'nowhere'"),
        ("robot.file=no_such_robot_model", "robot.file", "file: ", "unknown robot"),
    ],
)
def test_assembly_errors_name_the_key_and_where_it_was_set(config_file, override, key, line_key,
                                                           expected):
    """Given with --set, the message names the --set argument; written in the file, the file
    and line of the key (the robot-dependent checks run after validation)."""
    path, line_of = config_file
    cfg = load_experiment(path, [override])
    with pytest.raises(InputError, match=re.escape(f"--set {override}: ")) as by_set:
        assemble(cfg)
    assert str(by_set.value).startswith(f"--set {override}: ") and expected in str(by_set.value)
    # The same value written into the file.
    section, name = key.split(".")
    data = yaml.safe_load(path.read_text())
    data[section][name] = yaml.safe_load(override.split("=", 1)[1])
    text = yaml.safe_dump(data, sort_keys=False)
    path.write_text(text)
    line = next(i for i, row in enumerate(text.splitlines(), 1) if row.strip().startswith(
        f"{name}:") and i > next(j for j, r in enumerate(text.splitlines(), 1)
                                 if r.startswith(f"{section}:")))
    with pytest.raises(InputError, match=re.escape(f"{path}:{line}: {key}: ")) as in_file:
        assemble(load_experiment(path))
    assert str(in_file.value).startswith(f"{path}:{line}: {key}: "), str(in_file.value)
    assert expected in str(in_file.value)
    assert type(in_file.value) is type(by_set.value)


def test_a_missing_task_frame_keeps_its_type_and_names_the_key(config_file):
    path, _ = config_file
    with pytest.raises(UnknownFrameError, match=r"--set robot.task_frame=nowhere: .*frames: "):
        assemble(load_experiment(path, ["robot.task_frame=nowhere"]))


def test_bounds_of_the_wrong_length_are_named_with_the_vector_that_disagrees(config_file):
    path, line_of = config_file
    with pytest.raises(ConfigError, match=r"initial\.p: must have 3") as info:
        load_experiment(path, ["bounds={k_m: [0.4, 0.4, 0.4]}"])
    problems = info.value.problems
    where = f"{path}:{line_of('  p: [')}: initial.p: must have 3"
    assert any(p.startswith(where) for p in problems)
    assert any("bounds.k_m: has 3 elements but initial.p has 2" in p for p in problems)


# --------------------------------------------------------------------------- robot files, URDFs

ARM = (ROOT / "robots" / "planar_2dof.urdf").read_text()


def test_robot_file_duplicate_keys_are_refused_with_both_lines(tmp_path: Path):
    robot = tmp_path / "robot.yaml"
    robot.write_text(f"urdf: {ROOT / 'robots' / 'planar_2dof.urdf'}\ngravity: [0, -9.81, 0]\n"
                     "task: {frame: tool, axes: xy}\ngravity: [0, 0, -9.81]\n")
    with pytest.raises(ConfigError, match="gravity") as info:
        load_robot(robot)
    assert "gravity" in str(info.value) and "2" in str(info.value) and "4" in str(info.value)
    assert "duplicate" in str(info.value)


def test_robot_file_gravity_beyond_1000_is_refused(tmp_path: Path):
    robot = tmp_path / "robot.yaml"
    robot.write_text(f"urdf: {ROOT / 'robots' / 'planar_2dof.urdf'}\ngravity: [0, -1e6, 0]\n"
                     "task: {frame: tool, axes: xy}\n")
    with pytest.raises(ConfigError, match="gravity: .* exceeds 1000"):
        load_robot(robot)


def _urdf(tmp_path: Path, old: str, new: str) -> Path:
    assert old in ARM
    path = tmp_path / "changed.urdf"
    path.write_text(ARM.replace(old, new, 1))
    return path


def _first(tag: str) -> str:
    start = ARM.index(f"<{tag} ")
    return ARM[start : ARM.index("/>", start) + 2]


def test_urdf_limits_with_lower_above_upper_are_refused(tmp_path: Path):
    limit = _first("limit")
    lower = limit.split('lower="')[1].split('"')[0]
    upper = limit.split('upper="')[1].split('"')[0]
    swapped = limit.replace(f'lower="{lower}"', "LOWER").replace(f'upper="{upper}"', "UPPER")
    swapped = swapped.replace("LOWER", f'lower="{upper}"').replace("UPPER", f'upper="{lower}"')
    path = _urdf(tmp_path, limit, swapped)
    with pytest.raises(UrdfParseError, match="lower > upper"):
        load_robot(path, task_axes="xy", task_frame="tool")


def test_a_zero_joint_axis_is_named_as_such(tmp_path: Path):
    path = _urdf(tmp_path, _first("axis"), '<axis xyz="0 0 0"/>')
    try:
        load_robot(path, task_axes="xy", task_frame="tool")
    except UnsupportedJointError as exc:
        assert "zero axis" in str(exc) and "prismatic" not in str(exc)
    except UrdfParseError as exc:  # Pinocchio itself may refuse it: then it says why
        assert "axis" in str(exc).lower()
    else:
        raise AssertionError("a zero joint axis was accepted")


def test_implausible_masses_are_refused(tmp_path: Path):
    mass = _first("mass")
    path = _urdf(tmp_path, mass, '<mass value="1e300"/>')
    with pytest.raises(InvalidInertiaError, match=r"mass 1e\+300 kg is not in"):
        load_robot(path, task_axes="xy", task_frame="tool")


def test_a_positive_semidefinite_inertia_is_accepted_like_pinocchio_does(tmp_path: Path):
    """A thin rod along the link: ixx = 0 (semi-definite, triangle inequality 0 + I >= I).
    The model loads and its mass matrix is Pinocchio's CRBA of the same URDF."""
    inertia = _first("inertia")
    rod = '<inertia ixx="0" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/>'
    path = _urdf(tmp_path, inertia, rod)
    robot = load_robot(path, task_axes="xy", task_frame="tool")
    model = pin.buildModelFromUrdf(str(path))
    q = np.array([0.3, -0.7])
    np.testing.assert_allclose(robot.plant.mass_matrix(q), pin.crba(model, model.createData(), q),
                               rtol=1e-12, atol=1e-15)
    # Negative moments stay refused.
    path = _urdf(tmp_path, inertia, rod.replace('ixx="0"', 'ixx="-0.001"'))
    with pytest.raises(InvalidInertiaError, match="not positive semi-definite"):
        load_robot(path, task_axes="xy", task_frame="tool")


def test_example_robot_data_finger_edu_loads():
    """Refused before: one link's inertia is a thin rod (izz = 0)."""
    robot = load_robot("finger_edu")
    assert robot.dof == 3


# --------------------------------------------------------------------------- names, memory


@pytest.mark.parametrize(("name", "expected"), [
    ("a" * 300, "at most 200 bytes"),
    ("a\0b", "control characters such as NUL"),
    ("tab\there", "control characters"),
    ("../up", "no '/'"),
])
def test_run_names_that_cannot_name_a_folder_are_refused(name, expected):
    with pytest.raises(ConfigError, match=expected):
        load_experiment(TUNED, [f"name={json.dumps(name)}"])


def test_a_run_needing_more_memory_than_available_is_refused_before_it_allocates(capsys):
    """1e6 s at 100 Hz: 1e8 control steps, about 25 GiB of series before writing; refused in
    seconds with the estimate (this machine: far less memory than that x3)."""
    from safesync.preflight.resources import available_memory_bytes

    available = available_memory_bytes()
    if available is None or available > 60 * 2**30:
        pytest.skip("needs /proc/meminfo and less than 60 GiB available")
    argv = ["run", str(TUNED), "--set", "simulation.duration=1e6", "--quiet"]
    assert refused_without_allocating(argv, capsys) == 2
    err = capsys.readouterr().err
    assert "--set simulation.duration=1e6: simulation.duration: the run needs about" in err
    assert "100000000 control steps" in err and "shorten simulation.duration" in err


@pytest.mark.parametrize("overrides", [
    [],  # the ideal loop
    ["channel.loss=bernoulli"],  # the supervised loop
    ["controller.variant=predictive"],  # the ideal loop with its prediction series
], ids=["ideal", "supervised", "predictive"])
def test_the_memory_estimate_counts_what_the_recorder_holds(overrides, tmp_path: Path):
    """The estimate's series bytes (from the robot's sizes alone, before anything is built)
    equal the bytes of the series a real run recorded."""
    from safesync.assembly.assembly import build_experiment_robot
    from safesync.experiment.runner import run_experiment
    from safesync.preflight.resources import estimate_experiment_memory

    cfg = load_experiment(TUNED, ["simulation.duration=1", *overrides])
    estimate = estimate_experiment_memory(cfg, build_experiment_robot(cfg))
    outcome = run_experiment(cfg, tmp_path / "run", plots=False)
    recorded = sum(array.nbytes for array in outcome.result.series.values())
    assert estimate.series_bytes == recorded
    assert estimate.peak_bytes > estimate.series_bytes


@pytest.mark.parametrize(("flags", "expected"), [
    (["--duration", "1e308"], "--duration: must be a finite number > 0 and <= 100000000 s"),
    (["--control-rate", "1e9"], "--control-rate: must be a finite number > 0 and <= 100000 Hz"),
    (["--delay", "-1"], "--delay: must be a finite number >= 0"),
    (["--name", "a/b"], "would be refused: safesync init: name: must be usable as a folder"),
    (["--duration", "2e6"], "simulation.duration: the run would take 2e+09 plant steps"),
])  # fmt: skip
def test_init_refuses_what_the_run_would_refuse(flags, expected, tmp_path, capsys):
    """Before, init wrote these experiments (exit 0) and `safesync run` refused them."""
    out = tmp_path / "new.yaml"
    assert cli(["init", str(PLANAR_FILE), "--out", str(out), *flags, "--quiet"]) == 2
    err = capsys.readouterr().err
    assert expected in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists()


def test_init_output_paths_and_numbers_yaml_reads_back(tmp_path, capsys):
    (tmp_path / "afile").write_text("x")
    assert cli(["init", str(PLANAR_FILE), "--out", str(tmp_path / "afile" / "x.yaml")]) == 2
    err = capsys.readouterr().err
    assert "afile is a file, not a folder" in err and "Traceback" not in err  # was a traceback
    out = tmp_path / "long.yaml"
    # 1e6 s used to be written as 1e+06, which YAML 1.1 reads as a string: run refused the file
    assert cli(["init", str(PLANAR_FILE), "--out", str(out), "--duration", "1e6",
                "--control-rate", "100", "--quiet"]) == 0  # fmt: skip
    config = load_experiment(out)
    assert config.simulation.duration == 1e6
    assert yaml.safe_load(out.read_text())["simulation"]["duration"] == 1_000_000
