"""Scenes: what to simulate, as validated dataclasses in dimensionless units.

Units: mean grain diameter d = 1, grain density rho = 1, reference pressure P = 1, so times are
in d*sqrt(rho/P) and stresses (force per length, in 2D) in P. The inertial number is
I = gamma_dot * d / sqrt(P / rho).

Contacts are linear springs (2D): the normal stiffness per unit overlap is k_n = E (E in units
of P, i.e. a force per length per unit strain times the unit disc thickness), the tangential one
k_t = k_n * stiffness_ratio, with Coulomb friction mu_g and a normal dashpot tuned so that the
restitution coefficient is exactly e for every pair of sizes.
"""
from __future__ import annotations

import dataclasses
import math
import numbers
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .errors import InputError

#: Steps of the smallest pair's binary collision that a timestep may not go below.
MIN_STEPS_PER_COLLISION = 10.0
MIN_GRAINS = 50


def _number(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InputError(f"{name}: expected a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise InputError(f"{name}: expected a finite number, got {value!r}")
    return value


def _require(name: str, value: Any, ok: bool, allowed: str) -> None:
    if not ok:
        raise InputError(f"{name}: must be {allowed}, got {value!r}")


def _positive(name: str, value: Any) -> float:
    v = _number(name, value)
    _require(name, value, v > 0, "> 0")
    return v


def _integer(name: str, value: Any, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise InputError(f"{name}: expected an integer >= {minimum}, got {value!r}")
    _require(name, value, int(value) >= minimum, f"an integer >= {minimum}")
    return int(value)


@dataclass(frozen=True)
class Material:
    """Grain material with the paper's defaults (E = 1000 P, e = 0.5, mu_g = 0.5, +-20%)."""

    youngs_modulus: float = 1000.0
    restitution: float = 0.5
    friction: float = 0.5
    polydispersity: float = 0.2
    stiffness_ratio: float = 0.5
    density: float = 1.0

    def __post_init__(self) -> None:
        _positive("material.youngs_modulus", self.youngs_modulus)
        e = _number("material.restitution", self.restitution)
        _require("material.restitution", self.restitution, 0 < e <= 1, "in (0, 1]")
        mu = _number("material.friction", self.friction)
        _require("material.friction", self.friction, mu >= 0, ">= 0")
        p = _number("material.polydispersity", self.polydispersity)
        _require("material.polydispersity", self.polydispersity, 0 <= p < 1, "in [0, 1)")
        r = _number("material.stiffness_ratio", self.stiffness_ratio)
        _require("material.stiffness_ratio", self.stiffness_ratio, 0 < r <= 1, "in (0, 1]")
        _positive("material.density", self.density)

    @property
    def normal_stiffness(self) -> float:
        return float(self.youngs_modulus)

    @property
    def tangential_stiffness(self) -> float:
        return self.normal_stiffness * self.stiffness_ratio

    @property
    def diameter_range(self) -> tuple[float, float]:
        """Diameters are uniform on [1 - p, 1 + p] (mean d = 1)."""
        return 1.0 - self.polydispersity, 1.0 + self.polydispersity

    def disc_mass(self, diameter: float) -> float:
        return self.density * math.pi * diameter**2 / 4.0

    def collision_time(self, d1: float, d2: float) -> float:
        """Duration of a binary collision of discs d1, d2 (linear spring with exact restitution).

        For a damped linear spring of reduced mass m*, t_c = sqrt(m*/k_n) * sqrt(pi^2 + ln^2 e).
        """
        m1, m2 = self.disc_mass(d1), self.disc_mass(d2)
        reduced = m1 * m2 / (m1 + m2)
        return math.sqrt(reduced / self.normal_stiffness) * math.sqrt(
            math.pi**2 + math.log(self.restitution) ** 2
        )

    @property
    def smallest_collision_time(self) -> float:
        dmin = self.diameter_range[0]
        return self.collision_time(dmin, dmin)


@dataclass(frozen=True)
class PlaneShear:
    """Plane shear of N grains in a bi-periodic (Lees-Edwards) box at prescribed I and P.

    Give either ``inertial_number`` or ``shear_rate``. Strains are shear strains gamma = gamma_dot t.
    ``thermo_strain`` is the interval between thermo samples (each an average over the interval),
    ``dump_strain`` the interval between dumped snapshots (None: no dump), ``transient_strain``
    the start-up strain excluded from the steady averages.
    """

    grains: int = 10_000
    inertial_number: float | None = None
    shear_rate: float | None = None
    pressure: float = 1.0
    strain: float = 5.0
    transient_strain: float = 1.0
    thermo_strain: float = 0.02
    dump_strain: float | None = None
    checkpoint_strain: float = 1.0
    seed: int = 1
    dt_fraction: float = 0.02
    material: Material = field(default_factory=Material)

    kind = "plane-shear"

    def __post_init__(self) -> None:
        _integer("grains", self.grains, MIN_GRAINS)
        _positive("pressure", self.pressure)
        if self.inertial_number is None and self.shear_rate is None:
            object.__setattr__(self, "inertial_number", 0.1)
        if self.inertial_number is not None and self.shear_rate is not None:
            raise InputError("inertial_number, shear_rate: give one of them, not both")
        if self.inertial_number is not None:
            _positive("inertial_number", self.inertial_number)
        else:
            _positive("shear_rate", self.shear_rate)
        _positive("strain", self.strain)
        t = _number("transient_strain", self.transient_strain)
        _require("transient_strain", t, 0 <= t < self.strain, f"in [0, strain={self.strain:g})")
        _positive("thermo_strain", self.thermo_strain)
        _require("thermo_strain", self.thermo_strain, self.thermo_strain <= self.strain,
                 f"<= strain={self.strain:g}")
        if self.dump_strain is not None:
            _positive("dump_strain", self.dump_strain)
        _positive("checkpoint_strain", self.checkpoint_strain)
        _integer("seed", self.seed, 1)
        f = _number("dt_fraction", self.dt_fraction)
        fmax = 1.0 / MIN_STEPS_PER_COLLISION
        _require("dt_fraction", self.dt_fraction, 0 < f <= fmax,
                 f"in (0, {fmax:g}] of the collision time (larger steps are unstable)")
        if not isinstance(self.material, Material):
            raise InputError(f"material: expected a Material, got {type(self.material).__name__}")
        if self.timestep * self.rate > 1e-3:
            raise InputError(
                f"inertial_number: {self.inertial_number_value:g} shears the box by more than "
                f"1e-3 per step at E={self.material.youngs_modulus:g}; lower I or E"
            )
        if self.steps > 2**31 - 1:
            raise InputError(f"strain: {self.strain:g} needs {self.steps} steps, above LAMMPS's 2^31")

    # Derived quantities, in dimensionless units.
    @property
    def rate(self) -> float:
        """Shear rate gamma_dot = I sqrt(P/rho) / d."""
        if self.shear_rate is not None:
            return float(self.shear_rate)
        return float(self.inertial_number) * math.sqrt(self.pressure / self.material.density)

    @property
    def inertial_number_value(self) -> float:
        return self.rate / math.sqrt(self.pressure / self.material.density)

    @property
    def collision_time(self) -> float:
        """Binary collision time of the smallest pair at this material."""
        return self.material.smallest_collision_time

    @property
    def timestep(self) -> float:
        return self.dt_fraction * self.collision_time

    def steps_for(self, strain: float) -> int:
        return max(1, round(strain / (self.rate * self.timestep)))

    @property
    def steps(self) -> int:
        return self.steps_for(self.strain)

    @property
    def thermo_every(self) -> int:
        # A multiple of 10 so that the in-interval average samples every 10 steps.
        return max(10, 10 * round(self.steps_for(self.thermo_strain) / 10))

    @property
    def dump_every(self) -> int | None:
        return None if self.dump_strain is None else self.steps_for(self.dump_strain)

    @property
    def checkpoint_every(self) -> int:
        # Whole thermo intervals, so a resumed run's thermo rows continue without a gap.
        return self.thermo_every * max(1, round(self.steps_for(self.checkpoint_strain) / self.thermo_every))

    def to_dict(self) -> dict:
        out = dataclasses.asdict(self)
        out["kind"] = self.kind
        return out


SCENES = {PlaneShear.kind: PlaneShear}


def _build(cls, data: dict, where: str):
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise InputError(f"{where}: unknown key {unknown[0]!r}; allowed: {', '.join(sorted(names))}")
    return cls(**data)


def scene_from_dict(data: dict, where: str = "scene") -> PlaneShear:
    """Build a scene from a plain mapping (a TOML table): ``kind`` picks the scene class."""
    if not isinstance(data, dict):
        raise InputError(f"{where}: expected a table of scene parameters")
    data = dict(data)
    kind = data.pop("kind", PlaneShear.kind)
    if kind not in SCENES:
        raise InputError(f"{where}.kind: unknown scene {kind!r}; allowed: {', '.join(SCENES)}")
    material = data.pop("material", {})
    if not isinstance(material, dict):
        raise InputError(f"{where}.material: expected a table")
    return _build(SCENES[kind], {**data, "material": _build(Material, material, f"{where}.material")}, where)


def load_scene(path: str | Path) -> PlaneShear:
    """Read a scene from a TOML file."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(f"scene file: {path} does not exist") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"scene file: {path} is not valid TOML ({exc})") from None
    return scene_from_dict(data, where=str(path))
