"""An animated GIF written frame by frame: one fixed palette, only the changed rectangle stored.

matplotlib's Pillow writer keeps every RGBA frame until the end and lets Pillow quantize each
one to its own adaptive palette (about 140 ms a frame at 640 x 600, and 1.5 MB a frame of
memory). Here one palette serves the whole film:

* :func:`fixed_palette` quantizes a representative frame (Pillow's fast octree) to at most
  ``256 - len(extra)`` colours and adds the ``extra`` colours that must be exact (the colours
  of the drawing's artists), then tabulates, for every colour cell of 5 bits per channel
  (``32**3`` cells, each ``8 x 8 x 8`` RGB values), the nearest palette entry in RGB distance;
* :meth:`GifStream.add_frame` compares a frame's pixels with the previous frame's, maps the
  pixels that changed to palette indices with that table (a few vectorised array operations)
  and writes only their bounding rectangle (a GIF frame has an offset and a size; the frame
  below is kept, disposal 1), the unchanged pixels in it transparent, LZW-compressed by
  Pillow's GIF encoder (``GifImagePlugin.getdata``).

Memory is the previous frame's pixels (``4 x H x W`` bytes), a frame's indices and the table
(32 KiB), whatever the number of frames; the file grows as frames arrive.

Timing: a GIF delay is a whole number of centiseconds (1/100 s). Frame k is shown for
``round(100 (k+1) / fps) - round(100 k / fps)`` cs, so the film lasts ``frames / fps`` to
within 1 cs and an fps that does not divide 100 alternates two delays. Browsers show delays
below 2 cs as 10 cs, hence :data:`MAX_GIF_FRAME_RATE`; a delay is at most 65535 cs, hence
:data:`MIN_GIF_FRAME_RATE`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import BinaryIO, NamedTuple

import numpy as np

MAX_GIF_FRAME_RATE = 50.0
"""The highest frame rate a GIF plays as written: 2 cs a frame [frames/s]."""
MIN_GIF_FRAME_RATE = 100.0 / 65535.0
"""The lowest: 65535 cs (655.35 s) a frame, the largest delay a GIF stores [frames/s]."""
CELL_BITS = 5
"""Bits per channel of the colour table's cells."""
TRANSPARENT_INDEX = 255
"""The palette index of "unchanged" pixels in a frame after the first (the GIF's transparent
colour: the pixel below, from the frames before, shows through)."""


class FixedPalette(NamedTuple):
    """A palette and the table from colour cells to its entries.

    Attributes:
        colors: The palette, shape (K, 3), uint8, K <= 255 (index 255 is kept for
            :data:`TRANSPARENT_INDEX`).
        lookup: Palette index of each colour cell ``(r >> 3) << 10 | (g >> 3) << 5 | b >> 3``,
            shape (32768,), uint8.
    """

    colors: np.ndarray
    lookup: np.ndarray

    def indices(self, rgb: np.ndarray) -> np.ndarray:
        """Palette indices (uint8) of pixels, shape (...), from their (..., 3|4) uint8 values."""
        shift = 8 - CELL_BITS
        red = (rgb[..., 0] >> shift).astype(np.uint16)
        green = (rgb[..., 1] >> shift).astype(np.uint16)
        blue = (rgb[..., 2] >> shift).astype(np.uint16)
        cells = (red << (2 * CELL_BITS)) | (green << CELL_BITS) | blue
        return self.lookup[cells]


def _nearest_entries(colors: np.ndarray) -> np.ndarray:
    """For every colour cell, the palette entry nearest its centre (squared RGB distance)."""
    levels = (np.arange(1 << CELL_BITS) << (8 - CELL_BITS)) + (1 << (7 - CELL_BITS))
    red, green, blue = np.meshgrid(levels, levels, levels, indexing="ij")
    centres = np.stack([red.ravel(), green.ravel(), blue.ravel()], axis=1).astype(np.int32)
    palette = colors.astype(np.int32)
    lookup = np.empty(centres.shape[0], dtype=np.uint8)
    for start in range(0, centres.shape[0], 4096):  # 4096 x 256 distances at a time
        block = centres[start : start + 4096]
        distance = ((block[:, None, :] - palette[None, :, :]) ** 2).sum(axis=2)
        lookup[start : start + 4096] = np.argmin(distance, axis=1)
    return lookup


def fixed_palette(sample: np.ndarray, extra: Sequence[tuple[int, int, int]] = ()) -> FixedPalette:
    """A palette for a film whose frames look like ``sample``.

    Args:
        sample: A representative frame, (H, W, 3|4) uint8 (the first frame, all artists drawn).
        extra: Colours that must be in the palette exactly (the artists' colours, the colours
            they take later in the film), at most 64.

    Returns:
        The palette: the sample's colours (fast octree) and ``extra``, duplicates removed, at
        most 255 (the last index stays free for :data:`TRANSPARENT_INDEX`).
    """
    from PIL import Image

    extra_colors = np.array(list(extra), dtype=np.uint8).reshape(-1, 3)
    if extra_colors.shape[0] > 64:
        raise ValueError(f"at most 64 extra colours, got {extra_colors.shape[0]}")
    image = Image.fromarray(np.ascontiguousarray(sample[..., :3]), "RGB")
    budget = TRANSPARENT_INDEX - extra_colors.shape[0]
    quantized = image.quantize(colors=budget, method=Image.Quantize.FASTOCTREE)
    used = len(quantized.getcolors(256) or [])
    palette = quantized.getpalette()
    if palette is None:  # a "P" image from quantize always has one
        raise ValueError("Image.quantize made an image without a palette")
    flat = np.array(palette[: 3 * max(used, 1)], dtype=np.uint8).reshape(-1, 3)
    colors = np.unique(np.concatenate([extra_colors, flat[:budget]], axis=0), axis=0)
    return FixedPalette(colors, _nearest_entries(colors))


def _packed_rgb(rgb: np.ndarray) -> np.ndarray:
    """Each pixel's red, green and blue in one integer (``r << 16 | g << 8 | b``), (H, W)."""
    red = rgb[..., 0].astype(np.uint32)
    return (red << 16) | (rgb[..., 1].astype(np.uint32) << 8) | rgb[..., 2]


def frame_delays_cs(frames: int, frame_rate: float) -> np.ndarray:
    """The delay of each frame [cs]: ``round(100 (k+1)/fps) - round(100 k/fps)``, shape (F,)."""
    ends = np.round(100.0 * np.arange(frames + 1) / frame_rate)
    return np.diff(ends).astype(np.int64)


class GifStream:
    """Writes an animated GIF to an open binary file, one frame at a time.

    Args:
        handle: The file, opened for writing in binary mode.
        palette: The palette of every frame (:func:`fixed_palette`).
        size: (width, height) of every frame [px].
        frame_rate: Frames per second, in [MIN_GIF_FRAME_RATE, MAX_GIF_FRAME_RATE].
        frames: Number of frames that will be written (for the delays).
        loop: Times to repeat; 0 loops for ever.

    Call :meth:`add_frame` ``frames`` times, then :meth:`close` (writes the trailer).
    """

    def __init__(
        self, handle: BinaryIO, palette: FixedPalette, size: tuple[int, int], frame_rate: float,
        frames: int, loop: int = 0,
    ) -> None:  # fmt: skip
        from PIL import GifImagePlugin, Image

        if not MIN_GIF_FRAME_RATE <= frame_rate <= MAX_GIF_FRAME_RATE:
            raise ValueError(f"a GIF frame rate must be in [{MIN_GIF_FRAME_RATE:.6g}, "
                             f"{MAX_GIF_FRAME_RATE:g}], got {frame_rate:g}")  # fmt: skip
        self._image_module = Image
        self._getdata = GifImagePlugin.getdata
        self.handle = handle
        self.palette = palette
        self.size = size
        self.frames_written = 0
        self._delays = frame_delays_cs(frames, frame_rate)
        self._palette_bytes = palette.colors.tobytes() + bytes(3 * (256 - len(palette.colors)))
        self._previous: np.ndarray | None = None
        width, height = size
        blank = Image.new("P", (width, height), 0)
        blank.putpalette(self._palette_bytes)
        header, _ = GifImagePlugin.getheader(blank, None, {"loop": loop, "duration": 10})
        for part in header:
            handle.write(part)

    def _frame_image(self, indices: np.ndarray):
        image = self._image_module.fromarray(np.ascontiguousarray(indices), "P")
        image.putpalette(self._palette_bytes)
        return image

    def add_frame(self, rgb: np.ndarray) -> None:
        """Appends one frame, (height, width, 3|4) uint8 pixels.

        The first frame is stored whole. Each later one stores the bounding rectangle of the
        pixels that differ from the previous frame, those pixels mapped to the palette and the
        others :data:`TRANSPARENT_INDEX` (long runs, which LZW compresses to almost nothing).
        """
        if rgb.shape[:2] != (self.size[1], self.size[0]):
            raise ValueError(f"frame of shape {rgb.shape[:2]}, expected {self.size[::-1]}")
        k = self.frames_written
        delay = int(self._delays[min(k, self._delays.size - 1)])
        packed = _packed_rgb(rgb)
        if self._previous is None:
            offset, patch, options = (0, 0), self.palette.indices(rgb), {}
        else:
            changed = packed != self._previous
            rows, cols = np.flatnonzero(changed.any(axis=1)), np.flatnonzero(changed.any(axis=0))
            if rows.size == 0:  # nothing changed: one transparent pixel carries the delay
                top, bottom, left, right = 0, 1, 0, 1
            else:
                top, bottom, left, right = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
            window = changed[top:bottom, left:right]
            patch = np.full(window.shape, TRANSPARENT_INDEX, dtype=np.uint8)
            patch[window] = self.palette.indices(rgb[top:bottom, left:right][window])
            offset, options = (int(left), int(top)), {"transparency": TRANSPARENT_INDEX}
        image = self._frame_image(patch)
        for part in self._getdata(image, offset, duration=10 * delay, disposal=1, **options):
            self.handle.write(part)
        self._previous = packed
        self.frames_written += 1

    def close(self) -> None:
        """Writes the GIF trailer (the file stays open: its owner closes it)."""
        self.handle.write(b";")
