"""File and line for errors found after the YAML is validated (while a run is assembled).

Checks that need the robot (vector lengths against its parameter counts, reachability of
``initial.p``, the start inside the bounds, frames, robot names) run when the run is
assembled, after validation. Their errors name a config key (``initial.zeta_j: ...``) or are
robot-model errors; :func:`located` turns them into the validator's form,
``file:line: initial.zeta_j: ...`` (or ``--set initial.zeta_j=[...]: ...``), keeping the
exception's type.
"""

from __future__ import annotations

import contextlib
import functools
import re
from collections.abc import Callable, Iterator
from typing import Concatenate, ParamSpec, TypeVar

from safesync.exceptions import (
    ConfigError,
    InputError,
    NominalModelError,
    RobotModelError,
    TaskDimensionError,
    UnknownFrameError,
    UnknownJointError,
)
from safesync.settings.experiment import ExperimentConfig
from safesync.settings.yaml_source import KeyPath

SECTIONS = frozenset(
    ("name", "seed", "robot", "human", "delay", "controller", "icl", "bounds", "initial",
     "simulation", "output", "channel", "safety", "live")
)  # fmt: skip
"""Top-level keys of an experiment (a message starting with one of them names a key)."""

ROBOT_KEYS: dict[type, KeyPath] = {
    NominalModelError: ("robot", "nominal"),
    UnknownFrameError: ("robot", "task_frame"),
    UnknownJointError: ("robot", "lock"),
    TaskDimensionError: ("robot", "task_axes"),
}
"""The key a robot-model error is about (any other one: ``robot.file``)."""

_KEY = re.compile(r"([A-Za-z_]\w*(?:\.[A-Za-z_]\w*|\[\d+\])*): (.*)", re.DOTALL)
_PART = re.compile(r"\.?([A-Za-z_]\w*)|\[(\d+)\]")


def key_path_of(dotted: str) -> KeyPath:
    """``controller.Gamma1[1]`` -> ``("controller", "Gamma1", 1)``."""
    return tuple(name if name else int(index) for name, index in _PART.findall(dotted))


def locate_error(config: ExperimentConfig, error: InputError) -> str | None:
    """The located message of an assembly error, or None when it names no key."""
    text = str(error)
    if isinstance(error, RobotModelError):
        path = next((k for cls, k in ROBOT_KEYS.items() if isinstance(error, cls)), None)
        return config.locate(path or ("robot", "file"), text)
    match = _KEY.fullmatch(text)
    if match is None:
        return None
    path = key_path_of(match.group(1))
    if not path or path[0] not in SECTIONS:
        return None
    return config.locate(path, match.group(2))


@contextlib.contextmanager
def located(config: ExperimentConfig) -> Iterator[None]:
    """Re-raises an :class:`InputError` naming a key with its file and line (same type)."""
    try:
        yield
    except ConfigError:
        raise
    except InputError as exc:
        message = None if getattr(exc, "located", False) else locate_error(config, exc)
        if message is None:
            raise
        try:
            again = type(exc)(message)
        except TypeError:  # a subclass with another constructor
            again = InputError(message)
        again.located = True
        raise again from exc


Parameters = ParamSpec("Parameters")
Result = TypeVar("Result")


def located_in(
    function: Callable[Concatenate[ExperimentConfig, Parameters], Result],
) -> Callable[Concatenate[ExperimentConfig, Parameters], Result]:
    """Decorates ``function(config, ...)`` with :func:`located`."""

    @functools.wraps(function)
    def wrapper(
        config: ExperimentConfig, *args: Parameters.args, **kwargs: Parameters.kwargs
    ) -> Result:
        with located(config):
            return function(config, *args, **kwargs)

    return wrapper

