"""The live walk (:class:`~biped.play.live.LiveWalk`) in MuJoCo's interactive viewer (``launch_passive``).

The viewer's key callback runs on the viewer's own thread: it only queues :class:`~biped.play.live.Action` requests,
which the loop here (the main thread, the only one that touches the simulation) carries out between control steps.
The overlay (``set_texts``) shows the command, the measured speed and the falls; a push acting on the waist is drawn
as an arrow in the viewer's user scene; the camera follows the robot (:class:`~biped.sim.render.Follower`) and can
still be turned and zoomed with the mouse.

The viewer draws through GLFW on a display: ``biped play`` sets ``MUJOCO_GL=glfw`` before MuJoCo is imported, and
:func:`check_display` fails in one line when there is no display to open a window on.
"""

from __future__ import annotations

import os
import queue
import threading
import time
from collections.abc import Callable
from typing import Any

import glfw

from biped.errors import BipedError
from biped.play.live import Action, LiveStatus, LiveWalk, Pacer

#: The keys (GLFW key codes) and what they ask. MuJoCo's viewer keeps its own keys (Tab, [ ], F1..F7, Esc, Ctrl-Q
#: ...); in the passive viewer the arrows and Space are free, and Backspace is its "Reset" too.
KEYS: dict[int, Action] = {
    glfw.KEY_UP: Action.FASTER,
    glfw.KEY_DOWN: Action.SLOWER,
    glfw.KEY_RIGHT: Action.PUSH_FORWARD,
    glfw.KEY_LEFT: Action.PUSH_BACK,
    glfw.KEY_SPACE: Action.PAUSE,
    glfw.KEY_BACKSPACE: Action.RESET,
}
KEY_HELP = (
    "Up / Down\nRight / Left\nSpace\nBackspace\nCtrl-Q",
    "command faster / slower\npush forward / back\npause\nreset\nquit",
)
#: The alternative without a display, named in the error.
NO_DISPLAY_HINT = "`biped eval MODEL --video` films a policy instead"
#: The loop sleeps at most this long between looks at the keys and the window, s.
MAX_SLEEP_S = 0.01
#: How long to wait for the viewer's window to go after closing it, s.
CLOSE_TIMEOUT_S = 5.0


class DisplayError(BipedError):
    """No display to open the viewer's window on."""


def check_display() -> None:
    """Fail with :class:`DisplayError` unless a window with OpenGL can be opened (tried with a hidden one: MuJoCo's
    viewer would otherwise wait for ever on a window its thread could not make)."""
    name = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    if not name:
        raise DisplayError(f"no display for the viewer ($DISPLAY is not set); {NO_DISPLAY_HINT}")
    reporting = glfw.ERROR_REPORTING
    glfw.ERROR_REPORTING = "ignore"  # the failure is reported below, in one line
    try:
        window = None
        if glfw.init():
            glfw.window_hint(glfw.VISIBLE, glfw.FALSE)
            window = glfw.create_window(16, 16, "biped play", None, None)
            glfw.default_window_hints()
        if not window:
            raise DisplayError(f"cannot open an OpenGL window on display {name}; {NO_DISPLAY_HINT}")
        glfw.destroy_window(window)
    finally:
        glfw.terminate()
        glfw.ERROR_REPORTING = reporting


class KeyQueue:
    """The viewer's key callback: known keys become queued actions (safe from the viewer's thread)."""

    def __init__(self) -> None:
        self._queue: queue.SimpleQueue[Action] = queue.SimpleQueue()

    def __call__(self, key: int) -> None:
        action = KEYS.get(key)
        if action is not None:
            self._queue.put(action)

    def drain(self) -> list[Action]:
        """The actions asked for since the last call, in order."""
        out: list[Action] = []
        while not self._queue.empty():
            out.append(self._queue.get())
        return out


class TextPublisher:
    """Hands the overlay's texts to the viewer from a thread of its own: ``set_texts`` waits until the viewer has
    drawn a frame with them (a frame's time; on a software renderer, a tenth of a second), which the stepping loop
    must not. Only the latest texts are sent."""

    def __init__(self, set_texts: Callable[[Any], object]) -> None:
        self._set_texts = set_texts
        self._latest: Any = None
        self._stop = False
        self._ready = threading.Condition()
        self._thread = threading.Thread(target=self._run, name="biped-play-overlay", daemon=True)
        self._thread.start()

    def publish(self, texts: Any) -> None:
        with self._ready:
            self._latest = texts
            self._ready.notify()

    def _run(self) -> None:
        while True:
            with self._ready:
                self._ready.wait_for(lambda: self._latest is not None or self._stop)
                texts, self._latest = self._latest, None
            if texts is not None:
                self._set_texts(texts)
            elif self._stop:
                return

    def close(self, timeout: float = 0.5) -> None:
        """Send what is pending, then stop (waiting at most ``timeout`` s: a closed viewer draws no more frames)."""
        with self._ready:
            self._stop = True
            self._ready.notify()
        self._thread.join(timeout)


def run_viewer(
    live: LiveWalk,
    title: str = "",
    log: Callable[[str], object] = print,
    clock: Callable[[], float] = time.perf_counter,
    sleep: Callable[[float], object] = time.sleep,
    launch: Callable[..., Any] | None = None,
) -> LiveStatus:
    """Show ``live`` in MuJoCo's viewer, stepping it at the wall clock's pace, until the window closes; each event
    (a key's effect, a fall) is passed to ``log``. Returns the last status. ``launch`` stands in for
    ``mujoco.viewer.launch_passive`` (same arguments, a handle with its methods), ``clock`` and ``sleep`` for the
    wall clock."""
    import mujoco

    from biped.robot.names import WAIST
    from biped.sim.render import Follower, add_push_arrow

    if launch is None:
        import mujoco.viewer

        launch = mujoco.viewer.launch_passive
    model, data = live.sim.model, live.sim.data
    waist = model.body(WAIST).id
    keys = KeyQueue()
    before = set(threading.enumerate())
    handle = launch(model, data, key_callback=keys, show_left_ui=False, show_right_ui=False)
    # the viewer's thread: joined after closing, so that the window is gone before Python's exit handlers run
    # (MuJoCo's include glfw.terminate; a render thread still drawing then fails on the destroyed window)
    viewer_threads = [t for t in threading.enumerate() if t not in before]
    overlay = TextPublisher(handle.set_texts)
    follower = Follower(model, data)
    with handle.lock():
        follower.aim(handle.cam, data)
    pacer = Pacer(live.control_dt)
    help_left, help_right = KEY_HELP
    log(
        f"viewer open ({title or 'walking policy'}): "
        + "; ".join(f"{k} {v}" for k, v in zip(help_left.split("\n"), help_right.split("\n"), strict=True))
    )
    log(f"command {live.command:.2f} m/s")
    font, top_left, bottom_left = (
        mujoco.mjtFontScale.mjFONTSCALE_150,
        mujoco.mjtGridPos.mjGRID_TOPLEFT,
        mujoco.mjtGridPos.mjGRID_BOTTOMLEFT,
    )
    try:
        while handle.is_running():
            for action in keys.drain():
                log(live.handle(action))
            for _ in range(pacer.due(clock(), live.paused)):
                event = live.step()
                if event is not None:
                    log(event)
            status = live.status()
            with handle.lock():
                follower.aim(handle.cam, data, framing=False)
                handle.user_scn.ngeom = 0
                add_push_arrow(handle.user_scn, model, data, status.push_force_n)
            left, right = status.text()
            overlay.publish(
                [
                    (font, top_left, f"{title}\n{left}" if title else left, f"\n{right}" if title else right),
                    (font, bottom_left, *KEY_HELP),
                ]
            )
            t = data.time
            handle.sync()
            if data.time != t:  # the viewer's own Reset (Backspace) put MuJoCo's default state into the data
                live.reset()
            if live.push_force:  # sync clears the applied forces (it applies the mouse's perturbation)
                data.xfrc_applied[waist, 0] += live.push_force
            nxt = pacer.next_due()
            wait = MAX_SLEEP_S if nxt is None else min(MAX_SLEEP_S, nxt - clock())
            if wait > 0:
                sleep(wait)
    finally:
        overlay.close()
        handle.close()
        for thread in viewer_threads:
            thread.join(CLOSE_TIMEOUT_S)
    return live.status()
