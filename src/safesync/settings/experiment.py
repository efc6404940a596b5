"""One experiment (one run): its sections, the cross-section rules, and loading.

A run is described by one YAML file (see ``configs/``). :func:`load_experiment` reads it,
applies ``--set key.path=value`` overrides, validates *everything* and returns a frozen
:class:`ExperimentConfig`. Every problem found is reported at once, in one
:class:`~safesync.exceptions.ConfigError` whose message lists one problem per line as
``file:line: dotted.key: rule, got value`` (the list is also in ``error.problems``). A key
written in an old spelling (``controller.k``, ``alpha``, ``Gamma1``, ``Gamma2``, ``icl.N``,
``simulation.integrator``) is
read as its new name with a warning (:attr:`ExperimentConfig.warnings`, and a
:class:`~safesync.exceptions.RenamedSettingWarning`) naming the new key and the file:line.

The same classes are the Python API: ``dataclasses.replace(config.controller, k_r=3.0)`` is
checked by the rules the YAML states, with the same words.

Units: lengths in m, angles in rad, times in s, rates in Hz.
"""

from __future__ import annotations

import copy
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Annotated, Any, ClassVar

from safesync.exceptions import RenamedSettingWarning
from safesync.settings.control_sections import (
    BoundsConfig,
    ControllerConfig,
    DelayConfig,
    IclConfig,
    InitialConfig,
    OutputConfig,
    SimulationConfig,
)
from safesync.settings.engine import (
    INVALID,
    NOMINAL,
    Context,
    Integer,
    Nullable,
    Section,
    Text,
    Validated,
    ok,
)
from safesync.settings.human_sections import (
    HUMAN,
    HumanCircle,
    HumanConfig,
    HumanEllipse,
    HumanLissajous,
)
from safesync.settings.live_section import LiveConfig
from safesync.settings.overrides import apply_overrides
from safesync.settings.plant_section import PlantConfig
from safesync.settings.robot_sections import ROBOT, RobotConfig
from safesync.settings.rules import IntegerRule, format_number
from safesync.settings.supervision_sections import ChannelConfig, SafetyConfig
from safesync.settings.sweep_section import EXPERIMENT_KEYS, SWEEP, SweepConfig
from safesync.settings.variants import VARIANTS
from safesync.settings.yaml_source import KeyPath, YamlDocument, format_key_path, load_yaml
from safesync.shipped import experiment_path

MAX_NAME_BYTES = 200
"""The longest run name [bytes of UTF-8]: a run folder adds ``-N`` suffixes to it."""

RUN_NAME = Text(
    r"(?!\s*\.{1,2}\s*$)[^/\\\x00-\x1f\x7f]+",
    "usable as a folder name (no '/', '\\' or control characters such as NUL, not . or ..)",
    max_bytes=MAX_NAME_BYTES,
    max_bytes_why=" (it names the run folder, and file systems allow 255 per name)",
)
"""The rule of ``name``: JSON Schema says it with a pattern and maxLength (in characters; the
loader counts UTF-8 bytes)."""


def check_task_dimension(values: dict, raw: Mapping, ctx: Context, path: KeyPath) -> None:
    """Task-space vectors agree with the task dimension (robot.task_axes, else bounds)."""
    robot, bounds, human, initial = (values[k] for k in ("robot", "bounds", "human", "initial"))
    if ok(robot) and robot.task_axes is not None:
        dim = robot.task_dim
        source = f"the task dimension, from robot.task_axes {robot.task_axes!r}"
        if ok(bounds):
            for name in ("human", "robot", "k_m"):
                vector = getattr(bounds, name)
                if name == "k_m" and bounds.human is not None:
                    continue
                if vector is not None and len(vector) != dim:
                    ctx.report(
                        ("bounds", name), f"must have {dim} elements ({source}), got {len(vector)}"
                    )
                    values["bounds"] = INVALID
    elif ok(bounds):
        dim, source = len(bounds.k_m), "the task dimension, from the length of the bounds"
    else:
        return
    disagree = []
    if (
        ok(human)
        and isinstance(human, HumanCircle | HumanEllipse | HumanLissajous)
        and human.dim != dim
    ):
        ctx.report(("human", "center"), f"must have {dim} elements ({source}), got {human.dim}")
        values["human"] = INVALID
        disagree.append(f"human.center has {human.dim}")
    if ok(initial) and initial.p is not None and len(initial.p) != dim:
        ctx.report(("initial", "p"), f"must have {dim} elements ({source}), got {len(initial.p)}")
        values["initial"] = INVALID
        disagree.append(f"initial.p has {len(initial.p)}")
    if disagree and (robot is INVALID or robot.task_axes is None):
        key = "human" if bounds.human is not None else "k_m"
        ctx.report(
            ("bounds", key),
            f"has {dim} elements but {' and '.join(disagree)}: the task-space vectors disagree "
            "(robot.task_axes, e.g. xy or xyz, says which dimension is meant)",
        )


def check_channel_source(values: dict, raw: Mapping, ctx: Context, path: KeyPath) -> None:
    """channel.source: recorded sends the rows of a recording: human.source must be one."""
    channel, human = values["channel"], values["human"]
    if not ok(channel, human) or channel is None or channel.source != "recorded":
        return
    if human.source != "recorded":
        ctx.report(
            ("channel", "source"),
            "recorded sends the rows of the human's recording, so it needs human.source: "
            f"recorded (valid here: sampled), got human.source {human.source!r}",
        )
        values["channel"] = INVALID


def check_supervision(values: dict, raw: Mapping, ctx: Context, path: KeyPath) -> None:
    """safety.max_age_s >= delay.T (a sample's age includes the delay); the predictive and
    known_model variants run in the ideal delay loop only (the supervised loop has no predictor
    and its supervisor decides adaptation step by step)."""
    delay, safety, controller = values["delay"], values["safety"], values["controller"]
    supervised = values["channel"] is not None or safety is not None
    if ok(controller) and supervised and VARIANTS[controller.variant].ideal_loop_only:
        ctx.report(
            ("controller", "variant"),
            f"the {controller.variant} variant runs without a channel or safety section; "
            "valid with channel/safety: "
            + ", ".join(name for name, v in VARIANTS.items() if not v.ideal_loop_only)
            + f", got {controller.variant!r}",
        )
        values["controller"] = INVALID
    if not ok(delay, safety) or safety is None or safety.max_age_s is None:
        return
    if safety.max_age_s < delay.T:
        ctx.report(
            ("safety", "max_age_s"),
            f"must be >= delay.T ({format_number(delay.T)} s): a sample's age includes the "
            f"delay, got {format_number(safety.max_age_s)}",
        )
        values["safety"] = INVALID


def _initial_problem(initial: InitialConfig, name: str, has_nominal: bool) -> tuple[str, str]:
    """(key, message) of an initial estimate that the nominal model decides, or ('', '')."""
    value = getattr(initial, name)
    if value is None and not has_nominal:
        return "", (
            f"missing required key {name!r} in initial (give the values, or robot.nominal, "
            "whose parameters are then the default)"
        )
    if isinstance(value, str) and value == NOMINAL and not has_nominal:
        return name, (
            "'nominal' needs a nominal model: give robot.nominal (e.g. {spread: 0.1}, a "
            "+-10 % perturbation of the robot, or file: <manufacturer URDF>)"
        )
    written_by_name = isinstance(value, Mapping) or (isinstance(value, str) and value == NOMINAL)
    if name == "zeta_y" and written_by_name and initial.zeta_y_convention != "base":
        return "zeta_y_convention", (
            "paper_2link applies to a list of 7 values only; with a mapping or 'nominal' use base"
        )
    return "", ""


def check_nominal_needed(values: dict, raw: Mapping, ctx: Context, path: KeyPath) -> None:
    """``nominal`` initial estimates and ``auto`` gains need ``robot.nominal``; missing initial
    estimates default to ``nominal`` when it is given."""
    robot, initial, controller = values["robot"], values["initial"], values["controller"]
    if not ok(robot, initial):
        return
    has_nominal = robot.nominal is not None
    changes = {}
    for name in ("zeta_j", "zeta_y"):
        key, message = _initial_problem(initial, name, has_nominal)
        if message:
            ctx.report(("initial", key) if key else ("initial",), message)
            values["initial"] = INVALID
        elif getattr(initial, name) is None:
            changes[name] = NOMINAL
    if changes and ok(values["initial"]):
        values["initial"] = replace(initial, **changes)
    if ok(controller) and controller.auto_gains and not has_nominal:
        ctx.report(
            ("controller", controller.auto_gains[0]),
            f"'auto' ({', '.join(controller.auto_gains)}) is designed from a nominal model: give "
            "robot.nominal (e.g. {spread: 0.1} or file: <manufacturer URDF>), or numbers",
        )
        values["controller"] = INVALID


_EXPERIMENT_CHECKS = (
    check_task_dimension,
    check_supervision,
    check_channel_source,
    check_nominal_needed,
)


@dataclass(frozen=True, kw_only=True)
class ExperimentConfig(Validated):
    """One validated experiment (one run).

    Attributes:
        name: Name of the run (also the default output folder name).
        seed: Random seed, >= 0.
        robot, human, delay, controller, icl, bounds, initial, simulation, output: Sections.
        plant: The true plant's simulator and its plant-only effects (default: Pinocchio,
            none).
        channel: The simulated measurement channel, or None (the ideal delay of the paper).
        safety: The safety supervisor settings, or None. With neither ``channel`` nor
            ``safety`` the run uses the ideal delay loop; with either, the supervised loop.
        sweep: The runs ``safesync sweep`` makes from this experiment, or None; ``safesync
            run`` ignores it (it runs the experiment as written).
        live: The receiver of ``safesync live`` (senders, queue, jump filter); ``safesync run``
            ignores it.
        source_path: Absolute path of the config file; None when built from a dict.
        source_name: The config file as the user named it (in messages).
        key_lines: Line of each key path in the file (see :meth:`locate`).
        key_overrides: The ``--set`` argument that set each key path.
        warnings: What the loader warns of (keys written in an old spelling), each located
            ``file:line: key: ...``.
    """

    KEY: ClassVar[KeyPath] = ()
    RENAMED: ClassVar[Mapping[str, str]] = {"simulation.integrator": "plant.integrator"}
    SECTION_CHECKS = _EXPERIMENT_CHECKS
    name: Annotated[str, RUN_NAME]
    seed: Annotated[int, Integer(IntegerRule(0))] = 0
    robot: Annotated[RobotConfig, ROBOT]
    human: Annotated[HumanConfig, HUMAN]
    delay: Annotated[DelayConfig, Section(DelayConfig)]
    controller: Annotated[ControllerConfig, Section(ControllerConfig)]
    icl: Annotated[IclConfig, Section(IclConfig)]
    bounds: Annotated[BoundsConfig, Section(BoundsConfig)]
    initial: Annotated[InitialConfig, Section(InitialConfig)]
    simulation: Annotated[SimulationConfig, Section(SimulationConfig)]
    plant: Annotated[PlantConfig, Section(PlantConfig)] = PlantConfig()
    output: Annotated[OutputConfig, Section(OutputConfig)] = OutputConfig()
    channel: Annotated[ChannelConfig | None, Nullable(Section(ChannelConfig))] = None
    safety: Annotated[SafetyConfig | None, Nullable(Section(SafetyConfig))] = None
    sweep: Annotated[SweepConfig | None, Nullable(SWEEP)] = None
    live: Annotated[LiveConfig, Section(LiveConfig)] = LiveConfig()
    source_path: Path | None = field(default=None, compare=False)
    source_name: str = field(default="<config>", compare=False, repr=False)
    key_lines: Mapping[KeyPath, int] = field(default_factory=dict, compare=False, repr=False)
    key_overrides: Mapping[KeyPath, str] = field(default_factory=dict, compare=False, repr=False)
    warnings: tuple[str, ...] = field(default=(), compare=False, repr=False)

    def locate(self, path: KeyPath, message: str) -> str:
        """A problem found after validation (e.g. while the run is assembled), located like
        the validator's: ``file:line: dotted.key: message`` or ``--set k=v: message``.

        Args:
            path: The key path, e.g. ``("initial", "zeta_j")``.
            message: What is wrong.
        """
        for n in range(len(path), 0, -1):
            text = self.key_overrides.get(path[:n])
            if text is not None:
                return f"--set {text}: {format_key_path(path)}: {message}"
        for n in range(len(path), 0, -1):
            line = self.key_lines.get(path[:n])
            if line is not None:
                return f"{self.source_name}:{line}: {format_key_path(path)}: {message}"
        return f"{self.source_name}: {format_key_path(path)}: {message}"

    @property
    def supervised(self) -> bool:
        """Whether the run uses the supervised loop (a ``channel`` or ``safety`` section)."""
        return self.channel is not None or self.safety is not None

    @property
    def output_dir(self) -> Path:
        """``output.dir`` if given, else ``runs/<name>`` (relative to the working directory)."""
        return Path(self.output.dir) if self.output.dir is not None else Path("runs") / self.name

    def to_dict(self) -> dict[str, Any]:
        """The configuration as plain data (dicts, lists, str, float, int, bool, None).

        File paths are written as absolute paths, so the result can be saved anywhere (e.g.
        as the resolved config of a run) and loaded again with :func:`experiment_from_dict`
        or :func:`load_experiment` to the same configuration. Bounds keep the form they were
        given in.
        """
        return EXPERIMENT.dump(self)


EXPERIMENT = Section(ExperimentConfig)
"""The checker of an experiment document."""
EXPERIMENT_KEYS[:] = EXPERIMENT.keys()


def _validate(data: Any, ctx: Context, overrides: Sequence[str]) -> ExperimentConfig:
    data = apply_overrides(copy.deepcopy(data), overrides, ctx)
    config = EXPERIMENT.check(data, ctx, ())
    for message in ctx.warnings:  # an old spelling is named even when the file is refused
        warnings.warn(message, RenamedSettingWarning, stacklevel=3)
    ctx.raise_problems()
    return replace(config, warnings=tuple(ctx.warnings)) if ctx.warnings else config


def experiment_from_document(
    document: YamlDocument, overrides: Sequence[str] = (), *, check_files: bool = True
) -> ExperimentConfig:
    """Validate a loaded YAML document into an :class:`ExperimentConfig`.

    Args:
        document: From :func:`~safesync.settings.yaml_source.load_yaml`.
        overrides: ``key.path=value`` strings applied in order before validation; the value
            is parsed as YAML (``controller.k_r=0.5``, ``initial.zeta_j=[0.85,1.3]``,
            ``output.dir=null``); a list element can be addressed by index
            (``initial.zeta_j.1=1.3``).
        check_files: Whether referenced files (robot file / URDF, recorded trajectory) must
            exist.

    Returns:
        The validated configuration.

    Raises:
        ConfigError: Listing every problem found (also in its ``problems`` attribute).
    """
    source = None if document.path is None else Path(document.path).absolute()
    base_dir = Path.cwd() if source is None else source.parent
    ctx = Context(document.name, document.line_of, base_dir, check_files)
    config = _validate(document.data, ctx, overrides)
    lines = {}
    for key_path in document.key_paths():
        line = document.line_of(key_path)
        if line is not None:
            lines[ctx_new_path(ctx, key_path)] = line
    replaced = {key_path: text for key_path, (text, _, _) in ctx.origins.items()}
    return replace(
        config,
        source_path=source,
        source_name=document.name,
        key_lines=lines,
        key_overrides=replaced,
    )


def ctx_new_path(ctx: Context, key_path: KeyPath) -> KeyPath:
    """The key path under its new name when it was written in an old spelling."""
    for new, old in ctx.aliases.items():
        if key_path[: len(old)] == old:
            return (*new, *key_path[len(old) :])
    return key_path


def load_experiment(
    path: str | Path, overrides: Sequence[str] = (), *, check_files: bool = True
) -> ExperimentConfig:
    """Load, override and validate one experiment YAML file.

    Args:
        path: The experiment file (relative paths inside it are resolved relative to it), or
            the name of a shipped experiment (``paper_planar2dof_tuned``, see
            :func:`safesync.shipped.experiment_path`).
        overrides: ``key.path=value`` strings (see :func:`experiment_from_document`).
        check_files: Whether referenced files must exist.

    Returns:
        The validated configuration, with ``source_path`` set.

    Raises:
        ConfigError: If the file cannot be read or parsed, has duplicate keys, or fails
            validation; messages read ``file:line: dotted.key: rule, got value``.
    """
    return experiment_from_document(
        load_yaml(experiment_path(path)), overrides, check_files=check_files
    )


def experiment_from_dict(
    data: Mapping[str, Any],
    source: str = "<dict>",
    *,
    overrides: Sequence[str] = (),
    base_dir: str | Path | None = None,
    check_files: bool = True,
) -> ExperimentConfig:
    """Validate plain data (e.g. :meth:`ExperimentConfig.to_dict` output) into a config.

    Args:
        data: The configuration as a mapping, same schema as the YAML file.
        source: Name used in messages instead of a file name.
        overrides: ``key.path=value`` strings applied before validation.
        base_dir: Directory relative file paths are resolved against (default: the working
            directory).
        check_files: Whether referenced files must exist.

    Returns:
        The validated configuration (``source_path`` None).

    Raises:
        ConfigError: Listing every problem found.
    """
    base = Path(base_dir) if base_dir is not None else Path.cwd()
    ctx = Context(source, lambda _path: None, base.absolute(), check_files)
    return _validate(data, ctx, overrides)
