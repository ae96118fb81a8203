"""The PID gains as a dynamic_reconfigure parameter set, built in Python instead of by catkin from a ``.cfg`` file.

``dynamic_reconfigure.server.Server(type, callback)`` needs a ``type`` shaped like a catkin-generated ``*Config.py``
module: ``config_description`` (the group tree with its parameters) and the per-parameter ``defaults``, ``min``,
``max``, ``level`` and ``type`` dicts plus ``all_level``. :func:`gains_config_type` builds exactly that from
:class:`biped.control.pid.GainsConfig`, so rqt_reconfigure shows one slider per gain of Table II (``hip_kp`` ...).
Nothing here imports ROS.
"""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

from biped.control.pid import GainsConfig
from biped.robot.names import JOINT_KINDS

TERMS = ("kp", "ki", "kd")
#: Slider ranges of rqt_reconfigure (the server clamps to them), per gain term.
GAIN_MAX = {"kp": 600.0, "ki": 200.0, "kd": 200.0}
_UNITS = {"kp": "N·m/rad", "ki": "N·m/(rad·s)", "kd": "N·m·s/rad"}
_LEVEL = 1  # every gain change has the same effect: swap the controller's gains


def param_name(kind: str, term: str) -> str:
    return f"{kind}_{term}"


PARAM_NAMES: tuple[str, ...] = tuple(param_name(k, t) for k in JOINT_KINDS for t in TERMS)


def gains_to_params(gains: GainsConfig) -> dict[str, float]:
    return {param_name(k, t): float(getattr(getattr(gains, k), t)) for k in JOINT_KINDS for t in TERMS}


def params_to_gains(params: dict[str, Any]) -> GainsConfig:
    """Gains from a reconfigure request (extra keys such as ``groups`` are ignored); validated by pydantic."""
    return GainsConfig.model_validate({k: {t: float(params[param_name(k, t)]) for t in TERMS} for k in JOINT_KINDS})


def gains_config_type(defaults: GainsConfig) -> SimpleNamespace:
    """A dynamic_reconfigure config type with one double parameter per gain, defaulting to ``defaults``."""
    values = gains_to_params(defaults)
    parameters = [
        {
            "name": name,
            "type": "double",
            "default": values[name],
            "level": _LEVEL,
            "description": f"{name.split('_')[0]} {name.split('_')[1]}, {_UNITS[name.split('_')[1]]}",
            "min": 0.0,
            "max": max(GAIN_MAX[name.split("_")[1]], values[name]),  # never clamp the starting gains
            "edit_method": "",
        }
        for name in PARAM_NAMES
    ]
    description = {
        "name": "Default",
        "type": "",
        "state": True,
        "cstate": "true",
        "id": 0,
        "parent": 0,
        "parameters": parameters,
        "groups": [],
        "class": "DEFAULT",
        "parentclass": "",
        "parentname": "Default",
        "field": "default",
        "upper": "DEFAULT",
        "lower": "groups",
    }
    return SimpleNamespace(
        config_description=description,
        defaults={p["name"]: p["default"] for p in parameters},
        min={p["name"]: p["min"] for p in parameters},
        max={p["name"]: p["max"] for p in parameters},
        level={p["name"]: p["level"] for p in parameters},
        type={p["name"]: p["type"] for p in parameters},
        all_level=_LEVEL,
    )
