"""Animated previews: rendered frames to an animated GIF (Pillow) or, where Debian's ``ffmpeg``
is installed, an MP4 with the audio."""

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


def have_ffmpeg() -> bool:
    """Whether an ``ffmpeg`` program is on the PATH."""
    return shutil.which("ffmpeg") is not None


def write_mp4(frames: Sequence[np.ndarray], path: PathLike, fps: float, audio: Optional[PathLike] = None) -> Path:
    """Write ``frames`` (each ``(H, W, 3) uint8``, even sizes) as an H.264 MP4 at ``fps`` with
    ``audio`` (a WAV) as its sound track, by piping raw frames to ``ffmpeg``; atomically.
    Raises FileNotFoundError without ffmpeg, RuntimeError if it fails."""
    exe = shutil.which("ffmpeg")
    if exe is None:
        raise FileNotFoundError("ffmpeg is not installed")
    stack = np.ascontiguousarray(np.stack([np.asarray(f, np.uint8) for f in frames]))
    h, w = stack.shape[1:3]
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=".dnarig-", suffix=".mp4", dir=path.parent)
    os.close(fd)
    cmd = [exe, "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{w}x{h}",
           "-r", f"{fps:g}", "-i", "-"]
    if audio is not None:
        cmd += ["-i", os.fspath(audio), "-c:a", "aac", "-shortest"]
    cmd += ["-c:v", "libx264", "-pix_fmt", "yuv420p", "-movflags", "+faststart", tmp]
    try:
        done = subprocess.run(cmd, input=stack.tobytes(), capture_output=True)
        if done.returncode != 0:
            raise RuntimeError(f"ffmpeg failed: {done.stderr.decode(errors='replace').strip()[-300:]}")
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path
