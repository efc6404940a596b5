"""The caption line of an animation frame: the words drawn once, only the two numbers per frame.

The caption reads ``NAME   T = 0.45 s   t =  12.34 s   max |e_pT,i|/k_m,i = 0.53`` (and, on a
faulted run's last frame, a line above naming the fault); a run on another plant than the
default Pinocchio one names it after the run's name, ``NAME (mujoco plant)``. Drawing text is
most of the cost of a blitted frame (each glyph is rasterised by FreeType), so the caption is
four texts: the fixed words (``NAME ... t =`` and ``max ... =``) are static and land in the
background drawn once; the time and the ratio are short animated texts at fixed places: the
time right-aligned at the end of a field as wide as the widest time of the replay, the ratio
after the second words.
Positions are in canvas pixels, measured once with the canvas's renderer.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from safesync.visualization.replay import RunReplay

CAPTION_FONT_SIZE = 8
"""Font size of the caption [pt]."""
CAPTION_MARGIN_PX = 12
"""Distance of the caption from the figure's left and top edges [px]."""
FIELD_GAP_PX = 14
"""Space between a number and the next words [px]."""


def fault_text(replay: RunReplay) -> str:
    """``fault: KIND at t = ... s`` for a faulted run ("" otherwise)."""
    if replay.fault is None:
        return ""
    time_s = replay.fault.get("time_s")
    when = f" at t = {time_s:.2f} s" if isinstance(time_s, (int, float)) else ""
    return f"fault: {replay.fault.get('kind')}{when}"


def run_words(replay: RunReplay) -> str:
    """``NAME   T = 0.45 s   t = ``: the run's name (with its plant engine when it is not the
    default Pinocchio one) and its delay."""
    engine = "" if replay.plant_engine == "pinocchio" else f" ({replay.plant_engine} plant)"
    return f"{replay.name}{engine}   T = {replay.delay_s:g} s   t = "


def largest_ratio(ratio: np.ndarray) -> np.ndarray:
    """max_i |e_pT,i| / k_m,i of every frame, NaN where no axis has a finite ratio, (F,)."""
    finite = np.where(np.isfinite(ratio), ratio, -np.inf)
    largest = finite.max(axis=1)
    return np.where(np.isfinite(largest), largest, np.nan)


class FrameCaption:
    """The caption of every frame of a replay on a figure.

    Args:
        figure: The figure (with a canvas, for measuring text).
        replay: The frames.

    Attributes:
        moving: The texts that change from frame to frame (time, ratio, fault line).
    """

    def __init__(self, figure: Any, replay: RunReplay) -> None:
        from matplotlib.transforms import IdentityTransform

        self.replay = replay
        self._ratio = largest_ratio(replay.bound_ratio())
        renderer = figure.canvas.get_renderer()
        _, height = figure.canvas.get_width_height()
        baseline = height - CAPTION_MARGIN_PX - CAPTION_FONT_SIZE

        def text(x: float, y: float, content: str, **style: Any):
            return figure.text(
                x, y, content, transform=IdentityTransform(), fontsize=CAPTION_FONT_SIZE,
                va="baseline", **style,
            )  # fmt: skip

        head = text(CAPTION_MARGIN_PX, baseline, run_words(replay).rstrip())
        widest = text(0, baseline, self._time_text(float(np.max(np.abs(replay.time_s)))))
        field_end = (
            head.get_window_extent(renderer).x1 + 4 + widest.get_window_extent(renderer).width
        )
        widest.remove()
        self._time = text(field_end, baseline, "", ha="right")
        middle = text(field_end + FIELD_GAP_PX, baseline, "max |e_pT,i|/k_m,i =")
        self._value = text(middle.get_window_extent(renderer).x1 + 4, baseline, "")
        line = 1.5 * CAPTION_FONT_SIZE * figure.dpi / 72.0
        self._fault = text(CAPTION_MARGIN_PX, baseline + line, fault_text(replay), color="black")
        self._fault.set_visible(False)
        self.moving = (self._time, self._value, self._fault)

    @staticmethod
    def _time_text(time_s: float) -> str:
        return f"-{time_s:.2f} s" if time_s >= 0 else f"{time_s:.2f} s"

    def update(self, k: int) -> None:
        """Shows frame k's time and ratio (and the fault on a faulted run's last frame)."""
        self._time.set_text(f"{self.replay.time_s[k]:.2f} s")
        self._value.set_text(f"{self._ratio[k]:.2f}")
        self._fault.set_visible(self.replay.fault is not None and k == self.replay.frames - 1)

    def text_of(self, k: int) -> str:
        """The caption of frame k as one line of plain text (what the frame shows)."""
        self.update(k)
        ratio = f"max |e_pT,i|/k_m,i = {self._value.get_text()}"
        text = f"{run_words(self.replay)}{self._time.get_text()}   {ratio}"
        if self._fault.get_visible():
            text += f"\n{self._fault.get_text()}"
        return text
