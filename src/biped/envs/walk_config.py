"""The walking task's settings (``task:`` of ``configs/walk.yaml``): command, action, observation, reward and
randomization, each a typed block whose bad values fail in one line naming the field and the allowed range.

Defaults are the shipped task (``docs/rl.md`` explains each choice); every range is sampled per episode unless said.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import Field, field_validator, model_validator

from biped.configio import StrictModel, validate

NonNeg = Annotated[float, Field(ge=0.0)]
Pos = Annotated[float, Field(gt=0.0)]

#: What the actor may observe: the robot's own sensors and controller state (name: size).
ACTOR_OBSERVATIONS: dict[str, int] = {
    "joint_pos": 6,  # joint encoders, rad
    "joint_vel": 6,  # joint encoder velocities, rad/s (scaled by 0.1)
    "imu_quat": 4,  # waist IMU orientation (w, x, y, z)
    "imu_gyro": 3,  # waist IMU angular velocity, sensor frame, rad/s (scaled by 0.25)
    "imu_accel": 3,  # waist IMU specific force, sensor frame, in g
    "foot_touch": 2,  # foot touch sensors, 1 when the normal force is above 1 N
    "prev_action": 6,  # the action of the previous control step (7 with action.timing)
    "command": 1,  # commanded forward speed, m/s (scaled by 2)
    "clock": 2,  # sin, cos of the reference gait's cycle phase
    "gait_ref": 6,  # the reference gait's joint angles now (a function of the command and the time), rad
}
#: World-frame quantities a robot cannot measure: refused for the actor (named so that the error says why).
WORLD_QUANTITIES = ("com_pos", "com_vel", "waist_pos", "waist_linvel", "friction", "distance")
DEFAULT_OBSERVATION = tuple(ACTOR_OBSERVATIONS)


class RangeModel(StrictModel):
    """A closed interval ``[low, high]`` of a per-episode draw; ``low == high`` fixes the value."""

    low: float
    high: float

    @model_validator(mode="after")
    def _ordered(self) -> RangeModel:
        if self.low > self.high:
            raise ValueError(f"low ({self.low}) must be <= high ({self.high})")
        return self


class CommandConfig(StrictModel):
    """Commanded forward speed, m/s: drawn per episode from ``levels`` evenly spaced values in ``[low, high]``
    (each level is one precomputed reference gait; ``biped eval --speed`` evaluates at any value in between)."""

    low: Annotated[float, Field(ge=0.0, le=1.0)] = 0.0
    high: Annotated[float, Field(ge=0.0, le=1.0)] = 0.5
    levels: Annotated[int, Field(ge=1, le=51)] = 11

    @model_validator(mode="after")
    def _ordered(self) -> CommandConfig:
        if self.low > self.high:
            raise ValueError(f"command.low ({self.low}) must be <= command.high ({self.high})")
        return self


class FastGaitConfig(StrictModel):
    """The reference gait at the top speed; between the paper's gait (``configs/gait.yaml``, 0.23 m/s) and this one
    the period, hip height, double-support share and start duration are interpolated linearly in speed, and the
    stride is speed × period. Below 0.23 m/s the paper's gait is kept with a shorter stride.

    Its stride and hip height are shares of the robot's straight-leg height (``RobotConfig.leg_length``), so that
    the fast gait follows a changed robot; its period is the time that stride takes at ``speed``
    (:meth:`period_on`): 1.2 s for the 0.6-m stride of the paper's 0.64-m legs at 0.5 m/s."""

    speed: Annotated[float, Field(gt=0.0, le=1.0)] = 0.5
    stride_ratio: Annotated[float, Field(gt=0.0, le=1.5)] = 0.9375  # of the straight-leg height: 0.6 m here
    hip_height_ratio: Annotated[float, Field(gt=0.3, lt=1.0)] = 0.875  # of the straight-leg height: 0.56 m here
    double_support_fraction: Annotated[float, Field(ge=0.05, le=0.8)] = 0.1
    start_duration: Annotated[float, Field(ge=0.2, le=10.0)] = 1.5

    def period_on(self, leg_length: float) -> float:
        """The gait cycle at the top speed on legs of ``leg_length`` m: stride over speed, s."""
        return self.stride_ratio * leg_length / self.speed


class ActionConfig(StrictModel):
    """``residual``: offsets added to the reference gait's joint angles, ``bound`` rad at ±1 per joint kind (hip,
    knee, ankle); ``pure``: joint angles themselves, ``bound`` rad at ±1 about the standing pose, no reference."""

    mode: Literal["residual", "pure"] = "residual"
    bound: tuple[Pos, Pos, Pos] = (0.3, 0.3, 0.3)
    #: Residual mode: a 7th action entry changes the rate of the reference gait's clock by up to ± this share
    #: (0.5: half to one and a half times the gait's pace), so that the policy can step sooner or later; 0: the
    #: gait's own timing and 6 actions.
    timing: Annotated[float, Field(ge=0.0, le=0.9)] = 0.0
    #: Pure mode: the servos' targets move linearly from the last action's to this one's over a control step (a
    #: motion profile, as the XM540's profile settings give), ``feed_forward`` times that slope their reference
    #: velocity (its velocity feed-forward gain); False: each action's targets held with a zero reference velocity,
    #: so that every new action is a step for the PID and its D term brakes every motion.
    ramp: bool = False
    feed_forward: Annotated[float, Field(ge=0.0, le=1.0)] = 1.0

    @model_validator(mode="after")
    def _gait_options_need_a_gait(self) -> ActionConfig:
        if self.mode == "pure" and self.timing > 0:
            raise ValueError("action.timing needs action.mode = residual (a pure policy has no gait clock to pace)")
        if self.mode == "residual" and self.ramp:
            raise ValueError("action.ramp needs action.mode = pure (a residual rides on the gait's own velocity)")
        return self

    @property
    def size(self) -> int:
        return 6 + (self.timing > 0)


class WalkRewardConfig(StrictModel):
    """Weights of the walking reward (``biped.envs.walk_rewards``), per second: speed tracking and alive, eq. (4)'s
    penalties with smaller weights, an action-rate penalty, a clock-pace penalty, a power penalty and the imitation of
    the reference gait's joint angles."""

    tracking: NonNeg = 1.0  # × exp(-(v - v_target)² / sigma²)
    tracking_sigma: Pos = 0.15  # m/s
    alive: NonNeg = 0.5  # while upright
    lateral: NonNeg = 10.0  # eq. (4) b2, per (m/s)²
    vertical: NonNeg = 2.0  # b3, per (m/s)²
    orientation: NonNeg = 2.0  # b4
    pitch: NonNeg = 1.0  # b5
    roll: NonNeg = 1.0  # b6
    yaw: NonNeg = 1.0  # b7
    vertical_accel: NonNeg = 0.005  # b8, per m/s²
    control: NonNeg = 0.02  # b9, per unit² of action
    action_rate: NonNeg = 0.02  # per unit² of action change between control steps
    pace: NonNeg = 0.0  # per unit² of the reference clock's pace away from 1 (action.timing)
    power: NonNeg = 0.0  # per W of the servos' mechanical power, Σ|τ·q̇|
    imitation: NonNeg = 0.0  # × exp(-Σ(q - q_ref)² / imitation_sigma²), q_ref the reference gait's angles now
    imitation_sigma: Annotated[float, Field(ge=0.01, le=5.0)] = 0.5  # rad, over the six joints


class NoiseConfig(StrictModel):
    """Standard deviations of the Gaussian noise on the actor's sensors (drawn every control step)."""

    joint_pos: NonNeg = 0.005  # rad
    joint_vel: NonNeg = 0.1  # rad/s
    imu_quat: NonNeg = 0.01  # per quaternion component (renormalized)
    imu_gyro: NonNeg = 0.05  # rad/s
    imu_accel: NonNeg = 0.3  # m/s²


#: The strongest push a config may draw or ``biped eval --push`` give, N·s: a velocity change of 5 m/s on the
#: 3.9-kg robot, far past any recovery.
MAX_PUSH_IMPULSE = 20.0


class PushConfig(StrictModel):
    """Horizontal pushes on the waist: ``per_episode`` of them at uniformly random times of the walking phase, each
    ``duration`` s long with an impulse drawn from ``impulse`` (N·s), forward or backward with equal chance."""

    per_episode: Annotated[int, Field(ge=0, le=20)] = 2
    impulse: RangeModel = RangeModel(low=0.0, high=2.5)
    duration: Annotated[float, Field(gt=0.0, le=1.0)] = 0.1

    @field_validator("impulse")
    @classmethod
    def _in_range(cls, v: RangeModel) -> RangeModel:
        if v.low < 0 or v.high > MAX_PUSH_IMPULSE:
            raise ValueError(f"impulse must lie in [0, {MAX_PUSH_IMPULSE:g}] N·s (got {v.low}..{v.high})")
        return v


class RandomizationConfig(StrictModel):
    """Per-episode randomization beyond the floor friction (``friction_low/high`` of the env block)."""

    mass_scale: RangeModel = RangeModel(low=0.9, high=1.1)  # each link's mass and inertia, ×
    motor_strength: RangeModel = RangeModel(low=0.85, high=1.15)  # each servo's torque (stall, gains, back-EMF), ×
    latency: RangeModel = RangeModel(low=0.0, high=0.02)  # s before a new action reaches the servos (≤ 1 step)
    noise: NoiseConfig = NoiseConfig()
    push: PushConfig = PushConfig()
    payload: RangeModel = RangeModel(low=0.0, high=0.0)  # kg, a point mass on the waist (the robot is 3.9 kg)
    incline: RangeModel = RangeModel(low=0.0, high=0.0)  # degrees, the floor's slope along x (+ uphill)

    @model_validator(mode="after")
    def _ranges(self) -> RandomizationConfig:
        for name in ("mass_scale", "motor_strength"):
            r: RangeModel = getattr(self, name)
            if not 0.1 <= r.low <= r.high <= 10.0:
                raise ValueError(f"{name} must lie in [0.1, 10] (got {r.low}..{r.high})")
        if self.latency.low < 0:
            raise ValueError(f"latency.low must be >= 0 s (got {self.latency.low})")
        if not 0.0 <= self.payload.low <= self.payload.high <= 5.0:
            raise ValueError(f"payload must lie in [0, 5] kg (got {self.payload.low}..{self.payload.high})")
        if not -15.0 <= self.incline.low <= self.incline.high <= 15.0:
            raise ValueError(f"incline must lie in [-15, 15] degrees (got {self.incline.low}..{self.incline.high})")
        return self


class RecoveryConfig(StrictModel):
    """Push-recovery training (``biped/BipedPushRecovery-v0``, :mod:`biped.envs.push_recovery`): each walk's state
    just before its push is kept, and the push is tried ``trials`` times from it, each with a new impulse and sign
    from ``randomization.push``; a trial ends ``after_s`` s after its push starts (truncated, so that its value is
    bootstrapped) or at a fall."""

    trials: Annotated[int, Field(ge=1, le=100)] = 4
    after_s: Annotated[float, Field(gt=0.0, le=10.0)] = 2.5


class WalkTaskConfig(StrictModel):
    """The walking task (``biped/BipedCommandWalk-v0``; with ``recovery``, its push-recovery training
    ``biped/BipedPushRecovery-v0``)."""

    command: CommandConfig = CommandConfig()
    fast_gait: FastGaitConfig = FastGaitConfig()
    action: ActionConfig = ActionConfig()
    observation: tuple[str, ...] = DEFAULT_OBSERVATION
    reward: WalkRewardConfig = WalkRewardConfig()
    randomization: RandomizationConfig = RandomizationConfig()
    reset_noise: Annotated[float, Field(ge=0.0, le=0.2)] = 0.02  # rad, joint angles at reset, U(-x, x)
    recovery: RecoveryConfig | None = None  # None: the walking task itself

    @field_validator("observation")
    @classmethod
    def _known(cls, names: tuple[str, ...]) -> tuple[str, ...]:
        if not names:
            raise ValueError("observation must name at least one block")
        for n in names:
            if n in WORLD_QUANTITIES:
                raise ValueError(
                    f"{n!r} is a world-frame quantity the robot cannot sense; the actor sees only "
                    f"{', '.join(ACTOR_OBSERVATIONS)}"
                )
            if n not in ACTOR_OBSERVATIONS:
                raise ValueError(f"unknown observation {n!r}; allowed: {', '.join(ACTOR_OBSERVATIONS)}")
        if len(set(names)) != len(names):
            raise ValueError("observation names a block twice")
        return names

    @model_validator(mode="after")
    def _fast_speed(self) -> WalkTaskConfig:
        if self.command.high > self.fast_gait.speed + 1e-9:
            raise ValueError(
                f"command.high ({self.command.high} m/s) must be <= fast_gait.speed ({self.fast_gait.speed} m/s)"
            )
        if self.recovery is not None and self.randomization.push.per_episode != 1:
            raise ValueError(
                f"recovery needs randomization.push.per_episode = 1 (got {self.randomization.push.per_episode})"
            )
        return self

    def observation_size(self) -> int:
        sizes = {**ACTOR_OBSERVATIONS, "prev_action": self.action.size}
        return sum(sizes[n] for n in self.observation)


def as_task(task: WalkTaskConfig | dict[str, Any] | None) -> WalkTaskConfig:
    """An env's ``task`` keyword as a :class:`WalkTaskConfig` (None: the defaults; a dict: validated)."""
    return WalkTaskConfig() if task is None else task if isinstance(task, WalkTaskConfig) else WalkTaskConfig(**task)


#: Randomization off: the nominal robot, exact sensors, no latency, no pushes.
NO_RANDOMIZATION = RandomizationConfig(
    mass_scale=RangeModel(low=1.0, high=1.0),
    motor_strength=RangeModel(low=1.0, high=1.0),
    latency=RangeModel(low=0.0, high=0.0),
    noise=NoiseConfig(joint_pos=0.0, joint_vel=0.0, imu_quat=0.0, imu_gyro=0.0, imu_accel=0.0),
    push=PushConfig(per_episode=0),
)


def evaluation_task(
    task: WalkTaskConfig, speed: float | None = None, push: float | None = None, randomize: bool = False
) -> WalkTaskConfig:
    """The task a policy is evaluated in: the walking task itself (no push-recovery trials), on the nominal robot
    (``randomize``: the training randomization of masses, motors, latency and sensor noise), no random pushes but,
    with ``push``, one push of that impulse (N·s) at a random time of the walking phase, and, with ``speed``, that
    one command (m/s)."""
    data = task.model_dump()
    r = task.randomization if randomize else NO_RANDOMIZATION
    r = r.model_copy(update={"push": PushConfig(per_episode=0)})
    if push is not None:
        r = r.model_copy(
            update={"push": PushConfig(per_episode=1, impulse=RangeModel(low=push, high=push), duration=0.1)}
        )
    data["randomization"] = r.model_dump()
    data["recovery"] = None
    if speed is not None:
        data["command"] = {"low": speed, "high": speed, "levels": 1}
    return validate(WalkTaskConfig, data, "evaluation task")
