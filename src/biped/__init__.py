"""biped: a 6-DoF planar biped from DH parameters to walking, learning and ROS."""

from __future__ import annotations

__version__ = "0.1.0"
__all__ = ["__version__"]

# Importing the package registers biped/BipedWalk-v0 with Gymnasium.
from biped import envs as envs
