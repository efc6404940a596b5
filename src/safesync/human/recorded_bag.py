"""A topic of a ROS 2 bag read as a recording: one row per message, in blocks, no ROS install.

A rosbag2 bag (sqlite3 or MCAP storage: a ``.db3`` or ``.mcap`` file, or the bag folder with
its ``metadata.yaml``) is read with the ``rosbags`` package (the ``ros`` extra). The topic's
messages become the rows of the CSV format of :mod:`safesync.human.recorded`: a column ``t``
and one column per task axis (``x, y[, z]``), so the repair policy, the bounded-memory window
(:mod:`safesync.human.recorded_window`), the raw stream of the channel
(:mod:`safesync.human.recorded_stream`) and the sample gate treat a bag exactly as a CSV file.

Supported message types (the position p [m] and the stamp of each):

* ``geometry_msgs/msg/PointStamped``: ``point``, ``header.stamp``;
* ``geometry_msgs/msg/PoseStamped``: ``pose.position``, ``header.stamp`` (the orientation is
  not used);
* ``geometry_msgs/msg/TransformStamped``: ``transform.translation``, ``header.stamp``; with a
  child frame, only the messages whose ``child_frame_id`` is that frame;
* ``tf2_msgs/msg/TFMessage``: of each message, the transforms whose ``child_frame_id`` is the
  child frame (required), each one row. The translation is the child frame's origin in the
  transform's parent frame (``header.frame_id``): transforms are not chained through a tf tree.

Stamps. The row's time is the message header's stamp, never the bag's receive time:
t = (s - s_0) / 10^9 [s] with s = sec 10^9 + nanosec [ns] as an integer, s_0 = 0
(``stamp_origin: zero``) or the first message's s (``first``). The integer difference is exact,
and the one division rounds correctly: a stamp of (0 s, 70 000 000 ns) is the float ``0.07``, bit
for bit the value a CSV line ``0.07`` parses to (when |s - s_0| < 2^53 ns, 104 days).

Rows. The file line of a CSV row is the message's number here (1-based, in the topic's order
in the bag: the receive time's); problems are reported as ``message N``. A message that cannot
be decoded is a malformed row (an error, or dropped with ``human.repair.drop_bad_rows``), as a
CSV line that cannot be parsed; NaN or inf in a position is a bad row likewise.

Memory: one block of :data:`BLOCK_ROWS` rows (8 B per column and a line each) and one message
at a time; the storages are read a chunk (MCAP) or a row of the database (sqlite3) at a time.

Bad bags are :class:`~safesync.exceptions.RosbagError`: not a rosbag2, unreadable or corrupt
(the file named with the reader's words), a missing topic (the topics present listed with
their types and counts), an unsupported type (the supported ones listed), an empty topic, or a
missing child frame (the frames present listed).
"""

from __future__ import annotations

import functools
import math
import os
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from safesync.exceptions import InputError, MissingExtraError, RosbagError
from safesync.human.recorded_csv import ColumnLayout, CsvBlock, RecordingHeader
from safesync.settings.human_sections import BAG_AXES, BAG_KEYS, HumanRecorded, is_bag_path

BLOCK_ROWS = 1 << 16
"""Messages decoded into one block (65 536: 2 MiB for ``t, x, y, z`` and the lines)."""

FRAMES_LISTED = 50
"""Frames named in a missing-child-frame error (all are counted)."""

STAMP_ORIGINS = ("zero", "first")

_NANOSECONDS = 1_000_000_000


class MessageKind(NamedTuple):
    """How to find the stamped positions in a message of one type.

    Attributes:
        transforms: The transforms (with a child frame) of a message: a ``TFMessage``'s list,
            a ``TransformStamped`` itself; None for a point or pose message (its own header).
        position: The position (an object with ``x, y, z``) of a message or a transform.
    """

    transforms: Callable[[Any], list[Any]] | None
    position: Callable[[Any], Any]


SUPPORTED_TYPES: dict[str, MessageKind] = {
    "geometry_msgs/msg/PointStamped": MessageKind(None, lambda m: m.point),
    "geometry_msgs/msg/PoseStamped": MessageKind(None, lambda m: m.pose.position),
    "geometry_msgs/msg/TransformStamped": MessageKind(
        lambda m: [m], lambda t: t.transform.translation
    ),
    "tf2_msgs/msg/TFMessage": MessageKind(
        lambda m: list(m.transforms), lambda t: t.transform.translation
    ),
}
"""The message types a recorded human may come from (module docstring)."""


class BagTopic(NamedTuple):
    """What of a bag is the hand (the ``human`` keys of a bag).

    Attributes:
        topic: The topic (None: not chosen; the error lists the topics).
        child_frame: The transform's ``child_frame_id`` (transform topics), or None.
        axes: The position components taken as the task axes, in order.
        stamp_origin: ``zero`` (stamps as recorded) or ``first`` (minus the first stamp).
    """

    topic: str | None
    child_frame: str | None = None
    axes: tuple[str, ...] = BAG_AXES
    stamp_origin: str = "zero"


def bag_topic(config: HumanRecorded) -> BagTopic | None:
    """What of a ROS 2 bag is the hand (``human.topic``, ``child_frame``, ``axes``,
    ``stamp_origin``), or None when ``human.path`` is a CSV file.

    Raises:
        InputError: A bag key given for a CSV file (the YAML loader refuses it at its line;
            this is the same refusal for a section built in Python).
    """
    if config.file_path is None or not is_bag_path(config.file_path):
        given = [
            key
            for key in BAG_KEYS
            if getattr(config, key) is not None and (key, getattr(config, key)) != (
                "stamp_origin",
                "zero",
            )
        ]
        if given:
            raise InputError(
                f"human.{given[0]}: only for a ROS 2 bag (a .mcap or .db3 file or a bag "
                f"folder); {config.path!r} is read as a CSV file"
            )
        return None
    axes = BAG_AXES if config.axes is None else tuple(config.axes)
    return BagTopic(config.topic, config.child_frame, axes, config.stamp_origin)


@functools.cache
def _rosbags() -> tuple[Any, Any]:
    """The rosbags reader class and a typestore of the ROS 2 messages (built once).

    Raises:
        MissingExtraError: rosbags is not installed.
    """
    try:
        from rosbags.rosbag2 import Reader
        from rosbags.typesys import Stores, get_typestore
    except ImportError as error:
        raise MissingExtraError(
            "reading a ROS 2 bag needs the rosbags package: pip install 'safesync[ros]' "
            f"({error})"
        ) from error
    return Reader, get_typestore(Stores.LATEST)


def short_type(msgtype: str) -> str:
    """A type as ROS 2 users write it: ``geometry_msgs/PointStamped`` for ``.../msg/...``."""
    return msgtype.replace("/msg/", "/")


def _supported_list() -> str:
    return ", ".join(short_type(name) for name in SUPPORTED_TYPES)


@contextmanager
def _opened(path: Path) -> Iterator[Any]:
    """The bag open for reading; a file that rosbags cannot open is a RosbagError."""
    reader_class, _ = _rosbags()
    if not path.exists():
        raise RosbagError(f"ROS 2 bag {str(path)!r} does not exist")
    try:
        reader = reader_class(path)
        reader.open()
    except Exception as error:  # rosbags, apsw and the storages raise their own types
        raise RosbagError(
            f"{path}: cannot be read as a rosbag2 bag (sqlite3 or MCAP storage; corrupt or "
            f"not a bag?): {type(error).__name__}: {error}"
        ) from error
    try:
        yield reader
    finally:
        reader.close()


def _topic_list(reader: Any) -> str:
    rows = [
        f"{topic} ({short_type(info.msgtype or '?')}, {info.msgcount} messages)"
        for topic, info in sorted(reader.topics.items())
    ]
    return ", ".join(rows) if rows else "none"


def _connections(reader: Any, path: Path, selection: BagTopic) -> tuple[list[Any], str]:
    """The connections of the selected topic and its message type, checked.

    Raises:
        RosbagError: No topic chosen or a missing one (the topics listed), an unsupported
            type (the supported listed), an empty topic, or a TFMessage without a child frame.
    """
    topic = selection.topic
    if topic is None or topic not in reader.topics:
        asked = "no human.topic given" if topic is None else f"no topic {topic!r}"
        raise RosbagError(
            f"{path}: {asked}; the bag's topics are: {_topic_list(reader)} (set human.topic)"
        )
    info = reader.topics[topic]
    if info.msgtype not in SUPPORTED_TYPES:
        raise RosbagError(
            f"{path}: topic {topic!r} has message type {short_type(info.msgtype or '?')}; "
            f"a recorded human reads {_supported_list()}"
        )
    if info.msgcount == 0:
        raise RosbagError(f"{path}: topic {topic!r} has no messages (an empty recording)")
    if info.msgtype == "tf2_msgs/msg/TFMessage" and selection.child_frame is None:
        frames = _frames_present(reader, topic, info.msgtype)
        raise RosbagError(
            f"{path}: topic {topic!r} is a tf2_msgs/TFMessage: set human.child_frame to the "
            f"hand's frame; the frames present are: {frames}"
        )
    connections = [c for c in reader.connections if c.topic == topic]
    return connections, info.msgtype


def _frames_present(reader: Any, topic: str, msgtype: str) -> str:
    """The child frames of a transform topic (reads the topic), listed."""
    frames = frame_counts(reader, topic, msgtype)
    shown = [f"{name} ({count})" for name, count in sorted(frames.items())[:FRAMES_LISTED]]
    more = len(frames) - len(shown)
    return (", ".join(shown) or "none") + (f" and {more} more" if more > 0 else "")


def frame_counts(reader: Any, topic: str, msgtype: str) -> dict[str, int]:
    """Child frame -> transforms of it on a transform topic (messages that fail to decode are
    skipped)."""
    _, typestore = _rosbags()
    kind = SUPPORTED_TYPES[msgtype]
    counts: dict[str, int] = {}
    if kind.transforms is None:
        return counts
    connections = [c for c in reader.connections if c.topic == topic]
    for _, _, raw in reader.messages(connections=connections):
        try:
            transforms = kind.transforms(typestore.deserialize_cdr(raw, msgtype))
        except Exception:  # noqa: BLE001 - a message that does not decode names no frame
            continue
        for transform in transforms:
            counts[transform.child_frame_id] = counts.get(transform.child_frame_id, 0) + 1
    return counts


def bag_source(path: Path, selection: BagTopic) -> str:
    """The name of a bag's topic in messages: ``file, topic /hand``."""
    return f"{path}, topic {selection.topic}"


def read_bag_header(path: str | os.PathLike[str], selection: BagTopic) -> RecordingHeader:
    """The recording header of a bag's topic (columns ``t`` and the axes), after checking the
    bag, the topic, its type and its count.

    Raises:
        RosbagError: See :func:`_connections`, or a bag that cannot be opened.
        MissingExtraError: rosbags is not installed.
    """
    bag = Path(path)
    _check_selection(bag, selection)
    with _opened(bag) as reader:
        _connections(reader, bag, selection)
    names = ["t", *selection.axes]
    layout = ColumnLayout(0, tuple(range(1, len(names))), None, None)
    return RecordingHeader(bag_source(bag, selection), names, layout, 0, 0, "message")


def _check_selection(path: Path, selection: BagTopic) -> None:
    if selection.stamp_origin not in STAMP_ORIGINS:
        raise RosbagError(
            f"{path}: stamp_origin must be one of {', '.join(STAMP_ORIGINS)}, got "
            f"{selection.stamp_origin!r}"
        )
    if not selection.axes or not set(selection.axes) <= set(BAG_AXES):
        raise RosbagError(
            f"{path}: axes must be 2 or 3 distinct of x, y, z, got {list(selection.axes)}"
        )


class _BlockBuilder:
    """One block's rows as they are decoded: stamps [ns], positions, message numbers."""

    def __init__(self, axes: tuple[str, ...], origin: str, source: str) -> None:
        self.axes, self.origin, self.source = axes, origin, source
        self.first_ns: int | None = None
        self.reset()

    def reset(self, capacity: int = BLOCK_ROWS) -> None:
        self.stamps = np.zeros(capacity, dtype=np.int64)
        self.positions = np.full((capacity, len(self.axes)), np.nan)
        self.lines = np.zeros(capacity, dtype=np.int64)
        self.malformed: dict[int, str] = {}
        self.rows = 0

    def _make_room(self) -> None:
        """Doubles the block (a TFMessage with many transforms of the frame at its end)."""
        if self.rows < self.stamps.shape[0]:
            return
        capacity = 2 * self.stamps.shape[0]
        self.stamps = np.resize(self.stamps, capacity)
        self.positions = np.resize(self.positions, (capacity, len(self.axes)))
        self.lines = np.resize(self.lines, capacity)

    def add(self, stamp: Any, position: Any, number: int) -> None:
        stamp_ns = int(stamp.sec) * _NANOSECONDS + int(stamp.nanosec)
        if self.first_ns is None:
            self.first_ns = stamp_ns
        self._make_room()
        row = self.rows
        self.stamps[row] = stamp_ns
        for column, axis in enumerate(self.axes):
            self.positions[row, column] = getattr(position, axis)
        self.lines[row] = number
        self.rows += 1

    def add_malformed(self, number: int, message: str) -> None:
        self._make_room()
        self.malformed[self.rows] = f"{self.source}, message {number}: {message}"
        self.stamps[self.rows] = 0
        self.positions[self.rows] = np.nan
        self.lines[self.rows] = number
        self.rows += 1

    def block(self) -> CsvBlock:
        rows = self.rows
        origin = self.first_ns if self.origin == "first" and self.first_ns is not None else 0
        times = (self.stamps[:rows] - origin).astype(np.float64) / 1e9
        table = np.empty((rows, 1 + len(self.axes)))
        table[:, 0] = times
        table[:, 1:] = self.positions[:rows]
        for row in self.malformed:
            table[row] = math.nan
        block = CsvBlock(table, self.lines[:rows].copy(), dict(self.malformed))
        self.reset()
        return block


def read_bag_blocks(
    path: str | os.PathLike[str], header: RecordingHeader, selection: BagTopic
) -> Iterator[CsvBlock]:
    """The rows of a bag's topic (header from :func:`read_bag_header`), a block at a time.

    Raises:
        RosbagError: A bag that cannot be read to its end (corrupt), or a transform topic
            without a message of the child frame (the frames present listed).
        MissingExtraError: rosbags is not installed.
    """
    bag = Path(path)
    _, typestore = _rosbags()
    builder = _BlockBuilder(tuple(header.names[1:]), selection.stamp_origin, header.source)
    matched = 0
    with _opened(bag) as reader:
        connections, msgtype = _connections(reader, bag, selection)
        kind = SUPPORTED_TYPES[msgtype]
        messages = reader.messages(connections=connections)
        number = 0
        while True:
            try:
                item = next(messages, None)
            except Exception as error:  # the storage's own errors: a corrupt chunk or row
                raise RosbagError(
                    f"{header.source}: cannot read past message {number} (corrupt bag?): "
                    f"{type(error).__name__}: {error}"
                ) from error
            if item is None:
                break
            number += 1
            matched += _add_message(builder, kind, msgtype, typestore, item[2], number, selection)
            if builder.rows >= BLOCK_ROWS:
                yield builder.block()
        if builder.rows:
            yield builder.block()
        if kind.transforms is not None and selection.child_frame is not None and not matched:
            raise RosbagError(
                f"{header.source}: no transform of child frame {selection.child_frame!r}; the "
                f"frames present are: {_frames_present(reader, str(selection.topic), msgtype)}"
            )


def _add_message(
    builder: _BlockBuilder,
    kind: MessageKind,
    msgtype: str,
    typestore: Any,
    raw: bytes,
    number: int,
    selection: BagTopic,
) -> int:
    """Decodes one message into the block's rows; returns the rows of the child frame added."""
    try:
        message = typestore.deserialize_cdr(raw, msgtype)
        if kind.transforms is None:
            builder.add(message.header.stamp, kind.position(message), number)
            return 1
        added = 0
        for transform in kind.transforms(message):
            if selection.child_frame is None or transform.child_frame_id == selection.child_frame:
                builder.add(transform.header.stamp, kind.position(transform), number)
                added += 1
        return added
    except Exception as error:  # noqa: BLE001 - the CDR decoder's errors: a malformed row
        builder.add_malformed(
            number, f"cannot be decoded as {short_type(msgtype)}: {type(error).__name__}: {error}"
        )
        return 0


class BagExtent(NamedTuple):
    """A bag topic's size from its metadata and first message (the preflight's estimate).

    Attributes:
        rows: Messages on the topic.
        fields: Columns of a row (t and the axes).
        first_s: The first message's t [s], or None (it does not decode, or is another frame).
        last_s: first_s plus the receive times' span to the bag's end [s] (an estimate), or
            None.
    """

    rows: int
    fields: int
    first_s: float | None
    last_s: float | None


def bag_extent(path: str | os.PathLike[str], selection: BagTopic) -> BagExtent:
    """The rows, fields and the approximate span of a bag's topic, decoding one message.

    Raises:
        RosbagError: As :func:`read_bag_header`.
    """
    header = read_bag_header(path, selection)
    bag = Path(path)
    _, typestore = _rosbags()
    builder = _BlockBuilder(tuple(header.names[1:]), selection.stamp_origin, header.source)
    first_s = last_s = None
    with _opened(bag) as reader:
        connections, msgtype = _connections(reader, bag, selection)
        rows = sum(c.msgcount for c in connections)
        first = next(iter(reader.messages(connections=connections)), None)
        if first is not None:
            kind = SUPPORTED_TYPES[msgtype]
            if _add_message(builder, kind, msgtype, typestore, first[2], 1, selection):
                first_s = float(builder.block().table[0, 0])
                last_s = first_s + max(0, int(reader.end_time) - 1 - first[1]) / 1e9
    return BagExtent(rows, len(header.names), first_s, last_s)
