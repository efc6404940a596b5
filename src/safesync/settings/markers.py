"""The marker values of the settings: ``auto``, ``nominal``, an invalid value, a required key.

They sit in their own module so that the engine (:mod:`safesync.settings.engine`) and the
schema writer (:mod:`safesync.settings.section_schema`) share them without importing each
other.
"""

from __future__ import annotations

from typing import Any

AUTO = "auto"
"""A gain written as ``auto``: designed from the nominal model
(:mod:`safesync.control.gain_design`)."""
NOMINAL = "nominal"
"""An initial estimate written as ``nominal``: the nominal model's parameters."""


class _Invalid:
    """Marker of a value that failed validation (its problem is already reported)."""

    def __repr__(self) -> str:
        return "<invalid>"


INVALID: Any = _Invalid()
REQUIRED: Any = object()
"""The default of a key that must be given."""


def ok(*values: Any) -> bool:
    """True when no value is :data:`INVALID`."""
    return all(v is not INVALID for v in values)


UNSET: Any = None
"""The default of a key that its section's cross check fills in when it is not given (a gain
under ``gains: auto``, ``bounds.k_m`` from ``human`` and ``robot``, an initial estimate left to
the model): None, typed so that the field keeps the type of its resolved value."""
