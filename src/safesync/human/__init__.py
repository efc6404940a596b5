"""The human side: hand trajectories p_h(t) (analytic or recorded) and the delay line p_h(t - T)."""

from safesync.human.analytic import LissajousTrajectory, circle, ellipse, paper_circle
from safesync.human.delay_line import BEFORE_FIRST_SAMPLE_POLICIES, DelayedSource, DelayLine
from safesync.human.recorded import (
    DEFAULT_SMOOTHING_LAM,
    BagTopic,
    RecordedTrajectory,
    smoothing_lam_for_cutoff,
)
from safesync.human.sample_rule import interpolate_between_samples
from safesync.human.trajectory import (
    STAMP_RELATIVE_TOLERANCE,
    HumanSample,
    HumanSamples,
    HumanTrajectory,
    same_stamp,
)

__all__ = [
    "BEFORE_FIRST_SAMPLE_POLICIES",
    "BagTopic",
    "DEFAULT_SMOOTHING_LAM",
    "STAMP_RELATIVE_TOLERANCE",
    "DelayLine",
    "DelayedSource",
    "HumanSample",
    "HumanSamples",
    "HumanTrajectory",
    "LissajousTrajectory",
    "RecordedTrajectory",
    "circle",
    "ellipse",
    "interpolate_between_samples",
    "paper_circle",
    "same_stamp",
    "smoothing_lam_for_cutoff",
]
