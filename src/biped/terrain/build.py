"""Terrains into the MuJoCo model with MjSpec: ground boxes (slopes, stairs, patches) and a heightfield (rough).

Every ground geom is a child of the world body named ``floor`` (the flat approach) or ``floor_<i>``; patches of
their own friction are ``floor_patch_<i>``. All have contact priority, so the ground's friction decides every foot
contact, and the robot's geoms collide with them alone (:mod:`biped.robot.mjcf`).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from biped.robot import names
from biped.terrain.spec import HALF_WIDTH, THICKNESS, Terrain

#: Name prefix of the ground geoms that keep their own friction (the envs' friction draws leave them alone).
PATCH_PREFIX = f"{names.FLOOR}_patch_"


def is_ground(name: str) -> bool:
    """Whether a geom name is part of the ground."""
    return name == names.FLOOR or name.startswith(f"{names.FLOOR}_")


def _ground_geom(geom: mujoco.MjsGeom, friction: float, material: str) -> None:
    geom.friction = [friction, 0.005, 0.0001]
    geom.priority = 1
    geom.condim = 3
    geom.material = material


def add_terrain(spec: mujoco.MjSpec, terrain: Terrain, friction: float, material: str) -> None:
    """Add ``terrain``'s ground to ``spec`` (which must not hold a floor yet). Flat terrains are not handled here:
    their floor is the plane of :func:`biped.robot.mjcf.build_spec`."""
    world = spec.worldbody
    boxes = terrain.boxes()
    bottom = min(min(b.z0, b.z1) for b in boxes) - THICKNESS
    for i, b in enumerate(boxes):
        length = math.hypot(b.x1 - b.x0, b.z1 - b.z0)
        angle = math.atan2(b.z1 - b.z0, b.x1 - b.x0)  # rise of the top face
        # level boxes reach down to a common bottom (full risers); an incline is THICKNESS thick
        half_t = 0.5 * (b.z0 - bottom) if b.z0 == b.z1 else 0.5 * THICKNESS
        u = np.array([math.cos(angle), 0.0, math.sin(angle)])  # along the top face
        n = np.array([-math.sin(angle), 0.0, math.cos(angle)])  # its normal
        center = np.array([b.x0, 0.0, b.z0]) + 0.5 * length * u - half_t * n
        name = names.FLOOR if i == 0 else f"{PATCH_PREFIX}{i}" if b.friction is not None else f"{names.FLOOR}_{i}"
        geom = world.add_geom(
            name=name,
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[0.5 * length, HALF_WIDTH, half_t],
            pos=center,
            quat=[math.cos(-angle / 2), 0.0, math.sin(-angle / 2), 0.0],  # about +y by -angle: x tilts up by angle
        )
        _ground_geom(geom, friction if b.friction is None else b.friction, material)
        if b.friction is not None:
            geom.rgba = [0.75, 0.55, 0.35, 1.0]
    grid = terrain.heightfield()
    if grid is not None:
        top = max(float(grid.z.max()), 1e-6)
        base = 0.05
        hf = spec.add_hfield(
            name="rough",
            size=[0.5 * (grid.x[-1] - grid.x[0]), 0.5 * (grid.y[-1] - grid.y[0]), top, base],
            nrow=grid.y.size,
            ncol=grid.x.size,
            userdata=(grid.z / top).ravel().tolist(),
        )
        geom = world.add_geom(
            name=f"{names.FLOOR}_rough",
            type=mujoco.mjtGeom.mjGEOM_HFIELD,
            hfieldname=hf.name,
            pos=[0.5 * (grid.x[0] + grid.x[-1]), 0.5 * (grid.y[0] + grid.y[-1]), 0.0],
        )
        _ground_geom(geom, friction, material)
