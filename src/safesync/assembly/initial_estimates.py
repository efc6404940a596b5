"""Initial estimates zeta_j-hat(0), zeta_y-hat(0) from what the config says.

An initial vector is written in one of four forms (``initial.zeta_j`` / ``initial.zeta_y``):

* a list in base-parameter order (as ``safesync inspect`` prints it);
* one number, broadcast to every parameter (``zeta_y: 0``: nothing known);
* a mapping parameter name -> value (``{joint2.x: 0.8, task.x: 1.2}``); names not listed take
  the nominal model's value when ``robot.nominal`` is given, and are an error otherwise;
* ``nominal``: the nominal model's parameters (:mod:`safesync.model.nominal`).

Every form resolves to the same float vector, so a mapping, a broadcast scalar and the
equivalent list give the same run.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from safesync.exceptions import InputError
from safesync.settings import NOMINAL
from safesync.settings.control_sections import InitialVector_ as InitialVector


def resolve_initial_vector(
    value: InitialVector,
    names: Sequence[str],
    nominal: np.ndarray | None,
    key: str,
) -> np.ndarray:
    """The initial estimate a config value stands for.

    Args:
        value: The value as validated (list, number, mapping or ``"nominal"``).
        names: The robot's base-parameter names, in order.
        nominal: The nominal model's values in the same order, or None without a nominal model.
        key: The config key, for messages (e.g. ``initial.zeta_j``).

    Returns:
        The vector, shape (len(names),).

    Raises:
        InputError: Wrong length, unknown or missing names, or ``nominal`` without a nominal
            model; the message names the key and lists the valid names.
    """
    size = len(names)
    if isinstance(value, str):
        if value != NOMINAL:  # pragma: no cover - the config refuses other words
            raise InputError(f"{key}: unknown value {value!r}")
        if nominal is None:
            raise InputError(f"{key}: 'nominal' needs robot.nominal (a nominal model)")
        return np.array(nominal, dtype=float)
    if isinstance(value, Mapping):
        index = {name: i for i, name in enumerate(names)}
        unknown = [name for name in value if name not in index]
        if unknown:
            raise InputError(
                f"{key}: unknown parameter name(s) {unknown}; this robot's parameters are: "
                + ", ".join(repr(n) for n in names)
            )
        if nominal is None:
            missing = [name for name in names if name not in value]
            if missing:
                raise InputError(
                    f"{key}: no value for {missing}; name every parameter, or give robot.nominal "
                    "(its values fill the names not listed)"
                )
            out = np.zeros(size)
        else:
            out = np.array(nominal, dtype=float)
        for name, number in value.items():
            out[index[name]] = float(number)
        return out
    if isinstance(value, int | float):
        return np.full(size, float(value))
    vector = np.array(value, dtype=float)
    if vector.size != size:
        raise InputError(
            f"{key}: this robot has {size} parameters ({', '.join(names)}), got {vector.size} "
            "values (or give one number, a mapping by name, or 'nominal')"
        )
    return vector
