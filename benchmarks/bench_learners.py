"""The walking task's learner by measurement: SBX's PPO against rsl_rl's PPO (the PPO of legged_gym, Isaac Lab and
mjlab) on the same batched env, the same hyper-parameters and the same step budget.

Each learner trains ``configs/walk.yaml`` (from scratch, ``--steps`` env steps, seed ``--seed``) one after the
other on this machine, and every ``eval_freq`` steps both are evaluated the same way: the config's evaluation
(``eval_episodes`` deterministic episodes of the single env from ``eval_seed``, randomized and pushed as in
training), its mean return and its fall share, against the wall time of the run (evaluations included). The JSON
and a figure go to ``docs/data/bench_learners.json`` and ``docs/figures/bench_learners.png``.

    .venv/bin/python benchmarks/bench_learners.py [--steps 1000000] [--seed 0]

rsl_rl is driven through its own ``OnPolicyRunner`` on an adapter of :class:`biped.envs.walk_batch.BatchedCommandWalk`
(its ``VecEnv``: TensorDict observations, ``time_outs`` for the bootstrapping); the mapping of the hyper-parameters is
:func:`rsl_cfg`. rsl-rl-lib is not a dependency of the package: ``pip install rsl-rl-lib`` to run this benchmark.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def rsl_cfg(cfg: Any) -> dict[str, Any]:
    """rsl_rl's runner configuration for the walking config's PPO hyper-parameters (the same algorithm: the same
    rollout length, epochs, minibatch size, clip, GAE, loss weights, learning rate held fixed, network and initial
    exploration noise)."""
    h, p = cfg.hyper, cfg.hyper.ppo
    mlp = {
        "class_name": "MLPModel",
        "hidden_dims": list(h.net_arch),
        "activation": h.activation,
        "obs_normalization": False,  # as SBX: the observation is used as the env gives it
    }
    return {
        "num_steps_per_env": p.n_steps,
        "save_interval": 10**9,
        "obs_groups": {"actor": ["policy"], "critic": ["policy"]},
        "actor": {
            **mlp,
            "distribution_cfg": {
                "class_name": "GaussianDistribution",
                "init_std": float(np.exp(p.log_std_init)),
                "std_type": "log",
            },
        },
        "critic": dict(mlp),
        "algorithm": {
            "class_name": "PPO",
            "num_learning_epochs": p.n_epochs,
            "num_mini_batches": cfg.n_envs * p.n_steps // h.batch_size,
            "clip_param": p.clip_range,
            "gamma": h.gamma,
            "lam": p.gae_lambda,
            "value_loss_coef": p.vf_coef,
            "entropy_coef": p.ent_coef,
            "learning_rate": h.learning_rate,
            "max_grad_norm": p.max_grad_norm,
            "schedule": "fixed",
        },
    }


def _rsl_env(venv: Any, episode_steps: int) -> Any:
    import torch
    from rsl_rl.env import VecEnv
    from tensordict import TensorDict

    class RslWalk(VecEnv):
        """rsl_rl's view of the batched walking env (obs group ``policy``; time-outs for the bootstrapping)."""

        def __init__(self) -> None:
            self.venv = venv
            self.num_envs = venv.num_envs
            self.num_actions = int(venv.action_space.shape[0])
            self.max_episode_length = episode_steps
            self.episode_length_buf = torch.zeros(self.num_envs, dtype=torch.long)
            self.device = "cpu"
            self.cfg: dict[str, Any] = {}
            self._obs = self._td(venv.reset())

        def _td(self, obs: np.ndarray) -> TensorDict:
            return TensorDict({"policy": torch.from_numpy(obs)}, batch_size=[self.num_envs])

        def get_observations(self) -> TensorDict:
            return self._obs

        def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict[str, Any]]:
            obs, rew, done, infos = self.venv.step(actions.numpy())
            timeouts = np.array([bool(i.get("TimeLimit.truncated", False)) for i in infos])
            self._obs = self._td(obs)
            return (
                self._obs,
                torch.from_numpy(rew),
                torch.from_numpy(done.astype(np.uint8)),
                {"time_outs": torch.from_numpy(timeouts)},
            )

    return RslWalk()


class _Evaluator:
    """The config's evaluation, the same for both learners: SB3's ``evaluate_policy`` on the single env from
    ``eval_seed``, with each episode's fall."""

    def __init__(self, cfg: Any) -> None:
        from stable_baselines3.common.vec_env import DummyVecEnv

        from biped.rl.algos import make_env

        self.cfg = cfg
        self.env = DummyVecEnv([lambda: make_env(cfg.env.env_kwargs())])
        self.rows: list[dict[str, float]] = []
        self.eval_s = 0.0

    def __call__(self, predictor: Any, steps: int, wall_s: float) -> None:
        from stable_baselines3.common.evaluation import evaluate_policy

        t0 = time.perf_counter()
        fell: list[float] = []

        def note(locals_: dict[str, Any], _: dict[str, Any]) -> None:
            if locals_["done"]:
                info = locals_["info"]
                fell.append(float(bool(info.get("fell")) or bool(info.get("nonfinite"))))

        self.env.seed(self.cfg.eval_seed)
        returns, _ = evaluate_policy(
            predictor,
            self.env,
            n_eval_episodes=self.cfg.eval_episodes,
            deterministic=True,
            callback=note,
            return_episode_rewards=True,
        )
        self.eval_s += time.perf_counter() - t0
        row = {
            "steps": steps,
            "wall_s": round(wall_s, 1),
            "return": float(np.mean(returns)),
            "fall_share": float(np.mean(fell)),
        }
        self.rows.append(row)
        print(
            f"  {steps:>9d} steps  {wall_s:7.1f} s  return {row['return']:8.2f}  falls {row['fall_share']:.2f}",
            flush=True,
        )


def run_sbx(cfg: Any, steps: int) -> dict[str, Any]:
    """SBX's PPO as ``biped train`` builds it, evaluated every ``eval_freq`` steps."""
    from stable_baselines3.common.callbacks import BaseCallback

    from biped.rl.algos import make_model, make_vec_env, seed_everything

    seed_everything(cfg.seed, cfg.torch_threads)
    ev = _Evaluator(cfg)
    t0 = time.perf_counter()
    venv = make_vec_env(cfg.env.env_kwargs(), cfg.n_envs, seed=cfg.seed, kind=cfg.vec_env)
    model = make_model(cfg, venv, tensorboard_log=None)

    class Every(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps % cfg.eval_freq < cfg.n_envs:
                ev(self.model, self.num_timesteps, time.perf_counter() - t0)
            return True

    model.learn(steps, callback=Every())
    wall = time.perf_counter() - t0
    return {
        "learner": "sbx",
        "wall_s": round(wall, 1),
        "eval_s": round(ev.eval_s, 1),
        "train_steps_per_s": round(model.num_timesteps / (wall - ev.eval_s), 1),
        "evals": ev.rows,
    }


def run_rsl(cfg: Any, steps: int) -> dict[str, Any]:
    """rsl_rl's PPO (its ``OnPolicyRunner``) on the same batched env and hyper-parameters."""
    import torch
    from rsl_rl.runners import OnPolicyRunner

    from biped.rl.algos import make_vec_env, seed_everything

    seed_everything(cfg.seed, cfg.torch_threads)
    ev = _Evaluator(cfg)
    t0 = time.perf_counter()
    venv = make_vec_env(cfg.env.env_kwargs(), cfg.n_envs, seed=cfg.seed, kind=cfg.vec_env)
    env = _rsl_env(venv, venv.max_steps)  # type: ignore[attr-defined]
    runner = OnPolicyRunner(env, rsl_cfg(cfg), log_dir=None, device="cpu")
    per_it = cfg.n_envs * cfg.hyper.ppo.n_steps

    class Predictor:
        def predict(
            self, obs: np.ndarray, state: Any = None, episode_start: Any = None, deterministic: bool = True
        ) -> tuple[np.ndarray, None]:
            from tensordict import TensorDict

            with torch.inference_mode():
                td = TensorDict({"policy": torch.as_tensor(obs, dtype=torch.float32)}, batch_size=[obs.shape[0]])
                a = runner.alg.actor(td, stochastic_output=False)
            return np.clip(a.numpy(), -1.0, 1.0), None

    every = max(1, cfg.eval_freq // per_it)

    def on_iteration(r: Any, it: int, *_: Any) -> None:
        if (it + 1) % every == 0:
            ev(Predictor(), (it + 1) * per_it, time.perf_counter() - t0)

    runner.iteration_callbacks.append(on_iteration)
    runner.learn(-(-steps // per_it))
    wall = time.perf_counter() - t0
    done = -(-steps // per_it) * per_it
    return {
        "learner": "rsl_rl",
        "wall_s": round(wall, 1),
        "eval_s": round(ev.eval_s, 1),
        "train_steps_per_s": round(done / (wall - ev.eval_s), 1),
        "evals": ev.rows,
    }


def _figure(results: list[dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_r, ax_f) = plt.subplots(1, 2, figsize=(10, 3.6))
    for res in results:
        wall = [e["wall_s"] / 60 for e in res["evals"]]
        ax_r.plot(wall, [e["return"] for e in res["evals"]], marker=".", label=res["learner"])
        ax_f.plot(wall, [e["fall_share"] for e in res["evals"]], marker=".", label=res["learner"])
    ax_r.set(xlabel="wall time (min)", ylabel="evaluation return")
    ax_f.set(xlabel="wall time (min)", ylabel="evaluation fall share", ylim=(-0.05, 1.05))
    ax_r.legend()
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", default=str(ROOT / "configs" / "walk.yaml"))
    ap.add_argument("--steps", type=int, default=1_000_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--learners", default="sbx,rsl_rl")
    ap.add_argument("--json", default=str(ROOT / "docs" / "data" / "bench_learners.json"))
    ap.add_argument("--figure", default=str(ROOT / "docs" / "figures" / "bench_learners.png"))
    args = ap.parse_args()

    from biped.rl.config import load_train_config

    cfg = load_train_config(args.config).model_copy(update={"seed": args.seed})
    runs = {"sbx": run_sbx, "rsl_rl": run_rsl}
    results: list[dict[str, Any]] = []
    out = {"config": Path(args.config).name, "steps": args.steps, "seed": args.seed, "results": results}
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    for name in args.learners.split(","):
        print(f"{name}: {args.steps} steps of {Path(args.config).name}, seed {args.seed}", flush=True)
        results.append(runs[name](cfg, args.steps))
        print(f"{name}: {results[-1]['wall_s']} s, {results[-1]['train_steps_per_s']} steps/s training", flush=True)
        Path(args.json).write_text(json.dumps(out, indent=1) + "\n")  # each learner's as soon as it is measured
    _figure(results, Path(args.figure))
    print(f"wrote {args.json} and {args.figure}")


if __name__ == "__main__":
    main()
