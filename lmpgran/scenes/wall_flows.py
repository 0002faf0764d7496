"""The wall flows of the paper's Table 1: plane shear with gravity (PSG) and Poiseuille flow (PF)."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..checks import number, positive, require
from ..errors import InputError
from ..geometry import LAYER_SOLID_FRACTION, MIN_HEIGHT, WALL_GRAIN_DIAMETER, mean_disc_area
from .material import Material, Numerics, store_floats
from .plane_shear import MIN_GRAINS
from .schedule import LAMMPS_INT_MAX, Schedule, check_pressure, register_scene

#: Largest wall displacement per step, in d: beyond it a contact is crossed in a few steps.
MAX_WALL_STEP = 1e-3
#: Without ``max_time``, a run to a precision may reach this many times its ``time``.
MAX_TIME_FACTOR = 10.0


@dataclass(frozen=True)
class WallFlow(Schedule):
    """Grains flowing between two rough walls in an H x H domain, periodic in x.

    Walls are single rows of touching wall grains (mean diameter 2d); the bottom wall is fixed
    and the top wall is one rigid body pressed down by ``wall_pressure`` P_w (a total force
    P_w L_x), free in y and never rotating. Flowing grains (mean diameter d) fill the layer at
    solid fraction ~0.8 and feel a body force m g along the kind's ``gravity_direction``.

    The groups are Table 1's:
      * ``height``: H/d (also the period L_x = H);
      * ``material.youngs_modulus``: E/P_w (Table 1 gives 10^3 P_w/E);
      * ``wall_velocity``: v_w sqrt(rho/P_w) (shear with gravity only);
      * ``gravity_number``: rho g d / P_w. Table 1 writes it g sqrt(rho/P_w)/d, which is not
        dimensionless as printed; rho g d / P_w is the reading that is, and the one used here.
        It is the weight per unit length of a one-grain-thick layer over P_w (for phi = 1).

    Times are in d sqrt(rho/P) (P = 1 unit of stress): ``time`` is the run length,
    ``thermo_time`` the thermo interval, ``profile_time`` the block length of the in-situ strip
    profiles (None: no profiles), ``dump_time`` the dump interval (None: no dump).
    Steadiness is detected from the thermo, not assumed; ``record_strain`` is the paper's
    recording target (the slowest reported layer shears at least this much in the steady
    window), checked and reported by the runner.

    ``target_error`` (a fraction, or a string such as "5%") runs to a precision: the run is
    extended in chunks until the relative standard error of I in every strip of the flowing
    core (the strips clear of the walls' roughness whose I is at least a tenth of the largest;
    lmpgran.simulate.precision) is at most it, the window is steady, holds MIN_INDEPENDENT
    profile blocks and every core strip sheared ``record_strain``, or until ``max_time``
    (default MAX_TIME_FACTOR x ``time``, fixed when the scene is made). It needs
    ``profile_time``. ``time`` is then the first length tried; neither it nor the target and
    cap are part of the scene's identity (lmpgran.identity).
    """

    height: float = 30.0
    gravity_number: float = 0.019
    wall_velocity: float | None = None
    wall_pressure: float = 1.0
    time: float = 1000.0
    thermo_time: float = 1.0
    profile_time: float | None = None
    dump_time: float | None = None
    checkpoint_time: float = 100.0
    record_strain: float = 5.0
    seed: int = 1
    dt_fraction: float = 0.02
    material: Material = field(default_factory=Material)
    numerics: Numerics = field(default_factory=Numerics, kw_only=True)
    target_error: float | None = field(default=None, kw_only=True)
    max_time: float | None = field(default=None, kw_only=True)
    #: Tests only: lets dt_fraction exceed the stable 0.1 (to show the health watch at work).
    allow_unstable: bool = field(default=False, kw_only=True)

    kind = "walls"
    length_field = "time"

    def __post_init__(self) -> None:
        self._check_numerics()
        h = number("height", self.height)
        require("height", self.height, h >= MIN_HEIGHT,
                f">= {MIN_HEIGHT:g} (two rows of {WALL_GRAIN_DIAMETER:g}d wall grains plus a flowing layer)")
        positive("wall_pressure", self.wall_pressure)
        g = number("gravity_number", self.gravity_number)
        require("gravity_number", self.gravity_number, g >= 0, ">= 0 (rho g d / P_w)")
        self._check_wall_velocity()
        positive("time", self.time)
        for name in ("thermo_time", "profile_time", "dump_time"):
            value = getattr(self, name)
            if value is not None or name == "thermo_time":
                positive(name, value)
                require(name, value, value <= self.time, f"<= time={self.time:g}")
        positive("checkpoint_time", self.checkpoint_time)
        positive("record_strain", self.record_strain)
        self._check_target(MAX_TIME_FACTOR)
        if self.target_error is not None and self.profile_time is None:
            raise InputError("profile_time: a run to a precision (target_error) measures the steady strip "
                             "profiles; give profile_time (their block length), got None")
        self._check_run_settings()
        # The same size check as plane shear's grains, before a start is allocated.
        most = math.floor(math.sqrt(LAMMPS_INT_MAX * mean_disc_area(self.material.polydispersity)
                                    / LAYER_SOLID_FRACTION))
        require("height", self.height, h <= most,
                f"<= {most} (its flowing grains must fit LAMMPS's 32-bit atom IDs)")
        check_pressure("wall_pressure", self.wall_pressure, self.material)
        if self.wall_speed * self.timestep > MAX_WALL_STEP:
            raise InputError(f"wall_velocity: {self.wall_velocity:g} moves the wall more than "
                             f"{MAX_WALL_STEP:g}d per step at E={self.material.youngs_modulus:g}; lower it")
        self._check_lengths()
        store_floats(self)

    def _check_wall_velocity(self) -> None:
        raise NotImplementedError

    # Dimensional values, in d = rho = P = 1.
    @property
    def width(self) -> float:
        """The period L_x (the domain is H x H)."""
        return float(self.height)

    @property
    def wall_speed(self) -> float:
        return 0.0 if self.wall_velocity is None else self.wall_velocity * math.sqrt(
            self.wall_pressure / self.material.density)

    @property
    def gravity(self) -> float:
        """g = (rho g d / P_w) P_w / (rho d)."""
        return self.gravity_number * self.wall_pressure / self.material.density

    @property
    def flow_grains(self) -> int:
        """Flowing grains filling H x L_x at LAYER_SOLID_FRACTION (mean disc area pi<d^2>/4)."""
        mean_area = mean_disc_area(self.material.polydispersity)
        return max(MIN_GRAINS, round(LAYER_SOLID_FRACTION * self.height * self.width / mean_area))

    @property
    def progress_per_step(self) -> float:
        return self.timestep

    @property
    def kinetic_scale(self) -> float:
        """Expected kinetic energy per flowing grain: a mean grain at the larger of the wall
        speed and the confining velocity scale sqrt(P_w/rho)."""
        speed = max(self.wall_speed, math.sqrt(self.wall_pressure / self.material.density))
        return 0.5 * self.material.disc_mass(1.0) * speed**2


@register_scene
@dataclass(frozen=True)
class ShearWithGravity(WallFlow):
    """Plane shear with gravity (PSG): the top wall slides at v_w; gravity along -y.

    Defaults are Table 1's psg-30-a row (10^3 P_w/E = 0.4, so E = 2500 P_w).
    """

    wall_velocity: float | None = 0.316
    material: Material = field(default_factory=lambda: Material(youngs_modulus=2500.0))

    kind = "psg"
    gravity_direction = (0, -1)

    def _check_wall_velocity(self) -> None:
        if self.wall_velocity is None:
            raise InputError("wall_velocity: plane shear with gravity needs v_w sqrt(rho/P_w) > 0")
        positive("wall_velocity", self.wall_velocity)


@register_scene
@dataclass(frozen=True)
class Poiseuille(WallFlow):
    """Poiseuille flow (PF): both walls held at zero x velocity; gravity along +x.

    Defaults are Table 1's pf-40-b row (10^3 P_w/E = 1, so E = 1000 P_w).
    """

    height: float = 40.0
    gravity_number: float = 0.024

    kind = "pf"
    gravity_direction = (1, 0)

    def _check_wall_velocity(self) -> None:
        if self.wall_velocity is not None:
            raise InputError(f"wall_velocity: Poiseuille walls are held at zero x velocity; "
                             f"leave it unset, got {self.wall_velocity!r}")
        require("gravity_number", self.gravity_number, self.gravity_number > 0,
                "> 0 (gravity drives Poiseuille flow)")
