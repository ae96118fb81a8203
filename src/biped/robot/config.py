"""The robot's one description: dimensions, masses, joint and actuator limits (``configs/robot.yaml``).

The values live in ``configs/robot.yaml`` (the only place they are written); this module gives them types and
ranges. Dimensions are the paper's (§III-B); masses, inertias and actuator limits are ours (``docs/robot.md``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import numpy as np
from pydantic import Field, model_validator

from biped.configio import StrictModel, load_yaml
from biped.errors import ConfigError
from biped.paths import CONFIG_DIR
from biped.robot.names import JOINT_KINDS, JOINT_NAMES, JointKind

Positive = Annotated[float, Field(gt=0.0)]
NonNegative = Annotated[float, Field(ge=0.0)]

DEFAULT_ROBOT_FILE = CONFIG_DIR / "robot.yaml"


class Dimensions(StrictModel):
    """Link geometry in metres. The DH link lengths are ``thigh_length``, ``shank_length`` and ``ankle_height``."""

    waist_width: Positive  # hip-to-hip distance (paper: waist 0.1 m wide)
    waist_depth: Positive  # fore-aft size of the waist box
    waist_height: Positive  # vertical size of the waist box, which sits on the hip axis
    thigh_length: Positive  # hip axis to knee axis (paper)
    shank_length: Positive  # knee axis to ankle axis (paper)
    link_width: Positive  # square cross-section of thigh and shank
    foot_length: Positive  # heel to toe (paper)
    foot_width: Positive  # (paper)
    foot_thickness: Positive  # sole plate
    ankle_height: Positive  # ankle axis above the sole
    heel_length: Positive  # ankle axis to heel, horizontally; toe is foot_length - heel_length ahead

    @model_validator(mode="after")
    def _consistent(self) -> Dimensions:
        if self.heel_length >= self.foot_length:
            raise ValueError(f"heel_length must be < foot_length ({self.foot_length})")
        if self.foot_thickness > self.ankle_height:
            raise ValueError(f"foot_thickness must be <= ankle_height ({self.ankle_height})")
        if self.foot_width > self.waist_width:
            raise ValueError(f"foot_width must be <= waist_width ({self.waist_width}) so the feet do not overlap")
        return self


class Masses(StrictModel):
    """Link masses in kg; each link is a uniform box, which fixes its inertia."""

    waist: Positive
    thigh: Positive
    shank: Positive
    foot: Positive


class ActuatorSpec(StrictModel):
    """A geared DC servo, from its datasheet: the torque-speed line ``tau <= stall_torque·(1 - |qdot|/no_load_speed)``
    while driving, ``|tau| <= stall_torque`` always, and the rotor's inertia reflected through the gearbox. MuJoCo's
    ``dcmotor`` derives the motor constant and resistance from the voltage, stall torque and no-load speed."""

    model: str  # the part, for the docs and ``biped model info``
    voltage: Positive  # V, the supply voltage the stall torque and no-load speed are given at
    stall_torque: Positive  # N·m at the output shaft, zero speed, full voltage
    no_load_speed: Positive  # rad/s at the output shaft, zero torque, full voltage
    gear_ratio: Positive
    rotor_inertia: NonNegative  # kg·m², motor side

    @property
    def armature(self) -> float:
        """Reflected rotor inertia at the joint, ``rotor_inertia · gear_ratio²``, kg·m²."""
        return self.rotor_inertia * self.gear_ratio**2

    @property
    def back_emf_damping(self) -> float:
        """Slope of the torque-speed line, ``stall_torque / no_load_speed``, N·m·s/rad."""
        return self.stall_torque / self.no_load_speed


class JointSpec(StrictModel):
    """Limits and passive properties of one joint kind (the same on both legs) and the actuator that drives it."""

    lower: float  # rad
    upper: float  # rad
    actuator: str  # a key of RobotConfig.actuators
    damping: NonNegative  # N·m·s/rad, viscous gearbox friction (the back-EMF is the actuator's)
    frictionloss: NonNegative  # N·m, dry joint friction

    @model_validator(mode="after")
    def _ordered(self) -> JointSpec:
        if not self.lower < self.upper:
            raise ValueError(f"lower ({self.lower}) must be < upper ({self.upper})")
        if not (-np.pi <= self.lower and self.upper <= np.pi):
            raise ValueError("limits must lie within [-pi, pi]")
        return self


class Joints(StrictModel):
    """Joint limits. Every joint turns about +y (pointing left): positive hip swings the thigh back (extension),
    positive knee is flexion, positive ankle points the toes down (plantarflexion)."""

    hip: JointSpec
    knee: JointSpec
    ankle: JointSpec

    def of(self, kind: JointKind) -> JointSpec:
        spec: JointSpec = getattr(self, kind)
        return spec


class Contact(StrictModel):
    """Foot-ground contact."""

    friction: Positive  # sliding friction coefficient of the floor (feet use the same)


class Simulation(StrictModel):
    """The physics step of the MuJoCo model."""

    timestep: Annotated[float, Field(gt=0.0, le=0.01)]  # s


class RobotConfig(StrictModel):
    """Everything that describes the robot. Load with :func:`load_robot`."""

    name: str
    dimensions: Dimensions
    masses: Masses
    actuators: dict[str, ActuatorSpec]
    joints: Joints
    contact: Contact
    simulation: Simulation

    @model_validator(mode="after")
    def _known_actuators(self) -> RobotConfig:
        for kind in JOINT_KINDS:
            name = self.joints.of(kind).actuator
            if name not in self.actuators:
                known = ", ".join(self.actuators) or "none"
                raise ValueError(f"joints.{kind}.actuator {name!r} is not in actuators (defined: {known})")
        return self

    def actuator_of(self, kind: JointKind) -> ActuatorSpec:
        """The servo driving one joint kind."""
        return self.actuators[self.joints.of(kind).actuator]

    def with_legs_scaled(self, scale: float) -> RobotConfig:
        """This robot with thighs and shanks ``scale`` times as long, nothing else changed."""
        d = self.dimensions
        dims = d.model_copy(update={"thigh_length": scale * d.thigh_length, "shank_length": scale * d.shank_length})
        return self.model_copy(update={"dimensions": dims})

    # ---- derived quantities (not fields; plain properties, so ``model_copy(update=...)`` never leaves them stale) ----
    @property
    def leg_length(self) -> float:
        """Hip axis to sole with the leg straight, m."""
        d = self.dimensions
        return d.thigh_length + d.shank_length + d.ankle_height

    @property
    def total_mass(self) -> float:
        m = self.masses
        return m.waist + 2.0 * (m.thigh + m.shank + m.foot)

    @property
    def joint_lower(self) -> np.ndarray:
        """Lower limits in :data:`JOINT_NAMES` order, rad."""
        return np.array([self.joints.of(k).lower for _ in range(2) for k in JOINT_KINDS])

    @property
    def joint_upper(self) -> np.ndarray:
        return np.array([self.joints.of(k).upper for _ in range(2) for k in JOINT_KINDS])

    def _per_joint(self, value: str) -> np.ndarray:
        return np.array([getattr(self.actuator_of(k), value) for _ in range(2) for k in JOINT_KINDS], dtype=float)

    @property
    def effort_limit(self) -> np.ndarray:
        """Stall torque of each joint's actuator in :data:`JOINT_NAMES` order, N·m (the most it can ever give)."""
        return self._per_joint("stall_torque")

    @property
    def velocity_limit(self) -> np.ndarray:
        """No-load speed of each joint's actuator, rad/s: above it the motor can only brake."""
        return self._per_joint("no_load_speed")

    @property
    def back_emf_damping(self) -> np.ndarray:
        """Slope of each actuator's torque-speed line, N·m·s/rad."""
        return self._per_joint("back_emf_damping")

    def joint_spec(self, joint: str) -> JointSpec:
        """Spec of a joint by its full name (``left_knee``)."""
        if joint not in JOINT_NAMES:
            raise ConfigError(f"unknown joint {joint!r}; expected one of {', '.join(JOINT_NAMES)}")
        return self.joints.of(joint.split("_", 1)[1])  # type: ignore[arg-type]


def load_robot(path: str | Path | None = None) -> RobotConfig:
    """Load a robot description; ``None`` gives the packaged defaults (``configs/robot.yaml``)."""
    return load_yaml(RobotConfig, DEFAULT_ROBOT_FILE if path is None else path)
