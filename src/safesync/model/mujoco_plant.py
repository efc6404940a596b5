"""A second true plant: MuJoCo's model of the same URDF, with what real arms add.

``plant.engine: mujoco`` replaces Pinocchio's dynamics (:mod:`safesync.model.plant`) by MuJoCo's,
compiled by MuJoCo's own URDF parser from the file the regressors come from. The URDF is cut
to its links and joints (no meshes: contacts are off unless a table is asked for), its locked
joints are made ``fixed`` at their locked angle (the same reduced chain Pinocchio builds), the
task point is a site, and ``<compiler fusestatic="false"/>`` keeps the task frame a body.

The robot's own friction (URDF ``<dynamics>`` or ``robot.friction``) becomes MuJoCo's joint
``damping`` (viscous, f_v qdot) and ``frictionloss`` (dry Coulomb friction, a constraint of the
solver, not the smooth f_c tanh(qdot / epsilon) the regressor assumes). The plant-only effects
of ``plant:`` (:class:`~safesync.settings.plant_section.PlantConfig`) add to them:

* ``joint_damping`` b_i [N m s/rad] -> ``dof_damping``, ``coulomb_friction`` [N m] ->
  ``dof_frictionloss``, ``armature`` I_a,i [kg m^2] -> ``dof_armature`` (M(q) + diag(I_a));
* ``payload``: a point mass at the task point (plus ``offset``, in the task frame);
* ``mass_scale`` s: every link's mass m -> s m and rotational inertia I -> s I (the payload not);
* ``torque_limits``: the applied torque is clip(tau, -tau_max, tau_max);
* ``table``: a plane the task point's sphere can touch, normal to gravity (contacts on).

With every effect off and no Coulomb friction, M(q), the bias C(q, qdot) qdot + G(q) and the
forward dynamics equal Pinocchio's to rounding, and MuJoCo's RK4 at the plant step equals
safesync's (``tests/test_mujoco_plant.py``). Joint position limits are off (as in the Pinocchio
plant: the safety layer, not the plant, keeps the joints inside them).

A plant owns one ``mujoco.MjData`` work buffer: use one plant per thread.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from types import ModuleType
from typing import Any

import numpy as np
import pinocchio as pin

from safesync.exceptions import InputError, MissingExtraError
from safesync.model.pinocchio_loading import LoadedModel
from safesync.model.robot_description import RobotDescription
from safesync.settings.plant_section import PlantConfig

TASK_SITE = "safesync_task_point"
"""The MuJoCo site at the task point."""
PAYLOAD_BODY = "safesync_payload"
"""The MuJoCo body of ``plant.payload``."""


def import_mujoco() -> ModuleType:
    """The ``mujoco`` module.

    Raises:
        MissingExtraError: MuJoCo is not installed (naming the ``mujoco`` extra).
    """
    try:
        import mujoco
    except ImportError as exc:
        raise MissingExtraError(
            f"plant.engine: mujoco needs MuJoCo 4 ({exc}); install it with "
            "`pip install 'safesync[mujoco]'` (or use plant.engine: pinocchio)"
        ) from exc
    return mujoco


def mujoco_version() -> str:
    """MuJoCo's version (the summary's ``plant_engine_version``)."""
    return str(import_mujoco().__version__)


def rpy_matrix(rpy: np.ndarray) -> np.ndarray:
    """The URDF rotation of roll, pitch, yaw [rad]: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    (cr, cp, cy), (sr, sp, sy) = np.cos(rpy), np.sin(rpy)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])  # fmt: skip


def matrix_rpy(rotation: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw [rad] of a rotation matrix (the inverse of :func:`rpy_matrix`, pitch in
    [-pi/2, pi/2])."""
    pitch = np.arctan2(-rotation[2, 0], np.hypot(rotation[0, 0], rotation[1, 0]))
    roll = np.arctan2(rotation[2, 1], rotation[2, 2])
    yaw = np.arctan2(rotation[1, 0], rotation[0, 0])
    return np.array([roll, pitch, yaw])


def axis_angle_matrix(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues' rotation by ``angle`` [rad] about the unit vector ``axis``."""
    skew = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return np.eye(3) + np.sin(angle) * skew + (1.0 - np.cos(angle)) * skew @ skew


def quaternion_z_to(normal: np.ndarray) -> np.ndarray:
    """The unit quaternion (w, x, y, z) turning the z axis onto the unit vector ``normal``."""
    z = np.array([0.0, 0.0, 1.0])
    cosine = float(z @ normal)
    if cosine < -1.0 + 1e-12:
        return np.array([0.0, 1.0, 0.0, 0.0])  # half a turn about x
    quaternion = np.concatenate([[1.0 + cosine], np.cross(z, normal)])
    return quaternion / np.linalg.norm(quaternion)


def _lock_in_place(joint: ET.Element, angle: float) -> None:
    """Makes a URDF joint ``fixed`` at ``angle`` [rad or m]: the child frame's origin becomes
    origin * Rot(axis, angle) (revolute, continuous) or origin * Trans(axis angle) (prismatic)."""
    kind = joint.get("type")
    joint.set("type", "fixed")
    if angle == 0.0 or kind not in ("revolute", "continuous", "prismatic"):
        return
    origin = joint.find("origin")
    if origin is None:
        origin = ET.SubElement(joint, "origin")
    xyz = np.array([float(v) for v in origin.get("xyz", "0 0 0").split()])
    rpy = np.array([float(v) for v in origin.get("rpy", "0 0 0").split()])
    axis_element = joint.find("axis")
    axis = np.array([float(v) for v in (axis_element.get("xyz", "1 0 0") if axis_element
                                        is not None else "1 0 0").split()])  # fmt: skip
    axis = axis / np.linalg.norm(axis)
    rotation = rpy_matrix(rpy)
    if kind == "prismatic":
        xyz = xyz + rotation @ (angle * axis)
    else:
        rotation = rotation @ axis_angle_matrix(axis, angle)
    origin.set("xyz", " ".join(repr(float(v)) for v in xyz))
    origin.set("rpy", " ".join(repr(float(v)) for v in matrix_rpy(rotation)))


def mujoco_urdf_text(loaded: LoadedModel, description: RobotDescription) -> str:
    """The URDF as MuJoCo reads it: links (inertials only) and joints, locked joints fixed at
    their angle, ``<mujoco><compiler fusestatic="false" .../></mujoco>`` added.

    Raises:
        InputError: The robot was built in code (MuJoCo needs its URDF file).
    """
    if description.source_kind == "model":
        raise InputError(
            "plant.engine: mujoco needs the robot's URDF file; a pinocchio.Model built in code "
            "has none (use plant.engine: pinocchio)"
        )
    root = ET.parse(loaded.urdf_path).getroot()
    for child in list(root):
        if child.tag not in ("link", "joint"):
            root.remove(child)  # transmissions, gazebo tags, materials
    for link in root.findall("link"):
        for tag in ("visual", "collision"):
            for element in link.findall(tag):
                link.remove(element)
    locked = dict(description.locked_joints)
    for joint in root.findall("joint"):
        name = joint.get("name", "")
        if name in locked:
            angle = locked[name]
            _lock_in_place(joint, 0.0 if angle is None else float(angle))
    extension = ET.SubElement(root, "mujoco")
    ET.SubElement(
        extension, "compiler", fusestatic="false", discardvisual="true", balanceinertia="false"
    )
    return ET.tostring(root, encoding="unicode")


def per_joint(value: float | tuple[float, ...] | None, n: int, key: str) -> np.ndarray:
    """A ``plant:`` per-joint value as n numbers (one number broadcast).

    Raises:
        InputError: A list of the wrong length (naming ``plant.<key>``).
    """
    array = np.zeros(n) if value is None else np.asarray(value, dtype=float).reshape(-1)
    if array.size == 1:
        return np.full(n, float(array[0]))
    if array.size != n:
        raise InputError(
            f"plant.{key}: expected one number or {n} (one per joint), got {array.size}"
        )
    return array.copy()


class MujocoPlant:
    """MuJoCo's model of the robot: M, bias forces, forward dynamics, the task point, and the
    integration of one held torque over whole plant steps.

    Args:
        loaded: The validated Pinocchio model (task frame, friction, joint order).
        description: The robot description (URDF, gravity, task point, locked joints).
        settings: The ``plant:`` section (engine ``mujoco``: integrator and effects).
        step_s: The plant step h [s] (MuJoCo's ``timestep``).

    Raises:
        MissingExtraError: MuJoCo is not installed.
        InputError: Continuous joints, a task frame MuJoCo does not have as a body, or a
            per-joint effect of the wrong length.
    """

    def __init__(
        self,
        loaded: LoadedModel,
        description: RobotDescription,
        settings: PlantConfig,
        step_s: float,
    ) -> None:
        mujoco = import_mujoco()
        self._mujoco = mujoco
        pinocchio_model = loaded.model
        if pinocchio_model.nq != pinocchio_model.nv:
            raise InputError(
                "plant.engine: mujoco supports revolute and prismatic joints (nq == nv); this "
                "robot has continuous joints (use plant.engine: pinocchio)"
            )
        self.settings = settings
        self.task_axes = np.array(loaded.task_axes, dtype=np.int64)
        spec = mujoco.MjSpec.from_string(mujoco_urdf_text(loaded, description))
        self._add_task_point(spec, loaded, description, settings)
        spec.option.gravity = np.array(description.gravity, dtype=float)
        spec.option.timestep = float(step_s)
        integrator = f"mjINT_{settings.integrator.upper()}"
        spec.option.integrator = getattr(mujoco.mjtIntegrator, integrator)
        disabled = mujoco.mjtDisableBit.mjDSBL_LIMIT
        if settings.table is None:
            disabled |= mujoco.mjtDisableBit.mjDSBL_CONTACT
        spec.option.disableflags |= int(disabled)
        self.model: Any = spec.compile()
        self.data: Any = mujoco.MjData(self.model)
        self._qpos, self._dof = self._joint_indices(pinocchio_model)
        self._set_joint_parameters(loaded, settings)
        self._scale_links(settings.mass_scale)
        mujoco.mj_setConst(self.model, self.data)
        n = pinocchio_model.nv
        limits = settings.torque_limits
        self.torque_limits = None if limits is None else per_joint(limits, n, "torque_limits")
        self._site = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, TASK_SITE)
        self._dense = np.zeros((self.model.nv, self.model.nv))

    @staticmethod
    def _add_task_point(spec: Any, loaded: LoadedModel, description: RobotDescription,
                        settings: PlantConfig) -> None:  # fmt: skip
        """The task site (and the payload body, the table's contact sphere) on the task body."""
        body = spec.body(loaded.task_parent_frame)
        if body is None:
            raise InputError(
                f"plant.engine: mujoco: the task frame {loaded.task_parent_frame!r} is not a "
                "link of the URDF (MuJoCo has a body per link only); give robot.task.frame a link"
            )
        offset = np.array(description.task_offset, dtype=float)
        body.add_site(name=TASK_SITE, pos=offset)
        payload = settings.payload
        if payload.mass > 0.0:
            mass = body.add_body(name=PAYLOAD_BODY, pos=offset + np.array(payload.offset))
            mass.mass = float(payload.mass)
            mass.ipos = [0.0, 0.0, 0.0]  # at the body's origin (MjSpec's default copies pos)
            mass.inertia = [0.0, 0.0, 0.0]  # a point mass
            mass.explicitinertial = True
        table = settings.table
        if table is not None:
            gravity = np.array(description.gravity, dtype=float)
            normal = -gravity / np.linalg.norm(gravity)
            spec.worldbody.add_geom(
                type=_mjgeom("mjGEOM_PLANE"), size=[0.0, 0.0, 1.0], pos=table.height * normal,
                quat=quaternion_z_to(normal),
            )  # fmt: skip
            body.add_geom(type=_mjgeom("mjGEOM_SPHERE"), size=[table.radius, 0.0, 0.0],
                          pos=offset, density=0.0)  # fmt: skip

    def _joint_indices(self, pinocchio_model: pin.Model) -> tuple[np.ndarray, np.ndarray]:
        """MuJoCo's qpos and dof index of each Pinocchio velocity index (matched by name)."""
        mujoco, model = self._mujoco, self.model
        if model.nv != pinocchio_model.nv:
            raise InputError(
                f"plant.engine: mujoco: MuJoCo's model of the URDF has {model.nv} degrees of "
                f"freedom, Pinocchio's {pinocchio_model.nv}"
            )
        qpos = np.zeros(pinocchio_model.nv, dtype=np.int64)
        dof = np.zeros(pinocchio_model.nv, dtype=np.int64)
        for jid in range(1, pinocchio_model.njoints):
            name = pinocchio_model.names[jid]
            index = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
            if index < 0:
                raise InputError(f"plant.engine: mujoco: MuJoCo's model has no joint {name!r}")
            v = pinocchio_model.joints[jid].idx_v
            qpos[v] = model.jnt_qposadr[index]
            dof[v] = model.jnt_dofadr[index]
        return qpos, dof

    def _set_joint_parameters(self, loaded: LoadedModel, settings: PlantConfig) -> None:
        """Damping, dry friction and armature per dof: the robot's own plus the effects'."""
        n = loaded.model.nv
        model, dof = self.model, self._dof
        model.dof_damping[dof] = np.asarray(loaded.viscous, dtype=float) + per_joint(
            settings.joint_damping, n, "joint_damping"
        )
        model.dof_frictionloss[dof] = np.asarray(loaded.coulomb, dtype=float) + per_joint(
            settings.coulomb_friction, n, "coulomb_friction"
        )
        model.dof_armature[dof] = np.asarray(loaded.model.armature, dtype=float) + per_joint(
            settings.armature, n, "armature"
        )

    def _scale_links(self, scale: float) -> None:
        """Every link's mass and rotational inertia times ``scale`` (not the payload's)."""
        if scale == 1.0:
            return
        payload = self._mujoco.mj_name2id(self.model, self._mujoco.mjtObj.mjOBJ_BODY,
                                          PAYLOAD_BODY)  # fmt: skip
        links = np.array([b for b in range(1, self.model.nbody) if b != payload], dtype=np.int64)
        self.model.body_mass[links] *= scale
        self.model.body_inertia[links] *= scale

    @property
    def nv(self) -> int:
        """Degrees of freedom."""
        return int(self._dof.size)

    def load(self, q: np.ndarray, qdot: np.ndarray, tau: np.ndarray | None = None) -> None:
        """Writes q, qdot [rad/s] (Pinocchio order) and the applied torque [N m] (after the
        torque limits) into MuJoCo's state."""
        data = self.data
        data.qpos[self._qpos] = q
        data.qvel[self._dof] = qdot
        applied = np.zeros(self.nv) if tau is None else self.applied_torque(tau)
        data.qfrc_applied[self._dof] = applied

    def applied_torque(self, tau: np.ndarray) -> np.ndarray:
        """clip(tau, -tau_max, tau_max) with ``plant.torque_limits``, else tau [N m]."""
        limits = self.torque_limits
        return np.asarray(tau, dtype=float) if limits is None else np.clip(tau, -limits, limits)

    def forward(self, q: np.ndarray, qdot: np.ndarray, tau: np.ndarray | None = None) -> None:
        """MuJoCo's ``mj_forward`` at (q, qdot, tau)."""
        self.load(q, qdot, tau)
        self._mujoco.mj_forward(self.model, self.data)

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q) [kg m^2] (armature included), Pinocchio's joint order (``mj_fullM``)."""
        self.forward(q, np.zeros(self.nv))
        self._mujoco.mj_fullM(self.model, self.data, self._dense)
        return self._dense[np.ix_(self._dof, self._dof)].copy()

    def bias_torque(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """C(q, qdot) qdot + G(q) [N m] (MuJoCo's ``qfrc_bias``; no friction)."""
        self.forward(q, qdot)
        return self.data.qfrc_bias[self._dof].copy()

    def forward_dynamics(self, q: np.ndarray, qdot: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """qddot [rad/s^2] of the whole plant (damping, dry friction, contacts included)."""
        self.forward(q, qdot, tau)
        return self.data.qacc[self._dof].copy()

    def task_position(self, q: np.ndarray) -> np.ndarray:
        """p(q) [m] on the task axes: the task site's world position."""
        self.load(q, np.zeros(self.nv))
        self._mujoco.mj_kinematics(self.model, self.data)
        return self.data.site_xpos[self._site][self.task_axes].copy()

    def step(self, q: np.ndarray, qdot: np.ndarray, tau: np.ndarray, steps: int):
        """The state after ``steps`` MuJoCo steps (``mj_step``, its integrator, its timestep)
        with ``tau`` held: (q, qdot), new arrays."""
        self.load(q, qdot, tau)
        self._mujoco.mj_step(self.model, self.data, steps)
        return self.data.qpos[self._qpos].copy(), self.data.qvel[self._dof].copy()


def _mjgeom(name: str) -> Any:
    """A ``mujoco.mjtGeom`` member by name."""
    return getattr(import_mujoco().mjtGeom, name)
