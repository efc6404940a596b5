"""The streamed GIF of ``safesync animate``: what Pillow's decoder reads back is what was drawn.

The writer (safesync.visualization.gif_stream) keeps one palette for the whole film and stores
only the changed rectangle of each frame, unchanged pixels transparent. Checked by decoding the
file with Pillow (an independent reader): every frame, every pixel, every delay.
"""

from __future__ import annotations

import gc
import io
import tracemalloc

import numpy as np
import pytest
from PIL import Image

from safesync.visualization.gif_stream import (
    MAX_GIF_FRAME_RATE,
    TRANSPARENT_INDEX,
    FixedPalette,
    GifStream,
    fixed_palette,
    frame_delays_cs,
)

COLORS = [(255, 255, 255), (224, 123, 0), (42, 157, 60), (31, 95, 191), (192, 57, 43), (0, 0, 0)]
WIDTH, HEIGHT = 120, 90


def moving_squares(frames: int, seed: int = 0) -> list[np.ndarray]:
    """Frames of a white canvas with squares of the palette colours that move about."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(frames):
        image = np.full((HEIGHT, WIDTH, 4), 255, dtype=np.uint8)
        for color in COLORS[1:]:
            x, y = rng.integers(0, WIDTH - 12), rng.integers(0, HEIGHT - 12)
            image[y : y + 12, x : x + 12, :3] = color
        out.append(image)
    return out


def written(frames: list[np.ndarray], frame_rate: float, palette: FixedPalette) -> bytes:
    handle = io.BytesIO()
    stream = GifStream(handle, palette, (WIDTH, HEIGHT), frame_rate, len(frames))
    for frame in frames:
        stream.add_frame(frame)
    stream.close()
    return handle.getvalue()


def decoded(data: bytes) -> tuple[list[np.ndarray], list[int]]:
    frames, durations = [], []
    with Image.open(io.BytesIO(data)) as gif:
        for k in range(gif.n_frames):
            gif.seek(k)
            frames.append(np.asarray(gif.convert("RGB")))
            durations.append(int(gif.info["duration"]))
    return frames, durations


def test_every_frame_decodes_to_the_pixels_drawn():
    frames = moving_squares(25)
    frames[7] = frames[6].copy()  # an unchanged frame: stored as one transparent pixel
    palette = fixed_palette(frames[0], COLORS)
    images, durations = decoded(written(frames, 20.0, palette))
    assert len(images) == 25
    for k, (image, frame) in enumerate(zip(images, frames, strict=True)):
        np.testing.assert_array_equal(image, frame[..., :3], err_msg=f"frame {k}")
    assert durations == [50] * 25


def test_colours_outside_the_palette_go_to_the_nearest_entry():
    frames = moving_squares(5, seed=1)
    frames[2][10:20, 10:20, :3] = (230, 120, 5)  # near the orange, not in the palette
    palette = fixed_palette(frames[0], COLORS)
    images, _ = decoded(written(frames, 10.0, palette))
    np.testing.assert_array_equal(images[2][15, 15], (224, 123, 0))
    np.testing.assert_array_equal(images[3], frames[3][..., :3])


def test_palette_holds_the_required_colours_and_leaves_the_transparent_index():
    rng = np.random.default_rng(2)
    noise = rng.integers(0, 256, size=(64, 64, 3), dtype=np.uint8)  # far more than 256 colours
    palette = fixed_palette(noise, COLORS)
    assert len(palette.colors) <= TRANSPARENT_INDEX
    table = {tuple(c) for c in palette.colors.tolist()}
    assert set(COLORS) <= table
    for color in COLORS:  # an exact colour maps to itself
        index = palette.indices(np.array([[color]], dtype=np.uint8))[0, 0]
        assert tuple(palette.colors[index]) == color


@pytest.mark.parametrize("frame_rate", [20.0, 30.0, 7.0, 0.5, MAX_GIF_FRAME_RATE])
def test_delays_are_whole_centiseconds_summing_to_the_film_length(frame_rate):
    delays = frame_delays_cs(90, frame_rate)
    assert delays.sum() == round(100 * 90 / frame_rate)
    assert delays.min() >= 2 and delays.max() - delays.min() <= 1


def test_delays_in_the_file_follow_the_frame_rate():
    frames = moving_squares(9)
    _, durations = decoded(written(frames, 30.0, fixed_palette(frames[0], COLORS)))
    assert sorted(set(durations)) == [30, 40] and sum(durations) == 300


def test_a_frame_rate_a_gif_cannot_play_is_refused():
    palette = fixed_palette(moving_squares(1)[0], COLORS)
    with pytest.raises(ValueError, match="a GIF frame rate must be in"):
        GifStream(io.BytesIO(), palette, (WIDTH, HEIGHT), 60.0, 3)
    with pytest.raises(ValueError, match="frame of shape"):
        GifStream(io.BytesIO(), palette, (WIDTH, HEIGHT), 20.0, 3).add_frame(
            np.zeros((10, 10, 4), dtype=np.uint8)
        )


def test_memory_does_not_grow_with_the_number_of_frames():
    """matplotlib's Pillow writer kept every frame (1.5 MB each at 640 x 600); the stream keeps
    one. Peak traced memory for 200 frames is that for 20, to within 64 kB. (Pillow's
    ``GifImagePlugin.getdata`` makes a throwaway class per call, a reference cycle that the
    cyclic collector frees: collected after each frame here so that the peak is memory held.)"""
    template = moving_squares(1)[0]
    palette = fixed_palette(template, COLORS)

    def peak(frames: int) -> int:
        handle = io.BytesIO()
        stream = GifStream(handle, palette, (WIDTH, HEIGHT), 20.0, frames)
        image = template.copy()
        tracemalloc.start()
        for k in range(frames):
            image[:, :, 0] = k % 256  # every pixel changes: the largest patch every frame
            stream.add_frame(image)
            handle.seek(0)
            handle.truncate()  # the file's own bytes are not the writer's memory
            gc.collect()
        _, top = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        return top

    small, large = peak(20), peak(200)
    assert large < small + 64 * 1024, (small, large)
