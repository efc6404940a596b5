"""The list of joints to lock, as every door gives it (``--lock``, a robot file, ``lock=``).

Converted here, once, into the mapping name -> angle the loader reads
(:func:`~safesync.model.pinocchio_loading.locked_joint_reference` then checks every name and
angle against the model, with the model's joints and limits in its messages).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from safesync.exceptions import JointLockError


def lock_mapping(
    lock: Mapping[str, float | None] | Sequence[str] | Sequence[tuple[str, float | None]],
    where: str = "lock",
) -> dict[str, float | None]:
    """The joints to lock as one mapping name -> angle [rad] (None: the neutral value).

    Every door that locks joints (``--lock`` of ``init`` and ``inspect``, ``load_robot(lock=)``,
    ``generate_experiment(lock=)``) converts its list here, where a joint given twice is still
    visible; :func:`~safesync.model.pinocchio_loading.locked_joint_reference` then checks each
    name and angle against the model.

    Args:
        lock: A mapping name -> angle, a sequence of names (each at neutral) or of
            (name, angle) pairs.
        where: The flag or key that gave the list (for messages).

    Raises:
        JointLockError: A joint given twice. (An empty name is kept: the loader refuses it with
            the model's list of joints.)
    """
    items = list(lock.items()) if isinstance(lock, Mapping) else list(lock)
    mapping: dict[str, float | None] = {}
    for item in items:
        name, angle = (item, None) if isinstance(item, str) else item
        name = str(name).strip()
        if name in mapping and name:
            raise JointLockError(
                f"{where}: joint {name!r} is locked twice; lock each joint once", joint=name
            )
        mapping[name] = angle
    return mapping
