"""Denavit-Hartenberg forward kinematics, planar leg IK and the foot workspace."""
