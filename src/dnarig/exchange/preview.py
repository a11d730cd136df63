"""Animated previews: rendered frames to an animated GIF (Pillow) or, where an ``ffmpeg`` is
available (Debian's on the PATH, or the one the ``imageio-ffmpeg`` wheel ships: the ``video``
extra), an MP4 with the audio."""

from __future__ import annotations

import io
import os
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import Optional, Sequence, Union

import numpy as np

from dnarig.dna.io import atomic_write

__all__ = ["write_gif", "write_mp4", "have_ffmpeg"]

PathLike = Union[str, os.PathLike]


def write_gif(frames: Sequence[np.ndarray], path: PathLike, fps: float) -> Path:
    """Write ``frames`` (each ``(H, W, 3) uint8``) as a looping animated GIF at ``fps``, atomically."""
    from PIL import Image
    images = [Image.fromarray(np.asarray(f, np.uint8)) for f in frames]
    if not images:
        raise ValueError("no frames to write")
    buf = io.BytesIO()
    images[0].save(buf, format="GIF", save_all=True, append_images=images[1:], loop=0,
                   duration=max(int(round(1000.0 / fps)), 20))
    atomic_write(path, buf.getvalue())
    return Path(path)


def _ffmpeg() -> Optional[str]:
    """The ``ffmpeg`` program on the PATH, else imageio-ffmpeg's, else None."""
    exe = shutil.which("ffmpeg")
    if exe is None:
        try:
            import imageio_ffmpeg
            exe = imageio_ffmpeg.get_ffmpeg_exe()
        except (ImportError, RuntimeError):
            return None
    return exe


def have_ffmpeg() -> bool:
    """Whether an ``ffmpeg`` program is available."""
    return _ffmpeg() is not None


def write_mp4(frames: Sequence[np.ndarray], path: PathLike, fps: float, audio: Optional[PathLike] = None) -> Path:
    """Write ``frames`` (each ``(H, W, 3) uint8``, even sizes) as an H.264 MP4 at ``fps`` with
    ``audio`` (a WAV) as its sound track, by piping raw frames to ``ffmpeg``; atomically.
    Raises FileNotFoundError without ffmpeg, RuntimeError if it fails."""
    exe = _ffmpeg()
    if exe is None:
        raise FileNotFoundError("no ffmpeg: install Debian's ffmpeg or pip install 'dnarig[video]'")
    stack = np.ascontiguousarray(np.stack([np.asarray(f, np.uint8) for f in frames]))
    h, w = stack.shape[1:3]
    path = Path(path)
    with tempfile.TemporaryDirectory(prefix="dnarig-") as work:
        tmp = os.path.join(work, "preview.mp4")
        cmd = [exe, "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{w}x{h}",
               "-r", f"{fps:g}", "-i", "-"]
        if audio is not None:
            cmd += ["-i", os.fspath(audio), "-c:a", "aac", "-shortest"]
        cmd += ["-c:v", "libx264", "-pix_fmt", "yuv420p", "-movflags", "+faststart", tmp]
        done = subprocess.run(cmd, input=stack.tobytes(), capture_output=True)
        if done.returncode != 0:
            raise RuntimeError(f"ffmpeg failed: {done.stderr.decode(errors='replace').strip()[-300:]}")
        atomic_write(path, Path(tmp).read_bytes())
    return path
