"""The conditions of the robustness suite: families of one varied quantity, each at increasing levels.

Every cell changes one thing from the nominal condition (flat floor, friction 0.75, the nominal robot, no push),
so a fall is that thing's doing. Terrains come from :mod:`biped.terrain`, the rest from
:class:`biped.envs.perturbations.Perturbation`: the same code the walking task randomizes with.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from biped.envs.perturbations import Perturbation
from biped.errors import ConfigError

#: Floor friction of every cell but the friction family's (the middle of the paper's U(0.5, 1.0)).
NOMINAL_FRICTION = 0.75
#: Tread length of the stairs families, m.
STAIR_DEPTH = 0.25
#: Bump wavelength of the rough family, m.
ROUGH_WAVELENGTH = 0.2


@dataclass(frozen=True)
class Condition:
    """One cell of the grid."""

    family: str
    level: float
    unit: str
    terrain: str | None = None
    friction: float = NOMINAL_FRICTION
    perturbation: Perturbation = field(default_factory=Perturbation)

    @property
    def label(self) -> str:
        return "nominal" if self.family == "nominal" else f"{self.family} {self.level:g}{self.unit}"


@dataclass(frozen=True)
class Family:
    """Levels of one varied quantity, mildest first, and how a level becomes a condition."""

    name: str
    unit: str
    levels: tuple[float, ...]
    make: Callable[[float], Condition]
    doc: str


def _family(name: str, unit: str, levels: tuple[float, ...], doc: str, **build: Callable[[float], object]) -> Family:
    def make(v: float) -> Condition:
        return Condition(name, v, unit, **{k: f(v) for k, f in build.items()})  # type: ignore[arg-type]

    return Family(name, unit, levels, make, doc)


FAMILIES: tuple[Family, ...] = (
    _family(
        "push",
        " N·s",
        (1.0, 2.0, 3.0),
        "one 0.1-s push on the waist, forward and backward in turn",
        perturbation=lambda v: Perturbation(push_impulse=v),
    ),
    _family("slope_up", "°", (3.0, 6.0, 10.0), "an uphill incline from x = 0.5 m", terrain=lambda v: f"slope:{v:g}"),
    _family(
        "slope_down", "°", (3.0, 6.0, 10.0), "a downhill incline from x = 0.5 m", terrain=lambda v: f"slope:{-v:g}"
    ),
    _family(
        "stairs_up",
        " cm",
        (1.0, 2.0, 3.0),
        f"steps up, {STAIR_DEPTH} m treads",
        terrain=lambda v: f"stairs:{v / 100:g}:{STAIR_DEPTH:g}",
    ),
    _family(
        "stairs_down",
        " cm",
        (1.0, 2.0, 3.0),
        f"steps down, {STAIR_DEPTH} m treads",
        terrain=lambda v: f"stairs:{-v / 100:g}:{STAIR_DEPTH:g}",
    ),
    _family(
        "rough",
        " cm",
        (0.5, 1.0, 2.0),
        f"bumps up to this high, wavelength {ROUGH_WAVELENGTH} m",
        terrain=lambda v: f"rough:{v / 100:g}:{ROUGH_WAVELENGTH:g}",
    ),
    _family("friction", "", (0.5, 0.4, 0.3), "the floor's sliding friction", friction=lambda v: v),
    _family(
        "payload",
        " kg",
        (0.5, 1.0, 2.0),
        "a mass on the waist (the robot weighs 3.9 kg)",
        perturbation=lambda v: Perturbation(payload_kg=v),
    ),
    _family(
        "motor",
        "×",
        (0.9, 0.75, 0.6),
        "every servo's torque scaled (stall, gains, back-EMF)",
        perturbation=lambda v: Perturbation(motor_strength=v),
    ),
)
FAMILY_NAMES: tuple[str, ...] = tuple(f.name for f in FAMILIES)
NOMINAL = Condition("nominal", 0.0, "")


def grid(families: list[str] | None = None) -> list[Condition]:
    """The nominal cell, then every level of every family (all of them, or those named), in a fixed order."""
    chosen = families if families else list(FAMILY_NAMES)
    unknown = [f for f in chosen if f not in FAMILY_NAMES]
    if unknown:
        raise ConfigError(f"--families: unknown family {unknown[0]!r}; one of {', '.join(FAMILY_NAMES)}")
    by_name = {f.name: f for f in FAMILIES}
    return [NOMINAL, *(by_name[n].make(v) for n in chosen for v in by_name[n].levels)]
