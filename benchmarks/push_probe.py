"""Why the walking policy does not learn to survive a 2-N·s push: the diagnostics of docs/RESULTS.md ("Pushes").

    .venv/bin/python benchmarks/push_probe.py open-loop [--hip-bound RAD] [--out docs/data/push_probe_open_loop.json]
    .venv/bin/python benchmarks/push_probe.py falls [--out docs/data/push_probe_falls.json]
    .venv/bin/python benchmarks/push_probe.py feedback [--gains 0,0.5,1,1.5,2.5] [--out ...feedback.json]
    .venv/bin/python benchmarks/push_probe.py oracle-train --out runs/push_oracle_s0 [--seed 0]
    .venv/bin/python benchmarks/push_probe.py oracle-eval RUN_OR_ZIP [--episodes 20] [--duration 20] [--out DIR]
    .venv/bin/python benchmarks/push_probe.py oracle-recover --out runs/oracle_recover [--set KEY=VALUE ...]
    .venv/bin/python benchmarks/push_probe.py checkpoints RUN [--every 500000] [--episodes 20] --out FILE.json
    .venv/bin/python benchmarks/push_probe.py as-walk MODEL.zip --out MODEL.zip [--duration 20] [--mirror HALF]

All but ``checkpoints`` on the walking task's evaluation conditions (``configs/walk.yaml``, nominal robot, friction
0.75, the command 0.23 m/s), with 16 pushes of 2 N·s: 8 start times spread over one gait cycle from 4 s, each
backward and forward.

- ``open-loop``: is the action space enough? From the moment of each push, a cross-entropy search over
  piecewise-constant residual actions (8 segments of 0.16 s, inside the action box; zero action afterwards) looks
  for any sequence after which the robot still stands 3 s after the push. It is an existence test per push, with
  the true state known (one deterministic rollout per candidate), not a controller. ``--hip-bound`` widens the
  hips' action bound (the config's 0.3 rad by default).
- ``falls``: how does the spline walk fall? Each of the 16 pushes with a zero residual: the fall test's reason, the
  time from the push to the fall, the waist pitch 0.3 s after the push and at the fall, the feet on the ground then.
- ``feedback``: does a classical balance reflex do it? SIMBICON's swing-hip feedback (Yin et al. 2007) on the spline
  walk: the swing hip's reference is moved by ``-c_v·(v - v_ref)``, ``v`` the true CoM velocity, ``v_ref`` the
  reference gait's, for each gain ``c_v`` of ``--gains`` (rad per m/s; the hip's action bound widened to 0.6 rad so
  that the bound does not clip it).
- ``oracle-train`` / ``oracle-eval``: is it what the actor can sense? ``biped train --config configs/walk.yaml`` with
  the true CoM velocity (x, z; m/s, x 2) appended to the actor's observation, which the walking task otherwise
  refuses (a world quantity a robot cannot measure); then its best model under 2-N·s pushes as ``biped eval
  --push 2`` runs them. The patch lives in this script only.
- ``oracle-recover``: is it what the actor senses, once pushes are what it trains on? ``configs/walk_recover.yaml``
  (the push-recovery task, from ``models/walk.zip``) with the same patch; the shipped policy's first layers (actor
  and critic) get zero weights for the two new inputs, so that training starts from its exact behaviour. Then
  ``oracle-eval`` of its best model, on 20-s episodes (``--duration``) as every shipped policy is measured.
- ``checkpoints``: do more samples help? A run's saved checkpoints (every ``--every`` steps, and its best model)
  under the same 2-N·s pushes as ``biped eval --push 2`` (``--episodes`` each, the same seeds for every model), and
  on the nominal walk at 0.23 m/s (its speed, stride and cost of transport): push survival against training steps.
- ``as-walk``: a push-recovery policy as the walking task's (how one is shipped as ``models/walk.zip``): a copy of
  the zip whose env is the walking task of 20-s walks without recovery trials; the weights are copied byte for byte.
  ``--mirror`` also sets the task's ``action.mirror`` (the same weights seen through the mirror, docs/rl.md).
"""

from __future__ import annotations

import argparse
import copy
import json
import sys
import time
from pathlib import Path
from typing import Any, get_args

import numpy as np
from numpy.typing import NDArray

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "walk.yaml"
IMPULSE = 2.0  # N·s
FIRST_PUSH, N_PHASES = 4.0, 8  # s; push start times over one gait cycle from here
SEGMENTS, SEGMENT_STEPS, JUDGED_STEPS = 8, 8, 150  # open loop: 8 × 0.16 s of action, judged 3 s after the push


def make_env(hip_bound: float | None = None) -> Any:
    """The walking task's evaluation env at 0.23 m/s, friction 0.75, no push of its own."""
    from biped.envs import make_task_env
    from biped.envs.walk_config import evaluation_task
    from biped.rl.config import load_train_config

    kw = load_train_config(CONFIG).env.env_kwargs()
    task = evaluation_task(kw["task"], None, None, False)
    if hip_bound is not None:
        bound = (hip_bound, *task.action.bound[1:])
        task = task.model_copy(update={"action": task.action.model_copy(update={"bound": bound})})
    kw.update(task=task, friction_range=(0.75, 0.75))
    return make_task_env(kw).unwrapped


def pushes(env: Any) -> list[tuple[float, float]]:
    """(start time, impulse) of the 16 probe pushes."""
    period = env.gait_for(env.gait_base.speed).period
    return [(FIRST_PUSH + period * i / N_PHASES, s * IMPULSE) for i in range(N_PHASES) for s in (-1.0, 1.0)]


def start(env: Any, t_push: float, impulse: float) -> None:
    """Reset to the nominal 0.23-m/s walk with one push at ``t_push``."""
    from biped.envs.perturbations import Push

    env.reset(seed=0, options={"speed": env.gait_base.speed})
    env.pusher.reset((Push(t_push, env.task.randomization.push.duration, impulse),))


def open_loop(args: argparse.Namespace) -> dict[str, Any]:
    env = make_env(args.hip_bound)
    zero = np.zeros(env.n_actions)
    rows = []
    for t_push, impulse in pushes(env):
        start(env, t_push, impulse)
        while env.sim.time < t_push - 1e-9:
            env.step(zero)
        snapshot = copy.deepcopy(env)  # the walk at the push's start, servos and reference clock included

        def survived_steps(theta: NDArray[np.float64], snapshot: Any = snapshot) -> int:
            e = copy.deepcopy(snapshot)
            seq = np.clip(theta.reshape(SEGMENTS, -1), -1.0, 1.0)
            for i in range(JUDGED_STEPS):
                if e.step(seq[i // SEGMENT_STEPS] if i < SEGMENTS * SEGMENT_STEPS else zero)[2]:
                    return i
            return JUDGED_STEPS

        rng = np.random.default_rng(args.seed)
        mu, sd = np.zeros(SEGMENTS * env.n_actions), np.full(SEGMENTS * env.n_actions, 0.6)
        spline = survived_steps(mu)
        found, iters, t0 = spline >= JUDGED_STEPS, 0, time.time()
        while not found and iters < args.iterations:
            iters += 1
            pop = mu + sd * rng.standard_normal((args.population, mu.size))
            score = np.array([survived_steps(p) for p in pop])
            elite = pop[np.argsort(-score)[: args.population // 5]]
            mu, sd = elite.mean(0), elite.std(0) + 0.05
            found = bool(score.max() >= JUDGED_STEPS)
        row = {
            "t_push": round(t_push, 4),
            "impulse": impulse,
            "spline_survives": spline >= JUDGED_STEPS,
            "spline_steps": spline,
            "found": found,
            "iterations": iters,
            "s": round(time.time() - t0, 1),
        }
        print(json.dumps(row), flush=True)
        rows.append(row)
    summary = {}
    for direction, forward in (("bwd", False), ("fwd", True)):
        chosen = [r for r in rows if (r["impulse"] > 0) == forward]
        summary[direction] = {
            "spline_survives": sum(r["spline_survives"] for r in chosen),
            "a_sequence_survives": sum(r["found"] for r in chosen),
            "of": N_PHASES,
        }
    return {
        "search": {"population": args.population, "iterations": args.iterations, "seed": args.seed},
        "action_bound_rad": list(env.task.action.bound),
        "summary": summary,
        "pushes": rows,
    }


def falls(args: argparse.Namespace) -> dict[str, Any]:
    from biped.sim.simulator import CONTACT_THRESHOLD_N

    env = make_env()
    zero, rows = np.zeros(env.n_actions), []
    for t_push, impulse in pushes(env):
        start(env, t_push, impulse)
        row: dict[str, Any] = {"t_push": round(t_push, 4), "impulse": impulse, "fell": False}
        while env.sim.time < t_push + JUDGED_STEPS * env.control_dt:
            if "pitch_0.3s_rad" not in row and env.sim.time >= t_push + 0.3:
                row["pitch_0.3s_rad"] = round(float(env.sim.waist_rpy()[1]), 3)
            if env.step(zero)[2]:
                lo, hi = env.healthy_z_range
                row.update(
                    fell=True,
                    after_s=round(env.sim.time - t_push, 3),
                    reason=env.sim.fall_reason(lo, hi, env.max_tilt),
                    pitch_at_fall_rad=round(float(env.sim.waist_rpy()[1]), 3),
                    feet_down=(env.sim.foot_forces() > CONTACT_THRESHOLD_N).astype(int).tolist(),
                )
                break
        print(json.dumps(row), flush=True)
        rows.append(row)
    return {"pushes": rows}


def feedback(args: argparse.Namespace) -> dict[str, Any]:
    from biped.robot import names
    from biped.sim.simulator import CONTACT_THRESHOLD_N

    hip_bound = 0.6
    env = make_env(hip_bound)
    v_ref = np.gradient(env.gait_for(env.gait_base.speed).com_x, env.sim.dt)
    hips = [names.JOINT_NAMES.index(names.joint_name(side, "hip")) for side in names.SIDES]  # in the action

    def survives(c_v: float, t_push: float, impulse: float) -> bool:
        start(env, t_push, impulse)
        while env.sim.time < t_push + JUDGED_STEPS * env.control_dt:
            error = float(env.sim.com_vel()[0]) - v_ref[min(env._k, len(v_ref) - 1)]
            a = np.zeros(env.n_actions)
            for leg, touching in enumerate(env.sim.foot_forces() > CONTACT_THRESHOLD_N):
                if not touching:  # the swing leg
                    a[hips[leg]] = -c_v * error / hip_bound
            if env.step(np.clip(a, -1.0, 1.0))[2]:
                return False
        return True

    rows = []
    for c_v in (float(g) for g in args.gains.split(",")):
        ok = [(imp, survives(c_v, t, imp)) for t, imp in pushes(env)]
        row = {"c_v": c_v, "bwd": sum(s for i, s in ok if i < 0), "fwd": sum(s for i, s in ok if i > 0), "of": N_PHASES}
        print(json.dumps(row), flush=True)
        rows.append(row)
    return {"hip_bound_rad": hip_bound, "gains": rows}


def _patch_oracle_observation() -> None:
    """Append the true CoM velocity (x, z) to the walking task's actor observation (this process only)."""
    from gymnasium import spaces

    from biped.envs import command_walk

    cls = command_walk.BipedCommandWalkEnv
    init, observe = cls.__init__, cls._observation

    def init_wider(self: Any, *a: Any, **k: Any) -> None:
        init(self, *a, **k)
        self.observation_space = spaces.Box(-np.inf, np.inf, (self.observation_space.shape[0] + 2,), np.float32)

    def observe_oracle(self: Any, rpy: Any = None) -> NDArray[np.float32]:
        v = self.sim.com_vel()
        return np.concatenate([observe(self, rpy), 2.0 * np.array([v[0], v[2]], np.float32)]).astype(np.float32)

    cls.__init__, cls._observation = init_wider, observe_oracle  # type: ignore[method-assign]


def _copy_weights_padded(model: Any, source: Any) -> None:
    """``biped.rl.algos.copy_weights`` for a model with more observation entries than ``source`` (SBX PPO): the
    first dense layer of actor and critic gets zero weights for the extra, last entries, so that the model acts and
    values exactly as ``source`` does until it learns to use them."""
    import jax.numpy as jnp
    from flax.core import unfreeze
    from sbx import PPO

    src = PPO.load(source, device="cpu")
    for state in ("actor_state", "vf_state"):
        ours, theirs = getattr(model.policy, state), getattr(src.policy, state)
        params = unfreeze(theirs.params)
        kernel = params["params"]["Dense_0"]["kernel"]
        extra = ours.params["params"]["Dense_0"]["kernel"].shape[0] - kernel.shape[0]
        params["params"]["Dense_0"]["kernel"] = jnp.concatenate([kernel, jnp.zeros((extra, kernel.shape[1]))])
        setattr(model.policy, state, ours.replace(params=params))


def checkpoints(args: argparse.Namespace) -> dict[str, Any]:
    from biped.gait.params import load_gait
    from biped.rl.callbacks import checkpoint_paths, list_checkpoints
    from biped.rl.evaluate import EVAL_SEED, evaluate
    from biped.rl.train import best_model_in

    run, v0 = Path(args.run), load_gait().speed
    seed = EVAL_SEED if args.seed is None else args.seed
    steps = [s for s in list_checkpoints(run / "checkpoints", with_buffer=False) if s % args.every == 0]
    if not steps:
        print(f"{run}: no checkpoint at a multiple of --every {args.every}", file=sys.stderr)
        raise SystemExit(2)
    models = [(str(s), checkpoint_paths(run / "checkpoints", s)[0]) for s in steps] + [("best", best_model_in(run))]
    rows = []
    for name, model in models:
        pushed, _, _ = evaluate(model, episodes=args.episodes, seed=seed, film_first=False, speed=v0, push=IMPULSE)
        nominal, _, _ = evaluate(model, episodes=args.nominal_episodes, seed=seed, film_first=False, speed=v0)
        g = nominal["gait"]
        row = {
            "model": name,
            "push_survived": round((1.0 - pushed["fall_rate"]) * args.episodes),
            "of": args.episodes,
            "nominal_falls": round(nominal["fall_rate"] * args.nominal_episodes),
            "nominal_speed_mps": g.get("walking_speed_mps"),
            "nominal_cost_of_transport": g.get("cost_of_transport"),
            "nominal_stride_m": (g.get("stride_length_m") or {}).get("mean"),
        }
        print(json.dumps(row), flush=True)
        rows.append(row)
    return {"run": str(run), "impulse_ns": IMPULSE, "command_mps": v0, "seed": seed, "models": rows}


def as_walk(args: argparse.Namespace) -> int:
    from biped.envs.push_recovery import walking_env_kwargs
    from biped.errors import BipedError
    from biped.rl.algos import read_model_info, retag_model_file

    try:
        env_kwargs = walking_env_kwargs(read_model_info(args.model).env_kwargs, args.duration)
        if args.mirror is not None:  # the same weights through the mirror (or without it)
            from biped.configio import validate
            from biped.envs.walk_config import WalkTaskConfig

            data = env_kwargs["task"].model_dump()
            data["action"]["mirror"] = args.mirror
            env_kwargs["task"] = validate(WalkTaskConfig, data, "--mirror")
        retag_model_file(args.model, args.out, env_kwargs)
    except (BipedError, OSError) as err:  # not a walking-task policy zip; an --out that cannot be written
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(f"wrote {args.out}")
    return 0


def main() -> int:
    from biped.cli.common import bounded_float, int_in_range
    from biped.envs.walk_config import MirrorHalf

    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="probe", required=True)
    o = sub.add_parser("open-loop")
    o.add_argument("--population", type=int, default=40)
    o.add_argument("--iterations", type=int, default=10)
    o.add_argument("--seed", type=int, default=0)
    o.add_argument("--hip-bound", type=float, default=None, help="rad at |a| = 1 (default: the config's)")
    o.add_argument("--out", type=Path, default=ROOT / "docs" / "data" / "push_probe_open_loop.json")
    fa = sub.add_parser("falls")
    fa.add_argument("--out", type=Path, default=ROOT / "docs" / "data" / "push_probe_falls.json")
    f = sub.add_parser("feedback")
    f.add_argument("--gains", default="0,0.5,1,1.5,2.5")
    f.add_argument("--out", type=Path, default=ROOT / "docs" / "data" / "push_probe_feedback.json")
    t = sub.add_parser("oracle-train")
    t.add_argument("--out", required=True)
    t.add_argument("--seed", default="0")
    t.add_argument("--episodes", default="20")
    e = sub.add_parser("oracle-eval")
    e.add_argument("run")
    e.add_argument("--episodes", default="20")
    e.add_argument("--duration", default=None, help="episode length, s (default: the run's training episodes)")
    e.add_argument("--seed", default=None, help="seed of the first episode (default: biped eval's)")
    e.add_argument("--out", default=None, help="metrics folder (default: RUN/eval_push2; needed for a model zip)")
    r = sub.add_parser("oracle-recover")
    r.add_argument("--out", required=True)
    r.add_argument("--seed", default="0")
    r.add_argument("--episodes", default="20")
    r.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="as biped train --set")
    c = sub.add_parser("checkpoints")
    c.add_argument("run")
    c.add_argument("--every", type=int_in_range("--every", 1), default=500_000)
    c.add_argument("--episodes", type=int_in_range("--episodes", 1), default=20)
    c.add_argument("--nominal-episodes", type=int_in_range("--nominal-episodes", 1), default=5)
    # other seeds than biped eval's, to pick a checkpoint without picking it on the episodes it is then reported on
    c.add_argument(
        "--seed", type=int_in_range("--seed", 0), default=None, help="seed of the first episode (default: biped eval's)"
    )
    c.add_argument("--out", type=Path, required=True)
    w = sub.add_parser("as-walk")
    w.add_argument("model", type=Path)
    w.add_argument(
        "--duration", type=bounded_float("--duration", 4.5, 120.0, lo_open=False), default=20.0, help="episode, s"
    )
    w.add_argument("--out", type=Path, required=True)
    w.add_argument(
        "--mirror",
        choices=get_args(MirrorHalf),
        default=None,
        help="also set the task's action.mirror (default: the model's own)",
    )
    args = p.parse_args()

    if args.probe == "as-walk":
        return as_walk(args)

    if args.probe in ("oracle-train", "oracle-eval", "oracle-recover"):
        _patch_oracle_observation()
        import biped.rl.train as rl_train
        from biped.cli.main import main as biped
        from biped.gait.params import load_gait
        from biped.rl.train import best_model_in

        run = args.run if args.probe == "oracle-eval" else args.out
        train = ["train", "--seed", args.seed, "--out", run, "--no-progress"]
        if args.probe == "oracle-recover":
            rl_train.copy_weights = _copy_weights_padded
            train += ["--config", str(ROOT / "configs" / "walk_recover.yaml")]
            train += [x for kv in args.set for x in ("--set", kv)]
        else:
            train += ["--config", str(CONFIG)]
        if args.probe != "oracle-eval":
            try:
                biped(train)
            except SystemExit as done:
                if done.code:
                    return int(done.code)
        speed = str(load_gait().speed)
        duration = getattr(args, "duration", None) or ("20" if args.probe == "oracle-recover" else None)
        more = (["--duration", duration] if duration else []) + (
            ["--seed", args.seed] if args.probe == "oracle-eval" and args.seed else []
        )
        biped(
            [
                "eval",
                run if run.endswith(".zip") else str(best_model_in(run)),
                "--speed",
                speed,
                "--push",
                str(IMPULSE),
                "--episodes",
                args.episodes,
                "--no-video",
                *more,
                "--out",
                (args.out if args.probe == "oracle-eval" else None) or str(Path(run) / "eval_push2"),
            ]
        )
        return 0
    from biped.io import write_json

    t0 = time.time()
    probes = {"open-loop": open_loop, "falls": falls, "feedback": feedback, "checkpoints": checkpoints}
    result = probes[args.probe](args)
    result.update(command=" ".join(["benchmarks/push_probe.py", *sys.argv[1:]]), wall_s=round(time.time() - t0, 1))
    write_json(args.out, result)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
