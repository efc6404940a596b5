"""The sections of the controller and the run: delay, controller, icl, bounds, initial,
simulation, output.

Each class is at the same time the YAML section, the Python API object (built by hand it is
checked by the same rules, with the same words) and the source of the JSON Schema and of
``docs/config_reference.md``. The paper's symbol of each value is in its description.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Annotated, ClassVar, Literal, NamedTuple

import numpy as np

from safesync.exceptions import InputError
from safesync.settings import setting_rules as rules
from safesync.settings.engine import (
    AUTO,
    INVALID,
    AutoOr,
    Choice,
    Context,
    DumpWith,
    Flag,
    InitialVector,
    Integer,
    Nullable,
    Number,
    ScalarOrVector,
    Section,
    Text,
    Validated,
    Vector,
    WordOr,
    ok,
)
from safesync.settings.human_sections import same_lengths
from safesync.settings.markers import UNSET
from safesync.settings.rules import FINITE, NON_NEGATIVE, POSITIVE, NumberRule, format_number
from safesync.settings.variants import PREDICTION_METHODS, VARIANTS
from safesync.settings.yaml_source import KeyPath

Vector_ = tuple[float, ...]
Gain = float | tuple[float, ...]
InitialVector_ = Vector_ | float | dict[str, float] | str
"""An initial estimate as written: a list (base order), one number (broadcast), a mapping by
parameter name, or ``nominal``; resolved against the robot by
:func:`safesync.assembly.initial_estimates.resolve_initial_vector`."""

ANY = Number(FINITE)
POS = Number(POSITIVE)
NONNEG = Number(NON_NEGATIVE)
FIGURE_FORMATS = ("png", "svg", "pdf")
"""File formats ``output.figure_format`` accepts."""
RATE_RATIO_TOLERANCE = 1e-9
"""Relative tolerance of the check "plant_rate is an integer multiple of control_rate"."""


@dataclass(frozen=True, kw_only=True)
class DelayConfig(Validated):
    """The time delay of the human information.

    Attributes:
        T: Delay T [s], >= 0.
        before_first_sample: What the robot sees for t < T: ``"hold"`` (the initial human
            position) or ``"first_sample"``.
        sample_rate: Rate the human is sampled at [Hz], > 0; None = the control rate.
    """

    KEY: ClassVar[KeyPath] = ("delay",)
    T: Annotated[float, Number(rules.DELAY)]
    before_first_sample: Annotated[
        Literal["hold", "first_sample"], Choice(("hold", "first_sample"))
    ] = "hold"
    sample_rate: Annotated[float | None, Nullable(Number(rules.SAMPLE_RATE))] = None


@dataclass(frozen=True, kw_only=True)
class InverseConfig(Validated):
    """Singularity-robust inverse of the estimated Jacobian J-hat.

    Attributes:
        method: ``"damped"`` (damped least squares, damping ramped in below ``threshold``,
            Nakamura-Hanafusa style) or ``"exact"`` (the paper's inverse).
        damping: lambda_max, the damping at sigma_min = 0 [m/rad], >= 0.
        threshold: epsilon, the sigma_min below which the damping ramps in [m/rad], > 0.
    """

    KEY: ClassVar[KeyPath] = ("controller", "inverse")
    method: Annotated[Literal["damped", "exact"], Choice(rules.INVERSE_METHODS)] = "damped"
    damping: Annotated[float, Number(rules.DAMPING)] = 0.01
    threshold: Annotated[float, Number(rules.THRESHOLD)] = 0.05


@dataclass(frozen=True, kw_only=True)
class NullSpaceConfig(Validated):
    """The secondary objective of a redundant arm (n joints > m task axes), in the null space
    of J-hat: qdot_r = J# u + (I - J# J-hat) nu (:mod:`safesync.control.null_space`). Unused
    when n = m (the paper's law).

    Attributes:
        objective: ``"none"`` (nu = 0: the minimum-norm reference), ``"posture"`` (toward
            ``posture``), ``"joint_limits"`` (toward the middle of each joint's range, weighted
            by 1 / range^2) or ``"manipulability"`` (up the gradient of sqrt(det(J-hat
            J-hat^T))).
        gain: k_nu, the objective's gain, > 0 [1/s for posture and joint_limits].
        posture: The home configuration q_home of ``posture`` [rad], one angle per joint, or
            ``"start"`` (default): q(0).
    """

    KEY: ClassVar[KeyPath] = ("controller", "null_space")
    objective: Annotated[
        Literal["none", "posture", "joint_limits", "manipulability"],
        Choice(rules.NULL_SPACE_OBJECTIVES),
    ] = "none"
    gain: Annotated[float, Number(rules.NULL_SPACE_GAIN)] = 1.0
    posture: Annotated[
        tuple[float, ...] | str, WordOr("start", "the start configuration q(0)", Vector(ANY))
    ] = "start"


@dataclass(frozen=True, kw_only=True)
class PredictionConfig(Validated):
    """How the ``predictive`` variant predicts the current human state (see
    :mod:`safesync.human.prediction`; unused by the other variants).

    Attributes:
        method: ``"taylor"`` (second-order extrapolation of the delayed sample) or
            ``"kalman"`` (constant-acceleration Kalman filter on the delayed positions).
        max_shift: delta as a fraction of k_m, in [0, 1): the prediction moves at most
            delta_i from the delayed sample, and the barrier acts on the predicted error with
            the bound k_m - delta (so |e_pT,i| < k_m,i still holds).
        jerk_psd: Kalman: white-jerk spectral density q [m^2/s^5], >= 0.
        position_std: Kalman: position noise standard deviation [m], > 0.
    """

    KEY: ClassVar[KeyPath] = ("controller", "prediction")
    method: Annotated[Literal["taylor", "kalman"], Choice(PREDICTION_METHODS)] = "taylor"
    max_shift: Annotated[float, Number(NumberRule(0.0, hi=1.0, hi_strict=True))] = 0.25
    jerk_psd: Annotated[float, NONNEG] = 0.01
    position_std: Annotated[float, POS] = 0.001


GAIN_KEYS = ("k_r", "k_phi", "k1", "k_icl", "gamma_kinematic", "gamma_dynamic", "sigma")
"""The controller keys that ``gains: auto`` designs."""


class NumericGains(NamedTuple):
    """The gains of a resolved :class:`ControllerConfig`, typed as the numbers they are (same
    names and meanings as its fields; :meth:`ControllerConfig.numbers` makes one)."""

    k_r: Gain
    k_phi: float
    k1: float
    k_icl: float
    gamma_kinematic: Gain
    gamma_dynamic: Gain
    sigma: float


def check_gains(values: dict, raw: Mapping, ctx: Context, path: KeyPath) -> None:
    """``gains: auto`` fills every gain not given; without it every gain must be given."""
    auto = values["gains"] == AUTO
    for name in GAIN_KEYS:
        if values[name] is None:
            if auto:
                values[name] = AUTO
            else:
                ctx.report(
                    path,
                    f"missing required key {name!r} in controller (give a number or 'auto', or "
                    "set controller.gains: auto)",
                )
                values[name] = INVALID


def _gain(rule: NumberRule) -> AutoOr:
    return AutoOr(Number(rule))


def _diagonal_gain(rule: NumberRule) -> AutoOr:
    return AutoOr(ScalarOrVector(Number(rule)))


@dataclass(frozen=True, kw_only=True)
class ControllerConfig(Validated):
    """The controller's gains and options (paper Section III-C).

    Each gain is a number or ``"auto"`` (designed from the nominal model, the control rate and
    the bounds by :func:`safesync.control.gain_design.design_gains`); ``gains: auto`` makes
    every gain that is not written ``auto``. Resolving the ``auto`` markers
    (:func:`safesync.assembly.assembly.resolve_config`) yields the same class with numbers;
    the controller refuses a marker left.

    Attributes:
        k_r: K_r, the auxiliary-error gain [N m s/rad], > 0: a number (K_r = k_r I, the
            paper's) or the diagonal, one entry per active joint (its length is checked
            against the robot when the run is assembled).
        k_phi: k_phi, the barrier feedback gain, >= 0.
        k1: k_1, the task-space error gain [m^2/s] (it multiplies phi(e) e, in 1/m), > 0.
        k_icl: k, the ICL gain, >= 0 (the paper's k; YAML before 0.x: ``k``).
        gamma_kinematic: Gamma_1, the kinematic adaptation gain, > 0: a number (times
            identity) or the diagonal (its length is checked against the model). Old YAML
            name: ``Gamma1``.
        gamma_dynamic: Gamma_2, the dynamic adaptation gain, same form. Old YAML name:
            ``Gamma2``.
        sigma: sigma, the sigma-modification alpha_s4 of the dynamic update, >= 0. Old YAML
            name: ``alpha``.
        inverse: Inverse of J-hat.
        qddot_r: How the reference joint acceleration is computed: ``"analytic"`` or
            ``"finite_difference"``.
        friction_velocity: The velocity at which W_y's friction columns (viscous f_v qdot,
            smoothed Coulomb f_c tanh(qdot / eps)) are evaluated: ``"measured"`` (the paper's
            law, f(qdot)) or ``"reference"`` (f(qdot_r): passive for a monotone friction, and
            it holds a friction-dominated joint whose stiff Coulomb mode the sampled loop
            cannot follow; docs/theory.md, docs/deviations.md).
        gains: ``"auto"`` or None (every gain must then be given).
        variant: ``paper``, ``no_barrier``, ``no_icl``, ``known_model`` or ``predictive``
            (:data:`safesync.settings.variants.VARIANTS`).
        prediction: Settings of the ``predictive`` variant.
        null_space: The secondary objective of a redundant arm (n > m).
    """

    KEY: ClassVar[KeyPath] = ("controller",)
    RENAMED: ClassVar[Mapping[str, str]] = {
        "k": "k_icl",
        "Gamma1": "gamma_kinematic",
        "Gamma2": "gamma_dynamic",
        "alpha": "sigma",
    }
    SECTION_CHECKS = (check_gains,)
    k_r: Annotated[Gain | str, _diagonal_gain(rules.K_R)] = UNSET
    k_phi: Annotated[float | str, _gain(rules.K_PHI)] = UNSET
    k1: Annotated[float | str, _gain(rules.K1)] = UNSET
    k_icl: Annotated[float | str, _gain(rules.K_ICL)] = UNSET
    gamma_kinematic: Annotated[Gain | str, _diagonal_gain(rules.GAMMA)] = UNSET
    gamma_dynamic: Annotated[Gain | str, _diagonal_gain(rules.GAMMA)] = UNSET
    sigma: Annotated[float | str, _gain(rules.SIGMA)] = UNSET
    inverse: Annotated[InverseConfig, Section(InverseConfig)] = InverseConfig()
    qddot_r: Annotated[
        Literal["analytic", "finite_difference"], Choice(rules.REFERENCE_ACCELERATIONS)
    ] = "analytic"
    friction_velocity: Annotated[
        Literal["measured", "reference"], Choice(rules.FRICTION_VELOCITIES)
    ] = "measured"
    gains: Annotated[str | None, Nullable(Choice((AUTO,)))] = None
    variant: Annotated[str, Choice(tuple(VARIANTS))] = "paper"
    prediction: Annotated[PredictionConfig, Section(PredictionConfig)] = PredictionConfig()
    null_space: Annotated[NullSpaceConfig, Section(NullSpaceConfig)] = NullSpaceConfig()

    def numbers(self) -> NumericGains:
        """The gains as numbers, once the ``auto`` markers are resolved.

        Raises:
            InputError: Naming the gains still ``auto`` (resolve the config first:
                :func:`safesync.assembly.assembly.resolve_config`).
        """
        values = {name: getattr(self, name) for name in GAIN_KEYS}
        left = [name for name, value in values.items() if isinstance(value, str)]
        if left:
            raise InputError(
                f"controller: {', '.join(left)} still 'auto'; resolve the config first "
                "(safesync.assembly.assembly.resolve_config)"
            )
        return NumericGains(**values)

    @property
    def auto_gains(self) -> tuple[str, ...]:
        """Names of the gains to design (written ``auto``)."""
        return tuple(name for name in GAIN_KEYS if getattr(self, name) == AUTO)

    @property
    def idle_gains_auto(self) -> bool:
        """``gains: auto`` with every gain given a number: it designs nothing (``safesync check``
        and ``safesync run`` say so, once)."""
        return self.gains == AUTO and not self.auto_gains


@dataclass(frozen=True, kw_only=True)
class IclConfig(Validated):
    """Integral concurrent learning history stack.

    Attributes:
        stack_size: N, the number of stored data points, 1 ... 10 000 (old YAML name: ``N``).
        window: Delta t, the integration window [s], > 0 and <= 60.
        min_increment: Relative increase of lambda_min(sum Y^T Y) a new point must bring to
            replace a stored one once the stack is full, >= 0.
    """

    KEY: ClassVar[KeyPath] = ("icl",)
    RENAMED: ClassVar[Mapping[str, str]] = {"N": "stack_size"}
    stack_size: Annotated[int, Integer(rules.STACK_SIZE)]
    window: Annotated[float, Number(rules.ICL_WINDOW)]
    min_increment: Annotated[float, Number(rules.MIN_INCREMENT)] = rules.DEFAULT_MIN_INCREMENT


def check_bounds(values: dict, raw: Mapping, ctx: Context, path: KeyPath) -> None:
    """``human`` and ``robot`` (then k_m = robot - human), or ``k_m``."""
    human, robot, k_m = (raw.get(k) for k in ("human", "robot", "k_m"))
    pair_given = human is not None or robot is not None
    derived = ok(values["human"], values["robot"], values["k_m"]) and _difference(values)
    if pair_given and k_m is not None and values["k_m"] != derived:
        ctx.report((*path, "k_m"), "give either human and robot, or k_m, not both")
        values["k_m"] = INVALID
        return
    if not pair_given and k_m is None:
        ctx.report(path, "missing the bounds: give human and robot, or k_m")
        values["k_m"] = INVALID
        return
    if not pair_given:
        return
    for name, given in (("human", human), ("robot", robot)):
        if given is None:
            other = "robot" if name == "human" else "human"
            ctx.report(path, f"missing required key {name!r} in bounds (given with {other!r})")
            values["k_m"] = INVALID
    if not ok(values["human"], values["robot"], values["k_m"]):
        values["k_m"] = INVALID
        return
    h, r = values["human"], values["robot"]
    bad = [i for i in range(len(r)) if not r[i] > h[i]]
    if bad:
        detail = ", ".join(
            f"robot[{i}]={format_number(r[i])} <= human[{i}]={format_number(h[i])}" for i in bad
        )
        ctx.report(
            (*path, "robot"),
            f"must be > bounds.human elementwise (k_m = robot - human must be > 0), got {detail}",
        )
        values["k_m"] = INVALID
        return
    values["k_m"] = _difference(values)


def _difference(values: dict) -> tuple[float, ...] | None:
    h, r = values["human"], values["robot"]
    if h is None or r is None or len(h) != len(r):
        return None
    return tuple(ri - hi for ri, hi in zip(r, h, strict=True))


_BOUNDS_LENGTHS = same_lengths("human", "robot")


@dataclass(frozen=True, kw_only=True)
class BoundsConfig(Validated):
    """Barrier bounds |e_i| < k_m,i on the synchronization error.

    Given either as the human bounds ``human`` (k_h) and robot bounds ``robot`` (with
    ``k_m = robot - human``), or directly as ``k_m``; ``k_m`` is always the resolved value.

    Attributes:
        human: Human bounds k_h [m] when given in that form, else None.
        robot: Robot bounds [m] when given in that form, else None.
        k_m: k_m, the error bounds [m], > 0, one per task axis (resolved from human and robot
            when those are given).
    """

    KEY: ClassVar[KeyPath] = ("bounds",)
    SECTION_CHECKS = (_BOUNDS_LENGTHS, check_bounds)
    human: Annotated[Vector_ | None, Nullable(Vector(POS))] = None
    robot: Annotated[Vector_ | None, Nullable(Vector(POS))] = None
    k_m: Annotated[
        Vector_,
        Nullable(Vector(Number(rules.BOUND))),
        DumpWith(lambda b: None if b.human is not None else list(b.k_m)),
    ] = UNSET

    @property
    def k_h(self) -> Vector_ | None:
        """Alias of ``human``."""
        return self.human


def check_initial(values: dict, raw: Mapping, ctx: Context, path: KeyPath) -> None:
    """Exactly one of p and q; ik_branch / ik_seed only with p; qdot as long as q."""
    p_given, q_given = raw.get("p") is not None, raw.get("q") is not None
    if p_given == q_given:
        message = "give exactly one of p (task space) and q (joint space)"
        ctx.report(path, message + (", not both" if p_given else ""))
        values["p"] = INVALID
        return
    if q_given:
        for name in ("ik_branch", "ik_seed"):
            if raw.get(name) is not None:
                ctx.report((*path, name), "is used only with p (the start is given as q)")
                values[name] = INVALID
        q, qdot = values["q"], values["qdot"]
        if ok(q, qdot) and qdot is not None and len(qdot) != len(q):
            ctx.report(
                (*path, "qdot"),
                f"must have the same length as initial.q ({len(q)}), got {len(qdot)}",
            )
            values["qdot"] = INVALID
    elif raw.get("ik_seed") is not None and values["ik_branch"] not in ("nearest", INVALID):
        ctx.report(
            (*path, "ik_seed"),
            f"is used only with ik_branch: nearest (ik_branch is {values['ik_branch']!r})",
        )
        values["ik_seed"] = INVALID


@dataclass(frozen=True, kw_only=True)
class InitialConfig(Validated):
    """Initial state of the robot and of the parameter estimates.

    Exactly one of ``p`` and ``q`` is given. Lengths and names are checked against the model
    later (:mod:`safesync.assembly.initial_estimates`).

    Attributes:
        p: Task-space start [m] (solved by IK), or None.
        ik_branch: IK branch for ``p``: ``"elbow_up"`` / ``"elbow_down"`` (the solution with
            the highest / lowest elbow), or ``"nearest"``: the solution nearest ``ik_seed`` in
            joint space (a local solve from the seed, slid along a redundant arm's self-motion
            to the nearest point, with each angle's 2 pi turn taken nearest the seed's).
        ik_seed: Seed joint angles [rad] of the ``nearest`` branch (None: the zero angles).
        q: Joint-space start [rad], or None.
        qdot: Initial joint velocities [rad/s]; None = zeros.
        zeta_j: Initial kinematic parameter estimate zeta_j-hat(0): a list in base order, one
            number for every parameter, a mapping parameter name -> value (names as ``safesync
            inspect`` prints them), or ``"nominal"`` (the nominal model's values).
        zeta_y: Initial dynamic parameter estimate zeta_y-hat(0), same forms.
        zeta_y_convention: Parameterization ``zeta_y`` is written in: ``"base"`` or
            ``"paper_2link"``.
    """

    KEY: ClassVar[KeyPath] = ("initial",)
    SECTION_CHECKS = (check_initial,)
    p: Annotated[Vector_ | None, Nullable(Vector())] = None
    ik_branch: Annotated[
        Literal["elbow_up", "elbow_down", "nearest"], Choice(("elbow_up", "elbow_down", "nearest"))
    ] = "elbow_up"
    ik_seed: Annotated[Vector_ | None, Nullable(Vector())] = None
    q: Annotated[Vector_ | None, Nullable(Vector())] = None
    qdot: Annotated[Vector_ | None, Nullable(Vector())] = None
    zeta_j: Annotated[InitialVector_, Nullable(InitialVector())] = UNSET
    zeta_y: Annotated[InitialVector_, Nullable(InitialVector())] = UNSET
    zeta_y_convention: Annotated[
        Literal["base", "paper_2link"], Choice(("base", "paper_2link"))
    ] = "base"


def check_rates(values: dict, raw: Mapping, ctx: Context, path: KeyPath) -> None:
    """A bounded step count; plant_rate an integer multiple of control_rate."""
    plant, control = values["plant_rate"], values["control_rate"]
    if not ok(plant, control):
        return
    duration = values["duration"]
    if ok(duration) and duration * plant > rules.MAX_PLANT_STEPS:
        message = rules.step_count_problem(duration, plant)
        ctx.report((*path, "duration"), message.split(": ", 1)[1])
        values["duration"] = INVALID
        return
    ratio = plant / control
    nearest = round(ratio)
    if nearest < 1 or abs(ratio - nearest) > RATE_RATIO_TOLERANCE * max(1.0, ratio):
        ctx.report(
            (*path, "plant_rate"),
            "must be an integer multiple of simulation.control_rate "
            f"({format_number(control)} Hz), got {format_number(plant)} Hz "
            f"(ratio {ratio:.6g})",
        )
        values["plant_rate"] = INVALID


@dataclass(frozen=True, kw_only=True)
class SimulationConfig(Validated):
    """Simulation length, rates and actuator limits (the plant's integrator is
    ``plant.integrator``; ``simulation.integrator`` is its old spelling).

    Attributes:
        duration: Simulated time [s], > 0.
        plant_rate: Plant integration rate [Hz], > 0, an integer multiple of control_rate.
        control_rate: Controller rate [Hz], > 0.
        rtol: Relative tolerance of the scipy integrator (``plant.integrator: scipy``), > 0.
        atol: Absolute tolerance of the scipy integrator (``plant.integrator: scipy``), > 0.
        torque_limits: Actuator limits of the ideal loop: ``"urdf"`` (the URDF effort limits, or
            ``robot.limits.effort``; a zero limit is an error) or ``"none"`` (the paper's
            unlimited torque; the supervised loop has its own ``safety.torque_limits``).
    """

    KEY: ClassVar[KeyPath] = ("simulation",)
    SECTION_CHECKS = (check_rates,)
    CROSS_KEY_RULES: ClassVar[str] = (
        "plant_rate must be an integer multiple of control_rate (within a relative 1e-9), and "
        "duration x plant_rate at most 1e9 plant steps: checked by the loader (JSON Schema "
        "cannot express divisibility of non-integers)."
    )
    duration: Annotated[float, Number(rules.DURATION)]
    plant_rate: Annotated[float, Number(rules.PLANT_RATE)] = 1000.0
    control_rate: Annotated[float, Number(rules.CONTROL_RATE)] = 100.0
    rtol: Annotated[float, POS] = 1e-9
    atol: Annotated[float, POS] = 1e-11
    torque_limits: Annotated[Literal["urdf", "none"], Choice(("urdf", "none"))] = "urdf"

    @property
    def substeps(self) -> int:
        """Plant steps per control step, ``plant_rate / control_rate`` (an integer)."""
        return round(self.plant_rate / self.control_rate)

    @property
    def plant_dt(self) -> float:
        """Plant step [s]."""
        return 1.0 / self.plant_rate

    @property
    def control_dt(self) -> float:
        """Control period [s]."""
        return 1.0 / self.control_rate

    @property
    def control_steps(self) -> int:
        """Control periods in the run: floor(duration x control_rate) (ticks 0..control_steps,
        the last at most ``duration``)."""
        return int(math.floor(self.duration * self.control_rate + 1e-9))

    def tick_times(self, first_tick: int, stop_tick: int) -> np.ndarray:
        """Times t_k = k / control_rate [s] of the ticks first_tick <= k < stop_tick, each the
        correctly rounded quotient (exactly ``k / control_rate``, no accumulated sum)."""
        return np.arange(first_tick, stop_tick, dtype=np.int64) / self.control_rate


@dataclass(frozen=True, kw_only=True)
class OutputConfig(Validated):
    """Where and what to write.

    Attributes:
        dir: Output directory as written; None = ``runs/<name>`` (see
            :attr:`ExperimentConfig.output_dir`).
        plots: Whether to write plots.
        overwrite: Whether an existing output directory may be overwritten.
        figure_format: File formats of the figures, any of ``png``, ``svg``, ``pdf``.
        dpi: Resolution of the raster figures [dots per inch], > 0 and <= 2400.
    """

    KEY: ClassVar[KeyPath] = ("output",)
    dir: Annotated[str | None, Nullable(Text())] = None
    plots: Annotated[bool, Flag()] = True
    overwrite: Annotated[bool, Flag()] = False
    figure_format: Annotated[
        tuple[str, ...], Vector(Choice(FIGURE_FORMATS), what="figure formats")
    ] = ("png",)
    dpi: Annotated[float, Number(NumberRule(0.0, strict=True, hi=2400.0))] = 150.0
