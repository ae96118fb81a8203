"""Every name of the robot's joints, bodies, sites and sensors.

This is the one place that spells them: the URDF exporter, the MuJoCo builder, the controllers, the environment and
the ROS bridge all take names from here.
"""

from __future__ import annotations

from typing import Final, Literal

Side = Literal["left", "right"]
JointKind = Literal["hip", "knee", "ankle"]

SIDES: Final[tuple[Side, Side]] = ("left", "right")
JOINT_KINDS: Final[tuple[JointKind, JointKind, JointKind]] = ("hip", "knee", "ankle")
#: Lateral sign of each side: the left leg sits at +y (y points left), the right leg at -y.
SIDE_SIGN: Final[dict[Side, int]] = {"left": 1, "right": -1}

WAIST: Final = "waist"
ROOT_X: Final = "root_x"
ROOT_Z: Final = "root_z"
ROOT_PITCH: Final = "root_pitch"
ROOT_FREE: Final = "root"
FLOOR: Final = "floor"
IMU_SITE: Final = "imu"


def joint_name(side: Side, kind: JointKind) -> str:
    """``left_hip``, ``right_ankle``, ..."""
    return f"{side}_{kind}"


def joint_kind(joint: str) -> JointKind:
    """The kind of a joint by its full name: ``left_knee`` -> ``knee``."""
    kind = joint.split("_", 1)[1]
    if kind not in JOINT_KINDS:
        raise ValueError(f"unknown joint {joint!r}")
    return kind


#: Actuated joints in the canonical order used by every array in the project (qpos, actions, gains, metrics).
JOINT_NAMES: Final[tuple[str, ...]] = tuple(joint_name(s, k) for s in SIDES for k in JOINT_KINDS)
N_JOINTS: Final = len(JOINT_NAMES)

#: The link each joint drives (its child link).
_CHILD_LINK: Final[dict[JointKind, str]] = {"hip": "thigh", "knee": "shank", "ankle": "foot"}


def link_name(side: Side, kind: JointKind) -> str:
    """Child link of a joint: ``left_thigh``, ``left_shank``, ``left_foot``."""
    return f"{side}_{_CHILD_LINK[kind]}"


def foot_name(side: Side) -> str:
    return link_name(side, "ankle")


def sole_site(side: Side) -> str:
    """Site on the sole directly below the ankle axis: the DH chain's end effector."""
    return f"{side}_sole"


def touch_sensor(side: Side) -> str:
    return f"{side}_foot_touch"


LINK_NAMES: Final[tuple[str, ...]] = (WAIST, *(link_name(s, k) for s in SIDES for k in JOINT_KINDS))
#: Each joint's servo is one MuJoCo ``dcmotor`` actuator (motor and PID controller), named after the joint.
SERVO_ACTUATORS: Final[tuple[str, ...]] = JOINT_NAMES
ACTUATOR_NAMES: Final[tuple[str, ...]] = SERVO_ACTUATORS


def joint_pos_sensor(joint: str) -> str:
    return f"{joint}_pos"


def joint_vel_sensor(joint: str) -> str:
    return f"{joint}_vel"


def ground_contact_sensor(link: str) -> str:
    """The contact sensor that counts a link's contacts with the ground (every link but the feet: a fall)."""
    return f"{link}_ground_contact"


#: The links whose touching the ground is a fall: all but the feet.
NON_FOOT_LINKS: Final[tuple[str, ...]] = tuple(n for n in LINK_NAMES if not n.endswith("_foot"))

IMU_QUAT: Final = "imu_quat"
IMU_GYRO: Final = "imu_gyro"
IMU_ACCEL: Final = "imu_accel"
IMU_VELOCIMETER: Final = "imu_vel"
COM_POS: Final = "com_pos"
COM_VEL: Final = "com_vel"
