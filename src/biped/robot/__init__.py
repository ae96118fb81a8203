"""The robot described once: typed config, names, link geometry, URDF and MuJoCo models."""
