"""The paper's reward, eq. (4), as small named terms.

``r = b1·vx − b2·y'² − b3·z'² − b4·(b5·θ² + b6·φ² + b7·ψ²) − b8·|z''| − b9·Σa²``

with Table III's weights (``PAPER_WEIGHTS``). Every term below returns its *signed* contribution, so the reward is
exactly the sum of the terms (penalties are visibly negative). Velocities are the whole-robot centre-of-mass
velocity in the world frame (m/s); θ, φ, ψ are the waist pitch, roll and yaw (rad); ``a`` is the normalized action
in [-1, 1].

The b8 term: eq. (4) prints ``b8·|z'|``, which would penalize the vertical *velocity* a second time (b3 already does),
while Table III names b8 "vertical acceleration". We follow Table III: ``z''`` is the mean vertical acceleration of
the centre of mass over the control step, ``(z'(t) − z'(t − Δt)) / Δt`` in m/s².
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import NDArray

#: Keys of the reward terms in ``info`` (and in TensorBoard), in summation order.
TERM_KEYS: tuple[str, ...] = (
    "reward_forward",
    "reward_lateral",
    "reward_vertical",
    "reward_orientation",
    "reward_vertical_accel",
    "reward_control",
    "reward_healthy",
)


@dataclass(frozen=True)
class RewardWeights:
    """b1..b9 of eq. (4) (paper Table III) plus an optional alive bonus that the paper does not have (0 = off)."""

    forward: float = 100.0  # b1, per m/s of forward CoM velocity
    lateral: float = 10.0  # b2, per (m/s)² of lateral CoM velocity
    vertical: float = 50.0  # b3, per (m/s)² of vertical CoM velocity
    orientation: float = 20.0  # b4, scales the weighted orientation error
    pitch: float = 1.0  # b5, per rad² of waist pitch
    roll: float = 1.0  # b6, per rad² of waist roll
    yaw: float = 1.0  # b7, per rad² of waist yaw
    vertical_accel: float = 5.0  # b8, per m/s² of vertical CoM acceleration
    control: float = 0.005  # b9, per unit² of normalized action
    healthy: float = 0.0  # not in the paper: reward per step while not fallen

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


PAPER_WEIGHTS = RewardWeights()


def forward_reward(w: RewardWeights, com_vel: NDArray[np.float64]) -> float:
    """``+b1·vx``: forward progress of the centre of mass."""
    return w.forward * float(com_vel[0])


def lateral_penalty(w: RewardWeights, com_vel: NDArray[np.float64]) -> float:
    """``−b2·y'²`` (identically 0 on the planar mount)."""
    return -w.lateral * float(com_vel[1]) ** 2


def vertical_penalty(w: RewardWeights, com_vel: NDArray[np.float64]) -> float:
    """``−b3·z'²``: bouncing of the centre of mass."""
    return -w.vertical * float(com_vel[2]) ** 2


def orientation_penalty(w: RewardWeights, rpy: NDArray[np.float64]) -> float:
    """``−b4·(b5·θ² + b6·φ² + b7·ψ²)`` with θ pitch, φ roll, ψ yaw of the waist (roll, yaw are 0 on planar)."""
    roll, pitch, yaw = (float(v) for v in rpy)
    return -w.orientation * (w.pitch * pitch**2 + w.roll * roll**2 + w.yaw * yaw**2)


def vertical_accel_penalty(w: RewardWeights, vz: float, vz_prev: float, dt: float) -> float:
    """``−b8·|z''|`` with ``z''`` the mean vertical CoM acceleration over the control step (Table III's reading)."""
    return -w.vertical_accel * abs((vz - vz_prev) / dt)


def control_penalty(w: RewardWeights, action: NDArray[np.float64]) -> float:
    """``−b9·Σa²`` over the normalized action."""
    return -w.control * float(np.dot(action, action))


def healthy_reward(w: RewardWeights, healthy: bool) -> float:
    """Alive bonus (not in eq. 4; 0 by default)."""
    return w.healthy if healthy else 0.0


def reward_terms(
    w: RewardWeights,
    com_vel: NDArray[np.float64],
    vz_prev: float,
    rpy: NDArray[np.float64],
    action: NDArray[np.float64],
    dt: float,
    healthy: bool,
) -> dict[str, float]:
    """All terms of eq. (4), keyed by :data:`TERM_KEYS`; the reward is ``sum(terms.values())``."""
    return {
        "reward_forward": forward_reward(w, com_vel),
        "reward_lateral": lateral_penalty(w, com_vel),
        "reward_vertical": vertical_penalty(w, com_vel),
        "reward_orientation": orientation_penalty(w, rpy),
        "reward_vertical_accel": vertical_accel_penalty(w, float(com_vel[2]), vz_prev, dt),
        "reward_control": control_penalty(w, action),
        "reward_healthy": healthy_reward(w, healthy),
    }


def total(terms: dict[str, float]) -> float:
    """The reward: the plain sum of the terms, in :data:`TERM_KEYS` order."""
    return float(sum(terms[k] for k in TERM_KEYS))
