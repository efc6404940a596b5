"""The dynamic model (plant and Slotine-Li regressor W_y) against independent references.

Every reference here is computed *in the test* from a freshly built Pinocchio model
(``pin.buildModelFromUrdf`` of the URDF named in the robot file, joints locked with
``pin.buildReducedModel``, gravity from the robot file), friction read from the URDF
``<dynamics damping>`` with ``xml.etree``, central finite differences, or the closed-form
textbook formulas of the planar 2-link arm. safesync's own objects are only ever the thing
under test.

Tolerances:

* ``REL = 1e-10`` for W_y zeta == M a + C v_r + f + G (and other identities that are exact in
  exact arithmetic): both sides are sums of O(100) float64 products, so their round-off is
  ~1e-14 of the magnitude of the largest *term* (``scale`` below, not of the result, which may
  cancel); 1e-10 leaves four orders of margin and still catches any wrong coefficient.
* Finite differences of M along qdot: see :func:`test_mdot_minus_2c_is_skew`.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import example_robot_data
import numpy as np
import pinocchio as pin
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from safesync.model import load_robot
from safesync.model.dynamic_regressor import DynamicRegressor
from safesync.model.kernels import slotine_li_regressor_kernel
from safesync.model.plant import RigidBodyPlant
from safesync.model.structure import extract_structure
from safesync.model.two_link_convention import two_link_regressor, two_link_to_base_matrix

ROOT = Path(__file__).resolve().parents[1]
ROBOTS_DIR = ROOT / "robots"
DATA_DIR = ROOT / "tests" / "data" / "model"
ROBOT_FILES = sorted(ROBOTS_DIR.glob("*.yaml"))
ROBOT_NAMES = [p.stem for p in ROBOT_FILES]
OTHER_PLANAR = DATA_DIR / "planar_2dof_other_values.yaml"

REL = 1e-10
HYP = settings(max_examples=40, deadline=None, derandomize=True)

# rows: joint angles [rad], qdot, qdot_r [rad/s], qddot_r [rad/s^2] (first n columns used; n <= 7)
STATES = hnp.arrays(
    np.float64, (4, 7), elements=st.floats(-3.0, 3.0, allow_nan=False, allow_infinity=False)
)


# --------------------------------------------------------------------------------------
# Independent reference: a fresh Pinocchio model built from the robot file by the test
# --------------------------------------------------------------------------------------


def urdf_dynamics(path: Path) -> dict[str, tuple[float, float]]:
    """(damping, friction) of every top-level <joint> of a URDF, read with ElementTree."""
    out = {}
    for joint in ET.parse(path).getroot().findall("joint"):
        dyn = joint.find("dynamics")
        if dyn is not None:
            out[joint.get("name")] = (
                float(dyn.get("damping", 0.0)),
                float(dyn.get("friction", 0.0)),
            )
    return out


@dataclasses.dataclass
class Reference:
    """Pinocchio model of a robot file, built here, plus viscous friction from the URDF."""

    model: pin.Model
    viscous: np.ndarray
    frame_id: int
    offset: np.ndarray
    axes: list[int]

    def __post_init__(self) -> None:
        self.data = self.model.createData()

    def mass(self, q):
        M = pin.crba(self.model, self.data, q).copy()
        return np.triu(M) + np.triu(M, 1).T

    def coriolis(self, q, v):
        return pin.computeCoriolisMatrix(self.model, self.data, q, v).copy()

    def gravity(self, q):
        return pin.computeGeneralizedGravity(self.model, self.data, q).copy()

    def rnea(self, q, v, a):
        return pin.rnea(self.model, self.data, q, v, a).copy()

    def friction(self, v):
        return self.viscous * v

    def point(self, q):
        """Task point (3-D) and its linear Jacobian (3 x n), LOCAL_WORLD_ALIGNED."""
        pin.forwardKinematics(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        placement = self.data.oMf[self.frame_id]
        J = pin.computeFrameJacobian(
            self.model, self.data, q, self.frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        )
        r = placement.rotation @ self.offset
        return placement.translation + r, J[:3] - pin.skew(r) @ J[3:]


def reference_from_file(robot_file: Path, **overrides) -> Reference:
    spec = yaml.safe_load(robot_file.read_text())
    spec.update({k: v for k, v in overrides.items() if k not in ("offset", "frame", "axes")})
    task = dict(spec.get("task") or {})
    task.update({k: v for k, v in overrides.items() if k in ("offset", "frame", "axes")})
    if "urdf" in spec:
        urdf = (robot_file.parent / spec["urdf"]).resolve()
    else:
        urdf = Path(example_robot_data.load(spec["example_robot_data"]).urdf)
    model = pin.buildModelFromUrdf(str(urdf))
    lock = spec.get("lock") or {}
    if lock:
        q0 = pin.neutral(model)
        for name, value in lock.items():
            if value is not None:
                q0[model.joints[model.getJointId(name)].idx_q] = value
        model = pin.buildReducedModel(model, sorted(model.getJointId(n) for n in lock), q0)
    model.gravity = pin.Motion(np.array(spec["gravity"], dtype=float), np.zeros(3))
    dynamics = urdf_dynamics(urdf)
    viscous = np.zeros(model.nv)
    for j in range(1, model.njoints):
        damping, coulomb = dynamics.get(model.names[j], (0.0, 0.0))
        assert coulomb == 0.0, "these references model viscous friction only"
        viscous[model.joints[j].idx_v] = damping
    return Reference(
        model=model,
        viscous=viscous,
        frame_id=model.getFrameId(task["frame"]),
        offset=np.array(task.get("offset", (0, 0, 0)), dtype=float),
        axes=["xyz".index(c) for c in task["axes"]],
    )


@functools.cache
def robot(name: str):
    return load_robot(ROBOTS_DIR / f"{name}.yaml")


@functools.cache
def reference(name: str) -> Reference:
    return reference_from_file(ROBOTS_DIR / f"{name}.yaml")


def configuration(model: pin.Model, angles) -> np.ndarray:
    """Pinocchio configuration of a chain of revolute/continuous joints from joint angles."""
    q = np.zeros(model.nq)
    for j in range(1, model.njoints):
        joint = model.joints[j]
        angle = angles[joint.idx_v]
        if joint.nq == 1:
            q[joint.idx_q] = angle
        else:
            q[joint.idx_q : joint.idx_q + 2] = (math.cos(angle), math.sin(angle))
    return q


def unpack(ref: Reference, state: np.ndarray):
    n = ref.model.nv
    return configuration(ref.model, state[0, :n]), state[1, :n], state[2, :n], state[3, :n]


def slotine_li_reference(ref: Reference, q, v, vr, ar):
    """M ar + C(q, v) vr + f(v) + G and the size of its largest term (for the tolerance)."""
    M, C, G, f = ref.mass(q), ref.coriolis(q, v), ref.gravity(q), ref.friction(v)
    terms = (M @ ar, C @ vr, G, f)
    scale = 1.0 + sum(np.abs(t).max() for t in terms)
    return sum(terms), scale


def test_every_robot_file_is_covered() -> None:
    assert set(ROBOT_NAMES) >= {"planar_2dof", "spatial_3dof", "ur5_3dof"}


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_same_model_as_reference(name: str) -> None:
    """The plant's reduced model has the same joints as the test's own build."""
    r, ref = robot(name), reference(name)
    assert list(r.loaded.model.names) == list(ref.model.names)
    assert r.plant.nq == ref.model.nq and r.plant.nv == ref.model.nv
    np.testing.assert_array_equal(r.plant.friction.viscous, ref.viscous)
    np.testing.assert_array_equal(r.gravity, ref.model.gravity.linear)


# --------------------------------------------------------------------------------------
# Properties of M and C
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ROBOT_NAMES)
@HYP
@given(state=STATES)
def test_mass_matrix_spd_and_equal_to_crba(name: str, state) -> None:
    r, ref = robot(name), reference(name)
    q, *_ = unpack(ref, state)
    M = r.plant.mass_matrix(q)
    M_ref = ref.mass(q)
    np.testing.assert_allclose(M, M_ref, rtol=0, atol=REL * (1 + np.abs(M_ref).max()))
    np.testing.assert_array_equal(M, M.T)
    eig = np.linalg.eigvalsh(M)
    assert eig.min() > 0.0
    # condition well below what the float64 solves downstream can handle
    assert eig.max() / eig.min() < 1e8


@pytest.mark.parametrize("name", ROBOT_NAMES)
@HYP
@given(state=STATES)
def test_mdot_minus_2c_is_skew(name: str, state) -> None:
    """N = Mdot - 2C is skew-symmetric, Mdot by central differences of pin.crba along qdot.

    Central difference with step h: truncation error h^2/6 |d^3M/dt^3| <= h^2/6 |M| |v|^3
    (M is a trigonometric polynomial in q whose third derivative is bounded by its size, up to
    factors of order one), round-off ~ eps |M| / h. With h = 1e-5 and |v| <= 3 both are below
    1e-9 (1 + |M|), so a tolerance of 1e-7 (1 + |M|) is safe while a wrong C (an error of order
    |M| |v|) would fail by many orders of magnitude.
    """
    r, ref = robot(name), reference(name)
    q, v, *_ = unpack(ref, state)
    h = 1e-5
    Mdot = (
        ref.mass(pin.integrate(ref.model, q, h * v)) - ref.mass(pin.integrate(ref.model, q, -h * v))
    ) / (2 * h)
    C = r.plant.coriolis_matrix(q, v)
    np.testing.assert_allclose(C, ref.coriolis(q, v), rtol=0, atol=REL * (1 + np.abs(C).max()))
    N = Mdot - 2 * C
    tol = 1e-7 * (1 + np.abs(ref.mass(q)).max())
    np.testing.assert_allclose(N + N.T, 0.0, rtol=0, atol=tol)
    # equivalently Mdot = C + C^T
    np.testing.assert_allclose(Mdot, C + C.T, rtol=0, atol=tol)


@pytest.mark.parametrize("name", ROBOT_NAMES)
@HYP
@given(state=STATES)
def test_coriolis_christoffel_symmetry(name: str, state) -> None:
    """C(q, v) w = C(q, w) v for the Christoffel C (symmetric in its last two indices)."""
    ref = reference(name)
    q, v, w, _ = unpack(ref, state)
    lhs, rhs = ref.coriolis(q, v) @ w, ref.coriolis(q, w) @ v
    scale = 1 + np.abs(ref.coriolis(q, v)).max() * np.abs(w).max()
    np.testing.assert_allclose(lhs, rhs, rtol=0, atol=REL * scale)


# --------------------------------------------------------------------------------------
# The Slotine-Li regressor against Pinocchio
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ROBOT_NAMES)
@HYP
@given(state=STATES)
def test_regressor_matches_pinocchio_slotine_li(name: str, state) -> None:
    r, ref = robot(name), reference(name)
    q, v, vr, ar = unpack(ref, state)
    expected, scale = slotine_li_reference(ref, q, v, vr, ar)
    W = r.dynamic.regressor(q, v, vr, ar)
    assert W.shape == (r.dof, r.dynamic.size)
    assert np.all(np.isfinite(W))
    np.testing.assert_allclose(W @ r.dynamic.zeta_true, expected, rtol=0, atol=REL * scale)


@pytest.mark.parametrize("name", ROBOT_NAMES)
@HYP
@given(state=STATES)
def test_regressor_matches_rnea(name: str, state) -> None:
    r, ref = robot(name), reference(name)
    q, v, _, a = unpack(ref, state)
    expected = ref.rnea(q, v, a) + ref.friction(v)
    scale = 1 + np.abs(ref.mass(q) @ a).max() + np.abs(ref.coriolis(q, v) @ v).max()
    scale += np.abs(ref.gravity(q)).max()
    tau = r.dynamic.regressor(q, v, v, a) @ r.dynamic.zeta_true
    np.testing.assert_allclose(tau, expected, rtol=0, atol=REL * scale)
    # the plant's inverse dynamics too
    np.testing.assert_allclose(
        r.plant.inverse_dynamics(q, v, a), expected, rtol=0, atol=REL * scale
    )


def full_lumped_regressor(dynamic: DynamicRegressor, q, v, vr, ar) -> np.ndarray:
    """The regressor of *all* lumped parameters of the table (before base reduction)."""
    s, table = dynamic.structure, dynamic.table
    out = np.zeros((s.dof, table.rows.shape[0]))
    slotine_li_regressor_kernel(
        np.asarray(q, float),
        np.asarray(v, float),
        np.asarray(vr, float),
        np.asarray(ar, float),
        False,  # friction at v (the paper's W_y)
        dynamic.gravity,
        s.idx_q,
        s.continuous,
        s.parent,
        s.fixed_rotation,
        s.axis,
        s.support,
        np.array([t.frame for t in table.slots], dtype=np.int64),
        np.array([t.component for t in table.slots], dtype=np.int64),
        np.array([t.joint for t in table.slots], dtype=np.int64),
        np.ascontiguousarray(table.rows),
        dynamic.coulomb_smoothing,
        out,
    )
    return out


@pytest.mark.parametrize("name", ROBOT_NAMES)
@HYP
@given(state=STATES)
def test_base_regressor_reproduces_full_lumped_torques(name: str, state) -> None:
    r, ref = robot(name), reference(name)
    q, v, vr, ar = unpack(ref, state)
    W_full = full_lumped_regressor(r.dynamic, q, v, vr, ar)
    assert W_full.shape[1] == len(r.dynamic.table.names) >= r.dynamic.size
    tau_full = W_full @ r.dynamic.table.true_values
    tau_base = r.dynamic.regressor(q, v, vr, ar) @ r.dynamic.zeta_true
    expected, scale = slotine_li_reference(ref, q, v, vr, ar)
    np.testing.assert_allclose(tau_full, expected, rtol=0, atol=REL * scale)
    np.testing.assert_allclose(tau_base, tau_full, rtol=0, atol=REL * scale)


@pytest.mark.parametrize("name", ROBOT_NAMES)
@HYP
@given(state=STATES)
def test_pinocchio_joint_torque_regressor(name: str, state) -> None:
    """Pinocchio's own inertial-parameter regressor: sanity of the reference, then vs W_y."""
    r, ref = robot(name), reference(name)
    q, v, _, a = unpack(ref, state)
    Y = pin.computeJointTorqueRegressor(ref.model, ref.data, q, v, a).copy()
    theta = np.concatenate(
        [ref.model.inertias[j].toDynamicParameters() for j in range(1, ref.model.njoints)]
    )
    rnea = ref.rnea(q, v, a)
    scale = 1 + (np.abs(Y) @ np.abs(theta)).max()  # size of the largest sum of terms
    np.testing.assert_allclose(Y @ theta, rnea, rtol=0, atol=REL * scale)
    tau = r.dynamic.regressor(q, v, v, a) @ r.dynamic.zeta_true - ref.friction(v)
    np.testing.assert_allclose(tau, Y @ theta, rtol=0, atol=REL * scale)


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_estimate_all_has_more_parameters_and_same_torques(name: str) -> None:
    base = robot(name)
    full = load_robot(ROBOTS_DIR / f"{name}.yaml", estimate_all=True)
    ref = reference(name)
    assert len(full.dynamic.table.names) > len(base.dynamic.table.names)
    assert full.dynamic.size > base.dynamic.size
    assert full.kinematic.size >= base.kinematic.size
    rng = np.random.default_rng(3)
    for _ in range(20):
        state = rng.uniform(-3, 3, (4, 7))
        q, v, vr, ar = unpack(ref, state)
        expected, scale = slotine_li_reference(ref, q, v, vr, ar)
        W = full.dynamic.regressor(q, v, vr, ar)
        np.testing.assert_allclose(W @ full.dynamic.zeta_true, expected, rtol=0, atol=REL * scale)
        W_full = full_lumped_regressor(full.dynamic, q, v, vr, ar)
        np.testing.assert_allclose(
            W_full @ full.dynamic.table.true_values, expected, rtol=0, atol=REL * scale
        )


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_regressor_is_linear_in_the_reference_signals(name: str) -> None:
    """W_y(q, v, vr, ar) is affine in (vr, ar) for fixed (q, v): a structural property."""
    r, ref = robot(name), reference(name)
    rng = np.random.default_rng(5)
    q, v, vr, ar = unpack(ref, rng.uniform(-3, 3, (4, 7)))
    _, _, vr2, ar2 = unpack(ref, rng.uniform(-3, 3, (4, 7)))
    W = r.dynamic.regressor
    lhs = W(q, v, vr + vr2, ar + ar2) + W(q, v, 0 * vr, 0 * ar)
    rhs = W(q, v, vr, ar) + W(q, v, vr2, ar2)
    np.testing.assert_allclose(lhs, rhs, rtol=0, atol=1e-12 * (1 + np.abs(rhs).max()))


# --------------------------------------------------------------------------------------
# Same structure, different numbers: identical regressors
# --------------------------------------------------------------------------------------


def perturbed_spatial_urdf(target: Path) -> Path:
    """robots/spatial_3dof.urdf with every non-zero number changed, zeros and rotations kept."""
    rng = np.random.default_rng(11)
    tree = ET.parse(ROBOTS_DIR / "spatial_3dof.urdf")
    root = tree.getroot()

    def scaled(text: str) -> str:
        values = [float(x) for x in text.split()]
        return " ".join(repr(x * rng.uniform(0.6, 1.5)) if x != 0.0 else "0" for x in values)

    for joint in root.findall("joint"):
        origin = joint.find("origin")
        origin.set("xyz", scaled(origin.get("xyz")))  # rpy untouched
        dyn = joint.find("dynamics")
        if dyn is not None:
            dyn.set("damping", scaled(dyn.get("damping")))
    for link in root.findall("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        origin = inertial.find("origin")
        origin.set("xyz", scaled(origin.get("xyz")))
        mass = inertial.find("mass")
        mass.set("value", scaled(mass.get("value")))
        tensor = inertial.find("inertia")
        factor = rng.uniform(0.7, 1.4)
        for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
            value = float(tensor.get(key)) * factor
            if key in ("ixx", "iyy", "izz"):
                value += rng.uniform(0.0005, 0.002)  # stays positive definite
            tensor.set(key, repr(value))
    tree.write(target)
    return target


@pytest.fixture(scope="module")
def spatial_pair(tmp_path_factory):
    folder = tmp_path_factory.mktemp("perturbed")
    perturbed_spatial_urdf(folder / "spatial_perturbed.urdf")
    spec = yaml.safe_load((ROBOTS_DIR / "spatial_3dof.yaml").read_text())
    spec["urdf"] = "spatial_perturbed.urdf"
    robot_file = folder / "spatial_perturbed.yaml"
    robot_file.write_text(yaml.safe_dump(spec))
    return robot("spatial_3dof"), load_robot(robot_file), reference_from_file(robot_file)


@pytest.fixture(scope="module")
def planar_pair():
    return robot("planar_2dof"), load_robot(OTHER_PLANAR), reference_from_file(OTHER_PLANAR)


def test_other_values_urdf_has_the_intended_numbers(planar_pair) -> None:
    _, other, _ = planar_pair
    np.testing.assert_array_equal(other.kinematic.zeta_true, [0.6, 0.9])
    np.testing.assert_array_equal(other.plant.friction.viscous, [0.11, 0.07])


@pytest.mark.parametrize("pair", ["planar_pair", "spatial_pair"])
def test_same_structure_gives_identical_regressors(pair: str, request) -> None:
    a, b, ref_b = request.getfixturevalue(pair)
    assert a.kinematic.names == b.kinematic.names
    assert a.dynamic.names == b.dynamic.names
    assert not np.allclose(a.kinematic.zeta_true, b.kinematic.zeta_true)
    assert not np.allclose(a.dynamic.zeta_true, b.dynamic.zeta_true)
    rng = np.random.default_rng(13)
    for _ in range(20):
        q, v, vr, ar = unpack(ref_b, rng.uniform(-3, 3, (4, 7)))
        Wj_a, Wj_b = a.kinematic.regressor(q, v), b.kinematic.regressor(q, v)
        np.testing.assert_allclose(Wj_a, Wj_b, rtol=0, atol=1e-12)
        Wy_a, Wy_b = a.dynamic.regressor(q, v, vr, ar), b.dynamic.regressor(q, v, vr, ar)
        np.testing.assert_allclose(Wy_a, Wy_b, rtol=0, atol=1e-12)
        # ... and it is b's zeta that reproduces b's torques and velocities
        expected, scale = slotine_li_reference(ref_b, q, v, vr, ar)
        np.testing.assert_allclose(Wy_b @ b.dynamic.zeta_true, expected, rtol=0, atol=REL * scale)
        assert np.abs(Wy_b @ a.dynamic.zeta_true - expected).max() > 1e-6 * scale
        _, J = ref_b.point(q)
        np.testing.assert_allclose(
            Wj_b @ b.kinematic.zeta_true,
            (J @ v)[ref_b.axes],
            rtol=0,
            atol=1e-12 * (1 + np.abs(v).max()),
        )


# --------------------------------------------------------------------------------------
# Plant: forward dynamics
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ROBOT_NAMES)
@HYP
@given(state=STATES)
def test_forward_dynamics_inverts_inverse_dynamics(name: str, state) -> None:
    r, ref = robot(name), reference(name)
    q, v, _, a = unpack(ref, state)
    tau = r.plant.inverse_dynamics(q, v, a)
    qdd = r.plant.forward_dynamics(q, v, tau)
    M = ref.mass(q)
    cond = np.linalg.cond(M)
    np.testing.assert_allclose(qdd, a, rtol=0, atol=1e-12 * cond * (1 + np.abs(a).max()))
    # and against a dense solve of the reference equation of motion
    rhs = tau - ref.coriolis(q, v) @ v - ref.gravity(q) - ref.friction(v)
    np.testing.assert_allclose(
        qdd, np.linalg.solve(M, rhs), rtol=0, atol=1e-12 * cond * (1 + np.abs(a).max())
    )


# --------------------------------------------------------------------------------------
# Armature
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_no_armature_columns_without_armature(name: str) -> None:
    r = robot(name)
    assert not np.any(r.loaded.model.armature)
    assert not any("armature" in n for n in r.dynamic.table.names)


def test_armature_model_matches_reference() -> None:
    """URDF cannot carry armature: set it on the Pinocchio model and rebuild the parts."""
    r, ref = robot("spatial_3dof"), reference("spatial_3dof")
    armature = np.array([0.11, 0.07, 0.03])
    model = pin.Model(r.loaded.model)
    model.armature = armature
    loaded = dataclasses.replace(r.loaded, model=model)
    structure, geometry = extract_structure(loaded)
    plant = RigidBodyPlant(loaded)
    dynamic = DynamicRegressor.from_structure(
        structure, geometry, r.gravity, loaded.coulomb_smoothing
    )
    assert any("armature" in n for n in dynamic.table.names)
    rng = np.random.default_rng(17)
    for _ in range(20):
        q, v, vr, ar = unpack(ref, rng.uniform(-3, 3, (4, 7)))
        # reference: the armature-free fresh model plus diag(armature) added here
        expected, scale = slotine_li_reference(ref, q, v, vr, ar)
        expected = expected + armature * ar
        W = dynamic.regressor(q, v, vr, ar)
        np.testing.assert_allclose(W @ dynamic.zeta_true, expected, rtol=0, atol=REL * scale)
        np.testing.assert_allclose(
            plant.mass_matrix(q), ref.mass(q) + np.diag(armature), rtol=0, atol=1e-12
        )
        tau = ref.rnea(q, v, ar) + armature * ar + ref.friction(v)
        np.testing.assert_allclose(plant.forward_dynamics(q, v, tau), ar, rtol=0, atol=1e-9)
    # the armature-free regressor cannot explain these torques
    q, v, vr, ar = unpack(ref, rng.uniform(-3, 3, (4, 7)))
    expected, scale = slotine_li_reference(ref, q, v, vr, ar)
    assert (
        np.abs(
            r.dynamic.regressor(q, v, vr, ar) @ r.dynamic.zeta_true - expected - armature * ar
        ).max()
        > 1e-3
    )


# --------------------------------------------------------------------------------------
# The paper's planar arm in closed form
# --------------------------------------------------------------------------------------

M1, M2, L1, L2, GRAV = 0.558, 0.291, 0.85, 1.3, 9.81
LC1, LC2 = L1 / 2, L2 / 2
I1, I2 = M1 * L1**2 / 12, M2 * L2**2 / 12  # about the COM, z axis
FV1 = FV2 = 0.05
A1 = I1 + I2 + M1 * LC1**2 + M2 * (L1**2 + LC2**2)
A2 = I2 + M2 * LC2**2
A3 = M2 * L1 * LC2
A4 = M1 * LC1 + M2 * L1
A5 = M2 * LC2


def two_link_closed_form(q, v):
    c1, c2, s2, c12 = math.cos(q[0]), math.cos(q[1]), math.sin(q[1]), math.cos(q[0] + q[1])
    M = np.array([[A1 + 2 * A3 * c2, A2 + A3 * c2], [A2 + A3 * c2, A2]])
    C = A3 * s2 * np.array([[-v[1], -(v[0] + v[1])], [v[0], 0.0]])
    G = GRAV * np.array([A4 * c1 + A5 * c12, A5 * c12])
    return M, C, G


@HYP
@given(state=STATES)
def test_planar_closed_form_dynamics(state) -> None:
    r = robot("planar_2dof")
    q, v, vr, ar = state[0, :2], state[1, :2], state[2, :2], state[3, :2]
    M, C, G = two_link_closed_form(q, v)
    np.testing.assert_allclose(r.plant.mass_matrix(q), M, rtol=0, atol=1e-12)
    np.testing.assert_allclose(r.plant.coriolis_matrix(q, v), C, rtol=0, atol=1e-12)
    np.testing.assert_allclose(r.plant.gravity_torque(q), G, rtol=0, atol=1e-12)
    f = np.array([FV1, FV2]) * v
    expected = M @ ar + C @ vr + G + f
    W = r.dynamic.regressor(q, v, vr, ar)
    np.testing.assert_allclose(W @ r.dynamic.zeta_true, expected, rtol=0, atol=1e-11)
    theta = np.array([A1, A2, A3, FV1, GRAV * A4, GRAV * A5, FV2])
    np.testing.assert_allclose(two_link_regressor(q, v, vr, ar) @ theta, expected, atol=1e-11)


def test_planar_base_parameters() -> None:
    r = robot("planar_2dof")
    assert r.dynamic.size == 7
    assert r.dynamic.names == (
        "link1.Izz + link2.m*joint2.x^2",
        "link1.mc_x + link2.m*joint2.x",
        "link2.Izz",
        "link2.mc_x",
        "link2.mc_x*joint2.x",
        "joint1.viscous",
        "joint2.viscous",
    )
    # inertias about the joint origins (parallel axes)
    expected = [
        I1 + M1 * LC1**2 + M2 * L1**2,
        M1 * LC1 + M2 * L1,
        I2 + M2 * LC2**2,
        M2 * LC2,
        M2 * LC2 * L1,
        FV1,
        FV2,
    ]
    np.testing.assert_allclose(r.dynamic.zeta_true, expected, rtol=1e-12, atol=0)


def test_two_link_convention_maps_onto_base_parameters() -> None:
    r = robot("planar_2dof")
    A = two_link_to_base_matrix(r.dynamic)
    assert A.shape == (7, 7)
    theta = np.array([A1, A2, A3, FV1, GRAV * A4, GRAV * A5, FV2])
    np.testing.assert_allclose(A @ theta, r.dynamic.zeta_true, rtol=1e-9, atol=1e-12)
    # the same map holds for the other-values arm (A is structural)
    other = load_robot(OTHER_PLANAR)
    np.testing.assert_allclose(two_link_to_base_matrix(other.dynamic), A, rtol=0, atol=1e-9)


# --------------------------------------------------------------------------------------
# Continuous joints (nq = 2 per joint)
# --------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def continuous_planar(tmp_path_factory):
    folder = tmp_path_factory.mktemp("continuous")
    text = (ROBOTS_DIR / "planar_2dof.urdf").read_text()
    assert text.count('type="revolute"') == 2
    (folder / "planar_continuous.urdf").write_text(
        text.replace('type="revolute"', 'type="continuous"')
    )
    robot_file = folder / "planar_continuous.yaml"
    robot_file.write_text(
        "urdf: planar_continuous.urdf\n"
        "gravity: [0.0, -9.81, 0.0]\n"
        "task: {frame: tool, offset: [0.0, 0.0, 0.0], axes: xy}\n"
        "lock: {}\n"
    )
    return load_robot(robot_file), reference_from_file(robot_file)


def test_continuous_joint_model(continuous_planar) -> None:
    r, ref = continuous_planar
    assert r.plant.nq == 4 and r.plant.nv == 2
    assert ref.model.nq == 4
    assert list(r.structure.continuous) == [1, 1]
    revolute = robot("planar_2dof")
    rng = np.random.default_rng(19)
    for _ in range(25):
        state = rng.uniform(-3, 3, (4, 7))
        q, v, vr, ar = unpack(ref, state)
        assert q.shape == (4,)
        expected, scale = slotine_li_reference(ref, q, v, vr, ar)
        W = r.dynamic.regressor(q, v, vr, ar)
        np.testing.assert_allclose(W @ r.dynamic.zeta_true, expected, rtol=0, atol=REL * scale)
        tau = r.dynamic.regressor(q, v, v, ar) @ r.dynamic.zeta_true
        np.testing.assert_allclose(
            tau, ref.rnea(q, v, ar) + ref.friction(v), rtol=0, atol=REL * scale
        )
        _, J = ref.point(q)
        np.testing.assert_allclose(
            r.kinematic.regressor(q, v) @ r.kinematic.zeta_true, (J @ v)[:2], rtol=0, atol=1e-12
        )
        # the same arm with revolute joints at the same angles has the same regressors
        angles = state[0, :2]
        np.testing.assert_allclose(W, revolute.dynamic.regressor(angles, v, vr, ar), atol=1e-12)
    np.testing.assert_allclose(r.dynamic.zeta_true, revolute.dynamic.zeta_true, rtol=1e-12)


# --------------------------------------------------------------------------------------
# Friction override with smooth Coulomb friction
# --------------------------------------------------------------------------------------


def test_coulomb_friction_override() -> None:
    viscous, coulomb, eps = [0.2, 0.1, 0.3], [0.5, 0.25, 0.4], 0.05
    r = load_robot(
        ROBOTS_DIR / "spatial_3dof.yaml",
        friction={"viscous": viscous, "coulomb": coulomb, "coulomb_smoothing": eps},
    )
    ref = reference("spatial_3dof")
    assert any("coulomb" in n for n in r.dynamic.names)
    rng = np.random.default_rng(23)
    for _ in range(20):
        q, v, vr, ar = unpack(ref, rng.uniform(-3, 3, (4, 7)) * [[1], [0.1], [1], [1]])
        f = np.array(viscous) * v + np.array(coulomb) * np.tanh(v / eps)
        M, C, G = ref.mass(q), ref.coriolis(q, v), ref.gravity(q)
        expected = M @ ar + C @ vr + G + f
        scale = 1 + np.abs(M @ ar).max() + np.abs(C @ vr).max() + np.abs(G).max() + np.abs(f).max()
        W = r.dynamic.regressor(q, v, vr, ar)
        np.testing.assert_allclose(W @ r.dynamic.zeta_true, expected, rtol=0, atol=REL * scale)
        np.testing.assert_allclose(r.plant.friction_torque(v), f, rtol=0, atol=1e-14)
