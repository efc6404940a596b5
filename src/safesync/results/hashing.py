"""The key of a run: a hash of its resolved config (seed included) and of the files it reads.

``config_hash(config)`` is the SHA-256 of the canonical JSON of :meth:`ExperimentConfig.to_dict`
(keys sorted, floats as their shortest round-trip repr), first 16 hex digits (64 bits), with:

* the ``output``, ``sweep`` and ``live`` sections left out (where a run is written, which sweep
  it belongs to and how ``safesync live`` receives the human do not change what a simulated run
  computes), and the ``plant`` section when it is the default (the Pinocchio plant, no effect:
  runs made before the section existed keep their keys),
* the Pinocchio plant's ``plant.integrator`` hashed where it was before the key moved, as
  ``simulation.integrator`` (the MuJoCo plant's stays ``plant.integrator``, with
  ``simulation.integrator: rk4`` beside it, as before): every run keeps its key, and
* every file path replaced by the file's content: the SHA-256 of a URDF's or a recorded
  trajectory's bytes, a robot file's data (with the URDF it names replaced by that URDF's
  digest), so a moved checkout keeps its keys and an edited URDF gets new ones.

Two runs with the same key compute the same thing; a sweep runs each key once, and a
resumed sweep skips every key whose row exists. The safesync version is not part of the key
(rows record it): an upgrade does not invalidate finished runs.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json

from safesync.results.config_files import (
    ROBOT_KEYS,
    config_files,
    file_digest,
    robot_file_data,
    set_entry,
)
from safesync.settings import ExperimentConfig
from safesync.settings.plant_section import PlantConfig

#: Hex digits of the key (64 bits: a collision needs ~4e9 runs in one folder).
KEY_LENGTH = 16


def canonical_config(config: ExperimentConfig) -> dict:
    """What the key is computed from (see the module docstring)."""
    data = config.to_dict()
    data.pop("output", None)
    data.pop("sweep", None)
    data.pop("live", None)  # the receiver of safesync live: nothing a simulated run computes
    plant = config.plant
    pinocchio = plant.engine == "pinocchio"  # its integrator was simulation.integrator
    data["simulation"]["integrator"] = plant.integrator if pinocchio else "rk4"
    if pinocchio:
        plant = dataclasses.replace(plant, integrator="rk4")
        data["plant"]["integrator"] = "rk4"
    if plant == PlantConfig():  # the default plant keeps the keys of earlier runs
        data.pop("plant", None)
    paths = {f.key: f.path for f in config_files(config)}
    for key, entry in ROBOT_KEYS:
        if key not in paths:
            continue
        if f"{key}:urdf" in paths:
            # A robot file by its data (comments and layout do not count), with the URDF it
            # names replaced by the URDF's digest.
            urdf = {"sha256": file_digest(paths[f"{key}:urdf"])}
            content: object = {"robot_file": robot_file_data(paths[key], urdf)}
        elif paths[key].suffix.lower() in (".yaml", ".yml"):
            content = {"robot_file": robot_file_data(paths[key], None)}
        else:
            content = {"sha256": file_digest(paths[key])}
        set_entry(data, entry, content)
    if "human.path" in paths:
        data["human"]["path"] = {"sha256": file_digest(paths["human.path"])}
    return data


def config_digest(config: ExperimentConfig) -> str:
    """The SHA-256 (64 hex digits) of :func:`canonical_config`: what a run computes.

    ``summary.json`` records it as ``provenance.config_sha256``; its first
    :data:`KEY_LENGTH` digits are the run's key (:func:`config_hash`).
    """
    text = json.dumps(canonical_config(config), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def config_hash(config: ExperimentConfig) -> str:
    """The 16-hex-digit key of a run's resolved config and seed (a prefix of its digest)."""
    return config_digest(config)[:KEY_LENGTH]
