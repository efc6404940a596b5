"""Exception hierarchy of safesync.

Every error raised on purpose by safesync derives from :class:`SafesyncError`. Errors caused by
bad input (a file, a key, a value given by the user) also derive from :class:`ValueError`, so
callers that only know the standard library can still catch them.
"""

from __future__ import annotations


class SafesyncError(Exception):
    """Base class of every error raised on purpose by safesync."""


class InputError(SafesyncError, ValueError):
    """Bad input: a file, key or value given by the user is missing or invalid.

    Attributes:
        located: Whether the message already names the file and line of the key.
    """

    located: bool = False


class RenamedSettingWarning(FutureWarning):
    """A setting written in its old spelling (``controller.alpha``): read as the new key for
    one release. A FutureWarning, so Python shows it to the user by default; the message names
    the file:line (or the ``--set`` argument), the old key and the new one."""


class RobotModelError(InputError):
    """A robot description (URDF, robot file, model name) cannot be used."""


class UrdfNotFoundError(RobotModelError):
    """The URDF file (or example-robot-data name) does not exist."""


class UrdfParseError(RobotModelError):
    """The URDF does not parse."""


class InvalidInertiaError(RobotModelError):
    """A link has a non-positive mass or a non positive definite inertia tensor. ``joint``
    names the joint that moves it, when known; ``massless_subtree`` says that nothing that
    joint moves has mass (a gripper's finger without inertial data: it could be locked)."""

    def __init__(self, message: str, joint: str = "", massless_subtree: bool = False) -> None:
        super().__init__(message)
        self.joint = joint
        self.massless_subtree = massless_subtree


class NominalModelError(RobotModelError):
    """The nominal model (``robot.nominal``) cannot be used with this robot: its file does not
    load, its structure differs, or its perturbation is invalid."""


class UnknownFrameError(RobotModelError):
    """The requested task frame does not exist in the model."""


class UnknownJointError(RobotModelError):
    """A joint named in the input (e.g. a joint to lock) does not exist in the model."""


class JointLockError(UnknownJointError):
    """A joint to lock cannot be locked as asked: its name is empty, unknown or given twice, or
    its angle is not finite or lies outside the joint's position limits. ``joint`` is the name
    as given."""

    def __init__(self, message: str, joint: str = "") -> None:
        super().__init__(message)
        self.joint = joint


class TaskDimensionError(RobotModelError):
    """The model has fewer actuated degrees of freedom than the task space has axes, or a joint
    that does not move the task point. ``joints`` names the model's joints (after locking), when
    known; ``off_task`` the joints that do not move the task point (a gripper's on another
    branch of the tree), when that is the problem."""

    def __init__(
        self, message: str, joints: tuple[str, ...] = (), off_task: tuple[str, ...] = ()
    ) -> None:
        super().__init__(message)
        self.joints = tuple(joints)
        self.off_task = tuple(off_task)


class UnsupportedJointError(RobotModelError):
    """The model has a joint type the structural regressors do not support. ``joint`` names it
    and ``prismatic`` says whether it is prismatic or helical (it could be locked)."""

    def __init__(self, message: str, joint: str = "", prismatic: bool = False) -> None:
        super().__init__(message)
        self.joint = joint
        self.prismatic = prismatic


class ConfigError(InputError):
    """An experiment or robot YAML file is invalid (names the file, key and line).

    Attributes:
        problems: Every problem found, one message each (the message shows the first ones).
    """

    problems: list[str]



class RosbagError(InputError):
    """A ROS 2 bag cannot be used as a recorded human: the file is not a readable rosbag2
    (sqlite3 or MCAP storage, or a bag folder), the topic is missing or empty, its message type
    is not one of the supported ones, or a transform topic lacks the child frame. The message
    names the bag and lists what it holds (topics with their types, frames) and the valid
    choices."""


class MissingExtraError(InputError, ImportError):
    """An optional dependency is not installed; the message names the package and the extra
    that brings it (``pip install 'safesync[ros]'``). An :class:`InputError` (what was asked
    cannot be done as installed: the commands exit 2) and an ``ImportError``."""


class OutputPathError(InputError):
    """The output folder cannot be used: it names a file, lies under a file, is not writable,
    is held by a live run, or is not empty (without ``--overwrite``)."""


class OutputWriteError(SafesyncError):
    """Writing a file of the run folder failed (disk full, file-size limit, I/O error); the
    message names the file. What was written before it (``summary.json`` first) is kept."""


class RuntimeFault(SafesyncError):
    """A fault detected while running the controller or the simulation."""


class BarrierViolation(RuntimeFault):
    """A synchronization error reached or left its barrier bound |e_i| < k_m,i."""


class MeasurementError(RuntimeFault, ValueError):
    """A measurement given to the controller has a wrong type, shape or dtype, a non-finite
    value, a time that does not increase, or a human sample stamped after it. The message
    names the field; the controller state is unchanged. A :class:`RuntimeFault`, so a
    supervisor that catches controller faults stops safely on it."""


class SweepError(SafesyncError):
    """A sweep cannot go on (e.g. its Dask cluster is unreachable)."""


class SweepInterrupted(SweepError):
    """A sweep stopped by a signal; every finished run kept its row, and the same sweep
    started again on the same folder makes only the missing ones.

    Attributes:
        finished: Runs with a row.
        missing: Runs without one.
        signal_number: The signal (SIGINT for a plain KeyboardInterrupt).
    """

    def __init__(self, finished: int, missing: int, signal_number: int) -> None:
        import signal

        self.finished = finished
        self.missing = missing
        self.signal_number = signal_number
        try:
            name = signal.Signals(signal_number).name
        except ValueError:
            name = f"signal {signal_number}"
        super().__init__(
            f"sweep interrupted by {name}: {finished} runs finished, {missing} missing; run "
            "the same command again to make only the missing ones"
        )

    @property
    def exit_status(self) -> int:
        """128 + the signal number (130 SIGINT, 143 SIGTERM, 129 SIGHUP)."""
        return 128 + self.signal_number


class WorkerLost(SweepError):
    """A worker process died (killed, or crashed) while making a run, too many times."""
