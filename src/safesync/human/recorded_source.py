"""Where a recording's rows come from: a CSV file or a topic of a ROS 2 bag, one reader each.

:func:`open_recording` gives the header and the blocks of rows of either
(:mod:`safesync.human.recorded_csv`, :mod:`safesync.human.recorded_bag`), so that the
repaired trajectory (:mod:`safesync.human.recorded_window`) and the raw stream
(:mod:`safesync.human.recorded_stream`) read both through one path. A path is a bag when
:func:`~safesync.settings.human_sections.is_bag_path` says so (a folder, a ``.mcap`` or a
``.db3`` file).
"""

from __future__ import annotations

import os
from collections.abc import Iterator

from safesync.exceptions import InputError
from safesync.human.recorded_bag import BagTopic, read_bag_blocks, read_bag_header
from safesync.human.recorded_csv import (
    BLOCK_BYTES,
    CsvBlock,
    RecordingHeader,
    read_blocks,
    read_header,
)
from safesync.settings.human_sections import is_bag_path


def open_recording(
    path: str | os.PathLike[str], bag: BagTopic | None = None, block_bytes: int = BLOCK_BYTES
) -> tuple[RecordingHeader, Iterator[CsvBlock]]:
    """The header of a recording and an iterator over its blocks of rows (read lazily).

    Args:
        path: A CSV file, or a ROS 2 bag (a ``.mcap`` or ``.db3`` file or a bag folder).
        bag: What of a bag is the hand (None for a CSV; for a bag, None lists its topics).
        block_bytes: Bytes of a CSV file per block (a bag's blocks are messages).

    Raises:
        InputError: A CSV file with a ``bag`` selection, or what the reader refuses (a
            :class:`~safesync.exceptions.RosbagError` for a bag).
    """
    if is_bag_path(path):
        selection = BagTopic(None) if bag is None else bag
        header = read_bag_header(path, selection)
        return header, read_bag_blocks(path, header, selection)
    if bag is not None:
        raise InputError(
            f"{os.fspath(path)}: a topic ({bag.topic!r}) is given, but the file is read as a "
            "CSV recording; a ROS 2 bag is a .mcap or .db3 file or a bag folder"
        )
    header = read_header(path)
    return header, read_blocks(header, block_bytes)
