"""The walking task driven live, without a window: what ``biped play`` runs behind MuJoCo's viewer.

:class:`LiveWalk` steps a :class:`~biped.envs.command_walk.BipedCommandWalkEnv` one control step at a time with a
policy, takes :class:`Action` requests (a faster or slower command, a push forward or back, pause, reset), counts the
falls and measures the speed. :class:`Pacer` says how many control steps are due to keep the simulation on the wall
clock.

The env has a planned reference gait for each of its command levels (``env.speeds``), each planned for a whole
episode from standing start to stop. A new command therefore moves along those levels one at a time: the walk
changes over to the next level's gait at the same phase of the cycle, at the phase where the two gaits' joint
references lie closest (:func:`switch_phases`), and the policy's residual carries on. A walk that is not yet in its
periodic phase (the standing start) takes the command when it gets there; a reset starts at the command directly.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from biped.envs.command_walk import BipedCommandWalkEnv
from biped.envs.perturbations import Push
from biped.envs.walk_config import WalkTaskConfig
from biped.errors import ConfigError
from biped.gait.library import SampledGait
from biped.paths import MODELS_DIR
from biped.robot.config import RobotConfig
from biped.sim.render import TrailingSpeed
from biped.sim.simulator import Simulator

#: The policy ``biped play`` drives by default.
DEFAULT_MODEL = MODELS_DIR / "walk.zip"
#: The model argument that plays the spline + PID walk alone (a zero residual on the walking task).
SPLINE = "spline"
#: Length of a live episode, s: the reference walk is planned for it; at its end the walk starts again.
PLAY_EPISODE_S = 30.0
#: A push from the keys: impulse (N·s) over this duration (s), as the walking task's training pushes last.
PUSH_IMPULSE_NS = 2.0
PUSH_DURATION_S = 0.1
#: How long a fallen robot stays on screen before the walk starts again, s.
FALL_HOLD_S = 1.0
#: Phases sampled per half cycle when looking for where two gaits' references lie closest.
SWITCH_SAMPLES = 40


class Action(enum.Enum):
    """What a key asks of the live walk."""

    FASTER = "faster"
    SLOWER = "slower"
    PUSH_FORWARD = "push forward"
    PUSH_BACK = "push back"
    PAUSE = "pause"
    RESET = "reset"


class Predictor(Protocol):
    """Anything with Stable-Baselines3's ``predict`` (a model, an ONNX actor, :class:`ZeroResidual`)."""

    def predict(self, obs: Any, deterministic: bool = True) -> tuple[Any, Any]: ...


@dataclass(frozen=True)
class Player:
    """What drives the live walk: the policy, the env keywords it was trained with, and its name on screen."""

    policy: Predictor
    env_kwargs: dict[str, Any]
    label: str


def _walking_task(env_kwargs: dict[str, Any], where: Path) -> WalkTaskConfig:
    task = env_kwargs.get("task")
    if not isinstance(task, WalkTaskConfig):
        raise ConfigError(
            f"{where}: not a walking-task policy (biped play drives the speed-commanded walk; this model has no "
            "speed command: try biped eval)"
        )
    return task


def _model_path(model: str | Path | None) -> Path:
    """The file behind ``model`` as :func:`load_player` takes it."""
    if model is None or str(model) == SPLINE:
        return DEFAULT_MODEL
    src = Path(model)
    if not src.exists():
        raise ConfigError(f"{src}: no such run folder or model file (or `{SPLINE}` for the spline walk)")
    from biped.rl.train import best_model_in

    return best_model_in(src) if src.is_dir() else src


def policy_env_kwargs(model: str | Path | None = None) -> dict[str, Any]:
    """The env keywords ``model`` (as :func:`load_player` takes it) was trained with, read without loading its
    network; :class:`ConfigError` unless it is a walking-task policy."""
    path = _model_path(model)
    if path.suffix == ".onnx":
        from biped.deploy.onnx_export import OnnxPolicy

        kwargs = OnnxPolicy(path).env_kwargs
    else:
        from biped.rl.algos import read_model_info

        kwargs = read_model_info(path).env_kwargs
    _walking_task(kwargs, path)
    return kwargs


def load_player(model: str | Path | None = None) -> Player:
    """The policy of ``model``: a walking-task model zip, an exported ``.onnx`` with its sidecar, a run folder (its
    best model), :data:`SPLINE` (the spline + PID walk alone on :data:`DEFAULT_MODEL`'s task), or None
    (:data:`DEFAULT_MODEL`). :class:`ConfigError` for anything else, before any network is loaded."""
    kwargs = policy_env_kwargs(model)
    path = _model_path(model)
    if model is not None and str(model) == SPLINE:
        from biped.rl.evaluate import ZeroResidual

        task = _walking_task(kwargs, path)
        if task.action.mode != "residual":
            raise ConfigError(f"{path}: the spline walk needs a residual policy's task (this one is pure)")
        return Player(ZeroResidual(task.action.size), kwargs, "spline + PID")
    from biped.rl.evaluate import load_actor

    policy, kwargs = load_actor(path)
    return Player(policy, kwargs, path.name)


def check_speed(task: WalkTaskConfig, speed: float) -> float:
    """``speed`` (m/s) if it lies in the task's command range, else :class:`ConfigError`."""
    lo, hi = task.command.low, task.command.high
    if not (math.isfinite(speed) and lo - 1e-9 <= speed <= hi + 1e-9):
        raise ConfigError(f"--speed {speed:g} m/s is outside this policy's command range [{lo:g}, {hi:g}] m/s")
    return float(speed)


def make_play_env(
    env_kwargs: dict[str, Any], robot: RobotConfig | None = None, episode_s: float = PLAY_EPISODE_S
) -> BipedCommandWalkEnv:
    """The walking task as a policy is evaluated in (the nominal robot, exact sensors, no random pushes: its pushes
    come from the keys), with episodes of ``episode_s`` s, on MuJoCo (``robot`` replacing the policy's)."""
    from biped.envs import make_task_env
    from biped.envs.walk_config import evaluation_task

    kwargs = dict(env_kwargs)
    kwargs["task"] = evaluation_task(_walking_task(kwargs, Path("the policy")))
    kwargs["episode_duration"] = float(episode_s)
    kwargs.pop("engine", None)  # the viewer shows MuJoCo's own state
    if robot is not None:
        kwargs["robot"] = robot
    env = make_task_env(kwargs).unwrapped
    assert isinstance(env, BipedCommandWalkEnv)
    return env


# ---------------------------------------------------------------------------------------------- changing gaits
def walking(gait: SampledGait, t: float) -> bool:
    """Whether reference time ``t`` (s) lies in ``gait``'s periodic walk, a whole cycle before its stop."""
    return gait.t_start <= t <= gait.t_stop - gait.period


def matched_time(old: SampledGait, new: SampledGait, t: float) -> float | None:
    """The time of ``new`` nearest ``t`` at the phase ``old`` has at ``t`` (None: outside ``new``'s walk)."""
    phase = old.phase(t)
    start, period = new.params.start_duration, new.period
    t_new = start + (round((t - start) / period - phase) + phase) * period
    return t_new if walking(new, t_new) else None


def _reference_at_phase(gait: SampledGait, phase: float) -> NDArray[np.float64]:
    """``gait``'s joint references at ``phase`` of its first whole cycle in the periodic walk."""
    start, period = gait.params.start_duration, gait.period
    t = start + (math.ceil((gait.t_start - start) / period) + phase) * period
    q: NDArray[np.float64] = gait.q[min(round(t / gait.dt), len(gait.q) - 1)]
    return q


def switch_phases(a: SampledGait, b: SampledGait, samples: int = SWITCH_SAMPLES) -> tuple[float, float]:
    """The two phases, half a cycle apart (one per leg), where gaits ``a`` and ``b`` have the closest joint
    references (the largest joint difference at the phase and half a cycle on, smallest)."""
    phases = np.arange(samples) / (2.0 * samples)
    gaps = [
        max(
            float(np.abs(_reference_at_phase(a, p) - _reference_at_phase(b, p)).max()),
            float(np.abs(_reference_at_phase(a, p + 0.5) - _reference_at_phase(b, p + 0.5)).max()),
        )
        for p in phases
    ]
    best = float(phases[int(np.argmin(gaps))])
    return best, best + 0.5


def crossed(before: float, after: float, phase: float) -> bool:
    """Whether the cycle phase went past ``phase`` on its way from ``before`` to ``after`` (less than a cycle)."""
    step = (after - before) % 1.0
    return 0.0 < (phase - before) % 1.0 <= step


# ---------------------------------------------------------------------------------------------- the loop
class Pacer:
    """How many control steps of ``dt`` s are due at wall time ``now`` (s) to keep the simulation on the wall clock;
    at most ``max_steps`` at once (a machine too slow for real time runs in slow motion instead of jumping)."""

    def __init__(self, dt: float, max_steps: int = 5) -> None:
        if not dt > 0 or max_steps < 1:
            raise ValueError(f"dt must be > 0 and max_steps >= 1 (got {dt}, {max_steps})")
        self.dt, self.max_steps = dt, max_steps
        self._origin: float | None = None
        self._done = 0

    def due(self, now: float, paused: bool = False) -> int:
        """The steps to run now (0 while ``paused``; after a pause the clock starts again from ``now``)."""
        if paused:
            self._origin = None
            return 0
        if self._origin is None:
            self._origin, self._done = now, 0
        n = math.floor((now - self._origin) / self.dt + 1e-9) - self._done
        if n > self.max_steps:  # behind: forget the backlog
            self._origin += (n - self.max_steps) * self.dt
            n = self.max_steps
        self._done += max(n, 0)
        return max(n, 0)

    def next_due(self) -> float | None:
        """The wall time of the next step (None before the first call or while paused)."""
        return None if self._origin is None else self._origin + (self._done + 1) * self.dt


@dataclass(frozen=True)
class LiveStatus:
    """What the viewer shows of the live walk."""

    command_mps: float  # the speed asked for
    reference_mps: float  # the reference gait walked now (it follows the command level by level)
    speed_mps: float | None  # measured: the CoM's mean speed over the last gait cycle
    falls: int
    time_s: float  # simulated time in this episode
    paused: bool
    down: bool  # fallen, waiting for the reset
    push_force_n: float  # the push acting now, N (+ forward)

    def text(self) -> tuple[str, str]:
        """Labels and values for the viewer's overlay."""
        rows = [("command", f"{self.command_mps:.2f} m/s")]
        if abs(self.reference_mps - self.command_mps) > 1e-9:
            rows.append(("gait", f"{self.reference_mps:.2f} m/s, changing"))
        rows.append(("speed", "-" if self.speed_mps is None else f"{self.speed_mps:.2f} m/s"))
        rows.append(("falls", str(self.falls)))
        rows.append(("time", f"{self.time_s:.1f} s"))
        if self.push_force_n:
            rows.append(
                ("push", f"{'forward' if self.push_force_n > 0 else 'backward'} {abs(self.push_force_n):.0f} N")
            )
        if self.down:
            rows.append(("FELL", "starting again"))
        if self.paused:
            rows.append(("PAUSED", "Space resumes"))
        return "\n".join(r[0] for r in rows), "\n".join(r[1] for r in rows)


class LiveWalk:
    """The walking task stepped live by ``policy`` from the command ``speed`` (m/s, default the reference gait's),
    with pushes of ``push_impulse`` N·s from :meth:`handle`. A fall is shown for :data:`FALL_HOLD_S` and counted;
    then, as at the end of an episode, the walk starts again at the command."""

    def __init__(
        self,
        env: BipedCommandWalkEnv,
        policy: Predictor,
        speed: float | None = None,
        push_impulse: float = PUSH_IMPULSE_NS,
        seed: int = 0,
    ) -> None:
        if not isinstance(env.sim, Simulator):
            raise ConfigError(f"biped play shows MuJoCo's simulation (this env runs {env.engine})")
        if not push_impulse > 0:
            raise ConfigError(f"--push must be > 0 N·s (got {push_impulse})")
        expected = getattr(policy, "obs_size", None)  # an ONNX actor: its input size against this env's observation
        given = int(np.prod(env.observation_space.shape or (0,)))
        if expected is not None and expected != given:
            raise ConfigError(f"the policy takes {expected} observation entries, the walking task gives {given}")
        self.env, self.policy, self.sim = env, policy, env.sim
        start = check_speed(env.task, env.gait_base.speed if speed is None else speed)
        near = [v for v in env.speeds if abs(v - start) < 1e-6]
        #: The commands the keys step through: the env's levels, and the starting speed if it is none of them.
        self.levels: tuple[float, ...] = tuple(sorted({*env.speeds, near[0] if near else start}))
        self.target = self.levels.index(near[0] if near else start)  # the command asked for
        self.level = self.target  # the reference gait walked now
        self.push_impulse = float(push_impulse)
        self.seed = seed
        self.falls, self.episodes, self.paused = 0, 0, False
        self.control_dt = env.control_dt
        self._hold_steps = max(1, round(FALL_HOLD_S / self.control_dt))
        self._hold = 0
        self._speed = TrailingSpeed(env.gait_base.period)
        self._speed_mps: float | None = None
        self._switch: dict[tuple[float, float], tuple[float, float]] = {}
        self._obs: Any = None
        self.reset()

    # ------------------------------------------------------------------ state
    @property
    def command(self) -> float:
        """The commanded speed, m/s."""
        return self.levels[self.target]

    @property
    def push_force(self) -> float:
        """The push acting on the waist now, N (+ forward)."""
        return float(self.env.pusher.force)

    def status(self) -> LiveStatus:
        return LiveStatus(
            command_mps=self.command,
            reference_mps=float(self.env.command),
            speed_mps=self._speed_mps,
            falls=self.falls,
            time_s=self.sim.time,
            paused=self.paused,
            down=self._hold > 0,
            push_force_n=self.push_force,
        )

    def reset(self) -> None:
        """Start a walk from standing at the command."""
        self.level = self.target
        self._obs, _ = self.env.reset(seed=self.seed + self.episodes, options={"speed": self.command})
        self._hold = 0
        self._speed.reset()
        self._speed_mps = self._speed.update(self.sim.time, float(self.sim.com_pos()[0]))

    # ------------------------------------------------------------------ actions
    def handle(self, action: Action) -> str:
        """Do what ``action`` asks; a line saying what changed."""
        if action in (Action.FASTER, Action.SLOWER):
            target = min(max(self.target + (1 if action is Action.FASTER else -1), 0), len(self.levels) - 1)
            if target == self.target:
                edge = "top" if action is Action.FASTER else "lowest"
                return f"command stays at {self.command:.2f} m/s (the task's {edge} speed)"
            self.target = target
            return f"command {self.command:.2f} m/s"
        if action in (Action.PUSH_FORWARD, Action.PUSH_BACK):
            if self._hold > 0:
                return "no push: the robot is down"
            sign = 1.0 if action is Action.PUSH_FORWARD else -1.0
            push = Push(self.sim.time, PUSH_DURATION_S, sign * self.push_impulse)
            self.env.pusher.pushes = (*self.env.pusher.pushes, push)  # the env applies it from the next step on
            return f"push {'forward' if sign > 0 else 'back'} {self.push_impulse:g} N·s"
        if action is Action.PAUSE:
            self.paused = not self.paused
            return "paused" if self.paused else "running"
        self.reset()
        return f"reset: walking from standing at {self.command:.2f} m/s"

    # ------------------------------------------------------------------ stepping
    def step(self) -> str | None:
        """One control step (nothing while paused); a line when something happened (a fall, a new walk)."""
        if self.paused:
            return None
        if self._hold > 0:
            self._hold -= 1
            if self._hold == 0:
                self.reset()
                return f"walking again at {self.command:.2f} m/s"
            return None
        env = self.env
        phase_before = env.gait.phase(env.reference_time)
        action, _ = self.policy.predict(self._obs, deterministic=True)
        self._obs, _, terminated, truncated, info = env.step(action)
        self._speed_mps = self._speed.update(self.sim.time, float(self.sim.com_pos()[0]))
        if terminated:
            self.falls += 1
            self._hold = self._hold_steps
            what = "the physics blew up" if info.get("nonfinite") else "fell"
            return f"{what} at {self.sim.time:.1f} s (falls: {self.falls})"
        if truncated:
            self.episodes += 1
            self.reset()
            return f"end of the {self.env.episode_duration:g} s walk: walking again at {self.command:.2f} m/s"
        self._follow_command(phase_before)
        return None

    def _follow_command(self, phase_before: float) -> None:
        """Move the reference gait one level towards the command when the cycle passes the level's change-over."""
        if self.level == self.target:
            return
        env = self.env
        nxt = self.level + (1 if self.target > self.level else -1)
        old, new = env.gait, env.gait_for(self.levels[nxt])
        t = env.reference_time
        if not walking(old, t):
            return
        key = (old.speed, new.speed)
        if key not in self._switch:
            self._switch[key] = switch_phases(old, new)
        phase = old.phase(t)
        if not any(crossed(phase_before, phase, p) for p in self._switch[key]):
            return
        t_new = matched_time(old, new, t)
        if t_new is not None:
            env.follow(new, t_new)
            self.level = nxt
