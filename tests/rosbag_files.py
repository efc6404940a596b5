"""ROS 2 bags written with rosbags for the tests (both storages, each supported message type),
and the same samples as a recording CSV."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

TYPESTORE = get_typestore(Stores.LATEST)
TYPES = TYPESTORE.types
STORAGES = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}
POINT = "geometry_msgs/msg/PointStamped"
POSE = "geometry_msgs/msg/PoseStamped"
TRANSFORM = "geometry_msgs/msg/TransformStamped"
TF = "tf2_msgs/msg/TFMessage"
MESSAGE_TYPES = (POINT, POSE, TRANSFORM, TF)


def hand_samples(seconds: float = 3.0, rate_hz: float = 100.0) -> tuple[np.ndarray, np.ndarray]:
    """Stamps [ns] (int64) and 3-D positions of the paper's circle (z a slow ramp)."""
    count = round(seconds * rate_hz) + 1
    stamps = np.arange(count, dtype=np.int64) * round(1e9 / rate_hz)
    t = stamps / 1e9
    positions = np.column_stack(
        [0.55 + 0.2 * np.cos(0.5 * t), 0.25 + 0.2 * np.sin(0.5 * t), 0.1 + 0.01 * t]
    )
    return stamps, positions


def _time(stamp_ns: int):
    return TYPES["builtin_interfaces/msg/Time"](
        sec=int(stamp_ns // 1_000_000_000), nanosec=int(stamp_ns % 1_000_000_000)
    )


def _header(stamp_ns: int, frame: str = "world"):
    return TYPES["std_msgs/msg/Header"](stamp=_time(stamp_ns), frame_id=frame)


def _transform(stamp_ns: int, position: Sequence[float], child: str):
    vector = TYPES["geometry_msgs/msg/Vector3"](*map(float, position))
    rotation = TYPES["geometry_msgs/msg/Quaternion"](0.0, 0.0, 0.0, 1.0)
    return TYPES[TRANSFORM](
        header=_header(stamp_ns),
        child_frame_id=child,
        transform=TYPES["geometry_msgs/msg/Transform"](vector, rotation),
    )


def message(msgtype: str, stamp_ns: int, position: Sequence[float], child: str = "hand"):
    """One message of ``msgtype`` at ``stamp_ns`` holding ``position`` (a TFMessage: the hand's
    transform between two others, ``head`` and ``base``)."""
    x, y, z = map(float, position)
    if msgtype == POINT:
        return TYPES[POINT](_header(stamp_ns), TYPES["geometry_msgs/msg/Point"](x, y, z))
    if msgtype == POSE:
        pose = TYPES["geometry_msgs/msg/Pose"](
            TYPES["geometry_msgs/msg/Point"](x, y, z),
            TYPES["geometry_msgs/msg/Quaternion"](0.0, 0.0, 0.0, 1.0),
        )
        return TYPES[POSE](_header(stamp_ns), pose)
    if msgtype == TRANSFORM:
        return _transform(stamp_ns, position, child)
    head = _transform(stamp_ns, (9.0, 9.0, 9.0), "head")
    base = _transform(stamp_ns, (0.0, 0.0, 0.0), "base")
    return TYPES[TF]([head, _transform(stamp_ns, position, child), base])


def write_bag(
    path: Path,
    storage: str,
    msgtype: str,
    stamps: np.ndarray,
    positions: np.ndarray,
    topic: str = "/hand",
    others: dict[str, str] | None = None,
) -> Path:
    """A bag folder with ``topic`` (one message per row, in row order, each received 1 ms after
    the latest stamp so far) and an empty topic per entry of ``others`` (topic -> type).
    Returns the folder."""
    with Writer(path, version=9, storage_plugin=STORAGES[storage]) as writer:
        connection = writer.add_connection(topic, msgtype, typestore=TYPESTORE)
        for name, kind in (others or {}).items():
            writer.add_connection(name, kind, typestore=TYPESTORE)
        received = np.maximum.accumulate(stamps) + 1_000_000 + np.arange(stamps.size)
        rows = zip(stamps.tolist(), positions.tolist(), received.tolist(), strict=True)
        for stamp, position, receive_ns in rows:
            data = TYPESTORE.serialize_cdr(message(msgtype, stamp, position), msgtype)
            writer.write(connection, receive_ns, data)
    return path


def write_raw(path: Path, storage: str, msgtype: str, items: list[tuple[int, bytes]]) -> Path:
    """A bag folder of /hand holding the given (receive time, CDR bytes) as they are."""
    with Writer(path, version=9, storage_plugin=STORAGES[storage]) as writer:
        connection = writer.add_connection("/hand", msgtype, typestore=TYPESTORE)
        for timestamp, data in items:
            writer.write(connection, timestamp, data)
    return path


def write_csv(path: Path, stamps: np.ndarray, positions: np.ndarray) -> Path:
    """The same samples as a recording CSV: t = stamp / 1e9 and the positions, repr-exact."""
    names = ["x", "y", "z"][: positions.shape[1]]
    lines = [
        ",".join(repr(float(v)) for v in (stamp / 1e9, *row))
        for stamp, row in zip(stamps.tolist(), positions.tolist(), strict=True)
    ]
    path.write_text("t," + ",".join(names) + "\n" + "\n".join(lines) + "\n")
    return path
