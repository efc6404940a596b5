"""The files an experiment reads (robot file, URDF, recorded trajectory), so they can be hashed
and can travel with a task to a worker that does not share this filesystem.

Robot files are named by ``robot.file`` and ``robot.nominal.file`` (a robot file brings the
URDF it names). A run on a Dask worker gets the experiment as plain data plus the *content* of
these files
(:func:`pack`); the worker writes them into a content-addressed cache folder and loads the
experiment from there (:func:`unpack`). So a cluster needs the safesync package on its
workers but neither the configs nor the robot files. An example-robot-data name is resolved on
the worker, from its installed package. Meshes referenced by a URDF do not travel (the dynamics
never read them).
"""

from __future__ import annotations

import copy
import functools
import hashlib
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any, NamedTuple

import yaml

from safesync.model.robot_description import load_robot_file
from safesync.settings import ExperimentConfig
from safesync.settings.human_sections import BAG_SUFFIXES

#: File name of a recording inside a bundle; robot files go to ``robot/`` and ``nominal/``.
BUNDLED_RECORDING = "human.csv"
#: Folder of a recording that is a ROS 2 bag folder inside a bundle (a bag file: ``human.mcap``
#: or ``human.db3``).
BUNDLED_BAG_FOLDER = "human_bag"

#: The config keys that name a robot (a robot file, a URDF or an example-robot-data name),
#: with the dotted path of their entry in ``to_dict()``.
ROBOT_KEYS = (
    ("robot.file", ("robot", "file")),
    ("robot.nominal.file", ("robot", "nominal", "file")),
)


class ConfigFile(NamedTuple):
    """One file an experiment reads.

    Attributes:
        key: The dotted config key that names it (``robot.file``, ``robot.nominal.file``,
            ``human.path``); a URDF named inside a robot file is ``<key>:urdf``.
        path: Absolute path.
    """

    key: str
    path: Path


def _robot_paths(config: ExperimentConfig) -> dict[str, Path]:
    nominal = config.robot.nominal
    return {
        key: path
        for key, path in (
            ("robot.file", config.robot.file_path),
            ("robot.nominal.file", None if nominal is None else nominal.file_path),
        )
        if path is not None
    }


def _content_key(path: Path) -> tuple[str, str]:
    """A robot file's path and the SHA-256 of its bytes: the key of the parse caches below.
    Reading and hashing a small file costs microseconds; parsing its YAML a millisecond or
    more, and a sweep asks for the same robot file once per point (10^6 times for a
    10^6-point grid). Keyed by content, an edited file is parsed again however soon."""
    return str(path), hashlib.sha256(path.read_bytes()).hexdigest()


@functools.lru_cache(maxsize=64)
def _urdf_of(key: tuple[str, str]) -> str | None:
    description = load_robot_file(Path(key[0]))
    return str(description.source) if description.source_kind == "urdf" else None


@functools.lru_cache(maxsize=64)
def _robot_file_yaml(key: tuple[str, str]) -> Any:
    return yaml.safe_load(Path(key[0]).read_text())


def config_files(config: ExperimentConfig) -> list[ConfigFile]:
    """The files ``config`` reads, in a fixed order (none for an example-robot-data robot)."""
    files = []
    for key, path in _robot_paths(config).items():
        files.append(ConfigFile(key, path))
        if path.suffix.lower() in (".yaml", ".yml"):
            urdf = _urdf_of(_content_key(path))
            if urdf is not None:
                files.append(ConfigFile(f"{key}:urdf", Path(urdf)))
    if config.human.source == "recorded":
        files.append(ConfigFile("human.path", config.human.file_path))
    return files


def robot_file_data(path: Path, urdf_name: object) -> dict[str, Any]:
    """A robot file's data with its ``urdf`` entry replaced by ``urdf_name``."""
    description = copy.deepcopy(_robot_file_yaml(_content_key(path)))
    if "urdf" in description:
        description["urdf"] = urdf_name
    return description


def file_digest(path: Path) -> str:
    """SHA-256 of a file's bytes (hex), read 1 MiB at a time. A folder (a ROS 2 bag folder):
    SHA-256 over its files in name order, each its relative name, a NUL and its digest."""
    if path.is_dir():
        folder = hashlib.sha256()
        for member in sorted(p for p in path.rglob("*") if p.is_file()):
            name = member.relative_to(path).as_posix()
            folder.update(name.encode() + b"\0" + bytes.fromhex(file_digest(member)))
        return folder.hexdigest()
    digest = hashlib.sha256()
    with open(path, "rb") as stream:
        while chunk := stream.read(1 << 20):
            digest.update(chunk)
    return digest.hexdigest()


class Bundle(NamedTuple):
    """An experiment that can be loaded anywhere: plain data whose file keys name bundle
    members, and those members' bytes."""

    data: dict[str, Any]
    files: dict[str, bytes]

    @property
    def digest(self) -> str:
        """SHA-256 over the members (names and bytes), the name of the cache folder."""
        h = hashlib.sha256()
        for name in sorted(self.files):
            h.update(name.encode() + b"\0" + hashlib.sha256(self.files[name]).digest())
        return h.hexdigest()


def set_entry(data: dict[str, Any], path: tuple[str, ...], value: object) -> None:
    """``data[path[0]][path[1]]... = value`` (an entry of ``to_dict()`` output)."""
    for name in path[:-1]:
        data = data[name]
    data[path[-1]] = value


def pack(config: ExperimentConfig) -> Bundle:
    """The experiment with the content of every file it reads."""
    data = config.to_dict()
    files: dict[str, bytes] = {}
    by_key = {f.key: f.path for f in config_files(config)}
    for key, entry in ROBOT_KEYS:
        if key not in by_key:
            continue
        folder = key.split(".")[-2]  # robot/, nominal/: URDF names may clash
        path = by_key[key]
        if f"{key}:urdf" in by_key:
            urdf = by_key[f"{key}:urdf"]
            text = yaml.safe_dump(robot_file_data(path, urdf.name), sort_keys=False)
            files[f"{folder}/robot.yaml"] = text.encode()
            files[f"{folder}/{urdf.name}"] = urdf.read_bytes()
            set_entry(data, entry, f"{folder}/robot.yaml")
        else:
            files[f"{folder}/{path.name}"] = path.read_bytes()
            set_entry(data, entry, f"{folder}/{path.name}")
    if "human.path" in by_key:
        recording = by_key["human.path"]
        if recording.is_dir():  # a ROS 2 bag folder: its files under human_bag/
            for member in sorted(p for p in recording.rglob("*") if p.is_file()):
                name = member.relative_to(recording).as_posix()
                files[f"{BUNDLED_BAG_FOLDER}/{name}"] = member.read_bytes()
            data["human"]["path"] = BUNDLED_BAG_FOLDER
        else:  # a CSV keeps its name; a bag file its suffix (.mcap, .db3), which says it is one
            name = BUNDLED_RECORDING if recording.suffix.lower() not in BAG_SUFFIXES else (
                f"human{recording.suffix.lower()}"
            )
            files[name] = recording.read_bytes()
            data["human"]["path"] = name
    return Bundle(data, files)


def unpack(bundle: Bundle, cache: Path | None = None) -> Path:
    """Writes the bundle's files into ``cache/<digest>/`` (once; concurrent callers are safe)
    and returns that folder, the base the bundle's relative file keys resolve against."""
    cache = Path(cache) if cache is not None else Path(tempfile.gettempdir()) / "safesync-bundles"
    folder = cache / bundle.digest
    if folder.is_dir():
        return folder
    cache.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=".staging-", dir=cache))
    for name, content in bundle.files.items():
        (staging / name).parent.mkdir(parents=True, exist_ok=True)
        (staging / name).write_bytes(content)
    try:
        os.rename(staging, folder)
    except OSError:  # another task on this worker got there first: same content
        shutil.rmtree(staging, ignore_errors=True)
    return folder
