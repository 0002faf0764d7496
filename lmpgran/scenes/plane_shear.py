"""Plane shear with Lees-Edwards boundaries at a prescribed inertial number and pressure."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..checks import integer, number, positive, require
from ..errors import InputError
from ..geometry import LAYER_SOLID_FRACTION, PROFILE_BIN, mean_disc_area
from .material import Material, Numerics, store_floats
from .schedule import LAMMPS_INT_MAX, Schedule, check_pressure, register_scene

MIN_GRAINS = 50
#: Without ``max_strain``, a run to a precision may reach this many times its ``strain``.
MAX_STRAIN_FACTOR = 20.0
#: Largest shear of the box per step: beyond it a contact is crossed in a few steps.
MAX_SHEAR_STEP = 1e-3


@register_scene
@dataclass(frozen=True)
class PlaneShear(Schedule):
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
        self._check_numerics()
        integer("grains", self.grains, MIN_GRAINS)
        require("grains", self.grains, self.grains <= LAMMPS_INT_MAX, f"an integer <= {LAMMPS_INT_MAX} "
                "(LAMMPS's atom IDs)")
        positive("pressure", self.pressure)
        if self.inertial_number is None and self.shear_rate is None:
            object.__setattr__(self, "inertial_number", 0.1)
        if self.inertial_number is not None and self.shear_rate is not None:
            raise InputError("inertial_number, shear_rate: give one of them, not both")
        if self.inertial_number is not None:
            positive("inertial_number", self.inertial_number)
        else:
            positive("shear_rate", self.shear_rate)
        store_floats(self)
        positive("strain", self.strain)
        if self.transient_strain is not None:
            t = number("transient_strain", self.transient_strain)
            require("transient_strain", t, 0 <= t < self.strain, f"in [0, strain={self.strain:g}) or None (detect)")
        positive("thermo_strain", self.thermo_strain)
        require("thermo_strain", self.thermo_strain, self.thermo_strain <= self.strain,
                f"<= strain={self.strain:g}")
        for name in ("dump_strain", "profile_strain", "contact_strain", "analysis_strain"):
            if getattr(self, name) is not None:
                positive(name, getattr(self, name))
        positive("checkpoint_strain", self.checkpoint_strain)
        self._check_target(MAX_STRAIN_FACTOR)
        self._check_run_settings()
        check_pressure("pressure", self.pressure, self.material)
        if self.timestep * self.shear_rate_value > MAX_SHEAR_STEP:
            # Blame the field that was given: I (at this P) or the shear rate itself.
            name = "inertial_number" if self.shear_rate is None else "shear_rate"
            raise InputError(
                f"{name}: {getattr(self, name):g} shears the box by more than "
                f"{MAX_SHEAR_STEP:g} per step at E={self.material.youngs_modulus:g}; lower it or E"
            )
        self._check_lengths()
        self._check_analysis_grains()

    def _check_analysis_grains(self) -> None:
        grains = self.analysis_grains
        if grains is None:
            return
        if self.analysis_strain is None:
            raise InputError(f"analysis_grains: needs analysis_strain (in-situ analysis), got {grains!r}")
        if isinstance(grains, (list, tuple)):
            steps = tuple(integer("analysis_grains", step, 0) for step in grains)
            if not steps:
                raise InputError("analysis_grains: give an integer k >= 1 or a list of steps, got []")
            off = [step for step in steps if step % self.analysis_every or step == 0]
            if off:
                raise InputError(f"analysis_grains: step {off[0]} is not a sampling step (the multiples "
                                 f"of {self.analysis_every} from analysis_strain)")
            object.__setattr__(self, "analysis_grains", tuple(sorted(set(steps))))
        else:
            integer("analysis_grains", grains, 1)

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
    def inertial_number_value(self) -> float:
        """The imposed inertial number I, whichever of I and the shear rate was given."""
        return self.shear_rate_value / math.sqrt(self.pressure / self.material.density)

    @property
    def progress_per_step(self) -> float:
        return self.shear_rate_value * self.timestep

    @property
    def strips(self) -> int:
        """Strips of about PROFILE_BIN across the (roughly square) box of a dense packing."""
        height = math.sqrt(self.grains * mean_disc_area(self.material.polydispersity) / LAYER_SOLID_FRACTION)
        return max(1, round(height / PROFILE_BIN))

    @property
    def kinetic_scale(self) -> float:
        """Expected kinetic energy per grain of the velocity fluctuations: a mean grain moving
        at the confining velocity scale sqrt(P/rho), which dense flows (I < 1) stay below."""
        return 0.5 * self.material.disc_mass(1.0) * self.pressure / self.material.density

    @property
    def lees_edwards(self) -> dict | None:
        return {"shear_rate": self.shear_rate_value, "sheared_boundary": "y"}
