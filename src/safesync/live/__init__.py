"""The wall-clock loop (``safesync live``): a robot behind a small interface, the human over UDP.

:mod:`~safesync.live.datagram` is the versioned wire format of a human sample,
:mod:`~safesync.live.datagram_filter` the checks every datagram passes before it may reach the
controller (with one drop counter per reason), :mod:`~safesync.live.receiver` the UDP receiver
thread and its bounded newest-wins queue, :mod:`~safesync.live.robot` the robot interface and its
first implementation (the simulated Pinocchio plant advanced in real time),
:mod:`~safesync.live.wall_clock_loop` the loop that runs the supervised controller against the
clock, and :mod:`~safesync.live.streaming` the sender of ``safesync stream``.
"""
