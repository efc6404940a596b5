"""The last line before the motors: per-joint torque limits and a torque-rate limit.

Every torque a supervised loop sends goes through one :class:`TorqueGuard`:

1. a non-finite entry (a fault upstream, which the caller reports) is replaced by the previous
   guarded torque of that joint (0 before the first command), so the guard itself never emits
   NaN or inf;
2. the command is clipped to the per-joint limits |tau_i| <= tau_max,i (URDF effort limits by
   default, see :func:`effort_limits`);
3. the change from the previous guarded torque is clipped to the rate limit,
   |tau_k,i - tau_k-1,i| <= rate * dt (libfranka limits the commanded torque rate to
   1000 N m/s the same way).

Because the previous torque is inside the limits and step 3 moves towards a target inside
them, the output is always inside the limits. The very first command has no predecessor and is
only clipped (pass ``initial_torque`` to rate-limit it against a known torque instead).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numba import njit
from numba.extending import register_jitable

from safesync.compiled import entry_point
from safesync.exceptions import InputError

if TYPE_CHECKING:
    import pinocchio

    from safesync.settings.supervision_sections import SafetyConfig


class GuardedTorque(NamedTuple):
    """Result of :meth:`TorqueGuard.apply`.

    Attributes:
        torque: The torque to apply [N m], finite and inside the limits.
        saturated: Per joint: the command exceeded its magnitude limit.
        rate_limited: Per joint: the change was clipped by the rate limit.
        non_finite: Per joint: the command was NaN or inf (replaced by the previous torque).
    """

    torque: np.ndarray
    saturated: np.ndarray
    rate_limited: np.ndarray
    non_finite: np.ndarray

    @property
    def limited(self) -> bool:
        """Whether the applied torque differs from the command on any joint."""
        return bool(self.saturated.any() or self.rate_limited.any() or self.non_finite.any())


@register_jitable
def clipped(torque: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """min(max(tau, lower), upper) per joint [N m] (a new array; NaN stays NaN): the magnitude
    limit of the guard and of the ideal loop's actuators (``lower`` = -``upper``). Also callable
    from compiled code (the ideal loop's compiled tick)."""
    return np.minimum(np.maximum(torque, lower), upper)


def effort_limits(model: pinocchio.Model) -> np.ndarray:
    """Per-joint torque limits [N m] from a Pinocchio model's ``effortLimit`` (URDF effort).

    Raises:
        InputError: A limit that is missing (0, negative or non-finite): a joint without an
            effort limit cannot be guarded; give ``safety.torque_limits`` instead.
    """
    limits = np.array(model.effortLimit, dtype=float).copy()
    bad = [i for i, x in enumerate(limits) if not (math.isfinite(x) and x > 0)]
    if bad:
        raise InputError(
            f"the robot has no usable effort limit on joint(s) {bad} (URDF <limit effort=...> is "
            f"{limits.tolist()}); give safety.torque_limits"
        )
    return limits


def checked_limits(limits: object, size: int) -> np.ndarray:
    """``limits`` as ``size`` finite positive numbers (one per joint) [N m].

    Raises:
        InputError: Wrong length, non-finite or non-positive entries.
    """
    array = np.array(limits, dtype=float).reshape(-1)
    if array.size == 1 and size > 1:
        array = np.full(size, float(array[0]))
    if array.shape != (size,) or not np.all(np.isfinite(array)) or np.any(array <= 0):
        raise InputError(
            f"safety.torque_limits: expected {size} finite numbers > 0 (one per joint), got "
            f"{np.asarray(limits).tolist()}"
        )
    return array


def resolve_torque_limits(settings: SafetyConfig, effort: np.ndarray) -> np.ndarray:
    """The torque limits to apply: ``settings.torque_limits`` if given, else the URDF effort.

    Args:
        settings: The ``safety`` section.
        effort: The model's effort limits [N m] (``plant.model.effortLimit``).

    Raises:
        InputError: No usable limit (see :func:`safesync.safety.torque_guard.effort_limits`)
            or a wrong count.
    """
    effort = np.asarray(effort, dtype=float).reshape(-1)
    if settings.torque_limits is None:
        bad = [i for i, x in enumerate(effort) if not (math.isfinite(x) and x > 0)]
        if bad:
            raise InputError(
                f"the robot has no usable effort limit on joint(s) {bad} (URDF effort "
                f"{effort.tolist()}); give safety.torque_limits"
            )
        return effort.copy()
    return checked_limits(settings.torque_limits, effort.size)


class TorqueGuard:
    """Clips torques to per-joint limits and to a rate limit per control period.

    Args:
        limits: Per-joint magnitude limits [N m], shape (n,), each > 0.
        rate_limit: Maximum torque rate [N m/s] (> 0), or None for no rate limit.
        period_s: Control period dt [s] (> 0); the per-step change is bounded by rate * dt.
        initial_torque: Torque the first command is rate-limited against; None = the first
            command is only clipped.

    Raises:
        InputError: Invalid limits, rate or period.
    """

    def __init__(
        self,
        limits: np.ndarray,
        rate_limit: float | None,
        period_s: float,
        initial_torque: np.ndarray | None = None,
    ) -> None:
        self.limits = np.ascontiguousarray(
            checked_limits(limits, np.asarray(limits).reshape(-1).size), dtype=np.float64
        )
        self._lower = -self.limits
        if rate_limit is not None and not (math.isfinite(rate_limit) and rate_limit > 0):
            raise InputError(f"safety.torque_rate_limit: must be > 0 or null, got {rate_limit!r}")
        if not (math.isfinite(period_s) and period_s > 0):
            raise InputError(f"control period must be > 0, got {period_s!r}")
        self.rate_limit = None if rate_limit is None else float(rate_limit)
        self.period_s = float(period_s)
        self.max_step = math.inf if rate_limit is None else float(rate_limit) * float(period_s)
        self._previous: np.ndarray | None = None
        self.reset(initial_torque)
        n = self.limits.shape[0]
        vector, mask = np.zeros(n), np.zeros(n, dtype=bool)
        self._guard_into = entry_point(
            guard_into, vector, vector, True, self.limits, self._lower, 1.0, vector, mask,
            mask, mask,
        )  # fmt: skip
        """:func:`guard_into` resolved once for the types :meth:`apply` passes (1-D float64
        and bool C arrays it makes itself)."""
        self._command = np.empty(n)
        """:meth:`apply_into`'s copy of the command (the compiled call overwrites it)."""

    @property
    def previous(self) -> np.ndarray | None:
        """The last guarded torque (a copy), or None before the first command."""
        return None if self._previous is None else self._previous.copy()

    def reset(self, torque: np.ndarray | None = None) -> None:
        """Forgets the previous torque, or sets it (clipped to the limits, non-finite -> 0)."""
        if torque is None:
            self._previous = None
            return
        value = np.array(torque, dtype=float).reshape(-1)
        if value.shape != self.limits.shape:
            raise InputError(f"torque: expected {self.limits.size} values, got {value.size}")
        value[~np.isfinite(value)] = 0.0
        self._previous = np.clip(value, -self.limits, self.limits)

    @property
    def previous_torque(self) -> np.ndarray | None:
        """The guard's own previous guarded torque (not a copy: :func:`guard_into` overwrites
        it), for a caller's own compiled call (the supervisor's steady tick); None before the
        first command."""
        return self._previous

    def arguments_after(
        self, previous: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
        """What :meth:`apply_into` passes to :func:`guard_into` once a previous torque exists,
        for a caller's own compiled call: (the command scratch, ``previous``, limits, lower
        limits, rate * dt [N m]); the arrays are the guard's own (never replaced)."""
        return self._command, previous, self.limits, self._lower, self.max_step

    def new_output(self) -> GuardedTorque:
        """A :class:`GuardedTorque` of new arrays of this guard's size, for :meth:`apply_into`
        (allocate it once, outside the control loop)."""
        n = self.limits.shape[0]
        return GuardedTorque(np.zeros(n), *(np.zeros(n, dtype=bool) for _ in range(3)))

    def apply(self, torque: np.ndarray) -> GuardedTorque:
        """Guards one command; the result becomes the previous torque of the next call.

        The three steps of the module docstring in one compiled call (:func:`guard_into`);
        the result's four arrays are new (:meth:`apply_into` with :meth:`new_output`).

        Args:
            torque: The command [N m], shape (n,); may hold NaN or inf.

        Returns:
            The guarded torque and which joints were clipped, rate-limited or non-finite.
        """
        return self.apply_into(torque, self.new_output())

    def apply_into(self, torque: np.ndarray, out: GuardedTorque) -> GuardedTorque:
        """:meth:`apply` into arrays the caller owns (from :meth:`new_output`, overwritten):
        no NumPy array is allocated when ``torque`` is a float64 vector of the guard's size.

        Args:
            torque: The command [N m], shape (n,); may hold NaN or inf (not changed).
            out: The guarded torque and the three masks, written in place.

        Returns:
            ``out``.
        """
        limits = self.limits
        command = self._command
        if type(torque) is np.ndarray and torque.dtype == np.float64 and torque.ndim == 1:
            if torque.shape != limits.shape:
                raise InputError(f"torque: expected {limits.size} values, got {torque.size}")
            np.copyto(command, torque)
        else:
            value = np.array(torque, dtype=float).reshape(-1)
            if value.shape != limits.shape:
                raise InputError(f"torque: expected {limits.size} values, got {value.size}")
            command[:] = value
        previous = self._previous
        has_previous = previous is not None
        if previous is None:
            previous = self._previous = np.zeros(limits.shape[0])
        self._guard_into(
            command, previous, has_previous, limits, self._lower, self.max_step, out.torque,
            out.saturated, out.rate_limited, out.non_finite,
        )  # fmt: skip
        return out


@njit(cache=True)
def guard_into(command, previous, has_previous, limits, lower, max_step, out, saturated,
               rate_limited, non_finite):  # fmt: skip  # pragma: no cover - compiled
    """The guard's three steps per joint (module docstring), in the order and with the
    operations of NumPy's ``maximum``/``minimum`` (``a if a >= b else b`` and
    ``a if a <= b else b`` for non-NaN operands), so the result is bit for bit that of the
    array form; ``previous`` (the last guarded torque, read only when ``has_previous``) is
    overwritten with ``out``.

    Args:
        command: The command [N m], (n,); overwritten (its non-finite entries replaced).
        previous, limits, lower: (n,) [N m] (``lower`` = -``limits``).
        max_step: rate * dt [N m] (inf: no rate limit).
        out, saturated, rate_limited, non_finite: Out, (n,).
    """
    limit_rate = has_previous and max_step != math.inf
    for i in range(command.shape[0]):
        value = command[i]
        bad = not math.isfinite(value)
        non_finite[i] = bad
        if bad:
            value = previous[i] if has_previous else 0.0
            command[i] = value
        saturated[i] = abs(value) > limits[i]
        target = value if value >= lower[i] else lower[i]
        target = target if target <= limits[i] else limits[i]
        if limit_rate:
            change = target - previous[i]
            rate_limited[i] = abs(change) > max_step
            change = change if change >= -max_step else -max_step
            change = change if change <= max_step else max_step
            result = previous[i] + change
            result = result if result >= lower[i] else lower[i]  # rounding only
            out[i] = result if result <= limits[i] else limits[i]
        else:
            rate_limited[i] = False
            out[i] = target
    for i in range(command.shape[0]):
        previous[i] = out[i]


@njit(cache=True)
def any_each(saturated, rate_limited, non_finite):  # pragma: no cover - compiled
    """(saturated.any(), rate_limited.any(), non_finite.any()) of a :class:`GuardedTorque`'s
    masks (1-D bool arrays), in one call; their ``or`` is :attr:`GuardedTorque.limited`."""
    return _any(saturated), _any(rate_limited), _any(non_finite)


@njit(cache=True)
def _any(mask):  # pragma: no cover - compiled
    for i in range(mask.shape[0]):  # noqa: SIM110 - a generator does not compile
        if mask[i]:
            return True
    return False
