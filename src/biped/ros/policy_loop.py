"""The learned controller behind ``biped ros policy``, without ROS: sensor samples in, trajectory commands out.

:class:`PolicyCore` runs a walking-task policy (hybrid residual or pure, ``biped/BipedCommandWalk-v0``; a model zip
or an exported ``.onnx``) with the same :class:`biped.control.hybrid.HybridController` the env trains it with, so
the observation layout, the gait clock and the meaning of the action are the env's. Every control step (50 Hz of
simulation time) it turns the newest joint state, IMU and foot contacts into an action and the action into the
next control step's servo references, sent as a JointTrajectory of one waypoint per physics step, stamped 0 (start
on arrival, as joint_trajectory_controller reads it): a late message delays the step instead of being refused.

Before the policy starts, the robot is moved to the gait's standing pose (``transition`` s) and held there
(``settle`` s). When the joint state is older than :data:`STALE_AFTER_S` the core commands the standing pose
instead of acting on old data, and the gait clock waits; fresh data resumes the walk.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from biped.control.hybrid import HybridController, Readings
from biped.envs.robot_env import control_frame_skip
from biped.envs.walk_config import WalkTaskConfig
from biped.errors import BipedError
from biped.gait.params import load_gait
from biped.robot.config import RobotConfig, load_robot
from biped.robot.names import JOINT_NAMES, N_JOINTS
from biped.ros.command import JointTrajectoryCommand, TrajectoryPoint

#: A joint state older than this (simulation time, s) is stale: the core commands the standing pose.
STALE_AFTER_S = 0.1
#: The node ends its walk when stale input has held it up this long in all (simulation time, s).
GIVE_UP_S = 5.0


class PolicyNodeError(BipedError):
    """The model cannot run as a ROS policy node."""


@dataclass(frozen=True)
class JointSample:
    """The newest ``joint_states``: stamp (s, simulation time), position and velocity in ``JOINT_NAMES`` order."""

    stamp: float
    q: NDArray[np.float64]
    qd: NDArray[np.float64]


@dataclass(frozen=True)
class ImuSample:
    stamp: float
    quat_wxyz: NDArray[np.float64]
    gyro: NDArray[np.float64]
    accel: NDArray[np.float64]


class PolicyCore:
    """A walking-task policy stepping its controller on sensor samples; see the module docstring."""

    def __init__(
        self,
        model: str | Path,
        *,
        speed: float | None = None,
        duration: float = 10.0,
        transition: float = 1.0,
        settle: float = 0.5,
    ) -> None:
        from biped.envs.command_walk import reference_gait
        from biped.rl.evaluate import load_actor

        self.policy, kwargs = load_actor(model)
        task = kwargs.get("task")
        if task is None:
            raise PolicyNodeError(
                f"{model}: a policy of the paper's task (biped/BipedWalk-v0), whose observation holds world-frame "
                "CoM quantities that no robot sensor gives; `biped ros policy` runs walking-task policies "
                "(configs/walk.yaml)"
            )
        self.task: WalkTaskConfig = task  # load_actor validated the task and the robot
        self.robot: RobotConfig = kwargs.get("robot") or load_robot()
        top = self.task.fast_gait.speed
        self.speed = load_gait().speed if speed is None else float(speed)  # default: configs/gait.yaml's 0.23 m/s
        if not (np.isfinite(self.speed) and 0.0 <= self.speed <= top):
            raise PolicyNodeError(f"--speed must be in [0, {top:g}] m/s for this policy (got {self.speed:g})")
        self.dt = self.robot.simulation.timestep
        self.frame_skip = control_frame_skip(self.dt)
        self.control_dt = self.frame_skip * self.dt
        gait = reference_gait(self.robot, self.task, self.speed, duration)
        q_lower, q_upper = self.robot.joint_lower, self.robot.joint_upper
        self.controller = HybridController(
            gait, self.task.action, self.task.observation, q_lower, q_upper, self.frame_skip
        )
        self.controller.reset(gait, self.speed)
        self.duration, self.transition, self.settle = float(duration), float(transition), float(settle)
        self.t_policy: float | None = None  # simulation time at which the policy takes over
        self.acted = 0  # control steps the policy acted
        self.stale = 0  # control steps the standing pose was sent for stale input

    @property
    def standing_pose(self) -> NDArray[np.float64]:
        return self.controller.standing_reference

    def start(self, now: float) -> JointTrajectoryCommand:
        """The first command: to the standing pose over ``transition`` s; the policy starts after ``settle`` s more."""
        self.t_policy = now + self.transition + self.settle
        return self.stand(self.transition)

    def done(self, now: float) -> bool:
        """The walk (``duration`` s of gait) is over, or stale input held it up for :data:`GIVE_UP_S` in all."""
        if self.controller.reference_time >= self.duration - 1e-9:
            return True
        return self.t_policy is not None and now - self.t_policy >= self.duration + GIVE_UP_S

    def step(
        self, now: float, joints: JointSample | None, imu: ImuSample | None, touch: NDArray[np.float64] | None
    ) -> JointTrajectoryCommand | None:
        """The command of the control step starting at simulation time ``now`` (None: nothing to send yet)."""
        if self.t_policy is None:
            raise PolicyNodeError("PolicyCore.start must come first")
        if now < self.t_policy:
            return None
        if joints is None or imu is None or touch is None or now - joints.stamp > STALE_AFTER_S:
            self.stale += 1
            return self.stand(self.control_dt)
        obs = self.controller.observation(
            Readings(
                joint_pos=joints.q,
                joint_vel=joints.qd,
                imu_quat=imu.quat_wxyz,
                imu_gyro=imu.gyro,
                imu_accel=imu.accel,
                foot_touch=np.asarray(touch, dtype=float),
            )
        )
        action, _ = self.policy.predict(obs, deterministic=True)
        q_refs, qd_refs = self.controller.targets(np.asarray(action, dtype=np.float64).reshape(-1))
        self.acted += 1
        points = [TrajectoryPoint(list(q_refs[k]), (k + 1) * self.dt, list(qd_refs[k])) for k in range(self.frame_skip)]
        return JointTrajectoryCommand(JOINT_NAMES, points, stamp=0.0)  # 0: from its arrival (a late one waits)

    def stand(self, after: float) -> JointTrajectoryCommand:
        """To the standing pose in ``after`` s, from the command's arrival."""
        point = TrajectoryPoint(list(self.standing_pose), after, [0.0] * N_JOINTS)
        return JointTrajectoryCommand(JOINT_NAMES, [point], stamp=0.0)


def describe(core: PolicyCore) -> dict[str, Any]:
    """What the node runs, for its log line."""
    return {
        "speed_mps": core.speed,
        "action": core.task.action.mode,
        "observation": list(core.task.observation),
        "control_hz": round(1.0 / core.control_dt, 3),
    }
