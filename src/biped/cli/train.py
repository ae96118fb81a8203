"""``biped train``: train DDPG (the paper's), TD3 or SAC; ``--resume DIR`` continues a run."""

from __future__ import annotations

import argparse
from pathlib import Path

from biped.cli.common import add_robot_arg, int_in_range, positive_int, robot_from
from biped.errors import ConfigError


def register(sub: argparse._SubParsersAction) -> None:
    from typing import get_args

    from biped.rl.config import ALGOS, BACKENDS, MAX_ENVS, VecEnvKind

    p = sub.add_parser(
        "train", help="train a policy: the paper's DDPG (or TD3, SAC), or PPO on the walking task (--config)"
    )
    p.add_argument("--algo", choices=ALGOS, default=None, help="algorithm (default: the config's; ddpg)")
    p.add_argument("--config", type=Path, metavar="FILE", help="training config YAML (default: configs/<algo>.yaml)")
    p.add_argument(
        "--backend", choices=BACKENDS, default=None, help="sb3 (PyTorch) or sbx (JAX, faster); default: the config's"
    )
    p.add_argument(
        "--envs",
        type=int_in_range("--envs", 1, MAX_ENVS),
        metavar="N",
        help=f"envs stepped together, N transitions per step (1 to {MAX_ENVS}; default: the config's, 1)",
    )
    p.add_argument(
        "--vec-env",
        choices=get_args(VecEnvKind),
        default=None,
        help="how the N envs are stepped: dummy (one after the other), subproc (SB3, one process each, pipes), "
        "shm (in parallel on the cores, shared memory), batch (the walking task as one MuJoCo batch on every core, the "
        "fastest: docs/speed.md); default: the config's",
    )
    add_robot_arg(p, "the config's env.robot, else configs/robot.yaml")
    p.add_argument("--timesteps", type=positive_int("--timesteps"), metavar="N", help="total env steps")
    p.add_argument("--seed", type=int, metavar="S", help="random seed (default: the config's)")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a config key (dotted, e.g. hyper.ppo.log_std_init=-1; the value is YAML); repeatable",
    )
    p.add_argument("--out", type=Path, metavar="DIR", help="run folder to create")
    p.add_argument("--resume", type=Path, metavar="DIR", help="continue the run in DIR from its newest checkpoint")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(handler=_train)


def _train(args: argparse.Namespace) -> int:
    from biped.rl.config import config_for
    from biped.rl.train import resume, train

    if args.resume is not None:
        given = (args.out, args.config, args.algo, args.seed, args.backend, args.envs, args.vec_env, args.robot)
        if any(a is not None for a in given) or args.set:
            raise ConfigError("--resume DIR takes its config from DIR; give only --timesteps with it")
        path = resume(
            args.resume, timesteps=args.timesteps, progress=not args.no_progress, started=args.started, argv=args.argv
        )
    else:
        if args.out is None:
            raise ConfigError("--out DIR is required (or --resume DIR)")
        if args.seed is not None and args.seed < 0:
            raise ConfigError(f"--seed must be >= 0 (got {args.seed})")
        cfg = config_for(
            args.algo,
            args.config,
            args.set,
            timesteps=args.timesteps,
            seed=args.seed,
            backend=args.backend,
            n_envs=args.envs,
            vec_env=args.vec_env,
        )
        if args.robot is not None:
            cfg = cfg.model_copy(update={"env": cfg.env.model_copy(update={"robot": robot_from(args)})})
        path = train(cfg, args.out, progress=not args.no_progress, started=args.started, argv=args.argv)
    print(f"last checkpoint: {path}")
    return 0
