"""A push-recovery teacher and its student: the open-loop search of ``push_probe.py open-loop``, turned into a
planner on top of a walking policy, and the policy taught what the planner found (docs/RESULTS.md, "Pushes").

    .venv/bin/python benchmarks/push_teacher.py collect MODEL --scenarios 200 --seed 4000000 --out DATA.npz
    .venv/bin/python benchmarks/push_teacher.py dagger MODEL --scenarios 90 --seed 4600000 --blend 0.3 1 --out DATA.npz
    .venv/bin/python benchmarks/push_teacher.py anchors MODEL --speeds 0 0.25 0.5 --episodes 4 --out ANCHORS.npz
    .venv/bin/python benchmarks/push_teacher.py distill MODEL DATA.npz [DATA2.npz ...] --out STUDENT.zip
    .venv/bin/python benchmarks/push_teacher.py fit STUDENT.zip DATA.npz [DATA2.npz ...] [--out FIT.json]
    .venv/bin/python benchmarks/push_teacher.py agree MODEL --scenarios 24 --seed 4700000 --replicas 3 --out AGREE.json
    .venv/bin/python benchmarks/push_teacher.py generalize DATA.npz --heldout D2.npz [--time-since-push] --out G.json

``collect``: episodes of the walking task's pushed evaluation (nominal robot, friction U(0.5, 1.0), the command
0.23 m/s, one push of ``--impulse`` N·s, ± x, at a random time mid-walk), on seeds ``--seed`` on (the evaluation's
are 2,000,000 on, ``push_probe.py checkpoints --seed``'s 3,000,000 on). MODEL walks each episode up to its push.
From there, with the true state (a copy of the env per candidate), a cross-entropy search looks for offsets to
MODEL's actions (``--segments`` piecewise-constant segments of ``--segment-steps`` control steps, zero afterwards)
after which the robot still stands ``--judged-steps`` control steps later. Its elite are the survivors with the
smallest offsets, and the lesson is the elite's mean once that mean survives itself (after ``--min-iterations``
rounds at least); with ``--prune``, every segment and then every entry of it that survival does not need is set to
zero; with ``--lessons M``, M searches are made from the push and the lesson is their mean where that survives;
with ``--search-seed``, every push's search draws the same noise, so that alike states get alike lessons.
When MODEL survives the push alone, no search is needed. Written (``--out``, and a JSON summary beside it with one
row per push): the actor's observations and the actions to learn (MODEL's mean action plus the offset) along the
lesson, and along the walk before the push (MODEL's own, every ``--anchor-every`` step, so that the student keeps
walking as MODEL does).

The planner knows what no robot does (the exact state, and a simulator to try 25-321 futures per push): it is a
teacher and a measure of what the action space allows, not a controller.

``dagger``: the same episodes and search, but the teacher closes the loop. After the push an imperfect student acts
(MODEL's mean plus ``--blend`` times the plan's offset: 0 is MODEL alone, 1 the teacher), and at every segment
boundary the search plans again from the state it reached, warm-started with the rest of the last plan. Each
state it passed through is labelled with MODEL's mean plus the offset that the plan made there asks for (kind
``replanned``): the corrections that an open-loop lesson lacks once an imitation has drifted from it.

``anchors``: MODEL's own walk, without pushes, at each command of ``--speeds`` (``--episodes`` each, friction
U(0.5, 1.0); ``--randomize``: the training randomization of masses, motors, latency and sensor noise too), every
``--anchor-every`` step: pairs in ``collect``'s format (all of kind 0), so that a student taught lessons at one
command keeps walking at the others as MODEL does.

``distill``: MODEL's actor regressed on those pairs (weighted mean squared error of its mean action, Adam:
``--planned-weight`` for the planner's pairs, planned or replanned, ``--walk-weight`` for those of MODEL's own
walk, 1 for its own recoveries), the critic and the exploration noise left as they are: a model zip that ``biped
eval`` runs like any other.

``fit``: MODEL's mean squared error on each data file's pairs, kind by kind (walk, its own recoveries, planned,
replanned).

``agree``: two searches from each push state with independent search noise, and how alike their lessons are.
``generalize``: an MLP fitted from scratch on lesson pairs and measured on held-out ones, with or without the time
since the push as an input (what a student with memory could at best know of the push)."""

from __future__ import annotations

import argparse
import copy
import json
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray


def make_env(kw: dict[str, Any], impulse: tuple[float, float]) -> Any:
    """The pushed evaluation env of a walking-task policy (``kw``: its env keywords), with pushes of ``impulse``
    (N·s, a random sign)."""
    from biped.envs import make_task_env
    from biped.envs.walk_config import RangeModel, evaluation_task
    from biped.gait.params import load_gait

    task = evaluation_task(kw["task"], load_gait().speed, impulse[0], False)
    r = task.randomization
    push = r.push.model_copy(update={"impulse": RangeModel(low=impulse[0], high=impulse[1])})
    task = task.model_copy(update={"randomization": r.model_copy(update={"push": push})})
    return make_task_env({**kw, "task": task}).unwrapped


#: The ``collect`` flags that define the search, written in its summary.
SEARCH_KEYS = (
    "population",
    "iterations",
    "min_iterations",
    "sigma",
    "segments",
    "segment_steps",
    "replicas",
    "action_noise",
    "anchor_every",
    "prune",
)


class MeanActor:
    """The policy's mean action (before the action box clips it), batched and jitted."""

    def __init__(self, model: Any) -> None:
        import jax

        state = model.policy.actor_state
        self.params = state.params
        self._f = jax.jit(lambda p, o: state.apply_fn(p, o).mean())

    def __call__(self, obs: NDArray[np.float32]) -> NDArray[np.float64]:
        return np.asarray(self._f(self.params, np.atleast_2d(obs).astype(np.float32)), dtype=float)


def rollouts(
    snapshot: Any,
    obs0: NDArray[np.float32],
    actor: MeanActor,
    offsets: NDArray[np.float64],
    seg_steps: int,
    judged: int,
    noise: NDArray[np.float64] | None = None,
) -> tuple[NDArray[np.int64], NDArray[np.float32], NDArray[np.float64]]:
    """Each offset sequence ``(segments, n_actions)`` of ``offsets`` from a copy of ``snapshot``: the control steps
    survived (``judged`` if it stands at the end or the episode ends first), the observations and the actions to
    learn (mean + offset) along each (NaN where it had fallen or ended). ``noise`` ``(n, judged, n_actions)``:
    added to the actions executed, not to those to learn (an imitation's error, as DART injects it)."""
    n, segments, _ = offsets.shape
    envs = [copy.deepcopy(snapshot) for _ in range(n)]
    obs = np.repeat(obs0[None], n, 0)
    alive = np.ones(n, bool)
    survived = np.full(n, judged)
    all_obs = np.full((n, judged, obs0.size), np.nan, np.float32)
    targets = np.full((n, judged, offsets.shape[2]), np.nan)
    for i in range(judged):
        idx = np.flatnonzero(alive)
        if idx.size == 0:
            break
        mean = actor(obs[idx])
        target = mean + (offsets[idx, i // seg_steps] if i < segments * seg_steps else 0.0)
        all_obs[idx, i], targets[idx, i] = obs[idx], target
        executed = target if noise is None else target + noise[idx, i]
        for j, a in zip(idx, np.clip(executed, -1.0, 1.0), strict=True):
            obs[j], _, terminated, truncated, _ = envs[j].step(a.astype(np.float32))
            if terminated:
                alive[j], survived[j] = False, i
            elif truncated:
                alive[j] = False  # the episode's end before the judged time: it stood to the end
    return survived, all_obs, targets


Judge = Callable[[NDArray[np.float64]], tuple[NDArray[np.int64], NDArray[np.float32], NDArray[np.float64]]]


def make_judge(
    snapshot: Any, obs0: NDArray[np.float32], actor: MeanActor, args: argparse.Namespace, rng: np.random.Generator
) -> Judge:
    """Candidates' survival from ``snapshot``: each rolled out ``--replicas`` times with ``--action-noise`` on its
    executed actions, surviving only if every replica does (the control steps survived, and the rollouts)."""
    k = args.replicas

    def judge(cand: NDArray[np.float64]) -> tuple[NDArray[np.int64], NDArray[np.float32], NDArray[np.float64]]:
        reps = np.repeat(cand, k, 0)
        noise = None
        if args.action_noise > 0:
            noise = args.action_noise * rng.standard_normal((len(reps), args.judged_steps, snapshot.n_actions))
        s, o, t = rollouts(snapshot, obs0, actor, reps, args.segment_steps, args.judged_steps, noise)
        return s.reshape(len(cand), k).min(1), o, t

    return judge


def flat(o: NDArray[np.float32], t: NDArray[np.float64]) -> tuple[NDArray[np.float32], NDArray[np.float64]]:
    """Rollouts' pairs, one row per step, without the steps after an episode's end (a push late in it)."""
    o, t = o.reshape(-1, o.shape[-1]), t.reshape(-1, t.shape[-1])
    kept = ~np.isnan(o).any(1)
    return o[kept], t[kept]


def search(
    snapshot: Any,
    obs0: NDArray[np.float32],
    actor: MeanActor,
    args: argparse.Namespace,
    rng: np.random.Generator,
    warm: NDArray[np.float64] | None = None,
) -> tuple[int, NDArray[np.float32] | None, NDArray[np.float64] | None, NDArray[np.float64] | None]:
    """Cross-entropy search for an offset sequence that survives, the zero offset (MODEL alone) first, or ``warm``
    (a plan from a moment before: if it still survives it is kept at once, else the search starts from it). The elite
    are the survivors with the smallest offsets (then the longest survivals); after ``--min-iterations`` rounds the
    search stops as soon as the distribution's mean survives, and that mean is the lesson: an average of many
    survivors, not one lucky draw. With ``--replicas K``, every candidate is rolled out K times with
    ``--action-noise`` on its executed actions and survives only if all K do; the lesson's K noisy rollouts are all
    kept. Returns the rollouts spent and the lesson's observations, targets (stacked over the replicas) and
    offsets (None: no mean survived)."""
    shape, k = (args.segments, snapshot.n_actions), args.replicas
    judge = make_judge(snapshot, obs0, actor, args, rng)
    mu = np.zeros(shape) if warm is None else warm.copy()
    s, o, t = judge(mu[None])
    if s[0] >= args.judged_steps:
        return k, *flat(o, t), mu
    sd, spent = np.full(shape, args.sigma), k
    n_elite = max(2, args.population // 5)
    for it in range(args.iterations):
        cand = mu + sd * rng.standard_normal((args.population, *shape))
        s, _, _ = judge(cand)
        size = (cand**2).mean(axis=(1, 2))
        order = np.lexsort((np.where(s >= args.judged_steps, size, -s), s < args.judged_steps))
        elite = cand[order[:n_elite]]
        mu, sd = elite.mean(0), elite.std(0) + 0.02
        s, o, t = judge(mu[None])
        spent += (args.population + 1) * k
        if it + 1 >= args.min_iterations and s[0] >= args.judged_steps:
            if args.prune:
                mu, o, t, tries = prune(mu, o, t, judge, args.judged_steps)
                spent += tries * k
            return spent, *flat(o, t), mu
    return spent, None, None, None


def averaged(
    snapshot: Any,
    obs0: NDArray[np.float32],
    actor: MeanActor,
    args: argparse.Namespace,
    rng: np.random.Generator,
    lesson: tuple[NDArray[np.float32], NDArray[np.float64], NDArray[np.float64]],
) -> tuple[int, NDArray[np.float32], NDArray[np.float64], NDArray[np.float64], int]:
    """``--lessons M``: M − 1 more searches from the same state, and the mean of the lessons found if that mean
    survives (else ``lesson``, the first). Two searches from one state find lessons whose entries correlate by
    about 0.1 (docs/RESULTS.md, "Pushes"): a student taught one of them is taught that search's chance too.
    Returns the rollouts spent, the lesson's pairs and offsets, and the lessons averaged (1: none)."""
    o, t, mu = lesson
    found, spent = [mu], 0
    for _ in range(args.lessons - 1):
        tried, _, _, other = search(snapshot, obs0, actor, args, rng)
        spent += tried
        if other is not None and other.any():
            found.append(other)
    if len(found) > 1:
        mean = np.mean(found, axis=0)
        s, o2, t2 = make_judge(snapshot, obs0, actor, args, rng)(mean[None])
        spent += args.replicas
        if s[0] >= args.judged_steps:
            return spent, *flat(o2, t2), mean, len(found)
    return spent, o, t, mu, 1


def prune(
    mu: NDArray[np.float64], o: NDArray[np.float32], t: NDArray[np.float64], judge: Judge, judged: int
) -> tuple[NDArray[np.float64], NDArray[np.float32], NDArray[np.float64], int]:
    """The surviving offsets ``mu`` with every part that survival does not need set to zero: whole segments first,
    the last first, then single entries, the smallest first; a part stays zero when the candidate without it
    still survives (``judge``, with its noisy replicas). The cross-entropy mean is an average of a few random
    survivors and much of its size is their noise: pruning halves it, and a student fits what is left four times
    better, but survives fewer pushes (docs/RESULTS.md, "Pushes": a lesson pruned to the edge of survival leaves
    no room for an imitation's error). Returns the pruned offsets, the rollouts of the last candidate that survived
    (those of ``mu`` if none did), and the candidates tried."""
    tries = 0

    def without(cand: NDArray[np.float64]) -> None:
        nonlocal mu, o, t, tries
        tries += 1
        s, o2, t2 = judge(cand[None])
        if s[0] >= judged:
            mu, o, t = cand, o2, t2

    for seg in reversed(range(mu.shape[0])):
        if mu[seg].any():
            cand = mu.copy()
            cand[seg] = 0.0
            without(cand)
    for entry in np.argsort(np.abs(mu), axis=None):
        if mu.flat[entry] != 0.0:
            cand = mu.copy()
            cand.flat[entry] = 0.0
            without(cand)
    return mu, o, t, tries


def search_summary(args: argparse.Namespace) -> dict[str, Any]:
    """The head of a ``collect``, ``dagger`` or ``agree`` summary: MODEL, the pushed episodes and the search."""
    head = {"model": args.model, "scenarios": args.scenarios, "seed": args.seed, "impulse_ns": args.impulse}
    return {**head, "search": {k: getattr(args, k) for k in SEARCH_KEYS}, "judged_steps": args.judged_steps}


def walk_to_push(
    env: Any, actor: MeanActor, seed: int, anchor_every: int
) -> tuple[NDArray[np.float32], Any, NDArray[np.float32], NDArray[np.float64], bool]:
    """MODEL's walk in the episode of ``seed`` up to its push: the observation there, the push, MODEL's own pairs
    every ``anchor_every`` step on the way, and whether the episode ended before it."""
    obs, _ = env.reset(seed=seed)
    (push,) = env.pusher.pushes
    done, steps, before_o, before_t = False, 0, [], []
    while env.sim.time + env.control_dt <= push.t0 + 1e-9 and not done:
        mean = actor(obs)[0]
        if steps % anchor_every == 0:
            before_o.append(obs.copy())
            before_t.append(mean)
        obs, _, terminated, truncated, _ = env.step(np.clip(mean, -1, 1).astype(np.float32))
        done, steps = terminated or truncated, steps + 1
    return (
        obs,
        push,
        np.array(before_o, np.float32).reshape(-1, obs.size),
        np.array(before_t).reshape(-1, env.n_actions),
        done,
    )


def collect(args: argparse.Namespace) -> int:
    _, kw, actor = sbx_actor(args.model)
    env = make_env(kw, (args.impulse[0], args.impulse[-1]))
    rng = np.random.default_rng(args.seed)
    pairs = Pairs()
    log = []
    t_start = time.time()
    for k in range(args.scenarios):
        seed = args.seed + k
        obs, push, before_o, before_t, done = walk_to_push(env, actor, seed, args.anchor_every)
        if done:  # a fall before the push (none expected on the nominal walk)
            log.append({"seed": seed, "t_push": push.t0, "impulse": push.impulse, "result": "fell before the push"})
            continue
        t0 = time.time()
        if args.search_seed is not None:  # the same search noise for every push: alike states, alike lessons
            rng = np.random.default_rng(args.search_seed)
        spent, o, t, off = search(env, obs, actor, args, rng)
        row = {"seed": seed, "t_push": round(push.t0, 3), "impulse": round(push.impulse, 3)}
        if args.lessons > 1 and o is not None and t is not None and off is not None and off.any():
            more, o, t, off, row["lessons_averaged"] = averaged(env, obs, actor, args, rng, (o, t, off))
            spent += more
        row["rollouts"] = spent
        pairs.add(before_o, before_t, WALK)
        if o is None or t is None or off is None:
            row["result"] = "not found"
        else:
            own = not off.any()
            row["result"] = "policy survives" if own else "planned"
            row["offset_rms"] = round(float(np.sqrt((off**2).mean())), 3)
            pairs.add(o, t, OWN if own else PLANNED)
        row["s"] = round(time.time() - t0, 1)
        print(json.dumps(row), flush=True)
        log.append(row)
    summary = {
        **search_summary(args),
        "lessons": args.lessons,
        "search_seed": args.search_seed,
        "policy_survives": sum(r["result"] == "policy survives" for r in log),
        "planned": sum(r["result"] == "planned" for r in log),
        "averaged": sum(r.get("lessons_averaged", 1) > 1 for r in log),
        "not_found": sum(r["result"] == "not found" for r in log),
        "wall_s": round(time.time() - t_start, 1),
        "scenarios_log": log,
    }
    pairs.save(Path(args.out), summary)
    return 0


def dagger(args: argparse.Namespace) -> int:
    """DAgger with a replanning teacher: in each pushed episode a student that takes in part of the teacher's plan
    acts after the push (MODEL's mean plus ``blend`` times the plan's offset, ``blend`` drawn per episode from
    ``--blend``: 0 is MODEL alone, 1 the teacher), and the states it reaches are labelled by a plan made from each
    of them. At the push, and at every segment boundary after it (``--replans`` times at most), the search
    plans from the present state, warm-started with the rest of the previous plan; the steps of the next segment
    are labelled MODEL's mean plus the plan's first segment. It stops replanning when the plan is zero (MODEL
    alone survives from there) or when no plan is found; MODEL then walks alone to the judged time. Pushes that
    MODEL survives alone give its own recovery, as in ``collect``."""
    _, kw, actor = sbx_actor(args.model)
    env = make_env(kw, (args.impulse[0], args.impulse[-1]))
    rng = np.random.default_rng(args.seed)
    pairs = Pairs()
    log: list[dict[str, Any]] = []
    t_start = time.time()
    for k in range(args.scenarios):
        seed = args.seed + k
        obs, push, before_o, before_t, done = walk_to_push(env, actor, seed, args.anchor_every)
        if done:
            log.append({"seed": seed, "t_push": push.t0, "impulse": push.impulse, "result": "fell before the push"})
            continue
        pairs.add(before_o, before_t, WALK)
        t0 = time.time()
        row: dict[str, Any] = {"seed": seed, "t_push": round(push.t0, 3), "impulse": round(push.impulse, 3)}
        spent, o, t, plan = search(env, obs, actor, args, rng)
        if plan is None or o is None or t is None:
            row["result"] = "not found"
        elif not plan.any():
            row["result"] = "policy survives"
            pairs.add(o, t, OWN)
        else:
            pairs_o, pairs_t, outcome, replans, after = [], [], "", 0, 0
            blend = float(rng.uniform(args.blend[0], args.blend[-1]))
            row["blend"] = round(blend, 3)
            while not outcome:
                for _ in range(args.segment_steps):
                    mean = actor(obs)[0]
                    pairs_o.append(obs.copy())
                    pairs_t.append(mean + plan[0])
                    act = mean + blend * plan[0]
                    obs, _, terminated, truncated, _ = env.step(np.clip(act, -1, 1).astype(np.float32))
                    after += 1
                    if terminated or truncated:
                        outcome = "fell" if terminated else "stood"
                        break
                if outcome or replans == args.replans:
                    break
                warm = np.concatenate([plan[1:], np.zeros_like(plan[:1])])
                tried, _, _, new = search(env, obs, actor, args, rng, warm)
                spent, replans = spent + tried, replans + 1
                if new is None:
                    row["lost_after_steps"] = after  # no plan from where MODEL had got to
                    break
                plan = new
                if not plan.any():
                    row["handed_back_after_steps"] = after
                    break
            while not outcome and after < args.judged_steps:  # MODEL alone to the judged time
                obs, _, terminated, truncated, _ = env.step(np.clip(actor(obs)[0], -1, 1).astype(np.float32))
                after += 1
                outcome = "fell" if terminated else "stood" if truncated else ""
            row.update(result="replanned", replans=replans, pairs=len(pairs_o), stood=outcome != "fell")
            pairs.add(np.array(pairs_o, np.float32), np.array(pairs_t), REPLANNED)
        row.update(rollouts=spent, s=round(time.time() - t0, 1))
        print(json.dumps(row), flush=True)
        log.append(row)
    replanned = [r for r in log if r["result"] == "replanned"]
    summary = {
        **search_summary(args),
        "replans": args.replans,
        "blend": args.blend,
        "policy_survives": sum(r["result"] == "policy survives" for r in log),
        "replanned": len(replanned),
        "replanned_stood": sum(r["stood"] for r in replanned),
        "replanned_lost": sum("lost_after_steps" in r for r in replanned),
        "not_found": sum(r["result"] == "not found" for r in log),
        "wall_s": round(time.time() - t_start, 1),
        "scenarios_log": log,
    }
    pairs.save(Path(args.out), summary)
    return 0


class Pairs:
    """Observation and target pairs, each block of one ``KINDS`` code, kept in the order added (the layout that
    ``steps_since_push`` reads: each push's walk, then its lesson)."""

    def __init__(self) -> None:
        self.obs: list[NDArray[np.float32]] = []
        self.target: list[NDArray[np.float64]] = []
        self.kind: list[NDArray[np.int8]] = []

    def add(self, obs: NDArray[np.float32], target: NDArray[np.float64], kind: int) -> None:
        self.obs.append(obs)
        self.target.append(target)
        self.kind.append(np.full(len(obs), kind, np.int8))

    def save(self, out: Path, summary: dict[str, Any]) -> None:
        """The pairs to ``out`` (``.npz``) and ``summary`` beside it (``.json``)."""
        out.parent.mkdir(parents=True, exist_ok=True)
        obs, target, kind = np.concatenate(self.obs), np.concatenate(self.target), np.concatenate(self.kind)
        np.savez_compressed(out, obs=obs, target=target, kind=kind)
        write_summary(out.with_suffix(".json"), summary)


def write_json(out: Path, obj: dict[str, Any]) -> None:
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(obj, indent=1))


def write_summary(out: Path, summary: dict[str, Any]) -> None:
    """``summary`` to ``out``, and printed without its per-episode log."""
    write_json(out, summary)
    print(json.dumps({k: v for k, v in summary.items() if not k.endswith("_log")}))


def sbx_actor(path: str) -> tuple[Any, dict[str, Any], MeanActor]:
    """A walking-task policy trained with SBX, its env keywords and its jitted mean action."""
    from biped.errors import ConfigError
    from biped.rl.evaluate import load_actor

    model, kw = load_actor(path)
    if "task" not in kw:
        raise ConfigError(f"{path}: not a walking-task policy (the paper's has no command or push evaluation)")
    if not hasattr(getattr(model, "policy", None), "actor_state"):
        raise ConfigError(f"{path}: needs an SBX (JAX) policy zip, as the walking task trains")
    return model, kw, MeanActor(model)


def anchors(args: argparse.Namespace) -> int:
    from biped.envs import make_task_env
    from biped.envs.walk_config import evaluation_task

    _, kw, actor = sbx_actor(args.model)
    obs_rows: list[NDArray[np.float32]] = []
    target_rows: list[NDArray[np.float64]] = []
    log = []
    t_start = time.time()
    for i, speed in enumerate(args.speeds):
        env = make_task_env({**kw, "task": evaluation_task(kw["task"], speed, None, args.randomize)}).unwrapped
        for k in range(args.episodes):
            seed = args.seed + i * args.episodes + k
            obs, _ = env.reset(seed=seed)
            done, steps, fell = False, 0, False
            while not done:
                mean = actor(obs)[0]
                if steps % args.anchor_every == 0:
                    obs_rows.append(obs.copy())
                    target_rows.append(mean)
                obs, _, terminated, truncated, _ = env.step(np.clip(mean, -1, 1).astype(np.float32))
                done, fell, steps = terminated or truncated, terminated, steps + 1
            row = {"seed": seed, "speed": speed, "steps": steps, "fell": bool(fell)}
            print(json.dumps(row), flush=True)
            log.append(row)
        env.close()
    obs_all = np.array(obs_rows, np.float32)
    summary = {
        "model": args.model,
        "speeds": args.speeds,
        "episodes": args.episodes,
        "seed": args.seed,
        "randomize": args.randomize,
        "anchor_every": args.anchor_every,
        "pairs": len(obs_all),
        "falls": sum(r["fell"] for r in log),
        "wall_s": round(time.time() - t_start, 1),
        "episodes_log": log,
    }
    pairs = Pairs()
    pairs.add(obs_all, np.array(target_rows), WALK)
    pairs.save(Path(args.out), summary)
    return 0


#: The kinds of pair in the data, by their code in its ``kind`` array: MODEL's walk (before the push, and
#: anchors), its own recovery, the planner's lesson, the replanning teacher's labels.
WALK, OWN, PLANNED, REPLANNED = 0, 1, 2, 3
KINDS = {WALK: "walk", OWN: "own_recovery", PLANNED: "planned", REPLANNED: "replanned"}


def load_data(paths: list[str], model_path: str) -> tuple[list[Any], Any, MeanActor]:
    """The data files, each checked to hold observations of the width that MODEL takes, and MODEL with its actor."""
    from biped.errors import ConfigError

    for path in paths:
        if not Path(path).is_file():
            raise ConfigError(f"{path}: no such data file (push_teacher.py collect writes them)")
    data = [np.load(p) for p in paths]
    model, _, actor = sbx_actor(model_path)
    width = int(np.prod(model.observation_space.shape))
    for path, d in zip(paths, data, strict=True):
        if d["obs"].shape[1] != width:
            raise ConfigError(f"{path}: observations of {d['obs'].shape[1]} entries, {model_path} takes {width}")
    return data, model, actor


def pair_weights(kind: NDArray[np.int8], args: argparse.Namespace) -> NDArray[np.float32]:
    """Each pair's weight in a fit: ``--planned-weight`` for the planner's (planned or replanned), ``--walk-weight``
    for MODEL's walk, 1 for its own recoveries."""
    return np.select([kind >= PLANNED, kind == WALK], [args.planned_weight, args.walk_weight], 1.0).astype(np.float32)


def weighted_mse(pred: Any, target: Any, weight: Any) -> Any:
    """The mean squared error per action entry, each pair weighted (NumPy or JAX arrays)."""
    return (weight[:, None] * (pred - target) ** 2).sum() / (weight.sum() * target.shape[1])


def fit(args: argparse.Namespace) -> int:
    """How well MODEL's mean action meets the targets of each data file, kind by kind (mean squared error in
    action units): on a student's own lessons, how much of them it took in; on lessons it was not taught, how much
    of what it learnt carries over."""
    data, _, actor = load_data(args.data, args.model)
    rows = []
    for path, d in zip(args.data, data, strict=True):
        for code, name in KINDS.items():
            m = d["kind"] == code
            if m.any():
                mse = float(np.mean((actor(d["obs"][m]) - d["target"][m]) ** 2))
                rows.append({"data": path, "kind": name, "pairs": int(m.sum()), "mse": round(mse, 5)})
                print(json.dumps(rows[-1]))
    if args.out:
        write_json(Path(args.out), {"model": args.model, "fit": rows})
    return 0


def agree(args: argparse.Namespace) -> int:
    """How consistent the teacher is: two searches, with independent search noise, from the same push state of
    MODEL. For each push that both save with a lesson: the lessons' RMS, the RMS of their difference, the
    correlation of their entries, and whether their mean survives (judged as the lessons were)."""
    _, kw, actor = sbx_actor(args.model)
    env = make_env(kw, (args.impulse[0], args.impulse[-1]))
    rng = np.random.default_rng(args.seed)
    log: list[dict[str, Any]] = []
    t_start = time.time()
    for k in range(args.scenarios):
        obs, push, _, _, done = walk_to_push(env, actor, args.seed + k, args.anchor_every)
        row: dict[str, Any] = {"seed": args.seed + k, "impulse": round(push.impulse, 3)}
        if done:
            row["result"] = "fell before the push"
        else:
            a, b = (search(env, obs, actor, args, rng)[3] for _ in range(2))
            if a is None or b is None:
                row["result"] = "not found by one"
            elif not a.any() or not b.any():
                row["result"] = "policy survives"
            else:
                s, _, _ = make_judge(env, obs, actor, args, rng)(((a + b) / 2)[None])
                row.update(
                    result="two lessons",
                    rms=[round(float(np.sqrt((x**2).mean())), 3) for x in (a, b)],
                    rms_difference=round(float(np.sqrt(((a - b) ** 2).mean())), 3),
                    correlation=round(float(np.corrcoef(a.ravel(), b.ravel())[0, 1]), 3),
                    mean_survives=bool(s[0] >= args.judged_steps),
                )
        print(json.dumps(row), flush=True)
        log.append(row)
    two = [r for r in log if r["result"] == "two lessons"]
    summary = {
        **search_summary(args),
        "two_lessons": len(two),
        "median_correlation": float(np.median([r["correlation"] for r in two])) if two else None,
        "median_rms": float(np.median([r["rms"] for r in two])) if two else None,
        "median_rms_difference": float(np.median([r["rms_difference"] for r in two])) if two else None,
        "mean_survives": sum(r["mean_survives"] for r in two),
        "wall_s": round(time.time() - t_start, 1),
        "scenarios_log": log,
    }
    write_summary(Path(args.out), summary)
    return 0


def steps_since_push(path: str, kind: NDArray[np.int8]) -> NDArray[np.float64]:
    """Each pair's control steps since its push (−1 on the walk before it), from the layout ``collect`` writes:
    each push's walk, then its lesson's rollouts, one replica after another (the replicas from its summary)."""
    summary = Path(path).with_suffix(".json")
    replicas = json.loads(summary.read_text()).get("search", {}).get("replicas", 1) if summary.is_file() else 1
    since = np.full(len(kind), -1.0)
    edges = np.flatnonzero(np.diff(kind.astype(int))) + 1
    for a, b in zip(np.r_[0, edges], np.r_[edges, len(kind)], strict=True):
        if kind[a] != 0:
            per = (b - a) // replicas if (b - a) % replicas == 0 else b - a
            since[a:b] = np.arange(b - a) % per
    return since


def generalize(args: argparse.Namespace) -> int:
    """How well the lessons can be learnt from the state, and whether the time since the push would help: an MLP
    (``--hidden``, tanh, inputs standardized) fitted from scratch on the TRAIN pairs (weighted as ``distill``
    weighs them) and measured on the ``--heldout`` pairs, kind by kind, with or without features of the time
    since the push (``--time-since-push``: exp(−c·τ), τ the steps since it over 125, for c = 1, 2, 4, 8, 16;
    what a student with memory could at best know of the push)."""
    import flax.linen as nn
    import jax
    import optax

    from biped.errors import ConfigError

    for path in [*args.data, args.heldout]:
        if not Path(path).is_file():
            raise ConfigError(f"{path}: no such data file (push_teacher.py collect writes them)")

    def features(path: str) -> tuple[NDArray[np.float32], NDArray[np.float32], NDArray[np.int8]]:
        d = np.load(path)
        x = d["obs"].astype(np.float32)
        if args.time_since_push:
            tau = np.where((since := steps_since_push(path, d["kind"])) < 0, 200.0, since)[:, None] / 125.0
            x = np.concatenate([x, *(np.exp(-c * tau) for c in (1, 2, 4, 8, 16))], 1).astype(np.float32)
        return x, d["target"].astype(np.float32), d["kind"]

    train = [features(p) for p in args.data]
    xh, yh, kh = features(args.heldout)
    for path, width in zip([*args.data, args.heldout], [t[0].shape[1] for t in train] + [xh.shape[1]], strict=True):
        if width != train[0][0].shape[1]:
            raise ConfigError(f"{path}: observations of {width} entries, {args.data[0]} has {train[0][0].shape[1]}")
    x, y, kind = (np.concatenate([t[i] for t in train]) for i in range(3))
    mu, sd = x.mean(0), x.std(0) + 1e-3
    x, xh = (x - mu) / sd, (xh - mu) / sd
    w = pair_weights(kind, args)

    class MLP(nn.Module):
        @nn.compact
        def __call__(self, h: Any) -> Any:
            for size in args.hidden:
                h = nn.tanh(nn.Dense(size)(h))
            return nn.Dense(y.shape[1])(h)

    net = MLP()
    params = net.init(jax.random.PRNGKey(args.seed), x[:1])
    opt = optax.adam(args.lr)
    opt_state = opt.init(params)

    def loss_fn(p: Any, xb: Any, yb: Any, wb: Any) -> Any:
        return weighted_mse(net.apply(p, xb), yb, wb)

    @jax.jit
    def update(p: Any, s: Any, xb: Any, yb: Any, wb: Any) -> tuple[Any, Any]:
        grads = jax.grad(loss_fn)(p, xb, yb, wb)
        updates, s = opt.update(grads, s, p)
        return optax.apply_updates(p, updates), s

    rng = np.random.default_rng(args.seed)
    for _ in range(args.epochs):
        perm = rng.permutation(len(x))
        for b in range(0, len(x), args.batch):
            i = perm[b : b + args.batch]
            params, opt_state = update(params, opt_state, x[i], y[i], w[i])
    rows = []
    for name, xs, ys, ks in (("train", x, y, kind), ("heldout", xh, yh, kh)):
        err = (np.asarray(net.apply(params, xs)) - ys) ** 2
        for code, kname in KINDS.items():
            if (m := ks == code).any():
                rows.append({"set": name, "kind": kname, "pairs": int(m.sum()), "mse": round(float(err[m].mean()), 5)})
                print(json.dumps(rows[-1]))
    config = {k: getattr(args, k) for k in ("data", "heldout", "time_since_push", "hidden", "epochs", "lr", "seed")}
    write_json(Path(args.out), {**config, "fit": rows})
    return 0


def distill(args: argparse.Namespace) -> int:
    import jax
    import jax.numpy as jnp
    import optax

    from biped.rl.algos import save_model

    data, model, _ = load_data(args.data, args.model)
    obs = np.concatenate([d["obs"] for d in data]).astype(np.float32)
    target = np.concatenate([d["target"] for d in data]).astype(np.float32)
    kind = np.concatenate([d["kind"] for d in data])
    weight = pair_weights(kind, args)
    state = model.policy.actor_state
    apply = state.apply_fn

    def loss_fn(params: Any, o: Any, t: Any, w: Any) -> Any:
        return weighted_mse(apply(params, o).mean(), t, w)

    opt = optax.adam(args.lr)
    params = state.params
    opt_state = opt.init(params)
    whole_loss = jax.jit(loss_fn)  # on every pair at once, before and after

    @jax.jit
    def update(params: Any, opt_state: Any, o: Any, t: Any, w: Any) -> tuple[Any, Any, Any]:
        loss, grads = jax.value_and_grad(loss_fn)(params, o, t, w)
        # the exploration noise (log_std) is PPO's business: no gradient reaches it
        grads = jax.tree_util.tree_map_with_path(
            lambda path, g: jnp.zeros_like(g) if "log_std" in jax.tree_util.keystr(path) else g, grads
        )
        updates, opt_state = opt.update(grads, opt_state, params)
        return optax.apply_updates(params, updates), opt_state, loss

    rng = np.random.default_rng(args.seed)
    n = len(obs)
    print(json.dumps({"pairs": n, **{name: int((kind == code).sum()) for code, name in reversed(KINDS.items())}}))
    print(json.dumps({"loss_before": round(float(whole_loss(params, obs, target, weight)), 5)}))
    for epoch in range(args.epochs):
        perm = rng.permutation(n)
        losses = []
        for b in range(0, n, args.batch):
            i = perm[b : b + args.batch]
            params, opt_state, loss = update(params, opt_state, obs[i], target[i], weight[i])
            losses.append(float(loss))
        if epoch % 10 == 0 or epoch == args.epochs - 1:
            print(json.dumps({"epoch": epoch, "loss": round(float(np.mean(losses)), 5)}), flush=True)
    print(json.dumps({"loss_after": round(float(whole_loss(params, obs, target, weight)), 5)}))
    model.policy.actor_state = state.replace(params=params)
    save_model(model, args.out)
    print(f"wrote {args.out}")
    return 0


def search_parser(c: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """The flags of ``collect``, ``dagger`` and ``agree``: MODEL, the pushed episodes and the search."""
    from biped.cli.common import bounded_float, int_in_range

    c.add_argument("model")
    c.add_argument("--scenarios", type=int_in_range("--scenarios", 1), default=200)
    c.add_argument("--seed", type=int_in_range("--seed", 0), default=4_000_000)
    c.add_argument(
        "--impulse", type=bounded_float("--impulse", 0.0), nargs="+", default=[1.8, 2.4], help="N·s: one, or LOW HIGH"
    )
    c.add_argument("--population", type=int_in_range("--population", 2), default=24)
    c.add_argument("--iterations", type=int_in_range("--iterations", 1), default=6)
    c.add_argument("--min-iterations", type=int_in_range("--min-iterations", 1), default=2)
    c.add_argument(
        "--sigma", type=bounded_float("--sigma", 0.0, 2.0), default=0.5, help="initial offset std, action units"
    )
    c.add_argument("--segments", type=int_in_range("--segments", 1), default=6)
    c.add_argument("--segment-steps", type=int_in_range("--segment-steps", 1), default=8)
    c.add_argument("--replicas", type=int_in_range("--replicas", 1), default=1, help="noisy rollouts per candidate")
    c.add_argument(
        "--action-noise",
        type=bounded_float("--action-noise", 0.0, 1.0, lo_open=False),
        default=0.0,
        help="std of the noise on the executed actions with --replicas, action units",
    )
    c.add_argument(
        "--prune", action="store_true", help="set to zero every part of a found lesson that survival does not need"
    )
    c.add_argument("--judged-steps", type=int_in_range("--judged-steps", 1), default=125)
    c.add_argument("--anchor-every", type=int_in_range("--anchor-every", 1), default=3)
    return c


def main() -> int:
    from biped.cli.common import bounded_float, int_in_range
    from biped.errors import BipedError

    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="cmd", required=True)
    c = search_parser(sub.add_parser("collect"))
    c.add_argument(
        "--lessons",
        type=int_in_range("--lessons", 1),
        default=1,
        help="searches per push; the lesson is their mean if it survives",
    )
    c.add_argument(
        "--search-seed",
        type=int_in_range("--search-seed", 0),
        help="restart the search's noise from this seed at every push (common random numbers)",
    )
    c.add_argument("--out", required=True)
    g = search_parser(sub.add_parser("dagger"))
    g.add_argument("--replans", type=int_in_range("--replans", 0), default=12, help="plans after the push's, at most")
    g.add_argument(
        "--blend",
        type=bounded_float("--blend", 0.0, 1.0, lo_open=False),
        nargs="+",
        default=[0.3, 1.0],
        help="the share of the plan's offset that the acting student takes in: one, or LOW HIGH",
    )
    g.add_argument("--out", required=True)
    a = sub.add_parser("anchors")
    a.add_argument("model")
    a.add_argument("--speeds", type=bounded_float("--speeds", 0.0, 1.0, lo_open=False), nargs="+", required=True)
    a.add_argument("--episodes", type=int_in_range("--episodes", 1), default=4, help="per command")
    a.add_argument("--seed", type=int_in_range("--seed", 0), default=6_000_000)
    a.add_argument("--randomize", action="store_true", help="the training randomization, pushes aside")
    a.add_argument("--anchor-every", type=int_in_range("--anchor-every", 1), default=3)
    a.add_argument("--out", required=True)
    d = sub.add_parser("distill")
    d.add_argument("model")
    d.add_argument("data", nargs="+")
    d.add_argument("--epochs", type=int_in_range("--epochs", 1), default=40)
    d.add_argument("--batch", type=int_in_range("--batch", 1), default=256)
    d.add_argument("--lr", type=bounded_float("--lr", 0.0, 1.0), default=1e-4)
    d.add_argument(
        "--planned-weight",
        type=bounded_float("--planned-weight", 0.0),
        default=1.0,
        help="weight of the planner's pairs",
    )
    d.add_argument(
        "--walk-weight",
        type=bounded_float("--walk-weight", 0.0),
        default=1.0,
        help="weight of the pairs of MODEL's own walk (before the pushes, and anchors)",
    )
    d.add_argument("--seed", type=int_in_range("--seed", 0), default=0)
    d.add_argument("--out", required=True)
    r = search_parser(sub.add_parser("agree"))
    r.add_argument("--out", required=True)
    z = sub.add_parser("generalize")
    z.add_argument("data", nargs="+")
    z.add_argument("--heldout", required=True)
    z.add_argument("--time-since-push", action="store_true", help="features of the steps since the push as inputs")
    z.add_argument("--hidden", type=int_in_range("--hidden", 1), nargs="+", default=[256, 256])
    z.add_argument("--epochs", type=int_in_range("--epochs", 1), default=150)
    z.add_argument("--batch", type=int_in_range("--batch", 1), default=256)
    z.add_argument("--lr", type=bounded_float("--lr", 0.0, 1.0), default=1e-3)
    z.add_argument("--planned-weight", type=bounded_float("--planned-weight", 0.0), default=5.0)
    z.add_argument("--walk-weight", type=bounded_float("--walk-weight", 0.0), default=5.0)
    z.add_argument("--seed", type=int_in_range("--seed", 0), default=0)
    z.add_argument("--out", required=True)
    f = sub.add_parser("fit")
    f.add_argument("model")
    f.add_argument("data", nargs="+")
    f.add_argument("--out", help="a JSON file for the table")
    args = p.parse_args()
    if args.cmd in ("collect", "dagger", "agree") and (len(args.impulse) > 2 or args.impulse[0] > args.impulse[-1]):
        p.error(f"--impulse: one value, or LOW HIGH with LOW <= HIGH (got {args.impulse})")
    if args.cmd == "dagger" and (len(args.blend) > 2 or args.blend[0] > args.blend[-1]):
        p.error(f"--blend: one value, or LOW HIGH with LOW <= HIGH in [0, 1] (got {args.blend})")
    try:
        commands = {
            "collect": collect,
            "dagger": dagger,
            "agree": agree,
            "anchors": anchors,
            "distill": distill,
            "fit": fit,
            "generalize": generalize,
        }
        return commands[args.cmd](args)
    except BipedError as err:
        print(f"push_teacher: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
