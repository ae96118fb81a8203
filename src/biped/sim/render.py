"""Offscreen video of a run: replay recorded ``qpos`` snapshots through ``mujoco.Renderer`` into an MP4.

Rendering needs an OpenGL context without a display: ``MUJOCO_GL=egl`` (set here by default, before MuJoCo is
imported, and exported by the Makefile). Frames are encoded with the ffmpeg that ``imageio-ffmpeg`` ships, into a
temporary file that is renamed into place, so an interrupted render never leaves a broken video behind.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

import imageio_ffmpeg
import mujoco
import numpy as np
from numpy.typing import NDArray

#: The video frame rate the walk runner samples ``qpos`` at, frames/s.
DEFAULT_FPS = 30
DEFAULT_SIZE = (360, 640)  # (height, width) in pixels, multiples of 8; the offscreen buffer is 720 x 1280


class QposRecorder:
    """Collects a ``qpos`` snapshot every ``1/fps`` seconds of simulated time (call :meth:`maybe_record` each step)."""

    def __init__(self, fps: int = DEFAULT_FPS) -> None:
        if fps <= 0:
            raise ValueError(f"fps must be > 0 (got {fps})")
        self.fps = fps
        self._next_t = 0.0
        self.frames: list[NDArray[np.float64]] = []

    def maybe_record(self, time: float, qpos: NDArray[np.float64]) -> None:
        if time + 1e-9 >= self._next_t:
            self.frames.append(np.array(qpos, dtype=float))
            self._next_t += 1.0 / self.fps

    def array(self, nq: int) -> NDArray[np.float64]:
        """Frames as ``[n_frames, nq]`` (empty with the right width if none)."""
        return np.stack(self.frames) if self.frames else np.zeros((0, nq))


def iter_frames(
    model: mujoco.MjModel,
    qpos_frames: NDArray[np.float64],
    camera: str | int = "side",
    size: tuple[int, int] = DEFAULT_SIZE,
) -> Iterator[NDArray[np.uint8]]:
    """Yield an RGB image ``[H, W, 3]`` of the model posed at each row of ``qpos_frames`` (each a fresh copy)."""
    data = mujoco.MjData(model)
    height, width = size
    with mujoco.Renderer(model, height=height, width=width) as renderer:
        for qpos in np.asarray(qpos_frames, dtype=float):
            data.qpos[:] = qpos
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=camera)
            yield renderer.render().copy()


def render_frames(
    model: mujoco.MjModel,
    qpos_frames: NDArray[np.float64],
    camera: str | int = "side",
    size: tuple[int, int] = DEFAULT_SIZE,
) -> list[NDArray[np.uint8]]:
    """RGB images ``[H, W, 3]`` of the model posed at each row of ``qpos_frames``."""
    return list(iter_frames(model, qpos_frames, camera, size))


def render_video(
    model: mujoco.MjModel,
    qpos_frames: NDArray[np.float64],
    path: str | Path,
    fps: int = DEFAULT_FPS,
    camera: str | int = "side",
    size: tuple[int, int] = DEFAULT_SIZE,
    progress: Callable[[int], object] | None = None,
) -> Path:
    """Render ``qpos_frames`` (``[n_frames, model.nq]``, one per video frame) to an H.264 MP4 at ``path``.

    ``progress`` is called with 1 after each frame. Height and width should be multiples of 8.
    """
    frames = np.asarray(qpos_frames, dtype=float)
    if frames.ndim != 2 or frames.shape[1] != model.nq:
        raise ValueError(f"qpos_frames must have shape [n, {model.nq}] (got {frames.shape})")
    if frames.shape[0] == 0:
        raise ValueError("no frames to render")
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    height, width = size
    fd, tmp = tempfile.mkstemp(dir=out.parent, prefix=f".{out.stem}.", suffix=".mp4")
    os.close(fd)
    os.chmod(tmp, 0o644)  # mkstemp makes it private; a video is an ordinary output file
    try:
        writer = imageio_ffmpeg.write_frames(
            tmp, (width, height), fps=fps, codec="libx264", pix_fmt_out="yuv420p", macro_block_size=8
        )
        writer.send(None)  # start the generator
        for image in iter_frames(model, frames, camera, size):
            writer.send(np.ascontiguousarray(image))
            if progress is not None:
                progress(1)
        writer.close()
        os.replace(tmp, out)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return out
