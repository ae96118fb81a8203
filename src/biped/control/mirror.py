"""The robot's left-right mirror symmetry, as the walking task's controller sees it.

The biped is symmetric about its sagittal plane: the mirror image of a state (the left and right legs swapped, the
waist reflected in the plane) is a state of the same robot, and the mirror image of what the robot does next is what
it would do from there. The walking gait is symmetric too: the right leg moves as the left leg half a cycle later
(``docs/rl.md`` "Mirror"). :class:`Mirror` maps the actor's observation and action to their mirror images, block by
block of :data:`~biped.envs.walk_config.ACTOR_OBSERVATIONS`:

- per-joint blocks (``joint_pos``, ``joint_vel``, ``gait_ref``, the joint part of ``prev_action``) and ``foot_touch``:
  the two legs swapped;
- ``clock``: half a cycle on, ``(sin, cos) → (−sin, −cos)``;
- the waist IMU, reflected in the sagittal plane ``y → −y``: the orientation ``(w, x, y, z) → (w, −x, y, −z)``, the
  gyro (an axial vector) ``(x, y, z) → (−x, y, −z)``, the accelerometer ``(x, y, z) → (x, −y, z)``;
- ``command`` and the clock-pace action: unchanged.

With ``action.mirror`` set, :class:`~biped.control.hybrid.HybridController` applies it in one half of the gait cycle
(phase-based mirroring, Abdolhosseini et al., "On Learning Symmetric Locomotion", MIG 2019): there the policy sees
the mirror image of the robot and its action is mirrored back, so that a policy only ever meets one leg's swing and
what it learns for that leg serves the other.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from biped.envs.walk_config import ACTOR_OBSERVATIONS, MirrorHalf
from biped.robot import names

_OTHER_SIDE: dict[names.Side, names.Side] = {"left": "right", "right": "left"}
#: Index of each joint's mirror image in ``JOINT_NAMES`` order (its namesake on the other leg).
JOINT_MIRROR: NDArray[np.int64] = np.array(
    [names.JOINT_NAMES.index(names.joint_name(_OTHER_SIDE[s], k)) for s in names.SIDES for k in names.JOINT_KINDS]
)
#: Per-entry signs of the blocks that the sagittal reflection flips.
_SIGNS: dict[str, tuple[float, ...]] = {
    "imu_quat": (1.0, -1.0, 1.0, -1.0),
    "imu_gyro": (-1.0, 1.0, -1.0),
    "imu_accel": (1.0, -1.0, 1.0),
    "clock": (-1.0, -1.0),
}
_JOINT_BLOCKS = ("joint_pos", "joint_vel", "gait_ref")


def in_mirrored_half(half: MirrorHalf, phase: float) -> bool:
    """Whether gait phase ``phase`` (0 = the left foot lifts off, :meth:`SampledGait.phase`) lies in the half-cycle
    ``half`` that is mirrored: ``left_swing`` is ``[0, 0.5)``, ``right_swing`` ``[0.5, 1)``."""
    if half == "none":
        return False
    return (phase < 0.5) == (half == "left_swing")


class Mirror:
    """The mirror image of observations with the blocks ``observation`` (in that order) and of actions of
    ``action_size`` entries (6 joints, then the clock pace if any). Both maps are their own inverse."""

    def __init__(self, observation: Sequence[str], action_size: int) -> None:
        self.action_index = np.concatenate([JOINT_MIRROR, np.arange(names.N_JOINTS, action_size)])
        index: list[NDArray[np.int64]] = []
        sign: list[NDArray[np.float64]] = []
        start = 0
        for name in observation:
            size = action_size if name == "prev_action" else ACTOR_OBSERVATIONS[name]
            local = np.arange(size)
            if name in _JOINT_BLOCKS:
                local = JOINT_MIRROR
            elif name == "prev_action":
                local = self.action_index
            elif name == "foot_touch":
                local = np.array([1, 0])
            index.append(start + local)
            sign.append(np.asarray(_SIGNS.get(name, (1.0,) * size)))
            start += size
        self.obs_index = np.concatenate(index)
        self.obs_sign = np.concatenate(sign).astype(np.float32)

    def observation(self, obs: NDArray[np.floating]) -> NDArray[np.float32]:
        """The mirror image of an observation (or of a batch, the last axis the observation)."""
        return (np.asarray(obs)[..., self.obs_index] * self.obs_sign).astype(np.float32)

    def action(self, a: NDArray[np.floating]) -> NDArray[np.float64]:
        """The mirror image of an action (or of a batch)."""
        return np.asarray(a, dtype=np.float64)[..., self.action_index]
