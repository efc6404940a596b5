"""The controller side: barrier, ICL window and history stack, robust inverse, the paper's
synchronization controller, and the safety layer (sample gate, torque guard, projection,
supervisor)."""

from safesync.control.damped_inverse import InverseSettings, robust_inverse
from safesync.control.history_stack import HistoryStack
from safesync.control.integral_window import IntegralWindow
from safesync.control.synchronization_controller import (
    ControllerGains,
    ControllerSettings,
    ControllerState,
    ControlOutput,
    Measurement,
    StepDiagnostics,
    SynchronizationController,
)

__all__ = [
    "ControlOutput",
    "ControllerGains",
    "ControllerSettings",
    "ControllerState",
    "HistoryStack",
    "IntegralWindow",
    "InverseSettings",
    "Measurement",
    "StepDiagnostics",
    "SynchronizationController",
    "robust_inverse",
]
