"""Write rendered frames (``env.render()`` in ``rgb_array`` mode) to an MP4 or a GIF file."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import imageio.v2 as imageio
import imageio_ffmpeg
import numpy as np

from or_env.channels import RATE_HZ
from ttsnet.checks import is_real
from ttsnet.errors import InputError

MIN_FPS, MAX_FPS = 0.1, 1000.0  # frames per second a video file is written at


class VideoWriter:
    """Frames appended one at a time, so a long episode never sits in memory (MP4); a GIF is
    encoded at :meth:`close`. The suffix of ``path`` picks the format: ``.mp4`` (H.264 via
    imageio-ffmpeg) or ``.gif``. Use as a context manager.

    H.264 in yuv420p (what players read) needs an even width and height: an MP4 of odd-sized
    frames gets one more column or row, a copy of the last one (libx264 refused such frames:
    an empty file or a broken pipe from ffmpeg)."""

    def __init__(self, path: str | Path, fps: float = RATE_HZ):
        self.path = Path(path)
        suffix = self.path.suffix.lower()
        if suffix not in (".mp4", ".gif"):
            raise InputError(f"write_video: {str(self.path)!r} must end in .mp4 or .gif")
        if not (is_real(fps) and MIN_FPS <= fps <= MAX_FPS):  # ffmpeg wrote a broken file at 1e-6
            raise InputError(f"write_video: fps must be a number in [{MIN_FPS:g}, {MAX_FPS:g}] "
                             f"frames per second, got {fps!r}")
        if self.path.is_dir():
            raise InputError(f"write_video: {str(self.path)!r} is a directory, not a video file")
        self._gif = suffix == ".gif"
        self.fps, self.count, self._shape = fps, 0, None
        self._frames: list[np.ndarray] = []
        self._writer = None

    def append(self, frame: np.ndarray) -> None:
        """Add one H x W x 3 uint8 frame, of the same shape as the first."""
        f = np.asarray(frame)
        if self._shape is None:
            self._shape = f.shape
        if f.dtype != np.uint8 or f.ndim != 3 or f.shape[2] != 3 or f.shape != self._shape:
            raise InputError(f"write_video: frame {self.count} must be an H x W x 3 uint8 image like "
                             f"frame 0 {self._shape}, got {f.shape} {f.dtype}")
        if self._gif:
            self._frames.append(f)
        else:
            if self._writer is None:
                self.path.parent.mkdir(parents=True, exist_ok=True)
                self._writer = imageio.get_writer(self.path, fps=self.fps, codec="libx264",
                                                  macro_block_size=1, ffmpeg_log_level="error")
            self._writer.append_data(_even(f))
        self.count += 1

    def close(self) -> Path:
        """Finish the file; an empty video is an error. Returns the path."""
        if self._writer is not None:
            self._writer.close()
            self._writer = None
            _check_readable(self.path)
        if self.count == 0:
            raise InputError("write_video: no frames")
        if self._gif:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            imageio.mimsave(self.path, self._frames, duration=1000.0 / self.fps, loop=0)
            self._frames = []
        return self.path

    def __enter__(self) -> "VideoWriter":
        return self

    def __exit__(self, exc_type, *_) -> None:
        if exc_type is None:
            self.close()
        elif self._writer is not None:
            self._writer.close()


def _check_readable(path: Path) -> None:
    """Raise if ffmpeg did not leave a video it can read back at ``path``: imageio-ffmpeg does not
    look at ffmpeg's exit status, so a failed encode (a full disk, an unwritable folder) left a
    broken or no file behind a writer that reported success. Reads the header only (ms)."""
    try:
        frames = imageio_ffmpeg.read_frames(str(path))
        next(frames)
        frames.close()
    except (OSError, RuntimeError, StopIteration) as err:
        last = [line for line in str(err).splitlines() if line.strip()][-1:] or ["no output"]
        raise InputError(f"write_video: ffmpeg did not write a readable video to {str(path)!r} "
                         f"({last[0].strip()})") from None


def _even(frame: np.ndarray) -> np.ndarray:
    """``frame`` padded by edge copies to an even height and width."""
    h, w = frame.shape[:2]
    if h % 2 == 0 and w % 2 == 0:
        return frame
    return np.pad(frame, ((0, h % 2), (0, w % 2), (0, 0)), mode="edge")


def write_video(path: str | Path, frames: Iterable[np.ndarray], fps: float = RATE_HZ) -> Path:
    """Write ``frames`` (each H x W x 3 uint8) to ``path``; ``.mp4`` or ``.gif`` by the suffix.
    Returns the path."""
    with VideoWriter(path, fps) as writer:
        for frame in frames:
            writer.append(frame)
    return writer.path
