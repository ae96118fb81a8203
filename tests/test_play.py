"""``biped play``: the live loop without a window (commands, pushes, pause, reset, falls, pacing), its viewer glue
with a stand-in viewer, the command's one-line errors, and the real viewer in a window on Xvfb (a screenshot shows
the robot, a key press changes the command)."""

from __future__ import annotations

import contextlib
import os
import re
import select
import shutil
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pytest

from biped.envs.command_walk import BipedCommandWalkEnv
from biped.envs.walk_config import WalkTaskConfig
from biped.errors import BipedError, ConfigError
from biped.paths import MODELS_DIR
from biped.play.live import (
    FALL_HOLD_S,
    PUSH_DURATION_S,
    SPLINE,
    Action,
    LiveWalk,
    Pacer,
    crossed,
    load_player,
    make_play_env,
    matched_time,
    switch_phases,
)
from biped.play.viewer import KEYS, KeyQueue, run_viewer
from biped.rl.evaluate import ZeroResidual
from test_cli_rl import assert_one_line_error, run_cli

#: A small walking task: three command levels (0.2, the reference gait's 0.23, 0.3 m/s), 10 s walks.
SMALL_TASK = {"command": {"low": 0.2, "high": 0.3, "levels": 3}}
EPISODE_S = 10.0
REFERENCE_SPEED = 0.23076923076923075


def _task() -> WalkTaskConfig:
    return WalkTaskConfig.model_validate(SMALL_TASK)


@pytest.fixture(scope="module")
def env() -> BipedCommandWalkEnv:
    return make_play_env({"task": _task()}, episode_s=EPISODE_S)


def _live(env: BipedCommandWalkEnv, **kw: Any) -> LiveWalk:
    return LiveWalk(env, ZeroResidual(env.n_actions), **kw)


def _run(live: LiveWalk, steps: int) -> list[str]:
    return [e for e in (live.step() for _ in range(steps)) if e is not None]


# ---------------------------------------------------------------------------------------------- the loop
def test_play_env_is_the_evaluation_task(env: BipedCommandWalkEnv) -> None:
    assert env.speeds == pytest.approx((0.2, REFERENCE_SPEED, 0.3))
    assert env.episode_duration == EPISODE_S
    r = env.task.randomization
    assert r.push.per_episode == 0 and r.mass_scale.low == r.mass_scale.high == 1.0  # pushes come from the keys


def test_command_keys_step_through_the_levels_and_stop_at_the_range(env: BipedCommandWalkEnv) -> None:
    live = _live(env)
    assert live.command == pytest.approx(REFERENCE_SPEED) and live.levels == env.speeds
    assert live.handle(Action.FASTER) == "command 0.30 m/s"
    assert "stays at 0.30 m/s" in live.handle(Action.FASTER)
    for _ in range(3):
        live.handle(Action.SLOWER)
    assert live.command == pytest.approx(0.2)
    assert "lowest" in live.handle(Action.SLOWER)


def test_a_starting_speed_between_levels_is_a_level_of_its_own(env: BipedCommandWalkEnv) -> None:
    live = _live(env, speed=0.25)
    assert live.levels == pytest.approx((0.2, REFERENCE_SPEED, 0.25, 0.3))
    assert live.command == 0.25 and env.command == 0.25
    with pytest.raises(ConfigError, match=r"outside this policy's command range \[0.2, 0.3\]"):
        _live(env, speed=0.45)


def test_a_new_command_changes_the_gait_mid_walk_at_the_same_phase(env: BipedCommandWalkEnv) -> None:
    live = _live(env)
    live.handle(Action.FASTER)  # during the standing start: taken once the periodic walk begins
    _run(live, round(1.0 / env.control_dt))
    assert env.command == pytest.approx(REFERENCE_SPEED), "changed before the periodic walk"
    phases: list[tuple[float, float]] = []
    for _ in range(round(3.0 / env.control_dt)):
        before = env.gait.phase(env.reference_time)
        live.step()
        phases.append((before, env.gait.phase(env.reference_time)))
        if env.command == pytest.approx(0.3):
            break
    assert env.command == pytest.approx(0.3) and env.controller.command == pytest.approx(0.3)
    assert env.gait.speed == pytest.approx(0.3) and env.sim.time > 1.0
    before, after = phases[-1]
    assert 0.0 < (after - before) % 1.0 < 0.05  # the clock went on: the new gait took over at the same phase
    assert live.status().reference_mps == pytest.approx(0.3)
    events = _run(live, round(3.0 / env.control_dt))
    assert live.falls == 0, events
    assert live.status().speed_mps is not None and live.status().speed_mps > 0.26  # type: ignore[operator]


def test_switch_phases_matched_time_and_crossing(env: BipedCommandWalkEnv) -> None:
    slow, ref = env.gait_for(0.2), env.gait_for(REFERENCE_SPEED)
    p0, p1 = switch_phases(slow, ref)
    assert p1 == pytest.approx(p0 + 0.5)

    def gap(p: float) -> float:
        t = slow.params.start_duration + (2 + p) * slow.period
        return float(np.abs(slow.q[round(t / slow.dt)] - ref.q[round(t / ref.dt)]).max())

    assert gap(p0) <= min(gap(p) for p in np.arange(0.0, 1.0, 0.05)) + 1e-3  # the closest the references get
    t = 3.3
    t_new = matched_time(slow, ref, t)
    assert t_new is not None and abs(t_new - t) <= ref.period / 2
    assert ref.phase(t_new) == pytest.approx(slow.phase(t))
    assert matched_time(slow, ref, 0.5) is None  # in the standing start
    assert crossed(0.95, 0.02, 0.0) and crossed(0.1, 0.12, 0.11) and not crossed(0.1, 0.12, 0.13)
    assert not crossed(0.3, 0.3, 0.3)


def test_a_push_from_the_keys_acts_on_the_waist(env: BipedCommandWalkEnv) -> None:
    def com_speed_after(push: Action | None) -> float:
        live = _live(env)
        _run(live, round(2.5 / env.control_dt))
        if push is not None:
            assert live.handle(push) == f"push {'forward' if push is Action.PUSH_FORWARD else 'back'} 2 N·s"
            assert live.push_force == 0.0  # it starts with the next step
            live.step()
            assert live.push_force == pytest.approx((1 if push is Action.PUSH_FORWARD else -1) * 2.0 / PUSH_DURATION_S)
            assert live.status().push_force_n == live.push_force
        _run(live, round(PUSH_DURATION_S / env.control_dt))
        assert live.push_force == 0.0
        return float(env.sim.com_vel()[0])

    none, forward, back = com_speed_after(None), com_speed_after(Action.PUSH_FORWARD), com_speed_after(Action.PUSH_BACK)
    dv = 2.0 / env.sim.total_mass  # the impulse over the robot's mass
    assert forward - none == pytest.approx(dv, rel=0.35)
    assert none - back == pytest.approx(dv, rel=0.35)


def test_a_fall_is_counted_shown_and_followed_by_a_new_walk(env: BipedCommandWalkEnv) -> None:
    live = _live(env, push_impulse=8.0)
    _run(live, round(2.5 / env.control_dt))
    live.handle(Action.PUSH_BACK)
    event = None
    for _ in range(round(3.0 / env.control_dt)):
        event = live.step()
        if event is not None:
            break
    assert event is not None and event.startswith("fell at") and event.endswith("(falls: 1)")
    fallen_at = env.sim.time
    assert live.falls == 1 and live.status().down and "FELL" in live.status().text()[0]
    assert live.handle(Action.PUSH_FORWARD) == "no push: the robot is down"
    hold = round(FALL_HOLD_S / env.control_dt)
    assert _run(live, hold - 1) == [] and env.sim.time == fallen_at  # held still, on screen
    assert _run(live, 1) == [f"walking again at {live.command:.2f} m/s"]
    assert env.sim.time == 0.0 and not live.status().down and live.falls == 1


def test_pause_reset_and_the_end_of_a_walk(env: BipedCommandWalkEnv) -> None:
    live = _live(env)
    _run(live, 10)
    assert live.handle(Action.PAUSE) == "paused" and live.status().paused
    t = env.sim.time
    assert _run(live, 20) == [] and env.sim.time == t
    assert "PAUSED" in live.status().text()[0]
    assert live.handle(Action.PAUSE) == "running"
    live.handle(Action.FASTER)
    assert live.handle(Action.RESET) == "reset: walking from standing at 0.30 m/s"
    assert env.sim.time == 0.0 and env.command == pytest.approx(0.3)  # a reset starts at the command at once
    events = _run(live, round(EPISODE_S / env.control_dt))
    assert events == [f"end of the {EPISODE_S:g} s walk: walking again at 0.30 m/s"]
    assert live.episodes == 1 and live.falls == 0 and env.sim.time == 0.0


def test_status_text_shows_command_speed_and_falls(env: BipedCommandWalkEnv) -> None:
    live = _live(env)
    _run(live, 60)
    labels, values = live.status().text()
    assert labels.split("\n")[:4] == ["command", "speed", "falls", "time"]
    assert values.split("\n")[0] == "0.23 m/s" and re.fullmatch(r"-?\d\.\d\d m/s", values.split("\n")[1])
    live.handle(Action.FASTER)
    labels, values = live.status().text()
    assert "gait" in labels and "0.23 m/s, changing" in values  # the walk follows the new command level by level


def test_pacer_keeps_the_wall_clock_and_drops_a_backlog() -> None:
    pacer = Pacer(0.02, max_steps=3)
    assert pacer.due(10.0) == 0 and pacer.next_due() == pytest.approx(10.02)
    assert pacer.due(10.021) == 1 and pacer.due(10.03) == 0
    assert pacer.due(10.061) == 2
    assert pacer.due(11.0) == 3  # far behind: three steps, not fifty
    assert pacer.due(11.0) == 0 and pacer.due(11.021) == 1
    assert pacer.due(12.0, paused=True) == 0 and pacer.next_due() is None
    assert pacer.due(20.0) == 0 and pacer.due(20.02) == 1  # after a pause the clock starts again


# ---------------------------------------------------------------------------------------------- viewer glue
def test_keys_map_to_actions_and_are_queued() -> None:
    import glfw

    keys = KeyQueue()
    for k in (glfw.KEY_UP, glfw.KEY_A, glfw.KEY_RIGHT, glfw.KEY_SPACE, glfw.KEY_BACKSPACE, glfw.KEY_DOWN):
        keys(k)
    assert keys.drain() == [Action.FASTER, Action.PUSH_FORWARD, Action.PAUSE, Action.RESET, Action.SLOWER]
    assert keys.drain() == []
    assert KEYS[glfw.KEY_LEFT] is Action.PUSH_BACK


class FakeViewer:
    """Stands in for MuJoCo's passive viewer: presses the given keys at the given iterations of the loop, clears
    the applied forces on every sync as the real one does, and resets the data where asked (its Backspace)."""

    def __init__(
        self, model: mujoco.MjModel, data: mujoco.MjData, key_callback: Callable[[int], None], **_: object
    ) -> None:
        self.model, self.data, self.key_callback = model, data, key_callback
        self.cam = mujoco.MjvCamera()
        self.user_scn = mujoco.MjvScene(model, maxgeom=100)
        self.texts: list[Any] = []
        self.syncs, self.closed = 0, False
        self.arrows: list[int] = []

    script: dict[int, int] = {}  # noqa: RUF012  (sync number -> key)
    reset_at: int | None = None
    last_sync = 200

    def is_running(self) -> bool:
        return self.syncs < self.last_sync

    def lock(self) -> contextlib.AbstractContextManager[None]:
        return contextlib.nullcontext()

    def set_texts(self, texts: Any) -> None:
        self.texts = texts

    def sync(self) -> None:
        self.syncs += 1
        self.arrows.append(self.user_scn.ngeom)
        self.data.xfrc_applied[:] = 0.0
        if self.syncs == self.reset_at:
            mujoco.mj_resetData(self.model, self.data)
        if self.syncs in self.script:
            self.key_callback(self.script[self.syncs])

    def close(self) -> None:
        self.closed = True


class FakeClock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now

    def sleep(self, dt: float) -> None:
        self.now += dt


def _glue(
    env: BipedCommandWalkEnv, script: dict[int, int], reset_at: int | None = None, syncs: int = 200
) -> tuple[FakeViewer, list[str], float]:
    """Run the viewer loop on the stand-in viewer for ``syncs`` frames; the viewer, the log and the wall time."""
    made: list[FakeViewer] = []

    class Viewer(FakeViewer):
        pass

    Viewer.script, Viewer.reset_at, Viewer.last_sync = script, reset_at, syncs

    def launch(*args: Any, **kw: Any) -> FakeViewer:
        made.append(Viewer(*args, **kw))
        return made[0]

    clock, log = FakeClock(), list[str]()
    start = clock.now
    run_viewer(_live(env), title="test", log=log.append, clock=clock, sleep=clock.sleep, launch=launch)
    return made[0], log, clock.now - start


def test_viewer_loop_steps_in_real_time_and_takes_the_keys(env: BipedCommandWalkEnv) -> None:
    import glfw

    viewer, log, wall = _glue(env, {20: glfw.KEY_UP, 150: glfw.KEY_RIGHT})
    assert viewer.closed and log[0].startswith("viewer open (test): Up / Down command faster / slower")
    assert "command 0.30 m/s" in log and "push forward 2 N·s" in log
    assert wall > 1.0 and env.sim.time == pytest.approx(wall, abs=1.5 * env.control_dt)  # on the wall clock
    (_, _, left, right), (_, _, keys_left, _) = viewer.texts
    assert left.split("\n")[:3] == ["test", "command", "speed"] and right.split("\n")[1] == "0.30 m/s"
    assert keys_left.startswith("Up / Down")
    assert max(viewer.arrows) == 1 and viewer.arrows[-1] == 0  # the push's arrow, drawn while it acted
    com_x = float(env.sim.com_pos()[0])
    assert viewer.cam.distance > 0 and viewer.cam.lookat[0] == pytest.approx(com_x, abs=0.02)  # following it


def test_viewer_loop_keeps_the_push_through_syncs(env: BipedCommandWalkEnv) -> None:
    """The viewer's sync clears ``xfrc_applied``; the loop puts the push back, so its whole impulse arrives."""
    import glfw

    def speed_after(script: dict[int, int]) -> float:
        _glue(env, script, syncs=262)  # two syncs a step: a push at 2.5 s (walking), the loop ends as it does
        return float(env.sim.com_vel()[0])

    pushed, plain = speed_after({250: glfw.KEY_RIGHT}), speed_after({})
    assert pushed - plain == pytest.approx(2.0 / env.sim.total_mass, rel=0.35)


def test_viewer_reset_of_the_data_restarts_the_walk(env: BipedCommandWalkEnv) -> None:
    viewer, _, wall = _glue(env, {}, reset_at=100)
    assert viewer.syncs == 200
    assert env.sim.time == pytest.approx(wall / 2, abs=2 * env.control_dt)  # a new walk from halfway
    assert env.reference_time == pytest.approx(env.sim.time)  # the reference gait started again with it
    assert float(env.sim.waist_pos()[2]) > 0.5 * env.robot.leg_length  # standing, not MuJoCo's default pose


# ---------------------------------------------------------------------------------------------- the command
def _play(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "biped.cli.main", "play", *args],
        capture_output=True,
        text=True,
        timeout=120,
    )


def _one_line_exit_2(proc: subprocess.CompletedProcess[str]) -> str:
    assert proc.returncode == 2, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, proc.stderr
    return lines[0]


def test_load_player_refuses_what_is_not_a_walking_policy(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="not a walking-task policy"):
        load_player(MODELS_DIR / "ddpg_paper.zip")
    text = tmp_path / "notes.txt"
    text.write_text("not a model\n")
    with pytest.raises(BipedError, match="not a Stable-Baselines3 model zip"):
        load_player(text)
    with pytest.raises(ConfigError, match="no such run folder or model file"):
        load_player(tmp_path / "missing.zip")
    spline = load_player(SPLINE)
    assert isinstance(spline.policy, ZeroResidual) and spline.label == "spline + PID"
    assert isinstance(spline.env_kwargs["task"], WalkTaskConfig)


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["MODELS/ddpg_paper.zip"], "not a walking-task policy"),
        (["NOTES"], "not a Stable-Baselines3 model zip"),
        (["--speed", "0.7"], "outside this policy's command range [0, 0.5] m/s"),
        (["spline", "--push", "-1"], "--push must be in"),
    ],
)
def test_cli_bad_input_one_line_exit_2(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], args: list[str], needle: str
) -> None:
    monkeypatch.setenv("MUJOCO_GL", os.environ.get("MUJOCO_GL", "egl"))  # `biped play` sets it for its window
    notes = tmp_path / "notes.txt"
    notes.write_text("hello\n")
    args = [a.replace("MODELS", str(MODELS_DIR)).replace("NOTES", str(notes)) for a in args]
    code, _, err = run_cli(["play", *args], capsys)
    assert_one_line_error(code, err, needle)


def test_the_play_command_of_the_installed_package_refuses_bad_input() -> None:
    """The same check through ``python -m biped.cli.main``, in a process of its own."""
    assert "--speed must be in [0.0, 1.0]" in _one_line_exit_2(_play("--speed", "2"))


@pytest.mark.parametrize("display", [None, ":4077"])
def test_cli_without_a_display_says_so_and_names_video(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], display: str | None
) -> None:
    monkeypatch.setenv("MUJOCO_GL", os.environ.get("MUJOCO_GL", "egl"))
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    if display is None:
        monkeypatch.delenv("DISPLAY", raising=False)
    else:
        monkeypatch.setenv("DISPLAY", display)
    code, _, err = run_cli(["play", "spline"], capsys)
    assert_one_line_error(code, err, "$DISPLAY is not set" if display is None else f"on display {display}")
    assert "biped eval MODEL --video" in err


# ---------------------------------------------------------------------------------------------- a real window
#: Runs the small task's spline walk in MuJoCo's viewer (the same :func:`run_viewer` as ``biped play``), logging.
WINDOW_DRIVER = f"""
import os, sys
os.environ["MUJOCO_GL"] = "glfw"
from biped.envs.walk_config import WalkTaskConfig
from biped.play.live import LiveWalk, make_play_env
from biped.play.viewer import check_display, run_viewer
from biped.rl.evaluate import ZeroResidual
check_display()
env = make_play_env({{"task": WalkTaskConfig.model_validate({SMALL_TASK!r})}}, episode_s={EPISODE_S})
status = run_viewer(LiveWalk(env, ZeroResidual(env.n_actions)), title="test", log=lambda s: print(s, flush=True))
print(f"closed with command {{status.command_mps:.2f}} at {{status.time_s:.2f}} s", flush=True)
"""
#: A robot's link (thigh, shank) in the viewer: orange, where the floor and sky are blue and the text white.
ORANGE = 40  # R above B by this much (the floor and the sky are bluer than red), and R above G


@pytest.fixture(scope="module")
def xvfb() -> Iterator[str]:
    """A private X display on Xvfb (``make debs`` installs it, with xdotool and ffmpeg)."""
    for tool in ("Xvfb", "xdotool", "ffmpeg"):
        if shutil.which(tool) is None:
            pytest.skip(f"{tool} is not installed (make debs installs it)")
    read, write = os.pipe()
    proc = subprocess.Popen(
        ["Xvfb", "-displayfd", str(write), "-screen", "0", "1280x800x24", "-nolisten", "tcp"],
        pass_fds=(write,),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    os.close(write)
    try:
        ready, _, _ = select.select([read], [], [], 10.0)
        assert ready, "Xvfb did not start"
        number = os.read(read, 64).decode().strip()
        yield f":{number}"
    finally:
        os.close(read)
        proc.terminate()
        proc.wait(timeout=10)


class Lines:
    """The stdout of a process, line by line, waited for with a timeout."""

    def __init__(self, proc: subprocess.Popen[str]) -> None:
        assert proc.stdout is not None
        self.proc, self._buf = proc, ""
        self.seen: list[str] = []

    def wait_for(self, text: str, timeout: float) -> str:
        end = time.monotonic() + timeout
        stdout = self.proc.stdout
        assert stdout is not None
        while time.monotonic() < end:
            for line in self.seen:
                if text in line:
                    return line
            ready, _, _ = select.select([stdout], [], [], 0.1)
            if ready:
                chunk = os.read(stdout.fileno(), 4096).decode()
                if not chunk:
                    break
                self._buf += chunk
                *done, self._buf = self._buf.split("\n")
                self.seen += done
        raise AssertionError(f"no line with {text!r} in {timeout} s; got {self.seen}")


def _x(display: str, *cmd: str) -> str:
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=20, env={**os.environ, "DISPLAY": display})
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


def _screenshot(display: str, tmp_path: Path) -> np.ndarray:
    """The viewer's window as RGB pixels (the screen, grabbed by ffmpeg, cut to the window's geometry)."""
    from PIL import Image

    geo = dict(
        ln.split("=")
        for ln in _x(display, "xdotool", "search", "--name", "MuJoCo", "getwindowgeometry", "--shell").split()
    )
    png = tmp_path / "screen.png"
    _x(display, "ffmpeg", "-loglevel", "error", "-y", "-f", "x11grab", "-video_size", "1280x800", "-i", display,
       "-frames:v", "1", str(png))  # fmt: skip
    x, y, w, h = (int(geo[k]) for k in ("X", "Y", "WIDTH", "HEIGHT"))
    return np.asarray(Image.open(png).convert("RGB"))[y : y + h, x : x + w].astype(int)


def test_viewer_window_shows_the_robot_and_a_key_changes_the_command(xvfb: str, tmp_path: Path) -> None:
    env = {**os.environ, "DISPLAY": xvfb, "MUJOCO_GL": "glfw"}
    proc = subprocess.Popen(
        [sys.executable, "-c", WINDOW_DRIVER], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env
    )
    try:
        lines = Lines(proc)
        lines.wait_for("viewer open (test)", timeout=60)  # the imports and the model, on a loaded machine
        opened = time.monotonic()
        time.sleep(3.5)  # the robot walks off from its start: the camera must follow it
        image = _screenshot(xvfb, tmp_path)
        r, g, b = image[..., 0], image[..., 1], image[..., 2]
        robot = (r - b > ORANGE) & (r > g)
        rows, cols = np.flatnonzero(robot.any(axis=1)), np.flatnonzero(robot.any(axis=0))
        assert robot.sum() > 2000, f"too few robot pixels ({robot.sum()})"
        h, w = robot.shape
        assert (rows.max() - rows.min()) / h > 0.35  # the legs fill a fair part of the window's height
        assert abs(0.5 * (cols.min() + cols.max()) - w / 2) < 0.15 * w  # and the camera keeps them in the middle
        _x(xvfb, "xdotool", "search", "--name", "MuJoCo", "windowfocus", "--sync", "key", "Up")
        lines.wait_for("command 0.30 m/s", timeout=5)
        _x(xvfb, "xdotool", "search", "--name", "MuJoCo", "windowfocus", "--sync", "key", "ctrl+q")
        closed = lines.wait_for("closed with command", timeout=10)
        wall = time.monotonic() - opened
        assert closed.startswith("closed with command 0.30 at ")
        assert float(closed.split()[-2]) > 0.7 * wall  # the walk kept up with the wall clock (one 10 s walk)
        assert proc.wait(timeout=10) == 0, proc.stderr.read() if proc.stderr else ""
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
