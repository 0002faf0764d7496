"""Scenes: what to simulate, as validated dataclasses in dimensionless units.

Three scenes, registered in SCENES by their ``kind``: ``plane-shear`` (:class:`PlaneShear`,
Lees-Edwards), ``psg`` (:class:`ShearWithGravity`) and ``pf`` (:class:`Poiseuille`), the last
two between rough walls with the groups of the paper's Table 1 (see ``lmpgran.scenes.presets``).

Units: mean grain diameter d = 1, grain density rho = 1, reference pressure P = 1, so times are
in d*sqrt(rho/P) and stresses (force per length, in 2D) in P. The inertial number is
I = gamma_dot * d / sqrt(P / rho).

Contacts are linear springs (2D): the normal stiffness per unit overlap is k_n = E (E in units
of P, i.e. a force per length per unit strain times the unit disc thickness), the tangential one
k_t = k_n * stiffness_ratio, with Coulomb friction mu_g and a normal dashpot tuned so that the
restitution coefficient is exactly e for every pair of sizes.

Scenes are inert data: validation and the run schedule (steps, intervals) only. What a scene
kind needs to run (its start, thermo columns, steady report) is its recipe, in lmpgran.simulate.kinds.
Numbers are stored as floats, so PlaneShear(pressure=1) and PlaneShear(pressure=1.0) are one
scene with one identity (lmpgran.identity).
"""
from __future__ import annotations

import dataclasses
import math
import numbers
import tomllib
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import InputError
from ..geometry import (LAYER_SOLID_FRACTION, MIN_HEIGHT, PROFILE_BIN, PROFILE_SUBSTRIPS,  # noqa: F401
                       WALL_GRAIN_DIAMETER, mean_disc_area)

#: Steps of the smallest pair's binary collision that a timestep may not go below.
MIN_STEPS_PER_COLLISION = 10.0
#: With ``allow_unstable=True`` (tests of the health watch only) a timestep may reach one
#: collision time, far past what integrates a contact stably.
UNSTABLE_DT_FRACTION = 1.0
#: Scene fields that a scene file or CLI flag may not set.
PRIVATE_FIELDS = ("allow_unstable",)
MIN_GRAINS = 50
CONTACT_LAWS = ("granular", "hooke/history")
#: A target relative error of mu must be below this (a 50% error bar is no measurement).
MAX_TARGET_ERROR = 0.5
#: Without ``max_strain``, a run to a precision may reach this many times its ``strain``.
MAX_STRAIN_FACTOR = 20.0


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


def _check_dt_fraction(value: Any, allow_unstable: bool) -> None:
    f = _number("dt_fraction", value)
    if allow_unstable is True:
        _require("dt_fraction", value, 0 < f <= UNSTABLE_DT_FRACTION,
                 f"in (0, {UNSTABLE_DT_FRACTION:g}] of the collision time")
        return
    fmax = 1.0 / MIN_STEPS_PER_COLLISION
    _require("dt_fraction", value, 0 < f <= fmax,
             f"in (0, {fmax:g}] of the collision time (larger steps are unstable)")


def _check_run_settings(scene) -> None:
    """What every scene checks the same way: its seed, timestep and material."""
    _integer("seed", scene.seed, 1)
    _check_dt_fraction(scene.dt_fraction, scene.allow_unstable)
    if not isinstance(scene.material, Material):
        raise InputError(f"material: expected a Material, got {type(scene.material).__name__}")


#: LAMMPS's limit on a step count or interval, and on atom IDs (its 32-bit integers).
LAMMPS_INT_MAX = 2**31 - 1


def _check_step_limit(scene, length_name: str, length: float) -> None:
    steps = scene.steps_for(length)
    if steps > LAMMPS_INT_MAX:
        raise InputError(f"{length_name}: {length:g} needs {steps} steps, above LAMMPS's 2^31")
    # Every output interval is a LAMMPS integer too (thermo_strain -> thermo_every, ...).
    for name in ("thermo", "dump", "profile", "contact", "checkpoint"):
        every = getattr(scene, f"{name}_every", None)
        if every is not None and every > LAMMPS_INT_MAX:
            field_name = f"{name}_{length_name}"
            raise InputError(f"{field_name}: {getattr(scene, field_name, every):g} is {every} steps, above "
                             "LAMMPS's 2^31; give an interval shorter than the run")


def read_toml(path: str | Path, what: str) -> dict:
    """A TOML file's table; a missing or malformed file is an InputError naming ``what``."""
    path = Path(path)
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"{what}: {path} does not exist") from None
    except UnicodeDecodeError as exc:
        raise InputError(f"{what}: {path} is not UTF-8 text (byte {exc.start}); TOML files are UTF-8") from None
    except OSError as exc:
        raise InputError(f"{what}: cannot read {path}: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{what}: {path} is not valid TOML ({exc})") from None


def _store_floats(obj) -> None:
    """Store every validated number of a float field as a float (1 and 1.0 are one value)."""
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if "float" in str(f.type) and isinstance(value, numbers.Real) and not isinstance(value, bool):
            object.__setattr__(obj, f.name, float(value))


def _to_dict(scene) -> dict:
    out = dataclasses.asdict(scene)
    if not scene.allow_unstable:
        del out["allow_unstable"]  # absent unless set, so ordinary scenes keep their hashes
    for name in ("contact_strain", "analysis_strain", "analysis_grains", "target_error", "max_strain"):
        if out.get(name, 0) is None:
            del out[name]  # likewise: scenes without these outputs or a target keep their hashes
    if scene.numerics == Numerics():
        del out["numerics"]  # likewise: the default deck settings keep every scene's hash
    out["kind"] = scene.kind
    return out


def _fraction(name: str, value: Any) -> float:
    """A relative error given as a fraction (0.005) or a percentage string ("0.5%")."""
    given = value
    if isinstance(value, str):
        text = value.strip()
        try:
            value = float(text[:-1]) / 100 if text.endswith("%") else float(text)
        except ValueError:
            raise InputError(f"{name}: expected a fraction such as 0.005 or a percentage such as "
                             f"'0.5%', got {given!r}") from None
    v = _number(name, value)
    _require(name, given, 0 < v < MAX_TARGET_ERROR,
             f"a relative error in (0, {MAX_TARGET_ERROR:g}) (e.g. 0.005 or '0.5%')")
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
    #: "granular": pair granular, dashpot tuned per pair (exact e for every pair of sizes).
    #: "hooke/history": pair gran/hooke/history, ~2x faster, but its damping is per unit mass,
    #: tuned here for the mean pair (d = 1), so e scatters with the pair's sizes.
    contact_law: str = "granular"

    def __post_init__(self) -> None:
        if self.contact_law not in CONTACT_LAWS:
            raise InputError(f"material.contact_law: must be one of {', '.join(CONTACT_LAWS)}, "
                             f"got {self.contact_law!r}")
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
        _store_floats(self)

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


@dataclass(frozen=True)
class Numerics:
    """Deck settings that change how fast LAMMPS runs, not the physics it integrates.

    ``skin``: the neighbour skin in d (lists are checked every step, so any skin gives the same
    contacts); ``newton``: LAMMPS's ``newton`` for pairs (on: each ghost pair once, with reverse
    communication); ``sort_every``: steps between spatial sorts of the atoms for cache locality
    (0: never; LAMMPS's default is 1000). Each changes only the order of floating-point sums, so
    a run differs from the default by round-off (shown in tests/test_numerics.py); speeds are in
    benchmarks/bench_numerics.py: a skin of 0.5 ran 4.5-5 % faster than 0.3 there (two
    measurements); newton and sorting gave no consistent gain. Absent from a scene's identity
    unless changed.
    """

    skin: float = 0.3
    newton: bool = False
    sort_every: int = 1000

    def __post_init__(self) -> None:
        skin = _number("numerics.skin", self.skin)
        _require("numerics.skin", self.skin, 0 < skin <= 2, "in (0, 2] (in grain diameters d)")
        if not isinstance(self.newton, bool):
            raise InputError(f"numerics.newton: expected true or false, got {self.newton!r}")
        _integer("numerics.sort_every", self.sort_every, 0)
        _store_floats(self)


@dataclass(frozen=True)
class PlaneShear:
    """Plane shear of N grains in a bi-periodic (Lees-Edwards) box at prescribed I and P.

    Give either ``inertial_number`` or ``shear_rate``. Strains are shear strains gamma = gamma_dot t.
    ``thermo_strain`` is the interval between thermo samples (each an average over the interval),
    ``dump_strain`` the interval between dumped snapshots (None: no dump), ``transient_strain``
    the start-up strain excluded from the steady averages (None: detected on the mu series, see
    :func:`lmpgran.rundir.thermo.steady_state`; the strain used is in run.json's ``transient``), ``profile_strain`` the block length
    of in-situ strip stress profiles across y (None: no profiles; Fig. 1c of the paper).
    ``contact_strain`` is the interval between dumps of the contact network (every contact's
    grain ids, branch vector and forces, ``dump local``; None: no contact dump).

    ``target_error`` (a fraction, or a string such as "0.5%") runs to a precision: the run is
    extended in chunks until the relative standard error of the steady mu is at most it, or
    until ``max_strain`` (default MAX_STRAIN_FACTOR x ``strain``, fixed when the scene is
    made). ``strain`` is then the first length tried. Neither they nor ``strain`` are part of
    the scene's identity (lmpgran.identity): a run can be extended.
    ``analysis_strain`` is the interval of in-situ analysis (lmpgran.analysis.insitu: velocity gradient,
    jammed clusters and strip profiles computed by the in-process runner from LAMMPS's arrays,
    no dump; None: none); ``analysis_grains`` which of those samples also keep the per-grain
    F: every k-th sample (an integer k) or the samples at the listed steps (None: none).
    """

    grains: int = 10_000
    inertial_number: float | None = None
    shear_rate: float | None = None
    pressure: float = 1.0
    strain: float = 5.0
    transient_strain: float | None = None
    thermo_strain: float = 0.02
    dump_strain: float | None = None
    profile_strain: float | None = None
    checkpoint_strain: float = 1.0
    seed: int = 1
    dt_fraction: float = 0.02
    material: Material = field(default_factory=Material)
    numerics: Numerics = field(default_factory=Numerics, kw_only=True)
    contact_strain: float | None = field(default=None, kw_only=True)
    target_error: float | None = field(default=None, kw_only=True)
    max_strain: float | None = field(default=None, kw_only=True)
    analysis_strain: float | None = field(default=None, kw_only=True)
    analysis_grains: int | tuple[int, ...] | None = field(default=None, kw_only=True)
    #: Tests only: lets dt_fraction exceed the stable 0.1 (to show the health watch at work).
    allow_unstable: bool = field(default=False, kw_only=True)

    kind = "plane-shear"
    #: The field that sets the run's length (an extension changes only it).
    length_field = "strain"

    def __post_init__(self) -> None:
        if not isinstance(self.numerics, Numerics):
            raise InputError(f"numerics: expected lmpgran.Numerics, got {type(self.numerics).__name__}")
        _integer("grains", self.grains, MIN_GRAINS)
        _require("grains", self.grains, self.grains <= LAMMPS_INT_MAX, f"an integer <= {LAMMPS_INT_MAX} "
                 "(LAMMPS's atom IDs)")
        _positive("pressure", self.pressure)
        if self.inertial_number is None and self.shear_rate is None:
            object.__setattr__(self, "inertial_number", 0.1)
        if self.inertial_number is not None and self.shear_rate is not None:
            raise InputError("inertial_number, shear_rate: give one of them, not both")
        if self.inertial_number is not None:
            _positive("inertial_number", self.inertial_number)
        else:
            _positive("shear_rate", self.shear_rate)
        _store_floats(self)
        _positive("strain", self.strain)
        if self.transient_strain is not None:
            t = _number("transient_strain", self.transient_strain)
            _require("transient_strain", t, 0 <= t < self.strain, f"in [0, strain={self.strain:g}) or None (detect)")
        _positive("thermo_strain", self.thermo_strain)
        _require("thermo_strain", self.thermo_strain, self.thermo_strain <= self.strain,
                 f"<= strain={self.strain:g}")
        for name in ("dump_strain", "profile_strain", "contact_strain", "analysis_strain"):
            if getattr(self, name) is not None:
                _positive(name, getattr(self, name))
        _positive("checkpoint_strain", self.checkpoint_strain)
        self._check_target()
        _check_run_settings(self)
        if self.timestep * self.shear_rate_value > 1e-3:
            raise InputError(
                f"inertial_number: {self.inertial_number_value:g} shears the box by more than "
                f"1e-3 per step at E={self.material.youngs_modulus:g}; lower I or E"
            )
        _check_step_limit(self, "strain", self.strain)
        if self.max_strain is not None:
            _check_step_limit(self, "max_strain", self.max_strain)
        self._check_analysis_grains()

    def _check_target(self) -> None:
        if self.target_error is None:
            if self.max_strain is not None:
                raise InputError(f"max_strain: only with target_error (a run to a precision), "
                                 f"got {self.max_strain!r}")
            return
        object.__setattr__(self, "target_error", _fraction("target_error", self.target_error))
        if self.max_strain is None:  # fixed now, so that extending the strain keeps the cap
            object.__setattr__(self, "max_strain", MAX_STRAIN_FACTOR * self.strain)
        m = _number("max_strain", self.max_strain)
        _require("max_strain", self.max_strain, m >= self.strain, f">= strain={self.strain:g}")
        object.__setattr__(self, "max_strain", m)

    @property
    def max_steps(self) -> int:
        """The most steps a run to a precision may take (its ``steps`` otherwise)."""
        return self.steps if self.max_strain is None else self.steps_for(self.max_strain)

    def _check_analysis_grains(self) -> None:
        grains = self.analysis_grains
        if grains is None:
            return
        if self.analysis_strain is None:
            raise InputError(f"analysis_grains: needs analysis_strain (in-situ analysis), got {grains!r}")
        if isinstance(grains, (list, tuple)):
            steps = tuple(_integer("analysis_grains", step, 0) for step in grains)
            if not steps:
                raise InputError("analysis_grains: give an integer k >= 1 or a list of steps, got []")
            off = [step for step in steps if step % self.analysis_every or step == 0]
            if off:
                raise InputError(f"analysis_grains: step {off[0]} is not a sampling step (the multiples "
                                 f"of {self.analysis_every} from analysis_strain)")
            object.__setattr__(self, "analysis_grains", tuple(sorted(set(steps))))
        else:
            _integer("analysis_grains", grains, 1)

    def keeps_grains(self, step: int) -> bool:
        """Whether the in-situ sample at ``step`` keeps the per-grain F."""
        grains = self.analysis_grains
        if grains is None:
            return False
        return step in grains if isinstance(grains, tuple) else (step // self.analysis_every) % grains == 0

    # Derived quantities, in dimensionless units.
    @property
    def shear_rate_value(self) -> float:
        """The shear rate gamma_dot = I sqrt(P/rho) / d, whichever of the two was given."""
        if self.shear_rate is not None:
            return self.shear_rate
        return self.inertial_number * math.sqrt(self.pressure / self.material.density)

    @property
    def rate(self) -> float:
        """Deprecated alias of :attr:`shear_rate_value` (removed in the next release)."""
        warnings.warn("PlaneShear.rate is deprecated; use shear_rate_value", DeprecationWarning, stacklevel=2)
        return self.shear_rate_value

    @property
    def inertial_number_value(self) -> float:
        """The imposed inertial number I, whichever of I and the shear rate was given."""
        return self.shear_rate_value / math.sqrt(self.pressure / self.material.density)

    @property
    def collision_time(self) -> float:
        """Binary collision time of the smallest pair at this material."""
        return self.material.smallest_collision_time

    @property
    def timestep(self) -> float:
        return self.dt_fraction * self.collision_time

    def steps_for(self, strain: float) -> int:
        return max(1, round(strain / (self.shear_rate_value * self.timestep)))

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
    def contact_every(self) -> int | None:
        return None if self.contact_strain is None else self.steps_for(self.contact_strain)

    @property
    def analysis_every(self) -> int | None:
        """Steps between in-situ analyses: the same steps as a dump of the same strain."""
        return None if self.analysis_strain is None else self.steps_for(self.analysis_strain)

    @property
    def profile_every(self) -> int | None:
        if self.profile_strain is None:
            return None
        return self.thermo_every * max(1, round(self.steps_for(self.profile_strain) / self.thermo_every))

    @property
    def strips(self) -> int:
        """Strips of about PROFILE_BIN across the (roughly square) box of a dense packing."""
        height = math.sqrt(self.grains * mean_disc_area(self.material.polydispersity) / LAYER_SOLID_FRACTION)
        return max(1, round(height / PROFILE_BIN))

    @property
    def output_every(self) -> int:
        """Steps between the ends of every averaged output (profile blocks, thermo rows):
        checkpoints fall on its multiples, so a resumed run continues without a gap."""
        return self.profile_every or self.thermo_every

    @property
    def checkpoint_every(self) -> int:
        unit = self.output_every
        return unit * max(1, round(self.steps_for(self.checkpoint_strain) / unit))

    @property
    def kinetic_scale(self) -> float:
        """Expected kinetic energy per grain of the velocity fluctuations: a mean grain moving
        at the confining velocity scale sqrt(P/rho), which dense flows (I < 1) stay below."""
        return 0.5 * self.material.disc_mass(1.0) * self.pressure / self.material.density

    def to_dict(self) -> dict:
        return _to_dict(self)

    # The run's progress, in strain (see lmpgran.simulate.kinds for the rest of what the engine asks).
    @property
    def progress_total(self) -> float:
        return self.strain

    @property
    def progress_per_step(self) -> float:
        return self.shear_rate_value * self.timestep

    @property
    def lees_edwards(self) -> dict | None:
        return {"shear_rate": self.shear_rate_value, "sheared_boundary": "y"}

#: Largest wall displacement per step, in d: beyond it a contact is crossed in a few steps.
MAX_WALL_STEP = 1e-3


@dataclass(frozen=True)
class _WallFlow:
    """Grains flowing between two rough walls in an H x H domain, periodic in x.

    Walls are single rows of touching wall grains (mean diameter 2d); the bottom wall is fixed
    and the top wall is one rigid body pressed down by ``wall_pressure`` P_w (a total force
    P_w L_x), free in y and never rotating. Flowing grains (mean diameter d) fill the layer at
    solid fraction ~0.8 and feel a body force m g.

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
    #: Tests only: lets dt_fraction exceed the stable 0.1 (to show the health watch at work).
    allow_unstable: bool = field(default=False, kw_only=True)

    kind = "walls"
    length_field = "time"
    #: Body force direction on the flowing grains.
    gravity_vector = (0, -1)

    def __post_init__(self) -> None:
        if not isinstance(self.numerics, Numerics):
            raise InputError(f"numerics: expected lmpgran.Numerics, got {type(self.numerics).__name__}")
        h = _number("height", self.height)
        _require("height", self.height, h >= MIN_HEIGHT,
                 f">= {MIN_HEIGHT:g} (two rows of {WALL_GRAIN_DIAMETER:g}d wall grains plus a flowing layer)")
        _positive("wall_pressure", self.wall_pressure)
        g = _number("gravity_number", self.gravity_number)
        _require("gravity_number", self.gravity_number, g >= 0, ">= 0 (rho g d / P_w)")
        self._check_wall_velocity()
        _positive("time", self.time)
        for name in ("thermo_time", "profile_time", "dump_time"):
            value = getattr(self, name)
            if value is not None or name == "thermo_time":
                _positive(name, value)
                _require(name, value, value <= self.time, f"<= time={self.time:g}")
        _positive("checkpoint_time", self.checkpoint_time)
        _positive("record_strain", self.record_strain)
        _check_run_settings(self)
        if self.wall_speed * self.timestep > MAX_WALL_STEP:
            raise InputError(f"wall_velocity: {self.wall_velocity:g} moves the wall more than "
                             f"{MAX_WALL_STEP:g}d per step at E={self.material.youngs_modulus:g}; lower it")
        _check_step_limit(self, "time", self.time)
        _store_floats(self)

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
    def collision_time(self) -> float:
        return self.material.smallest_collision_time

    @property
    def timestep(self) -> float:
        return self.dt_fraction * self.collision_time

    def steps_for(self, time: float) -> int:
        return max(1, round(time / self.timestep))

    @property
    def steps(self) -> int:
        return self.steps_for(self.time)

    @property
    def thermo_every(self) -> int:
        return max(10, 10 * round(self.steps_for(self.thermo_time) / 10))

    @property
    def profile_every(self) -> int | None:
        # Whole thermo intervals, so profile blocks and thermo rows share their ends.
        if self.profile_time is None:
            return None
        return self.thermo_every * max(1, round(self.steps_for(self.profile_time) / self.thermo_every))

    @property
    def dump_every(self) -> int | None:
        return None if self.dump_time is None else self.steps_for(self.dump_time)

    @property
    def output_every(self) -> int:
        """Steps between the ends of every averaged output (profile blocks, thermo rows):
        checkpoints fall on its multiples, so a resumed run continues both cleanly."""
        return self.profile_every or self.thermo_every

    @property
    def checkpoint_every(self) -> int:
        unit = self.output_every
        return unit * max(1, round(self.steps_for(self.checkpoint_time) / unit))

    @property
    def kinetic_scale(self) -> float:
        """Expected kinetic energy per flowing grain: a mean grain at the larger of the wall
        speed and the confining velocity scale sqrt(P_w/rho)."""
        speed = max(self.wall_speed, math.sqrt(self.wall_pressure / self.material.density))
        return 0.5 * self.material.disc_mass(1.0) * speed**2

    def to_dict(self) -> dict:
        return _to_dict(self)

    # The run's progress, in time (see lmpgran.simulate.kinds for the rest of what the engine asks).
    @property
    def progress_total(self) -> float:
        return self.time

    @property
    def progress_per_step(self) -> float:
        return self.timestep

    lees_edwards = None

@dataclass(frozen=True)
class ShearWithGravity(_WallFlow):
    """Plane shear with gravity (PSG): the top wall slides at v_w; gravity along -y.

    Defaults are Table 1's psg-30-a row (10^3 P_w/E = 0.4, so E = 2500 P_w).
    """

    wall_velocity: float | None = 0.316
    material: Material = field(default_factory=lambda: Material(youngs_modulus=2500.0))

    kind = "psg"
    gravity_vector = (0, -1)

    def _check_wall_velocity(self) -> None:
        if self.wall_velocity is None:
            raise InputError("wall_velocity: plane shear with gravity needs v_w sqrt(rho/P_w) > 0")
        _positive("wall_velocity", self.wall_velocity)


@dataclass(frozen=True)
class Poiseuille(_WallFlow):
    """Poiseuille flow (PF): both walls held at zero x velocity; gravity along +x.

    Defaults are Table 1's pf-40-b row (10^3 P_w/E = 1, so E = 1000 P_w).
    """

    height: float = 40.0
    gravity_number: float = 0.024

    kind = "pf"
    gravity_vector = (1, 0)

    def _check_wall_velocity(self) -> None:
        if self.wall_velocity is not None:
            raise InputError(f"wall_velocity: Poiseuille walls are held at zero x velocity; "
                             f"leave it unset, got {self.wall_velocity!r}")
        _require("gravity_number", self.gravity_number, self.gravity_number > 0,
                 "> 0 (gravity drives Poiseuille flow)")


Scene = PlaneShear | ShearWithGravity | Poiseuille

SCENES = {cls.kind: cls for cls in (PlaneShear, ShearWithGravity, Poiseuille)}

def _build(cls, data: dict, where: str, **private):
    names = {f.name for f in dataclasses.fields(cls)} - set(PRIVATE_FIELDS)
    unknown = sorted(set(data) - names)
    if unknown:
        raise InputError(f"{where}: unknown key {unknown[0]!r}; allowed: {', '.join(sorted(names))}")
    return cls(**data, **private)


def scene_from_dict(data: dict, where: str = "scene", *, allow_unstable: bool = False) -> Scene:
    """Build a scene from a plain mapping (a TOML table): ``kind`` picks the scene class.

    ``allow_unstable`` is never read from the mapping (see PRIVATE_FIELDS): only code that
    means it (a test, or the engine re-reading the scene.json of such a test) passes it.

    A ``material`` table changes only the keys it gives, on the scene's own default material
    (E = 2500 P for shear with gravity, as in Table 1; the paper's plane-shear E = 1000 P otherwise).
    """
    if not isinstance(data, dict):
        raise InputError(f"{where}: expected a table of scene parameters")
    data = dict(data)
    kind = data.pop("kind", PlaneShear.kind)
    if not isinstance(kind, str) or kind not in SCENES:
        raise InputError(f"{where}.kind: unknown scene {kind!r}; allowed: {', '.join(SCENES)}")
    cls = SCENES[kind]
    material = data.pop("material", {})
    if not isinstance(material, dict):
        raise InputError(f"{where}.material: expected a table")
    default = next(f for f in dataclasses.fields(cls) if f.name == "material").default_factory()
    given = _build(Material, {**dataclasses.asdict(default), **material}, f"{where}.material")
    numerics = data.pop("numerics", {})
    if not isinstance(numerics, dict):
        raise InputError(f"{where}.numerics: expected a table")
    deck = _build(Numerics, numerics, f"{where}.numerics")
    extra = {"allow_unstable": True} if allow_unstable else {}
    return _build(cls, {**data, "material": given, "numerics": deck}, where, **extra)


def load_scene(path: str | Path) -> Scene:
    """Read a scene from a TOML file."""
    return scene_from_dict(read_toml(path, "scene file"), where=str(path))
