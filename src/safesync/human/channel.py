"""A simulated sensor and network channel between the human and the controller.

In a real set-up the human hand is estimated by cameras and sent over a network: the
measurements arrive late, late by varying amounts, out of order, twice, sometimes not at all and
sometimes corrupted. :class:`SimulatedChannel` reproduces this from a true
:class:`~safesync.human.trajectory.HumanTrajectory` for simulation and fault injection, as
configured by :class:`~safesync.settings.ChannelConfig` (the experiment's ``channel`` section).

The model, per sensor sample k (an integer tick):

* stamp t_k = k / sensor_rate_hz (computed as ``k / rate``, never accumulated), k = 0, 1, ...,
  sent at t_k; or, from a recording (``recording=``, a
  :class:`~safesync.human.recorded_stream.RecordedStream`), row k of the file with its own
  stamp and content, sent at the running maximum s_k of the stamps (``sensor_rate_hz`` is then
  unused, and the samples end with the file);
* loss: none, Bernoulli (each sample lost with ``loss_probability``) or Gilbert-Elliott (a
  two-state Markov chain good/bad, starting good; sample k is lost with ``ge_loss_good`` or
  ``ge_loss_bad`` depending on the state at k, then the state moves with ``ge_p_good_to_bad`` /
  ``ge_p_bad_to_good``; with ``ge_loss_good = 0`` and ``ge_loss_bad = 1`` the loss bursts are
  geometric with mean length 1 / ``ge_p_bad_to_good``);
* content: position p_h(t_k) (or the recorded row's) plus Gaussian noise N(0, noise_std_m^2)
  per component (velocity and acceleration, when ``include_derivatives``, are the
  trajectory's exact values, or the recorded row's, without noise); with
  ``corrupt_probability`` one component of the position (chosen uniformly) is replaced by NaN,
  +inf or -inf (equally likely);
* arrival time: (t_k + delay_s) + jitter ((s_k + delay_s) + jitter for a recording), with
  jitter 0 (``"none"``), uniform in [jitter_low_s, jitter_high_s] or
  jitter_shift_s + Gamma(jitter_shape, jitter_scale_s);
* reordering: with ``reorder_probability`` the message gets ``reorder_extra_delay_s`` more, so
  the messages sent during that time overtake it (the counter counts messages delayed so,
  whether or not one actually overtook them);
* duplication: with ``duplicate_probability`` a second copy of the same message (same content)
  is sent, with its own jitter draw and no reorder extra delay;
* outage: a message whose arrival time lies in [outage_start_s, outage_end_s) is dropped.

Randomness: one generator ``np.random.default_rng(seed)`` spawns one child stream per concern
(loss, jitter, duplication, reordering, noise, corruption); each stream is drawn in blocks of
:data:`BLOCK_SAMPLES` samples in sample order, the same numbers whether the sample is used or
not. The deliveries are hence a function of (trajectory, settings, seed) only, bit for bit,
independent of how the time axis is cut into windows; and changing one fault model (say, the
loss probability) leaves the draws of the others unchanged (common random numbers).

Cost: a sample is generated (one trajectory evaluation, one heap push) only once it can arrive by
the window being asked for, so the pending buffer holds the messages in flight (about
sensor_rate_hz times the spread of the delay) and ``deliveries`` is O(1) amortized per message
(O(log pending) for the heap).
"""

from __future__ import annotations

import heapq
import math
from typing import NamedTuple

import numpy as np

from safesync.exceptions import InputError
from safesync.human.messages import HumanMessage
from safesync.human.recorded_stream import RecordedStream
from safesync.human.trajectory import HumanTrajectory, checked_time, stamp_tolerance
from safesync.settings.supervision_sections import (
    ChannelConfig,
)

BLOCK_SAMPLES = 256
"""Samples per block of random draws (part of the reproducibility contract: do not change)."""

_CORRUPT_VALUES = (math.nan, math.inf, -math.inf)


class Delivery(NamedTuple):
    """A delivered message with its arrival time.

    Attributes:
        arrival_s: Arrival time [s] (stamp + delay + jitter, + the reorder extra delay).
        message: The message.
    """

    arrival_s: float
    message: HumanMessage


class SimulatedChannel:
    """Sensor samples of a trajectory delivered through a lossy, jittery network.

    Call :meth:`deliveries` once per control tick with consecutive windows
    (t_prev, t]; each message is delivered at most once, in the first window containing its
    arrival time. Counters are cumulative over the samples generated so far (a sample is
    generated once it can arrive by the latest window end asked for).
    """

    def __init__(
        self,
        trajectory: HumanTrajectory,
        settings: ChannelConfig,
        seed: int,
        *,
        recording: RecordedStream | None = None,
    ) -> None:
        """Creates the channel; no sample is generated yet.

        Args:
            trajectory: The true human trajectory p_h(t).
            settings: The channel model: the ``channel`` section of an experiment (built by
                hand, it checks itself by the YAML's rules) with ``delay_s`` and, without a
                ``recording``, ``sensor_rate_hz`` given (the experiment fills them from
                ``delay.T`` and the sample rate: ``safesync.assembly.assembly.channel_settings``).
            seed: Seed (an integer >= 0) of ``np.random.default_rng``.
            recording: The raw rows of a recording as the sensor samples (its stamps, faults
                and end; ``settings.sensor_rate_hz`` unused), or None: the trajectory sampled
                at ``settings.sensor_rate_hz``.

        Raises:
            InputError: On a wrong type, a negative seed, or a recording whose dimension
                differs from the trajectory's.
        """
        if not isinstance(trajectory, HumanTrajectory):
            raise InputError(f"trajectory must be a HumanTrajectory, got {trajectory!r}")
        if not isinstance(settings, ChannelConfig):
            raise InputError(f"settings must be a ChannelConfig, got {settings!r}")
        if settings.delay_s is None:
            raise InputError("channel.delay_s: the channel's delay [s] must be given, got None")
        if settings.sensor_rate_hz is None and recording is None:
            raise InputError(
                "channel.sensor_rate_hz: the sensor rate [Hz] must be given (without a "
                "recording the trajectory is sampled at it), got None"
            )
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise InputError(f"seed must be an integer >= 0, got {seed!r}")
        if recording is not None:
            if not isinstance(recording, RecordedStream):
                raise InputError(f"recording must be a RecordedStream, got {recording!r}")
            if recording.dimension != trajectory.dimension:
                raise InputError(
                    f"recording {recording.source!r} is {recording.dimension}-D, the trajectory "
                    f"{trajectory.dimension}-D"
                )
        self._recording = recording
        self._trajectory = trajectory
        self._settings = settings
        self._seed = int(seed)
        self._dimension = trajectory.dimension
        (
            self._loss_rng,
            self._jitter_rng,
            self._duplicate_rng,
            self._reorder_rng,
            self._noise_rng,
            self._corrupt_rng,
        ) = np.random.default_rng(self._seed).spawn(6)
        # The sensor rate [Hz] (unused with a recording: its stamps are the send times).
        self._rate = math.nan if settings.sensor_rate_hz is None else settings.sensor_rate_hz
        self._delay_s = settings.delay_s
        self._min_extra = settings.min_extra_delay_s
        self._next_tick = 0
        self._next_send = self._send_time(0)
        self._block_index = BLOCK_SAMPLES  # forces a block draw on the first sample
        self._bad_state = False
        self._pending: list[tuple[float, float, int, HumanMessage]] = []
        self._sequence = 0
        self._last_to = -math.inf
        self._sent = 0
        self._lost = 0
        self._duplicated = 0
        self._reordered = 0
        self._corrupted = 0
        self._delivered = 0
        self._missed = 0
        self._outage_dropped = 0

    # ------------------------------------------------------------------ properties

    @property
    def trajectory(self) -> HumanTrajectory:
        """The true human trajectory."""
        return self._trajectory

    @property
    def settings(self) -> ChannelConfig:
        """The channel model."""
        return self._settings

    @property
    def recording(self) -> RecordedStream | None:
        """The recording whose rows are the sensor samples, or None (sampled)."""
        return self._recording

    @property
    def source(self) -> str:
        """``"recorded"`` or ``"sampled"`` (:data:`CHANNEL_SOURCES`)."""
        return "sampled" if self._recording is None else "recorded"

    @property
    def seed(self) -> int:
        """The seed of the random streams."""
        return self._seed

    @property
    def sent(self) -> int:
        """Sensor samples generated so far (lost ones included; duplicates not)."""
        return self._sent

    @property
    def lost(self) -> int:
        """Samples dropped by the loss model."""
        return self._lost

    @property
    def duplicated(self) -> int:
        """Samples sent twice (extra copies)."""
        return self._duplicated

    @property
    def reordered(self) -> int:
        """Messages held back by ``reorder_extra_delay_s``."""
        return self._reordered

    @property
    def corrupted(self) -> int:
        """Samples whose position got a NaN or inf component."""
        return self._corrupted

    @property
    def delivered(self) -> int:
        """Messages returned by :meth:`deliveries` so far (duplicates included)."""
        return self._delivered

    @property
    def missed(self) -> int:
        """Messages never delivered because they arrived at or before a window's start."""
        return self._missed

    @property
    def outage_dropped(self) -> int:
        """Messages dropped because they arrived during the outage."""
        return self._outage_dropped

    @property
    def pending(self) -> int:
        """Messages in flight (generated, not yet delivered or dropped)."""
        return len(self._pending)

    # ------------------------------------------------------------------ generation

    def _draw_block(self) -> None:
        size = BLOCK_SAMPLES
        settings = self._settings
        self._loss_draws = self._loss_rng.random(size).tolist()
        self._transition_draws = self._loss_rng.random(size).tolist()
        if settings.jitter == "uniform":
            spread = settings.jitter_high_s - settings.jitter_low_s
            jitter = settings.jitter_low_s + spread * self._jitter_rng.random(2 * size)
            self._jitter_draws = jitter.tolist()
        elif settings.jitter == "gamma":
            gamma = self._jitter_rng.standard_gamma(settings.jitter_shape, 2 * size)
            self._jitter_draws = (
                settings.jitter_shift_s + settings.jitter_scale_s * gamma
            ).tolist()
        else:
            self._jitter_draws = [0.0] * (2 * size)
        self._duplicate_draws = self._duplicate_rng.random(size).tolist()
        self._reorder_draws = self._reorder_rng.random(size).tolist()
        noise = self._noise_rng.standard_normal((size, self._dimension))
        noise *= settings.noise_std_m
        self._noise_draws = noise
        self._corrupt_draws = self._corrupt_rng.random((size, 3)).tolist()
        self._block_index = 0

    def _is_lost(self, index: int) -> bool:
        settings = self._settings
        if settings.loss == "bernoulli":
            return self._loss_draws[index] < settings.loss_probability
        if settings.loss == "gilbert_elliott":
            bad = self._bad_state
            lost = self._loss_draws[index] < (
                settings.ge_loss_bad if bad else settings.ge_loss_good
            )
            if bad:
                self._bad_state = not self._transition_draws[index] < settings.ge_p_bad_to_good
            else:
                self._bad_state = self._transition_draws[index] < settings.ge_p_good_to_bad
            return lost
        return False

    def _send_time(self, tick: int) -> float:
        """When sensor sample ``tick`` is sent [s] (inf after the end of a recording)."""
        recording = self._recording
        if recording is None:
            return tick / self._rate
        return float(recording.send_times[tick]) if tick < recording.rows else math.inf

    def _push(self, arrival: float, tick: int, message: HumanMessage) -> None:
        # Arrival ties go by sample index (the stamp order of a sampled channel, the file
        # order of a recording), then by send order (a duplicate after its original).
        heapq.heappush(self._pending, (arrival, tick, self._sequence, message))
        self._sequence += 1

    def _sensor_sample(
        self, tick: int
    ) -> tuple[float, np.ndarray, np.ndarray | None, np.ndarray | None, bool]:
        """(stamp, position copy, velocity, acceleration, malformed) of sensor sample ``tick``."""
        recording = self._recording
        if recording is None:
            stamp = tick / self._rate
            sample = self._trajectory.sample(stamp)
            return stamp, sample.position, sample.velocity, sample.acceleration, False
        row = recording.row(tick)
        return row.stamp_s, row.position.copy(), row.velocity, row.acceleration, row.malformed

    def _emit_next(self) -> None:
        """Generates sensor sample ``self._next_tick`` and queues its message(s)."""
        if self._block_index == BLOCK_SAMPLES:
            self._draw_block()
        index = self._block_index
        self._block_index += 1
        tick = self._next_tick
        send = self._next_send
        self._next_tick = tick + 1
        self._next_send = self._send_time(tick + 1)
        self._sent += 1
        if self._is_lost(index):
            self._lost += 1
            return
        settings = self._settings
        stamp, position, velocity, acceleration, malformed = self._sensor_sample(tick)
        if not malformed:  # a malformed row stays as it is: the gate rejects it
            if settings.noise_std_m > 0.0:
                position = position + self._noise_draws[index]
            corrupt_draw, kind_draw, component_draw = self._corrupt_draws[index]
            if corrupt_draw < settings.corrupt_probability:
                component = min(int(component_draw * self._dimension), self._dimension - 1)
                position[component] = _CORRUPT_VALUES[min(int(kind_draw * 3.0), 2)]
                self._corrupted += 1
        position.flags.writeable = False
        if settings.include_derivatives:  # what the sample has (a recording may lack them)
            for array in (velocity, acceleration):
                if array is not None:
                    array.flags.writeable = False
            message = HumanMessage(stamp, position, velocity, acceleration)
        else:
            message = HumanMessage(stamp, position)
        nominal = send + self._delay_s
        arrival = nominal + self._jitter_draws[2 * index]
        if self._reorder_draws[index] < settings.reorder_probability:
            arrival += settings.reorder_extra_delay_s
            self._reordered += 1
        self._push(arrival, tick, message)
        if self._duplicate_draws[index] < settings.duplicate_probability:
            self._duplicated += 1
            self._push(nominal + self._jitter_draws[2 * index + 1], tick, message)

    # ------------------------------------------------------------------ delivery

    def deliveries(self, t_from: float, t_to: float) -> list[HumanMessage]:
        """The messages arriving in the window (t_from, t_to], in arrival order.

        Arrival ties are broken by sample index (stamp order; file order for a recording),
        then by send order (a duplicate after its original).
        A time within the stamp tolerance (1e-12 relative, see
        :func:`safesync.human.trajectory.stamp_tolerance`) of a window end counts as that end,
        so a message due exactly at a control tick is not lost to a rounding of the sum
        stamp + delay. Messages in flight that arrived at or before ``t_from`` (a window that
        skipped time) are dropped and counted in :attr:`missed`; messages arriving during the
        outage are dropped and counted in :attr:`outage_dropped`.

        The returned messages hold read-only arrays (a duplicate shares its original's arrays).

        Args:
            t_from: Window start [s] (exclusive), normally the previous call's ``t_to``;
                ``-inf`` for the first window (with zero delay, sample 0 arrives at t = 0,
                which the window (0, t_to] excludes).
            t_to: Window end [s] (inclusive), >= ``t_from`` and >= the previous call's
                ``t_to``.

        Returns:
            The delivered messages (possibly none).

        Raises:
            InputError: On a non-finite time, ``t_to < t_from``, or ``t_to`` before the previous
                call's ``t_to`` (time going backwards).
        """
        return self._collect(t_from, t_to, timed=False)

    def timed_deliveries(self, t_from: float, t_to: float) -> list[Delivery]:
        """:meth:`deliveries` with each message's arrival time (for logs and tests).

        Args:
            t_from: Window start [s] (exclusive).
            t_to: Window end [s] (inclusive).

        Returns:
            The delivered messages with their arrival times, in arrival order.

        Raises:
            InputError: As :meth:`deliveries`.
        """
        return self._collect(t_from, t_to, timed=True)

    def _collect(self, t_from: float, t_to: float, timed: bool) -> list:
        start = -math.inf if t_from == -math.inf else checked_time(t_from, "t_from")
        end = checked_time(t_to, "t_to")
        if end < start:
            raise InputError(f"t_to = {t_to!r} s must be >= t_from = {t_from!r} s")
        if end < self._last_to:
            raise InputError(
                f"t_to = {t_to!r} s is before the previous window end {self._last_to!r} s: "
                "windows must advance in time"
            )
        self._last_to = end
        horizon = end + stamp_tolerance(end)
        floor = start if start == -math.inf else start + stamp_tolerance(start)
        min_latency = self._delay_s
        min_extra = self._min_extra
        # Same association as the arrival (s_k + delay) + jitter, and jitter >= min_extra, so
        # no sample left ungenerated can arrive by the horizon (send times never decrease).
        while (self._next_send + min_latency) + min_extra <= horizon:
            self._emit_next()
        pending = self._pending
        delivered: list = []
        settings = self._settings
        outage_start, outage_end = settings.outage_start_s, settings.outage_end_s  # or neither
        if outage_start is None or outage_end is None:  # no outage: an empty window
            outage_start = outage_end = -math.inf
        while pending and pending[0][0] <= horizon:
            arrival, _, _, message = heapq.heappop(pending)
            if outage_start <= arrival < outage_end:

                self._outage_dropped += 1
            elif arrival <= floor:
                self._missed += 1
            else:
                delivered.append(Delivery(arrival, message) if timed else message)
        self._delivered += len(delivered)
        return delivered

    def __repr__(self) -> str:
        return (
            f"SimulatedChannel(trajectory={self._trajectory!r}, settings={self._settings!r}, "
            f"seed={self._seed})"
        )
