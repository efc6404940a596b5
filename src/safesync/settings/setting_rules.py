"""The rules of the settings: one rule object per value (see :mod:`safesync.settings.rules`).

The section dataclasses (:mod:`safesync.settings.control_sections`, ...) carry these objects in
their fields' metadata, so the YAML loader, the Python API and the JSON Schema apply the same
rule; ``ControllerSettings`` (the control layer's object) checks its remaining fields with these
rules. This module imports nothing heavy (no numba, no
Pinocchio) and nothing above the settings.
"""

from __future__ import annotations

from safesync.exceptions import InputError
from safesync.settings.rules import (
    NON_NEGATIVE,
    OPEN_FRACTION,
    POSITIVE,
    IntegerRule,
    NumberRule,
    is_real,
    shown,
)

# --------------------------------------------------------------------------- setting rules

K_R = POSITIVE
"""k_r, the auxiliary-error gain [N m s/rad]: > 0."""
K_PHI = NON_NEGATIVE
"""k_phi, the barrier feedback gain: >= 0."""
K1 = POSITIVE
"""k_1, the task-space error gain [m^2/s]: > 0."""
K_ICL = NON_NEGATIVE
"""k_icl (the paper's k), the ICL gain: >= 0."""
GAMMA = POSITIVE
"""Each diagonal entry of Gamma_1 and Gamma_2: > 0."""
SIGMA = NON_NEGATIVE
"""sigma (the paper's alpha_s4), the sigma-modification of the dynamic update: >= 0."""
BOUND = POSITIVE
"""Each barrier bound k_m,i [m]: > 0."""
CONTROL_PERIOD = NumberRule(0.0, strict=True, hi=1.0, unit="s")
"""The control period dt [s]: > 0 and <= 1 s (a control rate of at least 1 Hz)."""
STACK_SIZE = IntegerRule(1, 10_000)
"""N, the ICL history stack capacity: 1 ... 10 000 entries."""
ICL_WINDOW = NumberRule(0.0, strict=True, hi=60.0, unit="s")
"""Delta t, the ICL window [s]: > 0 and <= 60 s."""
MAX_WINDOW_STEPS = 100_000
"""Largest ICL window in control periods (its ring buffer holds that many W_j)."""
MIN_INCREMENT = NON_NEGATIVE
"""icl.min_increment, the relative lambda_min increase a stack replacement must bring: >= 0."""
DEFAULT_MIN_INCREMENT = 1e-6
"""The default of icl.min_increment (the history stack's default)."""
DAMPING = NON_NEGATIVE
"""lambda_max of the damped inverse [m/rad]: >= 0."""
THRESHOLD = POSITIVE
"""epsilon of the damped inverse [m/rad]: > 0."""
REFERENCE_ACCELERATIONS = ("analytic", "finite_difference")
"""The ways qddot_r is computed."""
LYAPUNOV_FUNCTIONS = ("barrier", "quadratic")
"""``ControllerSettings.lyapunov``: the paper's BLF or phi = I (the ``no_barrier`` variant)."""
FRICTION_VELOCITIES = ("measured", "reference")
"""``controller.friction_velocity``: where W_y's friction columns are evaluated, the measured
qdot (the paper's law) or the reference qdot_r."""
NULL_SPACE_OBJECTIVES = ("none", "posture", "joint_limits", "manipulability")
"""The secondary objectives of a redundant arm (``controller.null_space.objective``)."""
NULL_SPACE_GAIN = POSITIVE
"""k_nu, the gain of the null-space objective: > 0."""
INVERSE_METHODS = ("damped", "exact")
"""The ways J-hat is inverted."""

MAX_HOLD = IntegerRule(0)
"""Consecutive held periods before a stop: an integer >= 0."""
MAX_AGE = POSITIVE
"""Largest sample age [s]: > 0."""
TORQUE_LIMIT = POSITIVE
"""Each torque limit [N m]: > 0."""
TORQUE_RATE_LIMIT = POSITIVE
"""The torque-rate limit [N m/s]: > 0."""
BARRIER_MARGIN_STOP = OPEN_FRACTION
"""The barrier margin that triggers a stop: in [0, 1)."""
STOP_GAIN = NON_NEGATIVE
"""Each gain of the controlled stop: >= 0."""


def check_choice(value: object, options: tuple[str, ...], key: str) -> str:
    """``value`` if it is one of ``options``.

    Raises:
        InputError: ``key: must be one of a, b; got 'c'``.
    """
    if not isinstance(value, str) or value not in options:
        raise InputError(f"{key}: must be one of {', '.join(options)}; got {shown(value)}")
    return value


def check_scalar_or_each(rule: NumberRule, value: object, key: str) -> None:
    """A number or a sequence of numbers, every one satisfying ``rule``."""
    if is_real(value):
        rule.check(value, key)
    else:
        rule.check_each(value, key)


def check_window_steps(window_s: float, period_s: float, key: str) -> int:
    """The ICL window in control periods, at most :data:`MAX_WINDOW_STEPS`.

    Raises:
        InputError: The window spans more periods than that.
    """
    steps = max(1, int(round(window_s / period_s)))
    if steps > MAX_WINDOW_STEPS:
        raise InputError(
            f"{key}: the ICL window of {window_s:g} s spans {steps} control periods; at most "
            f"{MAX_WINDOW_STEPS} are allowed (its ring buffer holds one W_j per period)"
        )
    return steps


# --------------------------------------------------------------------------- resource bounds
# Every rate, size and duration of a run has an upper bound, checked before anything is
# allocated (docs/reliability.md); the memory a run needs is estimated by
# safesync.preflight.resources with the robot's sizes.

PLANT_RATE = NumberRule(0.0, strict=True, hi=1e6, unit="Hz")
"""simulation.plant_rate [Hz]: > 0 and <= 1 MHz."""
CONTROL_RATE = NumberRule(0.0, strict=True, hi=1e5, unit="Hz")
"""simulation.control_rate [Hz]: > 0 and <= 100 kHz."""
DURATION = NumberRule(0.0, strict=True, hi=1e8, unit="s")
"""simulation.duration [s]: > 0 and <= 1e8 s (the step count is bounded too)."""
SAMPLE_RATE = NumberRule(0.0, strict=True, hi=1e5, unit="Hz")
"""delay.sample_rate and channel.sensor_rate_hz [Hz]: > 0 and <= 100 kHz."""
DELAY = NumberRule(0.0, hi=1e4, unit="s")
"""delay.T and channel.delay_s [s]: >= 0 and <= 10 000 s."""
MAX_PLANT_STEPS = 10**9
"""The largest number of plant steps (duration x plant_rate) a run may take."""


def step_count_problem(duration_s: float, plant_rate_hz: float) -> str:
    """The message of a run with too many plant steps (names the keys to change)."""
    steps = duration_s * plant_rate_hz
    return (
        f"simulation.duration: the run would take {steps:.3g} plant steps "
        f"(duration {duration_s:g} s x plant_rate {plant_rate_hz:g} Hz), more than the "
        f"{MAX_PLANT_STEPS:.0e} allowed (at about 1-5 us per step: {steps * 3e-6 / 3600:.3g} h "
        "or more); shorten simulation.duration or lower simulation.plant_rate"
    )
