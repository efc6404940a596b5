"""The controller side: barrier, ICL window and history stack, robust inverse, the paper's
synchronization controller, and the safety layer (sample gate, torque guard, projection,
supervisor)."""

from safesync.control.damped_inverse import robust_inverse
from safesync.control.history_stack import HistoryStack
from safesync.control.integral_window import IntegralWindow
from safesync.control.synchronization_controller import (
    ControllerSettings,
    ControllerState,
    ControlOutput,
    Measurement,
    StepDiagnostics,
    SynchronizationController,
)

__all__ = [
    "ControlOutput",
    "ControllerSettings",
    "ControllerState",
    "HistoryStack",
    "IntegralWindow",
    "Measurement",
    "StepDiagnostics",
    "SynchronizationController",
    "robust_inverse",
]
