"""``safesync check``'s warnings about the true plant's effects (``plant:``, issue 19).

The controller's guarantee (the barrier keeps |e_pT,i| < k_m,i) is proved for the plant its
regressors describe, with the torque applied as commanded. Three effects of the MuJoCo plant
break that premise in ways the nominal design does not see, and are predicted here from the
reference path (q_k along the path the preflight follows, gravity G(q) of the MuJoCo plant,
payload and mass scale included):

* ``plant_friction``: a joint's dry friction f_c,i (the robot's ``robot.friction.coulomb`` plus
  ``plant.coulomb_friction``) above its torque margin over gravity, tau_max,i - max_k |G_i(q_k)|:
  the actuator cannot break the joint free everywhere on the path;
* ``plant_saturation``: ``plant.torque_limits`` below max_k |G_i(q_k)| + f_c,i: the plant cannot
  hold the arm against gravity and friction;
* ``plant_unmodeled_friction``: ``plant.coulomb_friction`` the regressor has no column for (the
  robot's own Coulomb friction gets smooth Coulomb columns; the plant-only one does not).
"""

from __future__ import annotations

import numpy as np

from safesync.assembly.assembly import ExperimentParts
from safesync.assembly.true_plant import build_mujoco_plant
from safesync.model.mujoco_plant import per_joint
from safesync.preflight.failure_prediction import WARNING, Finding

SATURATION_HEADROOM = 1.2
"""Suggested torque limit: this factor times max |G| + f_c."""


def _fmt(values: np.ndarray) -> str:
    return "[" + ", ".join(f"{v:.4g}" for v in np.atleast_1d(values)) + "]"


def plant_findings(parts: ExperimentParts, configurations: np.ndarray) -> list[Finding]:
    """The plant-effect warnings of a config with ``plant.engine: mujoco`` (none otherwise).

    Args:
        parts: The assembled experiment.
        configurations: q(0) and the reached configurations of the reference path, (K, n).
    """
    config = parts.config
    if config is None or config.plant.engine != "mujoco":
        return []
    robot = parts.robot
    n = robot.dof
    names = list(robot.structure.joint_names)
    plant = build_mujoco_plant(config, robot)
    gravity = np.max(
        [np.abs(plant.bias_torque(q, np.zeros(n))) for q in configurations], axis=0
    )
    settings = config.plant
    dry = np.asarray(robot.loaded.coulomb, dtype=float) + per_joint(
        settings.coulomb_friction, n, "coulomb_friction"
    )
    limits = np.full(n, np.inf)
    if config.simulation.torque_limits == "urdf":
        limits = np.asarray(robot.plant.model.effortLimit, dtype=float).copy()
    if plant.torque_limits is not None:
        limits = np.minimum(limits, plant.torque_limits)
    out: list[Finding] = []
    margin = limits - gravity
    over = dry > margin
    if np.any(over & (dry > 0.0)):
        joints = [names[i] for i in np.flatnonzero(over)]
        out.append(Finding(
            "plant_friction", WARNING, "plant.coulomb_friction",
            f"dry friction {_fmt(dry)} N m exceeds the torque margin over gravity "
            f"{_fmt(margin)} N m (limit - max |G(q)| along the path) at {joints}: the actuators "
            "cannot break those joints free everywhere, the tracking guarantee does not hold",
            _fmt(np.clip(0.5 * margin, 0.0, None)),
        ))  # fmt: skip
    if plant.torque_limits is not None:
        needed = gravity + dry
        short = plant.torque_limits < needed
        if np.any(short):
            out.append(Finding(
                "plant_saturation", WARNING, "plant.torque_limits",
                f"the plant's torque limits {_fmt(plant.torque_limits)} N m are below gravity "
                f"plus dry friction {_fmt(needed)} N m along the path at "
                f"{[names[i] for i in np.flatnonzero(short)]}: the plant saturates where the "
                "barrier's proof assumes the commanded torque",
                _fmt(SATURATION_HEADROOM * needed),
            ))  # fmt: skip
    extra = per_joint(settings.coulomb_friction, n, "coulomb_friction")
    if np.any(extra > 0.0):
        out.append(Finding(
            "plant_unmodeled_friction", WARNING, "plant.coulomb_friction",
            f"the plant has dry friction {_fmt(extra)} N m that the dynamic regressor has no "
            "column for: the gradient law absorbs it in the other parameters and the tracking "
            "error grows (docs/results.md, the robustness study); give it as "
            "robot.friction.coulomb instead to add the smooth Coulomb columns",
            "0",
        ))  # fmt: skip
    return out
