"""The timestamped human measurement as it travels from the sensor to the controller.

A camera (or motion-capture) pipeline estimates the human hand state and sends it over a network.
Each :class:`HumanMessage` carries the time the state refers to, stamped on the sender's clock
(in simulation: simulation time), and the measured position; velocity and acceleration are
optional (a pipeline may send positions only, the receiver then estimates the derivatives, see
:class:`safesync.safety.sample_gate.SampleGate`).

A message is plain data from an untrusted source: nothing here is validated. Its arrays may hold
NaN or inf, have the wrong shape, or repeat an earlier stamp; the receiving gate checks them.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class HumanMessage(NamedTuple):
    """One human measurement as received from the network (unvalidated).

    Attributes:
        stamp_s: Time [s] the human state refers to, on the sender's clock (= simulation time
            in simulation); the arrival time is later by the channel delay.
        position: Measured hand position p_h(stamp_s), expected shape (n,) [m].
        velocity: pdot_h(stamp_s), expected shape (n,) [m/s], or ``None`` if not sent.
        acceleration: pddot_h(stamp_s), expected shape (n,) [m/s^2], or ``None`` if not sent.
    """

    stamp_s: float
    position: np.ndarray
    velocity: np.ndarray | None = None
    acceleration: np.ndarray | None = None
