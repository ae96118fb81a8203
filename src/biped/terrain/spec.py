"""The terrains: their parameters, their height profile, and the ground pieces that make them.

Each kind is one small frozen class: its parameters (with units and allowed ranges, which the parser and the help
text read), :meth:`Terrain.height` (the ground height under a point, m) and :meth:`Terrain.pitch` (the ground's
rise angle along x, rad), and the pieces :mod:`biped.terrain.build` turns into MuJoCo geoms. A new kind is a new
class added to :data:`KINDS`.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, fields
from functools import cached_property
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from biped.errors import ConfigError

#: The terrain begins this far ahead of the start pose (x = 0); before it the ground is flat at z = 0, m.
START = 0.5
#: Length of the terrain along x, m; beyond ``START + LENGTH`` the ground is flat at the terrain's last height.
LENGTH = 15.0
#: The ground extends this far in -x and +x, m.
FAR = 60.0
#: Half-width of the ground in y, m.
HALF_WIDTH = 1.0
#: Ground boxes extend this far below their lowest top, m.
THICKNESS = 0.5


@dataclass(frozen=True)
class Param:
    """One ``KIND:PARAMS`` parameter."""

    name: str
    unit: str
    lo: float
    hi: float
    doc: str
    default: float | None = None  # None: required
    integer: bool = False


@dataclass(frozen=True)
class GroundBox:
    """A box of ground whose top face runs from ``(x0, z0)`` to ``(x1, z1)`` (a slope if they differ), with its
    own sliding friction (None: the floor's, which the envs draw per episode)."""

    x0: float
    x1: float
    z0: float
    z1: float
    friction: float | None = None


@dataclass(frozen=True)
class HeightGrid:
    """A heightfield: heights ``z[iy, ix]`` (m, >= 0) on the grid ``x[ix]``, ``y[iy]``."""

    x: NDArray[np.float64]
    y: NDArray[np.float64]
    z: NDArray[np.float64]


class Terrain(ABC):
    """A ground profile. Subclasses are frozen dataclasses whose fields are their ``params``, in order."""

    kind: ClassVar[str]
    params: ClassVar[tuple[Param, ...]]
    summary: ClassVar[str]
    #: Whether a gait can be planned for it (:mod:`biped.gait.terrain`): its height is known ahead.
    plannable: ClassVar[bool] = False

    @abstractmethod
    def height(self, x: ArrayLike, y: ArrayLike = 0.0) -> NDArray[np.float64]:
        """Ground height under ``(x, y)``, m."""

    def pitch(self, x: ArrayLike) -> NDArray[np.float64]:
        """Rise angle of the ground along +x under ``x``, rad (+ = uphill)."""
        return np.zeros_like(np.asarray(x, dtype=float))

    @abstractmethod
    def boxes(self) -> list[GroundBox]:
        """The ground as boxes (the first is the flat approach, which keeps the name ``floor``)."""

    def heightfield(self) -> HeightGrid | None:
        """A heightfield laid over the boxes, if the kind has one."""
        return None

    @property
    def is_flat(self) -> bool:
        return False

    def __str__(self) -> str:
        values = [getattr(self, f.name) for f in fields(self)]  # type: ignore[arg-type]
        shown = (f"{int(v)}" if p.integer else f"{v:g}" for p, v in zip(self.params, values, strict=True))
        return ":".join([self.kind, *shown])


def _approach() -> GroundBox:
    return GroundBox(-FAR, START, 0.0, 0.0)


@dataclass(frozen=True)
class Flat(Terrain):
    kind: ClassVar[str] = "flat"
    params: ClassVar[tuple[Param, ...]] = ()
    summary: ClassVar[str] = "the paper's flat floor (today's model, unchanged)"
    plannable: ClassVar[bool] = True

    def height(self, x: ArrayLike, y: ArrayLike = 0.0) -> NDArray[np.float64]:
        return np.zeros(np.broadcast(np.asarray(x, dtype=float), np.asarray(y, dtype=float)).shape)

    def boxes(self) -> list[GroundBox]:
        return []

    @property
    def is_flat(self) -> bool:
        return True


@dataclass(frozen=True)
class Slope(Terrain):
    angle: float
    kind: ClassVar[str] = "slope"
    params: ClassVar[tuple[Param, ...]] = (Param("angle", "deg", -20.0, 20.0, "incline; + uphill, - downhill"),)
    summary: ClassVar[str] = "a constant incline from x = 0.5 m"
    plannable: ClassVar[bool] = True

    @property
    def _tan(self) -> float:
        return math.tan(math.radians(self.angle))

    def height(self, x: ArrayLike, y: ArrayLike = 0.0) -> NDArray[np.float64]:
        xa = np.asarray(x, dtype=float) + 0.0 * np.asarray(y, dtype=float)
        out: NDArray[np.float64] = self._tan * np.clip(xa - START, 0.0, LENGTH)
        return out

    def pitch(self, x: ArrayLike) -> NDArray[np.float64]:
        xa = np.asarray(x, dtype=float)
        return np.where((xa > START) & (xa < START + LENGTH), math.radians(self.angle), 0.0)

    def boxes(self) -> list[GroundBox]:
        top = self._tan * LENGTH
        return [_approach(), GroundBox(START, START + LENGTH, 0.0, top), GroundBox(START + LENGTH, FAR, top, top)]


@dataclass(frozen=True)
class Stairs(Terrain):
    step_height: float
    step_depth: float
    kind: ClassVar[str] = "stairs"
    params: ClassVar[tuple[Param, ...]] = (
        Param("step_height", "m", -0.1, 0.1, "rise of each step; + up, - down"),
        Param("step_depth", "m", 0.1, 1.0, "tread length along x"),
    )
    summary: ClassVar[str] = "a staircase whose first tread begins at x = 0.5 m"
    plannable: ClassVar[bool] = True

    @property
    def n_steps(self) -> int:
        return math.floor(LENGTH / self.step_depth + 1e-9)

    @property
    def edges(self) -> NDArray[np.float64]:
        """x of each step's front edge (where tread k begins), m."""
        out: NDArray[np.float64] = START + np.arange(self.n_steps, dtype=float) * self.step_depth
        return out

    def height(self, x: ArrayLike, y: ArrayLike = 0.0) -> NDArray[np.float64]:
        xa = np.asarray(x, dtype=float) + 0.0 * np.asarray(y, dtype=float)
        k = np.where(xa >= START, np.floor((xa - START) / self.step_depth + 1e-12) + 1.0, 0.0)
        out: NDArray[np.float64] = self.step_height * np.minimum(k, self.n_steps)
        return out

    def boxes(self) -> list[GroundBox]:
        out = [_approach()]
        for k in range(self.n_steps):
            z = self.step_height * (k + 1)
            out.append(GroundBox(START + k * self.step_depth, START + (k + 1) * self.step_depth, z, z))
        top = self.step_height * self.n_steps
        out.append(GroundBox(START + self.n_steps * self.step_depth, FAR, top, top))
        return out


@dataclass(frozen=True)
class Rough(Terrain):
    amplitude: float
    wavelength: float
    seed: int = 0
    kind: ClassVar[str] = "rough"
    params: ClassVar[tuple[Param, ...]] = (
        Param("amplitude", "m", 0.0, 0.05, "bump height (the floor rises from 0 to this)"),
        Param("wavelength", "m", 0.05, 2.0, "typical distance between bumps"),
        Param("seed", "", 0, 1e9, "random seed of the bumps", default=0, integer=True),
    )
    summary: ClassVar[str] = "a seeded heightfield of smooth random bumps from x = 0.5 m"

    @cached_property
    def grid(self) -> HeightGrid:
        from scipy.interpolate import RectBivariateSpline

        dx = min(self.wavelength / 8.0, 0.02)
        x = np.linspace(START, START + LENGTH, round(LENGTH / dx) + 1)
        y = np.linspace(-HALF_WIDTH, HALF_WIDTH, round(2 * HALF_WIDTH / dx) + 1)
        coarse = self.wavelength / 2.0
        cx = np.arange(START - 2 * coarse, START + LENGTH + 3 * coarse, coarse)
        cy = np.arange(-HALF_WIDTH - 2 * coarse, HALF_WIDTH + 3 * coarse, coarse)
        rng = np.random.default_rng(self.seed)
        bumps = RectBivariateSpline(cy, cx, rng.uniform(0.0, 1.0, (cy.size, cx.size)), kx=3, ky=3)(y, x)
        lo, hi = float(bumps.min()), float(bumps.max())
        unit = (bumps - lo) / (hi - lo) if hi > lo else np.zeros_like(bumps)
        s = np.clip(np.minimum(x - START, START + LENGTH - x) / self.wavelength, 0.0, 1.0)
        ramp = s * s * (3.0 - 2.0 * s)  # 0 at both ends of the terrain: it joins the flat floor without a step
        return HeightGrid(x=x, y=y, z=self.amplitude * unit * ramp[None, :])

    @cached_property
    def _interpolator(self) -> Any:
        from scipy.interpolate import RegularGridInterpolator

        g = self.grid
        return RegularGridInterpolator((g.y, g.x), g.z, bounds_error=False, fill_value=0.0)

    def height(self, x: ArrayLike, y: ArrayLike = 0.0) -> NDArray[np.float64]:
        xa, ya = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        pts = np.stack([ya.ravel(), xa.ravel()], axis=-1)
        out: NDArray[np.float64] = self._interpolator(pts).reshape(xa.shape)
        return out

    def boxes(self) -> list[GroundBox]:
        return [_approach(), GroundBox(START + LENGTH, FAR, 0.0, 0.0)]

    def heightfield(self) -> HeightGrid:
        return self.grid


@dataclass(frozen=True)
class Patches(Terrain):
    friction: float
    patch_length: float
    kind: ClassVar[str] = "patches"
    params: ClassVar[tuple[Param, ...]] = (
        Param("friction", "", 0.05, 2.0, "sliding friction of the patches"),
        Param("patch_length", "m", 0.1, 5.0, "length of each patch and of the normal floor between two"),
    )
    summary: ClassVar[str] = "flat, with patches of another friction alternating with the floor from x = 0.5 m"

    def height(self, x: ArrayLike, y: ArrayLike = 0.0) -> NDArray[np.float64]:
        return np.zeros(np.broadcast(np.asarray(x, dtype=float), np.asarray(y, dtype=float)).shape)

    def friction_at(self, x: ArrayLike) -> NDArray[np.float64]:
        """The patch friction where a patch lies under ``x``, NaN where the floor's own friction applies."""
        xa = np.asarray(x, dtype=float)
        k = np.floor((xa - START) / self.patch_length)
        inside = (xa >= START) & (xa < START + LENGTH) & (k % 2 == 0)
        return np.where(inside, self.friction, np.nan)

    def boxes(self) -> list[GroundBox]:
        out, x, k = [_approach()], START, 0
        while x < START + LENGTH - 1e-9:
            x1 = min(x + self.patch_length, START + LENGTH)
            out.append(GroundBox(x, x1, 0.0, 0.0, self.friction if k % 2 == 0 else None))
            x, k = x1, k + 1
        out.append(GroundBox(START + LENGTH, FAR, 0.0, 0.0))
        return out


FLAT = Flat()
#: Every kind, by its name on the command line.
KINDS: dict[str, type[Terrain]] = {c.kind: c for c in (Flat, Slope, Stairs, Rough, Patches)}


def kinds_help() -> str:
    """The kinds and their parameters, one kind per line (``biped walk --terrain`` prints it)."""
    rows = []
    for cls in KINDS.values():
        names_ = (p.name.upper() if p.default is None else f"[{p.name.upper()}]" for p in cls.params)
        form = ":".join([cls.kind, *names_])
        detail = "; ".join(
            f"{p.name.upper()} {p.doc}{' in ' + p.unit if p.unit else ''}, [{p.lo:g}, {p.hi:g}]" for p in cls.params
        )
        rows.append(f"  {form}\n      {cls.summary}{'; ' + detail if detail else ''}")
    example = "slope:5, slope:-5, stairs:0.03:0.25, stairs:-0.03:0.25, rough:0.01:0.2, patches:0.3:0.5"
    return "terrains (KIND:PARAMS):\n" + "\n".join(rows) + f"\n  e.g. {example}"


def parse_terrain(text: str | Terrain | None, field: str = "--terrain") -> Terrain:
    """``KIND:PARAMS`` (``slope:5``, ``stairs:0.03:0.25``, ``rough:0.01:0.2``) as a :class:`Terrain`; None or ''
    is flat. :class:`ConfigError` (one line naming ``field``, the parameter and its range) on anything else."""
    if isinstance(text, Terrain):
        return text
    if text is None or not str(text).strip():
        return FLAT
    kind, *raw = str(text).strip().split(":")
    cls = KINDS.get(kind.strip().lower())
    if cls is None:
        raise ConfigError(f"{field}: unknown terrain {kind!r}; one of {', '.join(KINDS)} (e.g. slope:5)")
    required = sum(p.default is None for p in cls.params)
    if not required <= len(raw) <= len(cls.params):
        form = ":".join([cls.kind, *(p.name.upper() for p in cls.params)])
        raise ConfigError(f"{field}: {cls.kind} takes {form} (got {text!r})")
    values: list[float | int] = []
    for p, r in zip(cls.params, [*raw, *[None] * (len(cls.params) - len(raw))], strict=True):
        if r is None:
            assert p.default is not None
            values.append(int(p.default) if p.integer else p.default)
            continue
        try:
            v = float(r)
        except ValueError:
            raise ConfigError(f"{field}: {cls.kind} {p.name} must be a number (got {r!r})") from None
        unit = f" {p.unit}" if p.unit else ""
        if not math.isfinite(v) or not p.lo <= v <= p.hi or (p.integer and v != int(v)):
            what = "an integer" if p.integer else "a number"
            raise ConfigError(f"{field}: {cls.kind} {p.name} must be {what} in [{p.lo:g}, {p.hi:g}]{unit} (got {r})")
        values.append(int(v) if p.integer else v)
    if cls is Stairs and values[0] == 0.0:
        raise ConfigError(f"{field}: stairs step_height must be nonzero in [-0.1, 0.1] m (got 0)")
    return cls(*values)
