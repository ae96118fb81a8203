"""Run the robustness grid: one task per (controller, condition), spread over one process per core.

A controller is ``spline`` (the spline + PID walk alone: the walking task's env with a zero residual, which is
``biped walk`` step for step) or a policy zip (the paper's DDPG, a walking-task policy), each in the env it was
trained for, with the cell's terrain, friction and :class:`~biped.envs.perturbations.Perturbation`. Walking-task
policies run at the spline gait's command (0.23 m/s) on the nominal robot (:func:`evaluation_task`).

Episode ``i`` of cell ``c`` (its index in the whole grid) is seeded ``seed + 1000·c + i`` for every controller: all
face the same push times and reset noise, and the same seed gives the same table.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from functools import lru_cache
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import numpy as np

from biped.eval.metrics import G
from biped.robustness.conditions import Condition

SPLINE = "spline"
#: An episode must cover this distance for its cost of transport to count, m.
MIN_DISTANCE_M = 0.5


@dataclass(frozen=True)
class Task:
    controller: str  # "spline", a policy zip's path or a run folder
    condition: Condition
    cell: int  # the condition's index in the grid (seeds the episodes)
    episodes: int
    seed: int
    duration: float


def controller_name(controller: str) -> str:
    """How a controller is named in the tables: ``spline``, a run folder's name, or a policy zip's file name."""
    if controller == SPLINE:
        return SPLINE
    p = Path(controller)
    return p.name if p.is_dir() else p.stem


def policy_file(controller: str) -> Path:
    """The zip a policy controller runs: the zip itself, or a run folder's best model (:func:`best_model_in`)."""
    from biped.rl.train import best_model_in

    p = Path(controller)
    return best_model_in(p) if p.is_dir() else p


@lru_cache(maxsize=8)
def _policy(controller: str) -> tuple[Any, dict[str, Any]]:
    from biped.rl.algos import load_policy

    return load_policy(policy_file(controller))


def _env_and_actor(task: Task) -> tuple[Any, Any]:
    """The controller's env under the task's condition (wrapped in :class:`Perturbed`) and its actor."""
    from biped.envs import make_task_env
    from biped.envs.perturbations import Perturbed
    from biped.envs.walk_config import WalkTaskConfig, evaluation_task
    from biped.gait.params import load_gait
    from biped.rl.evaluate import ZeroResidual

    cond = task.condition
    speed = load_gait().speed
    if task.controller == SPLINE:
        kwargs: dict[str, Any] = {"task": evaluation_task(WalkTaskConfig(), speed)}
        actor: Any = None
    else:
        model, stored = _policy(task.controller)
        kwargs, actor = dict(stored), model
        if "task" in kwargs:
            kwargs["task"] = evaluation_task(kwargs["task"], speed)
    kwargs["friction_range"] = (cond.friction, cond.friction)
    kwargs["episode_duration"] = task.duration
    if cond.terrain is not None:
        kwargs["terrain"] = cond.terrain
    env: Any = make_task_env(kwargs).unwrapped
    if actor is None:
        actor = ZeroResidual(int(np.prod(env.action_space.shape or (1,))))
    # the push lands mid-walk, at least 3 s before the episode ends (20-s episodes: 3 to 14 s, as Perturbation says)
    lo, hi = cond.perturbation.push_window
    window = (lo, max(lo + env.control_dt, min(hi, task.duration - 3.0)))
    return Perturbed(env, replace(cond.perturbation, push_window=window), seed=task.seed + 1000 * task.cell), actor


def run_task(task: Task) -> list[dict[str, Any]]:
    """The task's episodes, one result dict each: survived, distance (m, CoM x), time (s), mean speed (m/s), energy
    (J, ``sum |tau·qd|·dt`` over every physics step, as ``biped walk`` counts it) and cost of transport."""
    import torch

    torch.set_num_threads(1)
    env, actor = _env_and_actor(task)
    base = env.unwrapped
    energy = [0.0]

    def hook(sim: Any, q_ref: Any) -> None:
        energy[0] += float(np.abs(sim.joint_torque() * sim.joint_vel()).sum()) * sim.dt

    out = []
    for i in range(task.episodes):
        obs, info = env.reset(seed=task.seed + 1000 * task.cell + i)
        energy[0] = 0.0
        base.substep_hook = hook
        done, steps = False, 0
        while not done:
            action, _ = actor.predict(obs, deterministic=True)
            obs, _, terminated, truncated, info = env.step(action)
            steps += 1
            done = terminated or truncated
        base.substep_hook = None
        fell = bool(info["fell"] or info["nonfinite"])
        distance, time = float(info["distance"]), steps * base.control_dt
        weight = base.sim.total_mass * G
        out.append(
            {
                "episode": i,
                "survived": not fell,
                "distance_m": distance,
                "time_s": time,
                "speed_mps": distance / time,
                "energy_j": energy[0],
                "cost_of_transport": energy[0] / (weight * distance) if distance >= MIN_DISTANCE_M else None,
            }
        )
    env.close()
    return out


def run_grid(
    tasks: list[Task], workers: int | None = None, progress: Callable[[int], object] | None = None
) -> Iterator[tuple[Task, list[dict[str, Any]]]]:
    """Run every task on ``workers`` processes (default: one per core), yielding (task, episodes) as they finish."""
    n = workers or os.cpu_count() or 1
    if n == 1:
        for task in tasks:
            yield task, run_task(task)
            if progress is not None:
                progress(1)
        return
    # spawn: the workers import JAX and MuJoCo themselves (a forked JAX is unsafe)
    with ProcessPoolExecutor(max_workers=n, mp_context=get_context("spawn")) as pool:
        futures = {pool.submit(run_task, t): t for t in _longest_first(tasks)}
        from concurrent.futures import as_completed

        for fut in as_completed(futures):
            yield futures[fut], fut.result()
            if progress is not None:
                progress(1)


def _longest_first(tasks: list[Task]) -> list[Task]:
    """Policies and terrains (slower to step and to build) first, so the cores finish together."""

    def cost(t: Task) -> float:
        return (t.controller != SPLINE) + (t.condition.terrain is not None) * 0.5

    return sorted(tasks, key=cost, reverse=True)


def summarize_cell(episodes: list[dict[str, Any]]) -> dict[str, Any]:
    """Survival rate and means over a cell's episodes (cost of transport over those that walked far enough)."""
    cots = [e["cost_of_transport"] for e in episodes if e["cost_of_transport"] is not None]

    def mean(key: str) -> float:
        return float(np.mean([e[key] for e in episodes]))

    return {
        "episodes": len(episodes),
        "survived": sum(e["survived"] for e in episodes),
        "survival_rate": mean("survived"),
        "distance_m": mean("distance_m"),
        "speed_mps": mean("speed_mps"),
        "cost_of_transport": float(np.mean(cots)) if cots else math.nan,
    }
