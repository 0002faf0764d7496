"""Grain material and deck numerics: the two tables that every scene kind shares.

Contacts are linear springs (2D): the normal stiffness per unit overlap is k_n = E (E in units
of P, i.e. a force per length per unit strain times the unit disc thickness), the tangential one
k_t = k_n * stiffness_ratio, with Coulomb friction mu_g and a normal dashpot tuned so that the
restitution coefficient is exactly e for every pair of sizes.
"""
from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass

from ..checks import integer, number, positive, require
from ..errors import InputError

CONTACT_LAWS = ("granular", "hooke/history")


def store_floats(obj) -> None:
    """Store every validated number of a float field as a float (1 and 1.0 are one value)."""
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if "float" in str(f.type) and isinstance(value, numbers.Real) and not isinstance(value, bool):
            object.__setattr__(obj, f.name, float(value))


@dataclass(frozen=True)
class Material:
    """Grain material with the paper's defaults (E = 1000 P, e = 0.5, mu_g = 0.5, +-20%)."""

    youngs_modulus: float = 1000.0
    restitution: float = 0.5
    friction: float = 0.5
    polydispersity: float = 0.2
    stiffness_ratio: float = 0.5
    density: float = 1.0
    #: "granular": pair granular, dashpot tuned per pair (exact e for every pair of sizes).
    #: "hooke/history": pair gran/hooke/history, ~2x faster, but its damping is per unit mass,
    #: tuned here for the mean pair (d = 1), so e scatters with the pair's sizes.
    contact_law: str = "granular"

    def __post_init__(self) -> None:
        if self.contact_law not in CONTACT_LAWS:
            raise InputError(f"material.contact_law: must be one of {', '.join(CONTACT_LAWS)}, "
                             f"got {self.contact_law!r}")
        positive("material.youngs_modulus", self.youngs_modulus)
        e = number("material.restitution", self.restitution)
        require("material.restitution", self.restitution, 0 < e <= 1, "in (0, 1]")
        mu = number("material.friction", self.friction)
        require("material.friction", self.friction, mu >= 0, ">= 0")
        p = number("material.polydispersity", self.polydispersity)
        require("material.polydispersity", self.polydispersity, 0 <= p < 1, "in [0, 1)")
        r = number("material.stiffness_ratio", self.stiffness_ratio)
        require("material.stiffness_ratio", self.stiffness_ratio, 0 < r <= 1, "in (0, 1]")
        positive("material.density", self.density)
        store_floats(self)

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

    @property
    def mean_disc_area(self) -> float:
        """pi <d^2> / 4 for d uniform on :attr:`diameter_range`."""
        low, high = self.diameter_range
        return math.pi / 4 * (low**2 + low * high + high**2) / 3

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
    def mass_damping(self) -> float:
        """gran/hooke/history's normal damping gamma_n (per unit reduced mass) giving e for d = 1.

        With m* x'' + m* gamma_n x' + k_n x = 0: e = exp(-pi beta / sqrt(w0^2 - beta^2)),
        beta = gamma_n / 2, w0^2 = k_n / m*, so beta = -ln(e) w0 / sqrt(pi^2 + ln^2 e).
        """
        reduced = self.disc_mass(1.0) / 2
        w0 = math.sqrt(self.normal_stiffness / reduced)
        log_e = math.log(self.restitution)
        return 2 * -log_e * w0 / math.sqrt(math.pi**2 + log_e**2)

    @property
    def smallest_collision_time(self) -> float:
        dmin = self.diameter_range[0]
        return self.collision_time(dmin, dmin)


#: How the plane-shear barostat's mass (its ``ptemp``) is set; see :class:`Numerics`.
BAROSTAT_MASSES = ("scene", "box")
#: The solid fraction behind ``barostat_mass = "scene"``: ptemp = P x the area per grain of a
#: packing at this fraction (sheared packings at P = 1 sit at 0.78-0.81).
BAROSTAT_PHI = 0.8


@dataclass(frozen=True)
class Numerics:
    """Deck settings that change how fast LAMMPS runs, or how faithfully it restarts, not the
    physics it integrates.

    ``skin``: the neighbour skin in d (lists are checked every step, so any skin gives the same
    contacts); ``newton``: LAMMPS's ``newton`` for pairs (on: each ghost pair once, with reverse
    communication); ``sort_every``: steps between spatial sorts of the atoms for cache locality
    (0: never; LAMMPS's default is 1000). Each changes only the order of floating-point sums, so
    a run differs from the default by round-off (shown in tests/test_numerics.py); speeds are in
    benchmarks/bench_numerics.py: a skin of 0.5 ran 4.5-5 % faster than 0.3 there (two
    measurements); newton and sorting gave no consistent gain.

    ``barostat_mass`` (plane shear only): ``"scene"`` makes the barostat's ptemp a constant of
    the scene, P x the mean disc area / :data:`BAROSTAT_PHI`; ``"box"`` (lmpgran's first runs)
    takes P x lx*ly/N of the box each time a deck is read, so every resume changed the mass by
    the box's breathing. The two differ by a few percent (0.9948 against 0.9717 at one restart,
    P = 1) in the mass of a damped barostat with a period of 1: the mass sets how fast the box
    answers a pressure error, not the state it relaxes to (tests/test_numerics.py checks the
    mechanism, the ptemp each deck issues).

    Absent from a scene's records and identity when equal to :data:`RECORDED_NUMERICS` (not to
    today's defaults).
    """

    skin: float = 0.5
    newton: bool = False
    sort_every: int = 1000
    barostat_mass: str = "scene"

    def __post_init__(self) -> None:
        skin = number("numerics.skin", self.skin)
        require("numerics.skin", self.skin, 0 < skin <= 2, "in (0, 2] (in grain diameters d)")
        if not isinstance(self.newton, bool):
            raise InputError(f"numerics.newton: expected true or false, got {self.newton!r}")
        integer("numerics.sort_every", self.sort_every, 0)
        if self.barostat_mass not in BAROSTAT_MASSES:
            raise InputError(f"numerics.barostat_mass: expected one of {', '.join(map(repr, BAROSTAT_MASSES))}, "
                             f"got {self.barostat_mass!r}")
        store_floats(self)


#: The numerics that a scene's records (scene.json, run.json, a study job's identity) leave out:
#: those of lmpgran's first runs, frozen here rather than read from Numerics()'s defaults. So a
#: change of the defaults neither moves an old run's key nor reads its scene.json back with the
#: new settings (lmpgran.rundir.recorded_scene fills these in), and a study that pins its
#: numerics keeps its jobs.
RECORDED_NUMERICS = Numerics(skin=0.3, newton=False, sort_every=1000, barostat_mass="box")
