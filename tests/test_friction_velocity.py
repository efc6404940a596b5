"""``controller.friction_velocity``: W_y's friction columns at the measured qdot (the paper) or
at qdot_r, against Pinocchio's dynamics and the friction model; the refusal of another value;
init's choice for a chain with Coulomb friction; and the plant-rate rule of the smoothed Coulomb
modes against their closed form (docs/theory.md, "Friction at the reference velocity")."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from safesync.exceptions import InputError
from safesync.model.robot_model import load_robot
from safesync.preflight.experiment_generator import friction_velocity_for
from safesync.preflight.failure_prediction import RK4_DAMPING_LIMIT
from safesync.preflight.friction_chatter import (
    COULOMB_STEP_RATIO,
    coulomb_mode_rate,
    coulomb_resolving_substeps,
)

ROOT = Path(__file__).resolve().parents[1]
PLANAR = ROOT / "robots" / "planar_2dof.yaml"
SPATIAL = ROOT / "robots" / "spatial_3dof.yaml"


@pytest.fixture(scope="module")
def rough_chain():
    """The spatial 3-joint arm with viscous and Coulomb friction on every joint (smoothed over
    0.01 rad/s, as the Z1's and the Talos arm's URDFs)."""
    return load_robot(
        SPATIAL,
        friction={
            "viscous": [0.3, 1.0, 0.5],
            "coulomb": [1.0, 2.0, 0.7],
            "coulomb_smoothing": 0.01,
        },
    )


def _rigid_body_terms(plant, q, v):
    """M(q), C(q, v) (Pinocchio's Christoffel-consistent C) and G(q), from Pinocchio."""
    model, data = plant.model, plant.data
    mass = pin.crba(model, data, q)
    mass = np.triu(mass) + np.triu(mass, 1).T
    coriolis = pin.computeCoriolisMatrix(model, data, q, v).copy()
    gravity = pin.computeGeneralizedGravity(model, data, q).copy()
    return mass, coriolis, gravity


def _independent_friction(plant, velocity):
    """f_v,i v_i + f_c,i tanh(v_i / eps), written out from the plant's coefficients."""
    friction = plant.friction
    return friction.viscous * velocity + friction.coulomb * np.tanh(velocity / friction.smoothing)


@settings(max_examples=30, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**32 - 1), speed=st.sampled_from([0.002, 0.02, 1.0]))
def test_w_y_with_friction_at_qdot_r_is_the_slotine_li_torque_with_f_of_qdot_r(
    rough_chain, seed, speed
) -> None:
    """W_y(q, qdot, qdot_r, qddot_r) zeta_y with ``reference`` = M qddot_r + C(q, qdot) qdot_r
    + G + f(qdot_r) (Pinocchio's CRBA, Coriolis matrix and gravity, the friction written out),
    and with ``measured`` the same with f(qdot): the two differ by f(qdot_r) - f(qdot) only.
    Velocities of the order of eps = 0.01 rad/s exercise the tanh's steep part."""
    chain = rough_chain
    plant, dynamic = chain.plant, chain.dynamic
    assert dynamic.size > 0 and np.any(plant.friction.coulomb > 0)
    rng = np.random.default_rng(seed)
    lower, upper = plant.model.lowerPositionLimit, plant.model.upperPositionLimit
    q = lower + rng.uniform(size=chain.dof) * (upper - lower)
    v, v_r, a_r = speed * rng.normal(size=(3, chain.dof))
    mass, coriolis, gravity = _rigid_body_terms(plant, q, v)
    rigid = mass @ a_r + coriolis @ v_r + gravity
    scale = 1e-9 * max(1.0, float(np.max(np.abs(rigid))))
    at_reference = dynamic.regressor(q, v, v_r, a_r, "reference") @ dynamic.zeta_true
    at_measured = dynamic.regressor(q, v, v_r, a_r, "measured") @ dynamic.zeta_true
    np.testing.assert_allclose(at_reference, rigid + _independent_friction(plant, v_r), atol=scale)
    np.testing.assert_allclose(at_measured, rigid + _independent_friction(plant, v), atol=scale)
    np.testing.assert_array_equal(
        dynamic.regressor(q, v, v_r, a_r), dynamic.regressor(q, v, v_r, a_r, "measured")
    )


def test_another_friction_velocity_is_refused_with_the_two_choices(rough_chain) -> None:
    chain = rough_chain
    zeros = np.zeros(chain.dof)
    with pytest.raises(InputError, match=r"controller\.friction_velocity: must be one of "
                       r"measured, reference; got 'desired'"):  # fmt: skip
        chain.dynamic.regressor(zeros, zeros, zeros, zeros, "desired")


def test_init_compensates_at_qdot_r_exactly_where_the_urdf_has_coulomb_friction() -> None:
    """A chain with Coulomb friction gets ``reference``; viscous friction alone, or none,
    keeps the paper's ``measured``."""

    def chain(viscous, coulomb):
        return load_robot(PLANAR, friction={"viscous": viscous, "coulomb": coulomb})

    assert friction_velocity_for(chain([0.0, 0.0], [0.0, 0.3])) == "reference"
    assert friction_velocity_for(chain([0.5, 0.5], [0.0, 0.0])) == "measured"
    assert friction_velocity_for(chain([0.0, 0.0], [0.0, 0.0])) == "measured"


def test_the_coulomb_plant_rate_rule_against_the_closed_form() -> None:
    """One joint: mu = (f_v + f_c / eps) / M, and the rule's substeps put dt_p mu at or below
    COULOMB_STEP_RATIO (inside RK4's limit) with one step fewer above it; two joints: mu_max is
    the larger root of det(F - mu M) = 0."""
    viscous, coulomb, eps, inertia = 0.5, 2.0, 0.01, 0.04
    mu = (viscous + coulomb / eps) / inertia  # 5012.5 1/s, a 0.2 ms time constant
    control = 100.0
    substeps = coulomb_resolving_substeps(mu, control)
    assert substeps == 21  # ceil(5012.5 / 250) = 21, already two digits
    assert mu / (substeps * control) <= COULOMB_STEP_RATIO < RK4_DAMPING_LIMIT
    assert mu / ((substeps - 1) * control) > COULOMB_STEP_RATIO
    assert coulomb_resolving_substeps(3.4531e5, 200.0) == 700  # 690.6 -> 691 -> 700
    assert coulomb_resolving_substeps(0.0, 200.0) == 0
    arm = load_robot(
        PLANAR,
        friction={"viscous": [0.1, 0.2], "coulomb": [1.0, 0.5], "coulomb_smoothing": eps},
    ).plant
    q = np.array([0.3, 0.8])
    mass = arm.mass_matrix(q)
    slope = np.array([0.1 + 1.0 / eps, 0.2 + 0.5 / eps])
    # det(F - mu M) = det(M) mu^2 - (F_1 M_22 + F_2 M_11) mu + F_1 F_2
    a = np.linalg.det(mass)
    b = slope[0] * mass[1, 1] + slope[1] * mass[0, 0]
    c = slope[0] * slope[1]
    larger = (b + np.sqrt(b * b - 4.0 * a * c)) / (2.0 * a)
    assert coulomb_mode_rate(arm, np.array([q])) == pytest.approx(larger, rel=1e-10)
    viscous_only = load_robot(PLANAR, friction={"viscous": [0.1, 0.2], "coulomb": [0.0, 0.0]})
    assert coulomb_mode_rate(viscous_only.plant, np.array([q])) == 0.0
