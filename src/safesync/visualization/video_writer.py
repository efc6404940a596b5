"""GIF and MP4 files of a replay: frames rendered once each and streamed to the file.

* ``.gif``: :class:`~safesync.visualization.gif_stream.GifStream` (one palette taken from the
  first frame and the drawing's colours; only the changed rectangle of each frame stored);
* ``.mp4``: raw RGBA frames piped to ffmpeg (libx264, yuv420p), which encodes as they arrive.

Either way memory holds a frame or two, not the film, and the file appears under its name only
when complete (:func:`~safesync.visualization.output_file.replaced_at_end`).
"""

from __future__ import annotations

import subprocess
from collections.abc import Callable
from pathlib import Path

from safesync.exceptions import InputError, OutputWriteError
from safesync.visualization.output_file import replaced_at_end
from safesync.visualization.replay import RunReplay

Progress = Callable[[int, int], None]
"""``progress(frames_done, frames_total)``, called after every frame."""
VIDEO_SUFFIXES = (".gif", ".mp4")


class AnimationWriterError(InputError):
    """The requested video format cannot be written here (e.g. no ffmpeg for MP4)."""


def check_video_request(path: Path, frame_rate: float) -> None:
    """Refuses a video suffix or a frame rate the format cannot play, before any work.

    Raises:
        AnimationWriterError: An unknown suffix.
        InputError: A GIF outside the frame rates a GIF plays (``--fps`` named).
    """
    from safesync.visualization.gif_stream import MAX_GIF_FRAME_RATE, MIN_GIF_FRAME_RATE

    suffix = path.suffix.lower()
    if suffix not in VIDEO_SUFFIXES:
        raise AnimationWriterError(
            f"{path}: unknown video format {suffix!r}; valid: .gif, .mp4 (or use --format html)"
        )
    if suffix == ".gif" and not MIN_GIF_FRAME_RATE <= frame_rate <= MAX_GIF_FRAME_RATE:
        raise InputError(
            f"animate: --fps {frame_rate:g}: a GIF shows each frame a whole number of "
            f"centiseconds, from 2 to 65535, so --fps for a GIF is {MIN_GIF_FRAME_RATE:.4f} .. "
            f"{MAX_GIF_FRAME_RATE:g}; use --format mp4 for more frames per second"
        )


def _ffmpeg_executable() -> str:
    """An ffmpeg binary: the one imageio-ffmpeg ships, else ``ffmpeg`` on PATH."""
    import shutil

    try:
        import imageio_ffmpeg

        return imageio_ffmpeg.get_ffmpeg_exe()
    except (ImportError, RuntimeError):
        found = shutil.which("ffmpeg")
        if found:
            return found
    raise AnimationWriterError(
        "MP4 needs ffmpeg: install safesync[animate] (imageio-ffmpeg ships one) or put ffmpeg on "
        "PATH; --format gif needs nothing more"
    )


def _write_gif(renderer, target: Path, frame_rate: float, progress: Progress | None) -> None:
    from safesync.visualization.figure_animation import drawing_colors
    from safesync.visualization.gif_stream import GifStream, fixed_palette

    total = renderer.replay.frames
    first = renderer.render(0).copy()
    palette = fixed_palette(first, drawing_colors())
    with open(target, "wb") as handle:
        stream = GifStream(handle, palette, renderer.size, frame_rate, total)
        stream.add_frame(first)
        if progress is not None:
            progress(1, total)
        for k in range(1, total):
            stream.add_frame(renderer.render(k))
            if progress is not None:
                progress(k + 1, total)
        stream.close()


def _write_mp4(renderer, target: Path, frame_rate: float, progress: Progress | None) -> None:
    width, height = renderer.size
    command = [
        _ffmpeg_executable(), "-hide_banner", "-loglevel", "error", "-y",
        "-f", "rawvideo", "-pix_fmt", "rgba", "-s", f"{width}x{height}", "-r", f"{frame_rate:g}",
        "-i", "pipe:0", "-c:v", "libx264", "-pix_fmt", "yuv420p", "-f", "mp4", str(target),
    ]  # fmt: skip
    total = renderer.replay.frames
    encoder = subprocess.Popen(command, stdin=subprocess.PIPE, stderr=subprocess.PIPE)
    stdin = encoder.stdin
    if stdin is None:  # stdin=PIPE always gives one; says so to the type checker
        encoder.kill()
        raise OutputWriteError(f"{target}: ffmpeg was started without its input pipe")
    try:
        for k in range(total):
            stdin.write(renderer.render(k).tobytes())
            if progress is not None:
                progress(k + 1, total)
        _, errors = encoder.communicate(timeout=600)  # closes ffmpeg's input, waits for it
    except BaseException:
        encoder.kill()
        encoder.wait()
        raise
    if encoder.returncode != 0:
        raise OSError(f"ffmpeg failed ({encoder.returncode}): {errors.decode(errors='replace')}")


def write_video(replay: RunReplay, path: Path | str, progress: Progress | None = None) -> Path:
    """Writes the replay as a GIF (``.gif``) or an MP4 (``.mp4``, needs ffmpeg).

    Args:
        replay: The frames.
        path: Output file; its suffix selects the format.
        progress: Called after each frame with (frames done, frames in all).

    Returns:
        The file written (complete: written to a temporary name, then renamed).

    Raises:
        AnimationWriterError: An unknown suffix, or MP4 without ffmpeg.
        InputError: A frame rate the format cannot play.
        OutputWriteError: The file could not be written (nothing is left behind).
    """
    from safesync.visualization.figure_animation import FrameRenderer

    path = Path(path)
    check_video_request(path, replay.frame_rate)
    if path.suffix.lower() == ".mp4":
        _ffmpeg_executable()  # refuse before rendering anything
    renderer = FrameRenderer(replay)
    try:
        with replaced_at_end(path) as target:
            if path.suffix.lower() == ".gif":
                _write_gif(renderer, target, replay.frame_rate, progress)
            else:
                _write_mp4(renderer, target, replay.frame_rate, progress)
    finally:
        renderer.close()
    return path


def render_frame(replay: RunReplay, k: int, path: Path | str) -> Path:
    """Draws frame k alone as a PNG (for documents and for looking at one moment)."""
    from PIL import Image

    from safesync.visualization.figure_animation import FrameRenderer

    renderer = FrameRenderer(replay)
    try:
        pixels = renderer.render(k)
        with replaced_at_end(Path(path)) as target:
            Image.fromarray(pixels[..., :3]).save(target, format="PNG")
    finally:
        renderer.close()
    return Path(path)
