"""The sweep section, its expansion into points, and the run keys (config hashes)."""

from __future__ import annotations

import itertools
import math
import shutil
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from safesync.exceptions import ConfigError
from safesync.results.config_files import config_files, pack, unpack
from safesync.results.hashing import config_hash
from safesync.settings import SweepConfig, load_experiment, sweep_from_dict
from safesync.sweep.points import expand, expand_values
from safesync.sweep.runner import SweepSpec, merge_sweep_sections

ROOT = Path(__file__).resolve().parents[1]
PLANAR = ROOT / "configs" / "paper_planar2dof_tuned.yaml"

grid_values = st.lists(st.floats(0.0, 5.0, allow_nan=False), min_size=1, max_size=4, unique=True)
grids = st.dictionaries(
    st.sampled_from(["delay.T", "controller.k_r", "controller.k1", "icl.window"]),
    grid_values,
    min_size=1,
    max_size=3,
)


@settings(max_examples=60, deadline=None)
@given(grid=grids, seeds=st.one_of(st.none(), st.integers(1, 4)), base_seed=st.integers(0, 50))
def test_grid_expansion_is_the_cartesian_product_times_the_seeds(grid, seeds, base_seed):
    sweep = sweep_from_dict({"grid": grid, "seeds": seeds})
    points = expand_values(sweep, base_seed)
    seed_list = [base_seed] if seeds is None else list(range(base_seed, base_seed + seeds))
    assert len(points) == math.prod(len(v) for v in grid.values()) * len(seed_list)
    # Every combination exactly once, the first key varying slowest, seeds innermost.
    expected = [
        (dict(zip(grid, combination, strict=True)), seed)
        for combination in itertools.product(*grid.values())
        for seed in seed_list
    ]
    assert points == expected


@settings(max_examples=40, deadline=None)
@given(
    low=st.floats(1e-3, 10.0),
    span=st.floats(1.01, 1e3),
    samples=st.integers(1, 30),
    random_seed=st.integers(0, 2**32 - 1),
    log=st.booleans(),
)
def test_random_draws_are_in_range_reproducible_and_seeded(low, span, samples, random_seed, log):
    high = low * span
    section = {
        "random": {"controller.k1": {"low": low, "high": high, "log": log}},
        "samples": samples,
        "random_seed": random_seed,
    }
    values = [v["controller.k1"] for v, _ in expand_values(sweep_from_dict(section), 0)]
    assert len(values) == samples
    assert all(low <= v <= high * (1 + 1e-12) for v in values)
    assert values == [v["controller.k1"] for v, _ in expand_values(sweep_from_dict(section), 0)]
    other = dict(section, random_seed=random_seed + 1)
    assert values != [v["controller.k1"] for v, _ in expand_values(sweep_from_dict(other), 0)]


def test_log_uniform_draws_are_uniform_in_log():
    section = {"random": {"controller.k1": "log:0.01:100"}, "samples": 4000}
    values = [v["controller.k1"] for v, _ in expand_values(sweep_from_dict(section), 0)]
    logs = sorted(math.log10(v) for v in values)
    # Kolmogorov-Smirnov distance to U(-2, 2): well below the 1 % critical value 1.63 / sqrt(n).
    distance = max(abs((i + 1) / len(logs) - (x + 2) / 4) for i, x in enumerate(logs))
    assert distance < 1.63 / math.sqrt(len(logs))
    assert sum(v < 1 for v in values) == pytest.approx(2000, abs=150)  # half below the mid-decade


def test_grid_and_random_combine_as_a_product():
    section = {
        "grid": {"delay.T": [0.0, 0.3]},
        "random": {"controller.k1": "0.5:1.5"},
        "samples": 3,
        "seeds": [4, 9],
    }
    points = expand_values(sweep_from_dict(section), 0)
    assert len(points) == 2 * 3 * 2
    draws = [v["controller.k1"] for v, _ in points]
    assert draws[:6] == draws[6:]  # the same random draws for each grid value
    assert [s for _, s in points[:4]] == [4, 9, 4, 9]


def test_linspace_grid():
    sweep = sweep_from_dict({"grid": {"delay.T": {"start": 0.0, "stop": 1.0, "num": 11}}})
    assert sweep.grid["delay.T"] == pytest.approx(tuple(i / 10 for i in range(11)), abs=1e-15)
    assert sweep.grid["delay.T"][-1] == 1.0


@pytest.mark.parametrize(
    ("section", "message"),
    [
        ({"grid": {"delay.T": []}}, "sweep.grid.delay.T: expected a non-empty list"),
        ({"grid": {"outputs.dir": [1]}}, "cannot sweep 'outputs.dir'"),
        ({"grid": {"output.dir": ["a"]}}, "cannot sweep 'output.dir'"),
        ({"grid": {"delay T": [1]}}, "must be a dotted key path"),
        ({"random": {"controller.k1": "1:0.5"}, "samples": 2}, "high must be > low"),
        ({"random": {"controller.k1": "log:0:1"}, "samples": 2}, "log-uniform range needs low > 0"),
        ({"random": {"controller.k1": "lo:hi"}, "samples": 2}, "expected 'low:high'"),
        ({"random": {"controller.k1": "0:1"}}, "needs sweep.samples"),
        ({"samples": 3}, "sweep.samples: is used only with sweep.random"),
        ({"seeds": 0}, "sweep.seeds: must be an integer >= 1"),
        ({"seeds": [1, 1]}, "must be distinct seeds"),
        ({"grid": {"seed": [1, 2]}, "seeds": 2}, "cannot be used when 'seed' itself is swept"),
        (
            {"grid": {"delay.T": [0]}, "random": {"delay.T": "0:1"}, "samples": 1},
            "give 'delay.T' once",
        ),
        ({"grids": {}}, "unknown key 'grids'"),
    ],
)
def test_bad_sweep_sections_are_refused_with_the_key(section, message):
    with pytest.raises(ConfigError, match=message.replace(".", r"\.").replace("(", r"\(")):
        sweep_from_dict(section)


def test_sweep_section_in_yaml_has_file_and_line(tmp_path):
    text = PLANAR.read_text().replace("../robots/", str(ROOT / "robots") + "/")
    good = tmp_path / "good.yaml"
    good.write_text(text + "sweep:\n  grid:\n    delay.T: [0.0, 0.5]\n  seeds: 2\n")
    config = load_experiment(good)
    assert config.sweep == SweepConfig(grid={"delay.T": (0.0, 0.5)}, seeds=2)
    bad = tmp_path / "bad.yaml"
    bad.write_text(text + "sweep:\n  grid:\n    delay.T: [0.0, 0.5]\n  seeds: -1\n")
    lines = bad.read_text().splitlines()
    with pytest.raises(ConfigError, match=rf"bad.yaml:{len(lines)}: sweep\.seeds"):
        load_experiment(bad)


def test_points_apply_the_values_and_invalid_points_are_named():
    spec = SweepSpec.from_file(PLANAR, ["simulation.duration=1"], {"grid": {"delay.T": [0, 0.5]}})
    assert [p.config.delay.T for p in spec.points] == [0.0, 0.5]
    assert all(p.config.sweep is None and p.config.simulation.duration == 1.0 for p in spec.points)
    with pytest.raises(
        ConfigError, match=r"sweep point 1 \(delay\.T=-1, seed 0\): delay\.T=-1: must be"
    ):
        SweepSpec.from_file(PLANAR, [], {"grid": {"delay.T": [0, -1]}})
    with pytest.raises(ConfigError, match=r"icl\.stack_size=[0-9.]+: must be an integer >= 1"):
        SweepSpec.from_file(PLANAR, [], {"random": {"icl.stack_size": "2:30"}, "samples": 2})


def test_command_line_entries_replace_the_same_key_of_the_yaml_section():
    written = sweep_from_dict({"random": {"delay.T": "0:1"}, "samples": 5, "seeds": 3})
    merged = merge_sweep_sections(written, {"grid": {"delay.T": [0.2]}})
    assert merged.grid == {"delay.T": (0.2,)} and merged.random == {} and merged.samples is None
    assert merged.seeds == 3
    assert merge_sweep_sections(written, {"seeds": 1}).seeds == 1


def test_the_key_ignores_output_and_sweep_and_depends_on_everything_else():
    base = load_experiment(PLANAR)
    again = load_experiment(PLANAR, ["output.dir=elsewhere", "sweep={seeds: 4}"])
    assert config_hash(base) == config_hash(again)
    for override in ("seed=1", "delay.T=0.46", "controller.k_r=0.1000001", "name=other"):
        assert config_hash(load_experiment(PLANAR, [override])) != config_hash(base), override
    points = expand(base, sweep_from_dict({"grid": {"delay.T": [0.0, 0.1, 0.2]}, "seeds": 3}))
    assert len({p.key for p in points}) == 9


def _copy_robot(folder: Path) -> Path:
    folder.mkdir()
    for name in ("planar_2dof.yaml", "planar_2dof.urdf"):
        shutil.copy(ROOT / "robots" / name, folder / name)
    config = folder / "experiment.yaml"
    config.write_text(PLANAR.read_text().replace("../robots/", ""))
    return config


def test_the_key_follows_file_content_not_file_location(tmp_path):
    first = load_experiment(_copy_robot(tmp_path / "a"))
    moved = load_experiment(_copy_robot(tmp_path / "b"))
    assert config_hash(first) == config_hash(moved)
    urdf = tmp_path / "b" / "planar_2dof.urdf"
    assert [f.path for f in config_files(moved)] == [tmp_path / "b" / "planar_2dof.yaml", urdf]
    urdf.write_text(urdf.read_text().replace("<mass value=", '<mass value="2.0" old=', 1))
    assert config_hash(moved) != config_hash(first)


def test_a_bundle_loads_where_the_original_files_are_gone(tmp_path):
    from safesync.settings import experiment_from_dict

    path = _copy_robot(tmp_path / "robot")
    shutil.copy(path.parent / "planar_2dof.urdf", path.parent / "nominal.urdf")
    config = load_experiment(path, ["robot.nominal={file: nominal.urdf}"])
    assert [f.key for f in config_files(config)] == [
        "robot.file", "robot.file:urdf", "robot.nominal.file"
    ]  # fmt: skip
    bundle = pack(config)
    assert sorted(bundle.files) == ["nominal/nominal.urdf", "robot/planar_2dof.urdf",
                                    "robot/robot.yaml"]  # fmt: skip
    key = config_hash(config)
    shutil.rmtree(tmp_path / "robot")
    folder = unpack(bundle, tmp_path / "cache")
    assert unpack(bundle, tmp_path / "cache") == folder  # written once, reused
    loaded = experiment_from_dict(bundle.data, "bundle", base_dir=folder)
    assert loaded.robot.file_path == folder / "robot" / "robot.yaml"
    assert loaded.robot.nominal.file_path == folder / "nominal" / "nominal.urdf"
    assert config_hash(loaded) == key
    # The nominal model's file is part of the key.
    nominal = folder / "nominal" / "nominal.urdf"
    nominal.write_text(nominal.read_text().replace("<mass value=", '<mass value="3.0" x=', 1))
    assert config_hash(loaded) != key


def test_a_swept_file_path_is_relative_to_the_config_as_a_set_path_is(tmp_path, monkeypatch):
    """``--grid human.path=a.csv,b.csv`` reads the files beside the config, from any folder."""
    folder = tmp_path / "experiment"
    folder.mkdir()
    config = folder / "experiment.yaml"
    config.write_text(PLANAR.read_text().replace("../robots/", f"{ROOT / 'robots'}/"))
    for name, radius in (("a.csv", 0.1), ("b.csv", 0.2)):
        rows = [f"{t:.2f},{0.55 + radius:.3f},0.25" for t in (0.0, 0.5, 1.0, 1.5, 2.0)]
        (folder / name).write_text("t,x,y\n" + "\n".join(rows) + "\n")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    human = "human={source: recorded, path: a.csv}"
    points = SweepSpec.from_file(config, [human], {"grid": {"human.path": ["a.csv", "b.csv"]}})
    paths = [point.config.human.file_path for point in points.points]
    assert paths == [folder / "a.csv", folder / "b.csv"]
    assert len({point.key for point in points.points}) == 2  # the files differ, so do the keys
