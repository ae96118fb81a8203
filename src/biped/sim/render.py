"""Offscreen video of a run: replay recorded ``qpos`` snapshots into an MP4 that a person can read.

:func:`render_video` films from a :class:`TrackingView`: a camera beside the robot that follows its centre of mass
at the distance where the robot fills a fair share of the frame. An :class:`Overlay` writes the commanded and the
measured speed on every frame (MuJoCo's own ``mjr_overlay``) and draws each push as an arrow on the waist while it
acts. The live viewer (:mod:`biped.play`) aims its camera and draws its arrows with the same functions.

Rendering needs an OpenGL context without a display: ``MUJOCO_GL=egl`` (set here by default, before MuJoCo is
imported, and exported by the Makefile). Frames are encoded with the ffmpeg that ``imageio-ffmpeg`` ships, into a
temporary file that is renamed into place, so an interrupted render never leaves a broken video behind.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import math
import tempfile
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import imageio_ffmpeg
import mujoco
import numpy as np
from numpy.typing import NDArray

from biped.robot.names import WAIST

#: The video frame rate the walk runner samples ``qpos`` at, frames/s.
DEFAULT_FPS = 30
DEFAULT_SIZE = (360, 640)  # (height, width) in pixels, multiples of 8; the offscreen buffer is 720 x 1280
#: The measured speed on a frame is the CoM's mean speed over this last stretch of time, s (about one gait cycle,
#: so that the speed's swing within a stride averages out).
SPEED_WINDOW_S = 1.3
#: A push's arrow: this long per newton of force, m, within the limits below.
ARROW_M_PER_N = 0.015
ARROW_LENGTH_M = (0.1, 0.4)
ARROW_WIDTH_M = 0.025
ARROW_RGBA = (1.0, 0.15, 0.1, 1.0)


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


class TimedPush(Protocol):
    """A horizontal push on the waist over ``[t0, t0 + duration)``; ``force`` N, + forward
    (:class:`biped.envs.perturbations.Push` is one)."""

    @property
    def t0(self) -> float: ...

    @property
    def duration(self) -> float: ...

    @property
    def force(self) -> float: ...


@dataclass(frozen=True)
class Overlay:
    """What a video shows beside the robot: ``command_mps`` (None: a task without a command) and the measured speed
    written in the top-left corner, ``title`` in the top-right one, and each of ``pushes`` drawn as an arrow on the
    waist while it acts (times in s of the run, the first frame being t = 0)."""

    command_mps: float | None = None
    pushes: Sequence[TimedPush] = ()
    title: str = ""
    speed_window_s: float = SPEED_WINDOW_S

    def push_force(self, t: float) -> float:
        """The pushes' total force on the waist at time ``t``, N."""
        return sum(p.force for p in self.pushes if p.t0 <= t < p.t0 + p.duration)


class TrailingSpeed:
    """The speed a viewer reads: how far the CoM went along x over the last ``window`` s, divided by the time
    (over what there is at first; None before a second sample)."""

    def __init__(self, window: float = SPEED_WINDOW_S) -> None:
        if not window > 0:
            raise ValueError(f"window must be > 0 (got {window})")
        self.window = window
        self._samples: deque[tuple[float, float]] = deque()

    def reset(self) -> None:
        self._samples.clear()

    def update(self, t: float, x: float) -> float | None:
        """Add the CoM x at time ``t`` (s, non-decreasing) and return the speed now, m/s."""
        s = self._samples
        s.append((t, x))
        while len(s) > 2 and s[1][0] <= t - self.window:
            s.popleft()
        (t0, x0), (t1, x1) = s[0], s[-1]
        return (x1 - x0) / (t1 - t0) if t1 > t0 else None


@dataclass(frozen=True)
class TrackingView:
    """A camera on the robot's side (``azimuth_deg`` 90: looking along +y, so forward is to the right) that follows
    the robot's centre of mass, at the distance where the robot's own height fills ``frame_share`` of the frame's
    height, tilted down by ``-elevation_deg``."""

    frame_share: float = 0.55
    elevation_deg: float = -8.0
    azimuth_deg: float = 90.0


class Follower:
    """Aims an ``MjvCamera`` at the robot per :class:`TrackingView`: the robot's height (its geoms' extent) is
    measured on the pose of ``data`` when made; the camera then looks at the CoM, raised by as much as the middle of
    the robot was above it then (on a slope or stairs the view rises with the robot)."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, view: TrackingView | None = None) -> None:
        self.view = TrackingView() if view is None else view
        self.waist = model.body(WAIST).id
        bottom, top = robot_z_extent(model, data)
        self.height = top - bottom
        half_fov = math.radians(float(model.vis.global_.fovy)) / 2.0
        self.distance = self.height / (self.view.frame_share * 2.0 * math.tan(half_fov))
        self.z_offset = 0.5 * (top + bottom) - float(data.subtree_com[self.waist, 2])

    def aim(self, cam: mujoco.MjvCamera, data: mujoco.MjData, framing: bool = True) -> None:
        """Point ``cam`` at the robot in ``data``; ``framing`` also sets its distance and angles (False keeps them:
        the live viewer's user may have turned or zoomed the camera)."""
        com = data.subtree_com[self.waist]
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.lookat[:] = (com[0], com[1], com[2] + self.z_offset)
        if framing:
            cam.distance = self.distance
            cam.azimuth = self.view.azimuth_deg
            cam.elevation = self.view.elevation_deg


def robot_z_extent(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[float, float]:
    """The lowest and highest points of the robot's geoms (every geom not on the world body) in ``data``, m."""
    robot = np.flatnonzero(model.geom_bodyid != 0)
    if robot.size == 0:
        raise ValueError("the model has no robot geoms")
    z = data.geom_xpos[robot, 2]
    half = np.empty(robot.size)
    for k, g in enumerate(robot):
        if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX:  # exact: the box's half-extent along world z
            half[k] = np.abs(data.geom_xmat[g].reshape(3, 3)[2]) @ model.geom_size[g]
        else:
            half[k] = model.geom_rbound[g]
    return float((z - half).min()), float((z + half).max())


def add_push_arrow(scene: mujoco.MjvScene, model: mujoco.MjModel, data: mujoco.MjData, force: float) -> bool:
    """Add an arrow for a horizontal ``force`` (N, + forward) on the waist to ``scene``: pointing along the force
    and ending at the waist's back (forward push) or front, its length growing with the force. False when the scene
    has no room left or the force is 0."""
    if force == 0.0 or scene.ngeom >= scene.maxgeom:
        return False
    waist = model.body(WAIST).id
    sign = 1.0 if force > 0 else -1.0
    length = min(max(ARROW_M_PER_N * abs(force), ARROW_LENGTH_M[0]), ARROW_LENGTH_M[1])
    geoms = np.flatnonzero(model.geom_bodyid == waist)
    centre, half_x = (
        (data.geom_xpos[geoms[0]], float(model.geom_size[geoms[0], 0])) if geoms.size else (data.xpos[waist], 0.05)
    )
    tip = centre - np.array([sign * (half_x + 0.01), 0.0, 0.0])
    tail = tip - np.array([sign * length, 0.0, 0.0])
    geom = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(
        geom, mujoco.mjtGeom.mjGEOM_ARROW, np.zeros(3), np.zeros(3), np.eye(3).ravel(), np.array(ARROW_RGBA, "f4")
    )
    mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_ARROW, ARROW_WIDTH_M, tail, tip)
    geom.size[2] = 2.0 * length  # MuJoCo draws an arrow half as long as the connector's size[2], from its tail
    scene.ngeom += 1
    return True


def overlay_text(overlay: Overlay, speed_mps: float | None, t: float) -> tuple[str, str]:
    """The top-left block of a frame: labels and values (command, measured speed, push, time)."""
    labels, values = [], []
    if overlay.command_mps is not None:
        labels.append("command")
        values.append(f"{overlay.command_mps:.2f} m/s")
    labels.append("speed")
    values.append("-" if speed_mps is None else f"{speed_mps:.2f} m/s")
    force = overlay.push_force(t)
    if force != 0.0:
        labels.append("push")
        values.append(f"{'forward' if force > 0 else 'backward'} {abs(force):.0f} N")
    labels.append("time")
    values.append(f"{t:.1f} s")
    return "\n".join(labels), "\n".join(values)


class OffscreenCanvas:
    """MuJoCo's renderer on an offscreen buffer, with text overlays (``mujoco.Renderer`` draws the scene only)."""

    def __init__(self, model: mujoco.MjModel, height: int, width: int) -> None:
        if width > model.vis.global_.offwidth or height > model.vis.global_.offheight:
            raise ValueError(
                f"frame {width} x {height} exceeds the model's offscreen buffer "
                f"{model.vis.global_.offwidth} x {model.vis.global_.offheight}"
            )
        self.model = model
        self.rect = mujoco.MjrRect(0, 0, width, height)
        self._gl = mujoco.GLContext(width, height)
        self._gl.make_current()
        scale = mujoco.mjtFontScale
        font = (
            scale.mjFONTSCALE_100 if height < 500 else scale.mjFONTSCALE_150 if height < 900 else scale.mjFONTSCALE_200
        )
        self.context: mujoco.MjrContext | None = mujoco.MjrContext(model, font)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self.context)
        self.scene = mujoco.MjvScene(model, maxgeom=10_000)
        self.option = mujoco.MjvOption()
        self._pixels = np.empty((height, width, 3), np.uint8)

    def update(self, data: mujoco.MjData, camera: mujoco.MjvCamera) -> mujoco.MjvScene:
        """Build the scene of ``data`` seen by ``camera`` (add geoms to the returned scene before :meth:`render`)."""
        mujoco.mjv_updateScene(self.model, data, self.option, None, camera, mujoco.mjtCatBit.mjCAT_ALL, self.scene)
        return self.scene

    def render(self, texts: Sequence[tuple[mujoco.mjtGridPos, str, str]] = ()) -> NDArray[np.uint8]:
        """The scene as an RGB image ``[H, W, 3]`` (a fresh array), with ``(corner, labels, values)`` texts."""
        if self.context is None:
            raise RuntimeError("render after close")
        self._gl.make_current()
        mujoco.mjr_render(self.rect, self.scene, self.context)
        for gridpos, left, right in texts:
            mujoco.mjr_overlay(mujoco.mjtFont.mjFONT_NORMAL, gridpos, self.rect, left, right, self.context)
        mujoco.mjr_readPixels(self._pixels, None, self.rect, self.context)
        return np.flipud(self._pixels).copy()

    def close(self) -> None:
        if self.context is not None:
            self._gl.make_current()
            self.context.free()
            self.context = None
            self._gl.free()

    def __enter__(self) -> OffscreenCanvas:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _fixed_camera(model: mujoco.MjModel, camera: str | int) -> mujoco.MjvCamera:
    cam_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera) if isinstance(camera, str) else camera
    if not 0 <= cam_id < model.ncam:
        raise ValueError(f"no camera {camera!r} in the model")
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
    cam.fixedcamid = cam_id
    return cam


def iter_frames(
    model: mujoco.MjModel,
    qpos_frames: NDArray[np.float64],
    camera: str | int | TrackingView = "side",
    size: tuple[int, int] = DEFAULT_SIZE,
    overlay: Overlay | None = None,
    fps: int = DEFAULT_FPS,
) -> Iterator[NDArray[np.uint8]]:
    """Yield an RGB image ``[H, W, 3]`` of the model posed at each row of ``qpos_frames`` (each a fresh copy), seen
    by the model's camera ``camera`` or from a :class:`TrackingView`. With ``overlay``, frame ``i`` (time ``i/fps``)
    carries its texts and push arrows."""
    data = mujoco.MjData(model)
    height, width = size
    speed = TrailingSpeed(overlay.speed_window_s if overlay is not None else SPEED_WINDOW_S)
    cam = _fixed_camera(model, camera) if not isinstance(camera, TrackingView) else mujoco.MjvCamera()
    follower: Follower | None = None
    waist = model.body(WAIST).id
    with OffscreenCanvas(model, height, width) as canvas:
        for i, qpos in enumerate(np.asarray(qpos_frames, dtype=float)):
            data.qpos[:] = qpos
            mujoco.mj_forward(model, data)
            if isinstance(camera, TrackingView):
                if follower is None:
                    follower = Follower(model, data, camera)
                follower.aim(cam, data)
            scene = canvas.update(data, cam)
            texts: list[tuple[mujoco.mjtGridPos, str, str]] = []
            if overlay is not None:
                t = i / fps
                add_push_arrow(scene, model, data, overlay.push_force(t))
                v = speed.update(t, float(data.subtree_com[waist, 0]))
                texts.append((mujoco.mjtGridPos.mjGRID_TOPLEFT, *overlay_text(overlay, v, t)))
                if overlay.title:
                    texts.append((mujoco.mjtGridPos.mjGRID_TOPRIGHT, overlay.title, ""))
            yield canvas.render(texts)


def render_frames(
    model: mujoco.MjModel,
    qpos_frames: NDArray[np.float64],
    camera: str | int | TrackingView = "side",
    size: tuple[int, int] = DEFAULT_SIZE,
    overlay: Overlay | None = None,
) -> list[NDArray[np.uint8]]:
    """RGB images ``[H, W, 3]`` of the model posed at each row of ``qpos_frames`` (see :func:`iter_frames`)."""
    return list(iter_frames(model, qpos_frames, camera, size, overlay))


def render_video(
    model: mujoco.MjModel,
    qpos_frames: NDArray[np.float64],
    path: str | Path,
    fps: int = DEFAULT_FPS,
    camera: str | int | TrackingView | None = None,
    size: tuple[int, int] = DEFAULT_SIZE,
    progress: Callable[[int], object] | None = None,
    overlay: Overlay | None = None,
) -> Path:
    """Render ``qpos_frames`` (``[n_frames, model.nq]``, one per video frame, the first at t = 0) to an H.264 MP4
    at ``path``, seen from a :class:`TrackingView` unless ``camera`` names another; ``overlay`` (default: the
    measured speed alone) says what is written and drawn on the frames.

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
    view = TrackingView() if camera is None else camera
    try:
        writer = imageio_ffmpeg.write_frames(
            tmp, (width, height), fps=fps, codec="libx264", pix_fmt_out="yuv420p", macro_block_size=8
        )
        writer.send(None)  # start the generator
        for image in iter_frames(model, frames, view, size, Overlay() if overlay is None else overlay, fps):
            writer.send(np.ascontiguousarray(image))
            if progress is not None:
                progress(1)
        writer.close()
        os.replace(tmp, out)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return out
