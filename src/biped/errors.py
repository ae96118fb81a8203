"""Exceptions the command line turns into a one-line message and exit code 2."""

from __future__ import annotations


class BipedError(Exception):
    """Base class for every error caused by the user's input (config, arguments, files)."""


class ConfigError(BipedError, ValueError):
    """A configuration file or value is malformed or out of range."""


class UnreachableError(BipedError, ValueError):
    """A foot target lies outside the leg's reach or its joint limits."""


class GaitError(BipedError, ValueError):
    """Gait parameters describe a gait the robot cannot execute."""
