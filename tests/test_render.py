"""Videos a person can read: the tracking camera frames the robot large and follows it, pushes are drawn as
arrows while they act, the command and the measured speed are written on the frame; the walking task's evaluation
passes its command and pushes to the video."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import imageio_ffmpeg
import mujoco
import numpy as np
import pytest
from numpy.typing import NDArray

from biped.envs.command_walk import BipedCommandWalkEnv
from biped.envs.perturbations import Push
from biped.envs.walk_config import WalkTaskConfig, evaluation_task
from biped.rl.evaluate import ZeroResidual, run_episode, video_overlay
from biped.robot.config import RobotConfig
from biped.robot.mjcf import build_model
from biped.sim.render import (
    DEFAULT_FPS,
    Overlay,
    TrackingView,
    TrailingSpeed,
    overlay_text,
    render_frames,
    render_video,
)

SIZE = (360, 640)


@pytest.fixture(scope="module")
def model(robot: RobotConfig) -> mujoco.MjModel:
    return build_model(robot, "planar")


def _standing(model: mujoco.MjModel, n: int = 1, x: float = 0.0) -> NDArray[np.float64]:
    frames = np.tile(model.qpos0, (n, 1))
    frames[:, 0] = x  # the planar mount's root x slide
    return frames


def _legs(image: NDArray[np.uint8]) -> NDArray[np.bool_]:
    """The robot's thighs and shanks: orange, where the floor and the sky are blue."""
    rgb = image.astype(int)
    return (rgb[..., 0] - rgb[..., 2] > 40) & (rgb[..., 0] > rgb[..., 1])


def _red(image: NDArray[np.uint8]) -> NDArray[np.bool_]:
    rgb = image.astype(int)
    return (rgb[..., 0] > 150) & (rgb[..., 1] < 90) & (rgb[..., 2] < 90)


def _rows_cols(mask: NDArray[np.bool_]) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    return np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))


def test_tracking_view_frames_the_robot_large_and_follows_it(model: mujoco.MjModel) -> None:
    tracked = render_frames(model, np.concatenate([_standing(model), _standing(model, x=1.5)]), TrackingView(), SIZE)
    (side,) = render_frames(model, _standing(model), "side", SIZE)
    h, w = SIZE
    rows, _ = _rows_cols(_legs(side))
    side_share = (rows.max() - rows.min()) / h
    for image in tracked:
        rows, cols = _rows_cols(_legs(image))
        share = (rows.max() - rows.min()) / h
        assert share > 0.45 and share > 1.3 * side_share  # the legs alone fill about half the frame's height
        assert abs(0.5 * (cols.min() + cols.max()) - w / 2) < 0.1 * w  # in the middle, also 1.5 m on
        assert rows.max() < 0.95 * h  # the feet in the frame


def test_push_arrows_act_while_the_push_does_and_point_its_way(model: mujoco.MjModel) -> None:
    dt = 1.0 / DEFAULT_FPS  # frame i is at i * dt: 20 N over frames 2 and 3, then -10 N over frame 5
    overlay = Overlay(0.3, pushes=(Push(1.5 * dt, 2 * dt, 40 * dt), Push(4.5 * dt, dt, -10 * dt)))
    images = render_frames(model, _standing(model, 7), TrackingView(), SIZE, overlay)
    arrows = [int(_red(im).sum()) for im in images]
    assert [a > 200 for a in arrows] == [False, False, True, True, False, True, False], arrows
    waist_col = 0.5 * SIZE[1]  # the camera looks at the robot, the waist in the middle
    _, forward = _rows_cols(_red(images[2]))
    _, backward = _rows_cols(_red(images[5]))
    assert forward.max() < waist_col < backward.min()  # behind the waist pushing forward, in front pushing back
    assert forward.max() - forward.min() > 1.5 * (backward.max() - backward.min())  # 20 N against 10 N
    assert abs(forward.max() - waist_col) < 0.1 * SIZE[1]  # it ends at the waist


def test_the_frame_shows_command_and_speed(model: mujoco.MjModel) -> None:
    frames = _standing(model, 2)
    plain = render_frames(model, frames, TrackingView(), SIZE)[1]
    slow, fast = (render_frames(model, frames, TrackingView(), SIZE, Overlay(v))[1] for v in (0.1, 0.4))
    corner = (slice(0, SIZE[0] // 4), slice(0, SIZE[1] // 3))
    assert np.abs(slow[corner].astype(int) - plain[corner]).mean() > 10  # a text box in the top-left corner
    assert np.abs(slow[corner].astype(int) - fast[corner]).sum() > 0  # that says which command
    right = (slice(0, SIZE[0] // 4), slice(SIZE[1] // 2, SIZE[1]))
    assert np.array_equal(slow[right], plain[right])  # and nothing else without a title
    titled = render_frames(model, frames, TrackingView(), SIZE, Overlay(0.1, title="walk.zip"))[1]
    assert not np.array_equal(titled[right], plain[right])
    labels, values = overlay_text(Overlay(0.3, (Push(0.0, 0.1, -2.0),)), 0.27, 0.06)
    assert labels.split("\n") == ["command", "speed", "push", "time"]
    assert values.split("\n") == ["0.30 m/s", "0.27 m/s", "backward 20 N", "0.1 s"]
    assert overlay_text(Overlay(), None, 1.0) == ("speed\ntime", "-\n1.0 s")  # no command: the paper's task


def test_trailing_speed_is_the_mean_over_its_window() -> None:
    speed = TrailingSpeed(1.0)
    assert speed.update(0.0, 0.0) is None
    values = [speed.update(0.1 * k, 0.3 * 0.1 * k + 0.01 * np.sin(k)) for k in range(1, 40)]
    assert values[-1] == pytest.approx(0.3, abs=0.03)
    speed.reset()
    speed.update(0.0, 5.0)
    for k in range(1, 30):  # standing for 1 s after walking: the window has forgotten the walk
        speed.update(0.1 * k, 5.0 + (0.5 * 0.1 * k if k < 10 else 0.5))
    assert speed.update(3.0, 5.5) == pytest.approx(0.0)
    with pytest.raises(ValueError, match="window"):
        TrailingSpeed(0.0)


def test_render_video_films_from_the_tracking_view(model: mujoco.MjModel, tmp_path: Path) -> None:
    out = render_video(model, _standing(model, 3, x=2.0), tmp_path / "v.mp4", size=SIZE)
    reader = imageio_ffmpeg.read_frames(str(out))
    meta = next(reader)
    first = np.frombuffer(next(reader), np.uint8).reshape(meta["size"][1], meta["size"][0], 3)
    rows, cols = _rows_cols(_legs(first))
    assert (rows.max() - rows.min()) / SIZE[0] > 0.45 and abs(0.5 * (cols.min() + cols.max()) - SIZE[1] / 2) < 64
    corner = first[: SIZE[0] // 6, : SIZE[1] // 6].astype(int)
    assert corner.std() > 20  # the measured speed's text box


def test_evaluation_video_gets_the_command_and_the_push() -> None:
    task = evaluation_task(WalkTaskConfig.model_validate({"command": {"low": 0.3, "high": 0.3, "levels": 1}}), push=2.0)
    env = BipedCommandWalkEnv(task=task, episode_duration=6.0)
    episode = run_episode(env, ZeroResidual(env.n_actions), seed=3, film=True)
    overlay = video_overlay(env, episode, "spline + PID")
    ((t0, impulse),) = episode.metrics["pushes"]
    assert overlay.command_mps == pytest.approx(0.3) and overlay.title == "spline + PID"
    assert len(overlay.pushes) == 1 and overlay.pushes[0].t0 == t0
    assert overlay.push_force(t0 + 0.05) == pytest.approx(impulse / 0.1)
    k = int(np.ceil(t0 * DEFAULT_FPS))  # the first video frame while the push acts
    # frames k - 3 to k only (rendering is slow without a GPU), the push moved as their times are
    shift = (k - 3) / DEFAULT_FPS
    moved = replace(overlay, pushes=tuple(Push(p.t0 - shift, p.duration, p.force * p.duration) for p in overlay.pushes))
    frames = render_frames(env.sim.render_model, episode.qpos_frames[k - 3 : k + 1], TrackingView(), SIZE, moved)
    assert _red(frames[0]).sum() == 0 and _red(frames[3]).sum() > 200
