"""The ``live`` section: the wall-clock loop's receiver (``safesync live``).

Used only by ``safesync live`` (``safesync run`` ignores it); the defaults accept datagrams from
the loopback only.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, ClassVar

from safesync.settings.engine import Integer, Number, Text, Validated, Vector
from safesync.settings.rules import IntegerRule, NumberRule
from safesync.settings.yaml_source import KeyPath

SENDER = Text(
    r"(?:25[0-5]|2[0-4]\d|1?\d?\d)(?:\.(?:25[0-5]|2[0-4]\d|1?\d?\d)){3}(?::\d{1,5})?",
    "a numeric IPv4 address, optionally with :port (e.g. 127.0.0.1 or 192.168.1.20:9000)",
)
"""One accepted sender: ``HOST`` (any port) or ``HOST:PORT``."""


@dataclass(frozen=True, kw_only=True)
class LiveConfig(Validated):
    """The receiver of the wall-clock loop (docs/live.md).

    Attributes:
        senders: The sender addresses datagrams are accepted from: numeric IPv4 ``HOST`` (any
            source port) or ``HOST:PORT``; every other source is dropped as ``sender``.
        queue_size: Capacity of the receive queue between the receiver thread and the control
            thread [datagrams], 1 to 10000; when it is full the oldest queued sample is
            dropped (as ``stale``): the newest sample wins.
        max_human_speed: The jump filter [m/s], > 0: a sample farther from the previous
            accepted one than this speed times their stamp difference is dropped as ``jump``.
    """

    KEY: ClassVar[KeyPath] = ("live",)
    senders: Annotated[tuple[str, ...], Vector(SENDER, what="sender addresses")] = ("127.0.0.1",)
    queue_size: Annotated[int, Integer(IntegerRule(1, 10000))] = 16
    max_human_speed: Annotated[float, Number(NumberRule(0.0, strict=True, hi=1000.0))] = 3.0
