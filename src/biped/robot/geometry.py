"""Link geometry and inertia derived from :class:`RobotConfig`: one function feeds both URDF and MuJoCo.

Every link is a uniform box. Link frames sit on the joint axis that drives the link (the waist frame on the hip
axis line, midway between the hips), with axes parallel to the waist's at zero joint angles.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from biped.robot.config import RobotConfig
from biped.robot.names import SIDE_SIGN, WAIST, JointKind, Side, link_name

#: The 8 corners of a box with half-sizes 1, one per row (times a box's half-sizes: its corners about its centre).
BOX_CORNERS: NDArray[np.float64] = np.array(np.meshgrid([-1.0, 1.0], [-1.0, 1.0], [-1.0, 1.0])).reshape(3, -1).T


@dataclass(frozen=True)
class LinkGeometry:
    """A link: its box (centre and half-sizes in the link frame), mass and inertia about the box centre."""

    name: str
    center: NDArray[np.float64]  # m, box centre = centre of mass, link frame
    half_size: NDArray[np.float64]  # m
    mass: float  # kg

    @property
    def inertia(self) -> NDArray[np.float64]:
        """Principal moments (Ixx, Iyy, Izz) of a uniform box, kg·m²."""
        a, b, c = 2.0 * self.half_size
        m = self.mass / 12.0
        return np.array([m * (b * b + c * c), m * (a * a + c * c), m * (a * a + b * b)])


@dataclass(frozen=True)
class JointPlacement:
    """Where a joint sits in its parent link's frame; all joints turn about +y."""

    name: str
    parent: str
    child: str
    origin: NDArray[np.float64]  # m, in the parent link frame
    kind: JointKind


AXIS: NDArray[np.float64] = np.array([0.0, 1.0, 0.0])
#: Display colour (RGBA) of each link kind, shared by the URDF materials and the MuJoCo geoms.
LINK_COLORS: dict[str, tuple[float, float, float, float]] = {
    "waist": (0.25, 0.35, 0.6, 1.0),
    "thigh": (0.8, 0.5, 0.2, 1.0),
    "shank": (0.85, 0.65, 0.3, 1.0),
    "foot": (0.3, 0.3, 0.3, 1.0),
}


def waist_geometry(robot: RobotConfig) -> LinkGeometry:
    d = robot.dimensions
    return LinkGeometry(
        WAIST,
        np.array([0.0, 0.0, d.waist_height / 2.0]),
        np.array([d.waist_depth, d.waist_width, d.waist_height]) / 2.0,
        robot.masses.waist,
    )


def leg_geometry(robot: RobotConfig, side: Side) -> list[tuple[JointPlacement, LinkGeometry]]:
    """Hip, knee and ankle joints of one leg with the link each one drives, parent to child."""
    d, m = robot.dimensions, robot.masses
    w = d.link_width / 2.0
    thigh, shank, foot = (link_name(side, k) for k in ("hip", "knee", "ankle"))
    foot_center_x = d.foot_length / 2.0 - d.heel_length
    return [
        (
            JointPlacement(
                f"{side}_hip", WAIST, thigh, np.array([0.0, SIDE_SIGN[side] * d.waist_width / 2, 0.0]), "hip"
            ),
            LinkGeometry(
                thigh,
                np.array([0.0, 0.0, -d.thigh_length / 2]),
                np.array([w, w, d.thigh_length / 2]),
                m.thigh,
            ),
        ),
        (
            JointPlacement(f"{side}_knee", thigh, shank, np.array([0.0, 0.0, -d.thigh_length]), "knee"),
            LinkGeometry(
                shank,
                np.array([0.0, 0.0, -d.shank_length / 2]),
                np.array([w, w, d.shank_length / 2]),
                m.shank,
            ),
        ),
        (
            JointPlacement(f"{side}_ankle", shank, foot, np.array([0.0, 0.0, -d.shank_length]), "ankle"),
            LinkGeometry(
                foot,
                np.array([foot_center_x, 0.0, -d.ankle_height + d.foot_thickness / 2]),
                np.array([d.foot_length, d.foot_width, d.foot_thickness]) / 2.0,
                m.foot,
            ),
        ),
    ]


def sole_offset(robot: RobotConfig) -> NDArray[np.float64]:
    """Sole point in the foot frame: straight below the ankle axis, on the bottom of the sole."""
    return np.array([0.0, 0.0, -robot.dimensions.ankle_height])
