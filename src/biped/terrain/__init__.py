"""Ground the robot walks on: flat (the paper's), slopes, stairs, a rough floor, patches of other friction.

A terrain is a profile along the walking direction x (and, for the rough floor, y too), written as
``KIND:PARAMS`` on the command line and in the env config (:func:`parse_terrain`), and built into the MuJoCo model
with MjSpec (:func:`biped.terrain.build.add_terrain`). Every terrain is flat for ``x <= start`` (the robot starts
there standing) and extends to ``start + length``; beyond, the ground stays flat at its last height.
"""

from biped.terrain.spec import (
    FLAT,
    KINDS,
    Flat,
    Patches,
    Rough,
    Slope,
    Stairs,
    Terrain,
    kinds_help,
    parse_terrain,
)

__all__ = ["FLAT", "KINDS", "Flat", "Patches", "Rough", "Slope", "Stairs", "Terrain", "kinds_help", "parse_terrain"]
