"""Settings: each section defined once, as the YAML schema, the API object and the JSON Schema.

A section is a frozen dataclass whose fields carry their rule (``Annotated[float,
Number(K_R)]``); :mod:`safesync.settings.engine` validates a YAML document with it (every
problem at once, with file:line and did-you-mean), ``__post_init__`` validates an object built
in Python with it (the same words), and :mod:`safesync.settings.schema` emits the JSON Schema
and ``docs/config_reference.md`` from it. The object the YAML loads is the object the API takes::

    experiment = load_experiment("paper_planar2dof_tuned")
    stiffer = dataclasses.replace(experiment.controller, k_r=3.0)   # checked like the YAML

This package sits below every other layer: it imports only the standard library, numpy, yaml,
:mod:`safesync.exceptions` and :mod:`safesync.shipped`.
"""

from safesync.settings.control_sections import (
    GAIN_KEYS,
    BoundsConfig,
    ControllerConfig,
    DelayConfig,
    IclConfig,
    InitialConfig,
    InverseConfig,
    NullSpaceConfig,
    OutputConfig,
    PredictionConfig,
    SimulationConfig,
)
from safesync.settings.engine import AUTO, NOMINAL
from safesync.settings.experiment import (
    ExperimentConfig,
    experiment_from_dict,
    experiment_from_document,
    load_experiment,
)
from safesync.settings.human_sections import (
    HumanCircle,
    HumanConfig,
    HumanEllipse,
    HumanLissajous,
    HumanPaperCircle,
    HumanRecorded,
    RecordedRepair,
)
from safesync.settings.robot_sections import (
    FrictionConfig,
    LimitsConfig,
    NominalConfig,
    RobotConfig,
    RobotFile,
    TaskConfig,
)
from safesync.settings.supervision_sections import (
    ChannelConfig,
    ProjectionBoxConfig,
    ProjectionConfig,
    SafetyConfig,
)
from safesync.settings.sweep_section import SweepConfig, SweepDistribution, sweep_from_dict

__all__ = [
    "AUTO",
    "GAIN_KEYS",
    "NOMINAL",
    "BoundsConfig",
    "ChannelConfig",
    "ControllerConfig",
    "DelayConfig",
    "ExperimentConfig",
    "FrictionConfig",
    "HumanCircle",
    "HumanConfig",
    "HumanEllipse",
    "HumanLissajous",
    "HumanPaperCircle",
    "HumanRecorded",
    "IclConfig",
    "InitialConfig",
    "InverseConfig",
    "LimitsConfig",
    "NominalConfig",
    "OutputConfig",
    "NullSpaceConfig",
    "PredictionConfig",
    "ProjectionBoxConfig",
    "ProjectionConfig",
    "RecordedRepair",
    "RobotConfig",
    "RobotFile",
    "SafetyConfig",
    "SimulationConfig",
    "SweepConfig",
    "SweepDistribution",
    "TaskConfig",
    "experiment_from_dict",
    "experiment_from_document",
    "load_experiment",
    "sweep_from_dict",
]
