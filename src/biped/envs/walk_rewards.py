"""The walking task's reward, term by term; the reward is exactly the sum of :data:`WALK_TERM_KEYS`' values.

Every weight is per second: each term is its rate times the control step (0.02 s), as legged_gym scales its terms,
so that an episode's return is in the units of its duration (a perfect 20-s walk earns ``20·(w_track + w_alive)``)
and the critic's targets stay of order one to ten whatever the control rate.

- ``reward_tracking`` = ``w_track · exp(−((v − v_target)/σ)²)``: ``v`` the CoM's forward displacement over the
  control step divided by the step, ``v_target`` the same for the reference walk's planned CoM (so the command,
  shaped in time by the plan: at rest while the walk starts, the LIPM's swing within each step).
- ``reward_alive`` = ``w_alive`` per step while upright (a fall ends the episode, losing every later step).
- eq. (4)'s penalties, with the paper's forms and smaller weights (``configs/walk.yaml``): ``reward_lateral``,
  ``reward_vertical``, ``reward_orientation``, ``reward_vertical_accel``, ``reward_control`` (on the action, which
  in residual mode is the offset from the reference gait: it asks for the spline walk unless deviating pays).
- ``reward_action_rate`` = ``−w_rate · Σ(a − a_prev)²``: smooth commands.
- ``reward_pace`` = ``−w_pace · (r − 1)²``, ``r`` the reference clock's pace this step (1 unless ``action.timing``
  lets the policy pace it): it holds the gait's period, so that at a tracked speed the stride stays the reference's. The
  control penalty already weighs the timing action like a joint's; this term prices the pace on its own scale.
- ``reward_power`` = ``−w_power · Σ|τ·q̇|``, the servos' mechanical power (W, every joint, no regeneration: the
  cost of transport's integrand) at the end of the control step: it prices effort itself, where the control
  penalty prices only the distance from the reference gait.
- ``reward_imitation`` = ``w_imit · exp(−Σ(q − q_ref)²/σ_imit²)``, ``q`` the joint angles at the end of the control
  step and ``q_ref`` the reference gait's at the reference clock then: the spline gait as a motion to imitate
  (DeepMimic's pose term), for a pure policy that has no gait under its action.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from biped.envs import rewards
from biped.envs.walk_config import WalkRewardConfig

WALK_TERM_KEYS: tuple[str, ...] = (
    "reward_tracking",
    "reward_alive",
    "reward_lateral",
    "reward_vertical",
    "reward_orientation",
    "reward_vertical_accel",
    "reward_control",
    "reward_action_rate",
    "reward_pace",
    "reward_power",
    "reward_imitation",
)


def eq4_weights(cfg: WalkRewardConfig) -> rewards.RewardWeights:
    """eq. (4)'s weights of the walking reward (no forward term: tracking replaces it)."""
    return rewards.RewardWeights(
        forward=0.0,
        lateral=cfg.lateral,
        vertical=cfg.vertical,
        orientation=cfg.orientation,
        pitch=cfg.pitch,
        roll=cfg.roll,
        yaw=cfg.yaw,
        vertical_accel=cfg.vertical_accel,
        control=cfg.control,
        healthy=0.0,
    )


def walk_terms(
    cfg: WalkRewardConfig,
    w4: rewards.RewardWeights,
    v: float,
    v_target: float,
    com_vel: NDArray[np.float64],
    vz_prev: float,
    rpy: NDArray[np.float64],
    action: NDArray[np.float64],
    prev_action: NDArray[np.float64],
    dt: float,
    healthy: bool,
    clock_rate: float = 1.0,
    power_w: float = 0.0,
    pose_error: float = 0.0,
) -> dict[str, float]:
    """Every term, keyed by :data:`WALK_TERM_KEYS` (``power_w``: the servos' mechanical power Σ|τ·q̇|, W;
    ``pose_error``: Σ(q − q_ref)² over the joints, rad²)."""
    da = action - prev_action
    rates = {
        "reward_tracking": cfg.tracking * math.exp(-(((v - v_target) / cfg.tracking_sigma) ** 2)),
        "reward_alive": cfg.alive if healthy else 0.0,
        "reward_lateral": rewards.lateral_penalty(w4, com_vel),
        "reward_vertical": rewards.vertical_penalty(w4, com_vel),
        "reward_orientation": rewards.orientation_penalty(w4, rpy),
        "reward_vertical_accel": rewards.vertical_accel_penalty(w4, float(com_vel[2]), vz_prev, dt),
        "reward_control": rewards.control_penalty(w4, action),
        "reward_action_rate": -cfg.action_rate * float(np.dot(da, da)),
        "reward_pace": -cfg.pace * (clock_rate - 1.0) ** 2,
        "reward_power": -cfg.power * power_w,
        "reward_imitation": cfg.imitation * math.exp(-pose_error / cfg.imitation_sigma**2),
    }
    return {k: v * dt for k, v in rates.items()}


def walk_total(terms: dict[str, float]) -> float:
    return float(sum(terms[k] for k in WALK_TERM_KEYS))
