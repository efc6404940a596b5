"""The nominal model: seeded perturbations, another URDF of the same structure, and the initial
estimates it feeds (mapping, scalar and ``nominal`` forms give the positional run)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from safesync.assembly.initial_estimates import resolve_initial_vector
from safesync.exceptions import ConfigError, InputError, NominalModelError, RobotModelError
from safesync.experiment.runner import run_experiment
from safesync.model import load_robot
from safesync.model.nominal import (
    PerturbationSpec,
    nominal_description,
    nominal_from_description,
    perturbed_nominal,
)
from safesync.model.robot_description import resolve_robot
from safesync.model.structure import random_configurations
from safesync.settings import load_experiment

ROOT = Path(__file__).resolve().parents[1]
PLANAR = ROOT / "robots" / "planar_2dof.yaml"
SPATIAL = ROOT / "robots" / "spatial_3dof.yaml"
OTHER_VALUES = ROOT / "tests" / "data" / "model" / "planar_2dof_other_values.yaml"
ELLIPSE = ROOT / "configs" / "planar_2dof_ellipse.yaml"



def test_identity_perturbation_gives_the_true_parameters(spatial):
    nominal = perturbed_nominal(spatial, PerturbationSpec(), seed=0)
    np.testing.assert_array_equal(nominal.zeta_j, spatial.kinematic.zeta_true)
    np.testing.assert_allclose(nominal.zeta_y, spatial.dynamic.zeta_true, rtol=0, atol=1e-15)


@settings(max_examples=15, deadline=None)
@given(factor=st.floats(0.5, 2.0))
def test_scaled_mass_and_inertia_scale_pinocchio_dynamics(spatial, factor):
    """Scaling every mass and inertia by f scales Pinocchio's M(q) and G(q) by f, and the
    rigid-body part of zeta_y by f (friction and armature columns untouched)."""
    spec = PerturbationSpec(scale={"mass": factor, "inertia": factor})
    nominal = perturbed_nominal(spatial, spec, seed=0)
    rng = np.random.default_rng(1)
    for q in random_configurations(spatial.structure, 3, rng):
        np.testing.assert_allclose(
            nominal.plant.mass_matrix(q), factor * spatial.plant.mass_matrix(q), rtol=1e-12
        )
        np.testing.assert_allclose(
            nominal.plant.gravity_torque(q),
            factor * spatial.plant.gravity_torque(q),
            rtol=1e-12,
            atol=1e-12,
        )
    rigid = [i for i, n in enumerate(spatial.dynamic.names) if "viscous" not in n]
    np.testing.assert_allclose(
        nominal.zeta_y[rigid], factor * spatial.dynamic.zeta_true[rigid], rtol=1e-12
    )


@settings(max_examples=15, deadline=None)
@given(factor=st.floats(0.5, 2.0))
def test_scaled_lengths_scale_zeta_j_and_the_task_point(planar, factor):
    nominal = perturbed_nominal(planar, PerturbationSpec(scale={"length": factor}), seed=0)
    np.testing.assert_allclose(nominal.zeta_j, factor * planar.kinematic.zeta_true, rtol=1e-12)
    q = np.array([0.3, -0.7])
    # Planar 2-link forward kinematics in closed form with the scaled link lengths.
    l1, l2 = factor * 0.85, factor * 1.3
    expected = [l1 * np.cos(0.3) + l2 * np.cos(-0.4), l1 * np.sin(0.3) + l2 * np.sin(-0.4)]
    np.testing.assert_allclose(nominal.plant.task_position(q), expected, atol=1e-12)


def test_random_perturbation_is_seeded_and_within_its_spread(spatial):
    spec = PerturbationSpec.uniform(0.1)
    a = perturbed_nominal(spatial, spec, seed=3)
    b = perturbed_nominal(spatial, spec, seed=3)
    c = perturbed_nominal(spatial, spec, seed=4)
    np.testing.assert_array_equal(a.zeta_y, b.zeta_y)
    assert not np.allclose(a.zeta_y, c.zeta_y)
    true = spatial.loaded.model
    for j in range(1, true.njoints):
        ratio = a.loaded.model.inertias[j].mass / true.inertias[j].mass
        assert 0.9 <= ratio <= 1.1
    # The true model is untouched.
    np.testing.assert_array_equal(load_robot(SPATIAL).dynamic.zeta_true, spatial.dynamic.zeta_true)


def test_bad_perturbation_specs_are_refused():
    with pytest.raises(RobotModelError, match="unknown quantity.*'masses'.*valid"):
        PerturbationSpec(spread={"masses": 0.1})
    with pytest.raises(RobotModelError, match=r"\[0, 1\)"):
        PerturbationSpec(spread={"mass": 1.5})
    with pytest.raises(RobotModelError, match="both"):
        PerturbationSpec(spread={"mass": 0.1}, scale={"mass": 1.1})


def test_nominal_file_of_the_same_structure_gives_its_own_parameters(planar):
    nominal = nominal_from_description(
        planar, nominal_description(planar, resolve_robot(OTHER_VALUES))
    )
    other = load_robot(OTHER_VALUES)
    np.testing.assert_allclose(nominal.zeta_j, other.kinematic.zeta_true, rtol=1e-12)
    np.testing.assert_allclose(nominal.zeta_y, other.dynamic.zeta_true, rtol=1e-12)
    assert not np.allclose(nominal.zeta_j, planar.kinematic.zeta_true)


def test_nominal_file_of_another_structure_is_refused(planar):
    with pytest.raises(RobotModelError, match="structure of the true robot.*joints"):
        nominal_from_description(planar, resolve_robot(SPATIAL))


def test_initial_vector_forms(planar):
    names = planar.kinematic.names
    nominal = np.array([0.8, 1.2])
    np.testing.assert_array_equal(resolve_initial_vector(0.5, names, None, "k"), [0.5, 0.5])
    np.testing.assert_array_equal(
        resolve_initial_vector({names[1]: 2.0}, names, nominal, "k"), [0.8, 2.0]
    )
    np.testing.assert_array_equal(resolve_initial_vector("nominal", names, nominal, "k"), nominal)
    with pytest.raises(
        InputError, match=r"initial.zeta_j: unknown parameter name\(s\) \['bogus'\].*joint2.x"
    ):
        resolve_initial_vector({"bogus": 1.0}, names, None, "initial.zeta_j")
    with pytest.raises(InputError, match="no value for"):
        resolve_initial_vector({names[0]: 1.0}, names, None, "initial.zeta_j")
    with pytest.raises(InputError, match="3 values"):
        resolve_initial_vector((1.0, 2.0, 3.0), names, None, "initial.zeta_j")


def test_config_refuses_nominal_without_a_nominal_model():
    with pytest.raises(
        ConfigError, match="initial.zeta_j=nominal: 'nominal' needs a nominal model"
    ):
        load_experiment(ELLIPSE, ["initial.zeta_j=nominal"])
    with pytest.raises(ConfigError, match="controller.k_r=auto: 'auto'.*robot.nominal"):
        load_experiment(ELLIPSE, ["controller.k_r=auto"])
    with pytest.raises(ConfigError, match="unknown quantity 'mas'.*did you mean 'mass'"):
        load_experiment(ELLIPSE, ["robot.nominal={spread: {mas: 0.1}}"])
    with pytest.raises(ConfigError, match="give exactly one of file"):
        load_experiment(ELLIPSE, ["robot.nominal={}"])


def test_config_nominal_file_of_another_structure_fails_before_running(tmp_path):
    config = load_experiment(ELLIPSE, [f"robot.nominal={{file: {SPATIAL}}}"])
    # The error is about robot.nominal (not robot.file, which is fine).
    with pytest.raises(NominalModelError, match=r"^--set robot.nominal=.*: robot.nominal: .*str"):
        run_experiment(config, tmp_path / "run")
    assert not (tmp_path / "run").exists()
    planar = (ROOT / "robots" / "planar_2dof.yaml").resolve()
    text = ELLIPSE.read_text().replace(
        "  file: ../robots/planar_2dof.yaml\n",
        f"  file: {planar}\n  nominal: {{file: {SPATIAL}}}\n",
    )
    (tmp_path / "with_nominal.yaml").write_text(text)
    with pytest.raises(NominalModelError, match=r"with_nominal.yaml:10: robot.nominal: "):
        run_experiment(load_experiment(tmp_path / "with_nominal.yaml"), tmp_path / "run")


def _short_run(tmp_path: Path, name: str, overrides: list[str]) -> dict:
    base = ["simulation.duration=1.0", "initial.zeta_y_convention=base"]
    config = load_experiment(ELLIPSE, base + overrides)
    return run_experiment(config, tmp_path / name, plots=False).summary


def test_mapping_scalar_and_nominal_give_the_positional_run(tmp_path, planar):
    names = planar.kinematic.names
    y_names = planar.dynamic.names
    nominal = perturbed_nominal(planar, PerturbationSpec.uniform(0.1), seed=5)
    positional = _short_run(
        tmp_path,
        "positional",
        [
            f"initial.zeta_j={nominal.zeta_j.tolist()}",
            f"initial.zeta_y={[0.0] * len(y_names)}",
        ],
    )
    mapped = _short_run(
        tmp_path,
        "mapped",
        [
            "robot.nominal={spread: 0.1, seed: 5}",
            "initial.zeta_j=nominal",
            "initial.zeta_y=0",
        ],
    )
    by_name = _short_run(
        tmp_path,
        "by_name",
        [
            "initial.zeta_j={"
            + ", ".join(f"{n}: {float(v)!r}" for n, v in zip(names, nominal.zeta_j, strict=True))
            + "}",
            "initial.zeta_y=0",
        ],
    )
    for other in (mapped, by_name):
        assert other["zeta_j_final"] == positional["zeta_j_final"]
        assert other["max_abs_ep_over_km"] == positional["max_abs_ep_over_km"]
        assert other["zeta_y_final"] == positional["zeta_y_final"]


def test_resolved_config_records_numbers(tmp_path):
    config = load_experiment(
        ELLIPSE,
        [
            "simulation.duration=0.2",
            "robot.nominal={spread: 0.1}",
            "initial.zeta_j=nominal",
            "initial.zeta_y=nominal",
            "initial.zeta_y_convention=base",
        ],
    )
    outcome = run_experiment(config, tmp_path / "run", plots=False)
    resolved = load_experiment(tmp_path / "run" / "config.resolved.yaml")
    assert isinstance(resolved.initial.zeta_j, tuple) and len(resolved.initial.zeta_j) == 2
    assert isinstance(resolved.initial.zeta_y, tuple) and len(resolved.initial.zeta_y) == 7
    again = run_experiment(resolved, tmp_path / "again", plots=False)
    assert again.summary["zeta_j_final"] == outcome.summary["zeta_j_final"]
