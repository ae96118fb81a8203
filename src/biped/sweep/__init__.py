"""Sweeps: many seeds and grid points of one training config, run on Ray, reported with interval estimates."""
