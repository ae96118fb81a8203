"""Shared fixtures."""

from __future__ import annotations

import importlib.util
import json
import os
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")
# One XLA compilation cache for the whole test session: both pytest workers and every process they start (CLI
# runs, Ray trials) compile SBX's same small networks again and again: a third to a half of a short training test.
# A cached executable is the one XLA would compile (the key is the program, the JAX version and the flags), so the
# weights and every assertion are unchanged; the cache lives beside pytest's own and speeds the next session too.
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", str(Path(__file__).resolve().parents[1] / ".pytest_cache" / "jax"))
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES", "0")

from biped.robot.config import RobotConfig, load_robot
from biped.sim.simulator import Simulator

#: The on-demand scripts (benchmarks/), which some tests import as modules.
BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"

#: Modules that keep pace with the wall clock, by what they start: a rosmaster and ROS nodes at a real-time factor,
#: or a local Ray with a trial per core. ``make test`` runs the tests on two pytest-xdist workers, one module per
#: worker at a time (its module fixtures built once); the modules that start the same kind of thing share a group,
#: so they never run beside each other, and these groups go first, since they take the longest.
WALL_CLOCK_GROUPS = {"test_ros_node": "ros", "test_ros_policy": "ros", "test_sweep": "ray"}
#: The longest of the other modules (half a minute to a minute each here), handed out next: a long module last would
#: keep one worker busy while the other has nothing left (it cost about a minute at the end of ``make test``).
LONG_MODULES = ("test_rl", "test_shipped", "test_walk_task", "test_walk_batch")


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        module = item.path.stem
        item.add_marker(pytest.mark.xdist_group(WALL_CLOCK_GROUPS.get(module, module)))

    def rank(item: pytest.Item) -> int:
        return 0 if item.path.stem in WALL_CLOCK_GROUPS else 1 if item.path.stem in LONG_MODULES else 2

    items.sort(key=rank)  # stable: the rest keep their order


@pytest.fixture(scope="session")
def robot() -> RobotConfig:
    return load_robot()


def mj(env: Any) -> Simulator:
    """The MuJoCo simulator of an env, for the tests that read MuJoCo's own model and data (an env's ``sim`` is
    typed as any engine's :class:`~biped.sim.engines.Physics`)."""
    sim = env.unwrapped.sim
    assert isinstance(sim, Simulator), f"a MuJoCo env was expected (engine {sim.engine})"
    return sim


def load_benchmark(name: str) -> ModuleType:
    """The script ``benchmarks/NAME.py``, imported as a module (a fresh one per call)."""
    spec = importlib.util.spec_from_file_location(name, BENCHMARKS / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def run_benchmark(monkeypatch: pytest.MonkeyPatch, name: str, *argv: str) -> int:
    """``benchmarks/NAME.py``'s ``main()`` with ``argv`` as its command line: its exit code."""
    monkeypatch.setattr(sys, "argv", [str(BENCHMARKS / f"{name}.py"), *argv])
    code: int = load_benchmark(name).main()
    return code


def write_metrics(path: Path, episodes: list[dict[str, Any]]) -> str:
    """A ``biped eval`` metrics file holding only these ``per_episode`` records; its path."""
    path.write_text(json.dumps({"per_episode": episodes}))
    return str(path)
