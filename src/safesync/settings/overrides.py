"""``--set key.path=value`` overrides, applied to a document's data before validation.

Each override records where it came from (``ctx.origins``), so a problem in the value it set is
reported as ``--set key.path=value: ...`` instead of a file line.
"""

from __future__ import annotations

import re
from collections.abc import Hashable, Sequence
from typing import Any

from safesync.exceptions import ConfigError
from safesync.settings.engine import Context, describe
from safesync.settings.yaml_source import KeyPath, format_key_path, load_yaml_string


def apply_overrides(data: Any, overrides: Sequence[str], ctx: Context) -> Any:
    """Apply ``key.path=value`` overrides to a deep copy of ``data``; report bad ones."""
    if isinstance(overrides, str | bytes):
        raise TypeError("overrides must be a sequence of 'key.path=value' strings, not a string")
    for index, text in enumerate(overrides):
        if not isinstance(text, str):
            raise TypeError(f"override {index} must be a str, got {type(text).__name__}")
        key_text, sep, value_text = text.partition("=")
        segments = [s.strip() for s in key_text.split(".")]
        if not sep or not any(segments) or not all(segments):
            ctx.report_raw(
                index, f"--set {text}: expected key.path=value (e.g. controller.k_r=0.5)"
            )
            continue
        if len(segments) > 3 and segments[0] == "sweep" and segments[1] in ("grid", "random"):
            # a swept key is itself dotted: --set sweep.grid.delay.T=[0, 0.5] names 'delay.T'
            segments = [*segments[:2], ".".join(segments[2:])]
        try:
            value = load_yaml_string(value_text, name=f"--set {text}").data
        except ConfigError as exc:
            # A one-line value has no useful line number: "--set k=[1:1: ..." -> "--set k=[1: ..."
            line_prefix = re.compile(re.escape(f"--set {text}") + r":1:")
            location = f"--set {text}:"  # literal text: a backslash in it is no escape

            def literal(_match: re.Match, location: str = location) -> str:
                return location

            for problem in getattr(exc, "problems", [str(exc)]):
                ctx.report_raw(index, line_prefix.sub(literal, problem, count=1))
            continue
        if data is None:
            data = {}
        if not isinstance(data, dict):
            ctx.report_raw(index, f"--set {text}: the config's top level is not a mapping")
            continue
        _set_path(data, segments, value, text, index, ctx)
    return data


def _set_path(
    data: dict, segments: list[str], value: Any, text: str, index: int, ctx: Context
) -> None:
    node: Any = data
    path: KeyPath = ()
    planned: list[KeyPath] = []
    steps: list[tuple[Any, Hashable]] = []
    for position, segment in enumerate(segments):
        last = position == len(segments) - 1
        if isinstance(node, dict):
            key: Hashable = segment
            path = (*path, key)
            steps.append((node, key))
            if last:
                break
            child = node.get(key)
            if child is None:
                planned.append(path)
                child = {}
                node[key] = child
            node = child
        elif isinstance(node, list):
            if not segment.isdigit() or int(segment) >= len(node):
                where = format_key_path(path)
                ctx.report_raw(
                    index,
                    f"--set {text}: {where} is a list of {len(node)} elements; "
                    f"{segment!r} is not an index in 0..{len(node) - 1}",
                )
                return
            key = int(segment)
            path = (*path, key)
            steps.append((node, key))
            if last:
                break
            node = node[key]
        else:
            ctx.report_raw(
                index,
                f"--set {text}: cannot set {segment!r}: {format_key_path(path)} holds "
                f"{describe(node)}, not a mapping",
            )
            return
    container, key = steps[-1]
    container[key] = value
    full_path = path
    for created in planned:
        ctx.origins[created] = (text, full_path, index)
    ctx.origins[full_path] = (text, full_path, index)
