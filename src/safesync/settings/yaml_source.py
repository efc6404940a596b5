"""Line-aware YAML loading.

:func:`load_yaml` reads a YAML file into plain Python data (dicts, lists, scalars) and keeps,
for every key and every list element, the 1-based line it was written on, so that later
validation can point the user at ``file:line``. Compared with ``yaml.safe_load`` it

* rejects duplicate keys (PyYAML silently keeps the last one),
* reads floats with YAML 1.2 semantics: ``1e-3``, ``1E5`` and ``-2.5e-4`` are floats (PyYAML's
  YAML 1.1 resolver reads them as strings), ``.inf`` and ``.nan`` stay floats so that a
  validator can reject them as non-finite,
* turns every YAML problem (syntax error, unknown tag, unreadable file) into a
  :class:`~safesync.exceptions.ConfigError` naming the file and the line.

Key paths are tuples of mapping keys and list indices, e.g. ``("controller", "k_r")`` or
``("initial", "zeta_j", 1)``.
"""

from __future__ import annotations

import re
from collections.abc import Hashable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

import yaml
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode

from safesync.exceptions import ConfigError

__all__ = [
    "KeyPath",
    "YamlDocument",
    "config_error",
    "format_key_path",
    "load_yaml",
    "load_yaml_string",
]

KeyPath = tuple[Hashable, ...]
"""Path to a value inside a document: mapping keys and list indices, outermost first."""

_MAP_TAG = "tag:yaml.org,2002:map"
_SEQ_TAG = "tag:yaml.org,2002:seq"
_MERGE_TAG = "tag:yaml.org,2002:merge"
_FLOAT_TAG = "tag:yaml.org,2002:float"

# YAML 1.2 core-schema float (decimal with optional fraction and optional, optionally signed,
# exponent). Integers also match, but PyYAML's int resolver is tried first for them.
_FLOAT_12 = re.compile(r"^[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?$")

# Upper bound on the number of nodes built, a guard against alias bombs ("billion laughs").
_MAX_NODES = 1_000_000


class _Loader(yaml.SafeLoader):
    """SafeLoader that also resolves YAML 1.2 floats such as ``1e-3``."""


_Loader.add_implicit_resolver(_FLOAT_TAG, _FLOAT_12, list("-+0123456789."))


def config_error(problems: Sequence[str]) -> ConfigError:
    """Build one :class:`ConfigError` listing several problems.

    Args:
        problems: One message per problem, each already prefixed with its location.

    Returns:
        A ConfigError whose message lists the problems one per line and whose ``problems``
        attribute holds them as a list of str.
    """
    items = list(problems)
    if len(items) == 1:
        message = items[0]
    else:
        message = f"{len(items)} problems:\n" + "\n".join(f"  {p}" for p in items)
    error = ConfigError(message)
    error.problems = items
    return error


def format_key_path(path: KeyPath) -> str:
    """Render a key path in dotted form, list indices in brackets: ``initial.zeta_j[1]``."""
    out = ""
    for part in path:
        if isinstance(part, int) and not isinstance(part, bool):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out


@dataclass(frozen=True)
class YamlDocument:
    """A loaded YAML document: plain data plus the line of every key and list element.

    Attributes:
        data: The document as plain Python data (dict, list, str, int, float, bool, None, ...).
        path: The file it was read from, as given by the caller; None for a string source.
        name: Display name used in messages (``str(path)``, or e.g. ``"<string>"``).
    """

    data: Any
    path: Path | None
    name: str
    _key_lines: Mapping[KeyPath, int] = field(default_factory=dict, repr=False)
    _node_lines: Mapping[KeyPath, int] = field(default_factory=dict, repr=False)

    def line_of(self, key_path: Sequence[Hashable]) -> int | None:
        """1-based line of a key path.

        Args:
            key_path: Mapping keys and list indices, e.g. ``("controller", "k_r")``.

        Returns:
            The line of the key for a mapping entry, of the element for a list item, of the
            document start for ``()``; None if the path is not in the document.
        """
        path = tuple(key_path)
        line = self._key_lines.get(path)
        return line if line is not None else self._node_lines.get(path)

    def value_line_of(self, key_path: Sequence[Hashable]) -> int | None:
        """1-based line where the value at ``key_path`` starts (None if absent)."""
        return self._node_lines.get(tuple(key_path))

    def key_paths(self) -> Iterator[KeyPath]:
        """Every key path of the document (mapping entries and list items), in file order."""
        return iter(self._node_lines)


MAX_YAML_BYTES = 4 * 2**20
"""The largest YAML file read (4 MiB): reading stops there (``/dev/zero`` is refused at once)."""


READ_CHUNK_BYTES = 64 * 2**10
"""Bytes read per call while reading a YAML file [B] (one ``read(MAX_YAML_BYTES + 1)`` would
allocate its whole 4 MiB buffer up front, even for a file of a few kB)."""


def _read_at_most(handle: BinaryIO, limit: int) -> bytes:
    """The first ``limit`` bytes of ``handle`` (all of it if shorter), read in chunks."""
    chunks: list[bytes] = []
    size = 0
    while size < limit and (chunk := handle.read(min(READ_CHUNK_BYTES, limit - size))):
        chunks.append(chunk)
        size += len(chunk)
    return b"".join(chunks)


def load_yaml(path: str | Path) -> YamlDocument:
    """Read and parse a YAML file, keeping line numbers.

    Args:
        path: The file to read (UTF-8). Messages name it exactly as given.

    Returns:
        The parsed document.

    Raises:
        ConfigError: If the file cannot be read, is not valid YAML, uses an unsupported tag or
            has duplicate keys (every duplicate is listed, with both lines).
    """
    file = Path(path)
    name = str(path)
    try:
        if file.exists() and not file.is_file():
            what = "a folder" if file.is_dir() else "not a regular file (a device or a pipe)"
            raise config_error([f"{name}: {what}; expected a YAML file"])
        with file.open("rb") as handle:
            raw = _read_at_most(handle, MAX_YAML_BYTES + 1)
        if len(raw) > MAX_YAML_BYTES:
            limit = MAX_YAML_BYTES // 2**20
            raise config_error(
                [f"{name}: larger than {limit} MiB; not an experiment or robot file"]
            )
        text = raw.decode("utf-8")
    except FileNotFoundError:
        raise config_error([f"{name}: file not found"]) from None
    except UnicodeDecodeError as exc:
        raise config_error([f"{name}: not a UTF-8 text file ({exc.reason})"]) from None
    except OSError as exc:
        raise config_error([f"{name}: cannot read file ({exc.strerror or exc})"]) from None
    return _parse(text, name, file)


def load_yaml_string(text: str, name: str = "<string>") -> YamlDocument:
    """Parse YAML text, keeping line numbers.

    Args:
        text: The YAML source.
        name: Display name used in messages, e.g. ``"--set controller.k_r=0.5"``.

    Returns:
        The parsed document (``path`` is None).

    Raises:
        ConfigError: As :func:`load_yaml`.
    """
    return _parse(text, name, None)


def _parse(text: str, name: str, path: Path | None) -> YamlDocument:
    try:
        loader = _Loader(text)
    except yaml.reader.ReaderError as exc:
        line = text[: exc.position].count("\n") + 1
        raise config_error(
            [f"{name}:{line}: unacceptable character #x{exc.character:04x} in YAML"]
        ) from None
    try:
        try:
            node = loader.get_single_node()
        except yaml.MarkedYAMLError as exc:
            raise config_error([_describe_yaml_error(exc, name)]) from None
        except yaml.reader.ReaderError as exc:
            line = text[: exc.position].count("\n") + 1
            raise config_error(
                [f"{name}:{line}: unacceptable character #x{exc.character:04x} in YAML"]
            ) from None
        except yaml.YAMLError as exc:
            raise config_error([f"{name}: YAML error: {exc}"]) from None
        except RecursionError:
            raise config_error([f"{name}: YAML nested too deeply"]) from None
        if node is None:  # empty document
            return YamlDocument(None, path, name, {}, {})
        builder = _Builder(loader, name)
        try:
            data = builder.build(node, (), frozenset())
        except RecursionError:
            raise config_error([f"{name}: YAML nested too deeply"]) from None
        except _AbortError:
            raise config_error(builder.problems) from None
        if builder.problems:
            raise config_error(builder.problems)
        return YamlDocument(data, path, name, builder.key_lines, builder.node_lines)
    finally:
        loader.dispose()


def _describe_yaml_error(exc: yaml.MarkedYAMLError, name: str) -> str:
    mark = exc.problem_mark or exc.context_mark
    location = f"{name}:{mark.line + 1}" if mark is not None else name
    problem = exc.problem or exc.context or "invalid YAML"
    message = f"{location}: YAML syntax error: {problem}"
    if exc.context and exc.problem:
        context = exc.context
        if exc.context_mark is not None:
            context += f" starting on line {exc.context_mark.line + 1}"
        message += f" ({context})"
    return message


_Entry = tuple[Node, Node, bool]  # key node, value node, written explicitly (not merged)


class _Builder:
    """Walks a composed node graph into plain data, recording lines and problems."""

    def __init__(self, loader: _Loader, name: str) -> None:
        self.loader = loader
        self.name = name
        self.key_lines: dict[KeyPath, int] = {}
        self.node_lines: dict[KeyPath, int] = {}
        self.problems: list[str] = []
        self._count = 0

    def _problem(self, node: Node, message: str) -> None:
        self.problems.append(f"{self.name}:{node.start_mark.line + 1}: {message}")

    def build(self, node: Node, path: KeyPath, active: frozenset[int]) -> Any:
        self._count += 1
        if self._count > _MAX_NODES:
            self._problem(node, f"document too large (more than {_MAX_NODES} nodes after aliases)")
            raise _AbortError
        self.node_lines.setdefault(path, node.start_mark.line + 1)
        where = format_key_path(path) or "document"
        if isinstance(node, ScalarNode):
            return self._scalar(node, where)
        if id(node) in active:
            self._problem(node, f"{where}: recursive alias")
            return None
        active = active | {id(node)}
        if isinstance(node, SequenceNode):
            if node.tag != _SEQ_TAG:
                self._problem(node, f"{where}: unsupported tag {node.tag!r}")
            return [self.build(child, (*path, i), active) for i, child in enumerate(node.value)]
        if isinstance(node, MappingNode):
            if node.tag != _MAP_TAG:
                self._problem(node, f"{where}: unsupported tag {node.tag!r}")
            return self._mapping(node, path, active)
        self._problem(node, f"{where}: unsupported YAML node")  # pragma: no cover
        return None

    def _scalar(self, node: ScalarNode, where: str) -> Any:
        try:
            return self.loader.construct_object(node, deep=True)
        except yaml.MarkedYAMLError as exc:
            self._problem(node, f"{where}: {exc.problem or exc.context or 'invalid value'}")
        except (ValueError, TypeError, OverflowError) as exc:
            self._problem(node, f"{where}: invalid value {node.value!r} ({exc})")
        return None

    def _entries(self, node: MappingNode, active: frozenset[int]) -> list[_Entry]:
        """Entries of a mapping, explicit ones first, then those pulled in by ``<<`` merges."""
        explicit: list[_Entry] = []
        merged: list[_Entry] = []
        for key_node, value_node in node.value:
            if key_node.tag != _MERGE_TAG:
                explicit.append((key_node, value_node, True))
                continue
            sources = value_node.value if isinstance(value_node, SequenceNode) else [value_node]
            for source in sources:
                if not isinstance(source, MappingNode):
                    self._problem(source, "a '<<' merge key needs a mapping or a list of mappings")
                elif id(source) in active:
                    self._problem(source, "recursive alias in a '<<' merge")
                else:
                    merged.extend(
                        (k, v, False) for k, v, _ in self._entries(source, active | {id(source)})
                    )
        return explicit + merged

    def _mapping(self, node: MappingNode, path: KeyPath, active: frozenset[int]) -> dict:
        result: dict[Hashable, Any] = {}
        first_line: dict[Hashable, int] = {}
        for key_node, value_node, is_explicit in self._entries(node, active):
            line = key_node.start_mark.line + 1
            if not isinstance(key_node, ScalarNode):
                self._problem(key_node, "mapping keys must be plain scalars, not lists or mappings")
                continue
            key = self._scalar(key_node, format_key_path(path) or "document")
            try:
                hash(key)
            except TypeError:
                self._problem(key_node, f"unhashable mapping key {key_node.value!r}")
                continue
            key_path = (*path, key)
            if key in result:
                if is_explicit:
                    self.problems.append(
                        f"{self.name}:{line}: {format_key_path(key_path)}: duplicate key "
                        f"{key!r} (first defined on line {first_line[key]}, again on line {line})"
                    )
                continue  # merged keys never override explicit or earlier ones
            first_line[key] = line
            self.key_lines[key_path] = line
            result[key] = self.build(value_node, key_path, active)
        return result


class _AbortError(Exception):
    """Internal: stop building (the problem is already recorded)."""
