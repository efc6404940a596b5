"""``safesync stream``'s source: the human trajectory of an experiment, sent as datagrams.

The trajectory is the config's ``human`` (an analytic path or a recording, repaired as
``human.repair`` says), sampled at ``channel.sensor_rate_hz``, else ``delay.sample_rate``,
else the control rate, unless a rate is given; it is sent for ``simulation.duration`` plus the
lead-in unless a duration is given (:func:`safesync.live.streaming.stream_positions`).
"""

from __future__ import annotations

from collections.abc import Callable

from safesync.assembly.assembly import build_human
from safesync.live.streaming import (
    Impairments,
    StreamReport,
    check_lead_in,
    stream_positions,
)
from safesync.settings import ExperimentConfig


def stream_rate_hz(config: ExperimentConfig) -> float:
    """The rate the experiment's human is sent at by default [Hz]."""
    channel = config.channel
    if channel is not None and channel.sensor_rate_hz is not None:
        return float(channel.sensor_rate_hz)
    if config.delay.sample_rate is not None:
        return float(config.delay.sample_rate)
    return float(config.simulation.control_rate)


def stream_experiment_human(
    config: ExperimentConfig,
    target: tuple[str, int],
    impairments: Impairments,
    rate_hz: float | None = None,
    duration_s: float | None = None,
    lead_in_s: float = 0.0,
    should_stop: Callable[[], bool] = lambda: False,
    bind: tuple[str, int] | None = None,
) -> StreamReport:
    """Streams the experiment's human to ``target`` (see the module docstring).

    Raises:
        InputError: A bad recording, rate, duration or lead-in.
    """
    check_lead_in(lead_in_s)
    human = build_human(config.human)
    rate = stream_rate_hz(config) if rate_hz is None else rate_hz
    duration = config.simulation.duration + lead_in_s if duration_s is None else duration_s

    def position_at(tau: float) -> list[float]:
        return human.sample(tau).position.tolist()

    return stream_positions(
        position_at, target, rate, duration, impairments, lead_in_s, should_stop=should_stop,
        bind=bind,
    )  # fmt: skip
