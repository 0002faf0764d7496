"""The run schedule that every scene kind shares, and the table of scene classes by ``kind``.

A scene's run is measured in one length, its ``length_field``: a shear strain for plane shear,
a time for the wall flows. Every output interval is a field named ``<output>_<length_field>``
(``thermo_strain``, ``dump_time``, ...), converted here into steps of the scene's timestep, so
that each kind writes only how far one step goes (``progress_per_step``).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import ClassVar

from typing import Any

from ..checks import integer, number, require
from ..errors import InputError
from .extras import check_extra_commands
from .material import RECORDED_NUMERICS, Material, Numerics

#: Steps of the smallest pair's binary collision that a timestep may not go below.
MIN_STEPS_PER_COLLISION = 10.0
#: With ``allow_unstable=True`` (tests of the health watch only) a timestep may reach one
#: collision time, far past what integrates a contact stably.
UNSTABLE_DT_FRACTION = 1.0
#: Scene fields that a scene file or CLI flag may not set.
PRIVATE_FIELDS = ("allow_unstable",)
#: LAMMPS's limit on a step count or interval, and on atom IDs (its 32-bit integers).
LAMMPS_INT_MAX = 2**31 - 1
#: A confining pressure over E at which overlaps reach a tenth of a diameter: no longer the
#: rigid-grain limit that the paper's P/E = 1e-3 stands for.
MAX_PRESSURE_OVER_MODULUS = 0.1
#: Fields left out of a scene's dict while unset, so that scenes without them keep their hashes.
_UNSET_OMITTED = ("contact_strain", "analysis_strain", "analysis_grains", "target_error", "max_strain", "max_time")
#: A target relative error must be below this (a 50% error bar is no measurement).
MAX_TARGET_ERROR = 0.5

#: Scene classes by their ``kind``: what a scene file's ``kind`` picks (see register_scene).
SCENES: dict[str, type] = {}


def register_scene(cls: type) -> type:
    """Class decorator: make ``cls`` the scene of its ``kind`` in scene files and records."""
    if cls.kind in SCENES and SCENES[cls.kind] is not cls:
        raise ValueError(f"scene kind {cls.kind!r} is already {SCENES[cls.kind].__name__}")
    SCENES[cls.kind] = cls
    return cls


def fraction(name: str, value: Any) -> float:
    """A relative error given as a fraction (0.005) or a percentage string ("0.5%")."""
    given = value
    if isinstance(value, str):
        text = value.strip()
        try:
            value = float(text[:-1]) / 100 if text.endswith("%") else float(text)
        except ValueError:
            raise InputError(f"{name}: expected a fraction such as 0.005 or a percentage such as "
                             f"'0.5%', got {given!r}") from None
    v = number(name, value)
    require(name, given, 0 < v < MAX_TARGET_ERROR,
            f"a relative error in (0, {MAX_TARGET_ERROR:g}) (e.g. 0.005 or '0.5%')")
    return v


def check_pressure(name: str, pressure: float, material: Material) -> None:
    """A confining pressure far below the grains' stiffness (rigid grains)."""
    limit = MAX_PRESSURE_OVER_MODULUS * material.youngs_modulus
    require(name, pressure, pressure <= limit,
            f"<= {limit:g} ({MAX_PRESSURE_OVER_MODULUS:g} E at material.youngs_modulus = "
            f"{material.youngs_modulus:g}: beyond it grains overlap like soft ones)")


@dataclass(frozen=True)
class Schedule:
    """What every scene has beyond its own fields: the timestep, steps and output intervals.

    A subclass is a frozen dataclass with ``kind``, ``length_field``, the fields ``seed``,
    ``dt_fraction``, ``material``, ``numerics`` and ``allow_unstable``, the interval fields of
    its outputs, and ``progress_per_step``; its ``__post_init__`` calls
    ``_check_run_settings``. The class attributes below are the optional capabilities of
    lmpgran.scenes.Scene, off unless a kind declares them as fields. A kind that runs to a
    precision declares ``target_error`` and the cap of its length field, ``max_<length_field>``
    (``max_strain``, ``max_time``; :attr:`max_length`), and calls ``_check_target``.

    Every kind inherits one field from here, keyword-only: ``extra_commands``, LAMMPS commands
    (strings) that the deck issues in a marked section after lmpgran's own (compute rdf and
    its fix ave/time, a dump, ...; lmpgran.scenes.extras says what is allowed). They are part
    of the scene's records and identity, and left out of its dict while empty, so that scenes
    without them keep their keys.
    """

    extra_commands: tuple[str, ...] = field(default=(), kw_only=True)

    kind: ClassVar[str]
    length_field: ClassVar[str]
    target_error = None
    max_strain = None
    max_time = None
    transient_strain = None
    analysis_grains = None
    lees_edwards = None
    #: Gravity per unit mass is ``gravity`` along ``gravity_direction`` (x, y).
    gravity = 0.0
    gravity_direction = (0, 0)

    @property
    def progress_per_step(self) -> float:
        raise NotImplementedError

    @property
    def progress_total(self) -> float:
        """The run's length, in its ``length_field``'s unit."""
        return getattr(self, self.length_field)

    def interval(self, output: str) -> float | None:
        """The length between two ``output`` rows or frames (None: the scene has no such output)."""
        return getattr(self, f"{output}_{self.length_field}", None)

    @property
    def gravity_vector(self) -> tuple[float, float]:
        """The body force per unit mass on the flowing grains, (g_x, g_y)."""
        dx, dy = self.gravity_direction
        return self.gravity * dx, self.gravity * dy

    @property
    def collision_time(self) -> float:
        """Binary collision time of the smallest pair at this material."""
        return self.material.smallest_collision_time

    @property
    def timestep(self) -> float:
        return self.dt_fraction * self.collision_time

    def steps_for(self, length: float) -> int:
        return max(1, round(length / self.progress_per_step))

    @property
    def steps(self) -> int:
        return self.steps_for(self.progress_total)

    @property
    def max_length_field(self) -> str:
        """The field that caps a run to a precision: ``max_<length_field>``."""
        return f"max_{self.length_field}"

    @property
    def max_length(self) -> float | None:
        """The most a run to a precision may run, in its ``length_field``'s unit (None: not one)."""
        return getattr(self, self.max_length_field, None)

    @property
    def max_steps(self) -> int:
        """The most steps a run to a precision may take (its ``steps`` otherwise)."""
        return self.steps if self.max_length is None else self.steps_for(self.max_length)

    def _every(self, output: str) -> int | None:
        length = self.interval(output)
        return None if length is None else self.steps_for(length)

    @property
    def thermo_every(self) -> int:
        # A multiple of 10 so that the in-interval average samples every 10 steps.
        return max(10, 10 * round(self._every("thermo") / 10))

    @property
    def dump_every(self) -> int | None:
        return self._every("dump")

    @property
    def contact_every(self) -> int | None:
        return self._every("contact")

    @property
    def analysis_every(self) -> int | None:
        """Steps between in-situ analyses: the same steps as a dump of the same length."""
        return self._every("analysis")

    @property
    def profile_every(self) -> int | None:
        # Whole thermo intervals, so profile blocks and thermo rows share their ends.
        steps = self._every("profile")
        return None if steps is None else self.thermo_every * max(1, round(steps / self.thermo_every))

    @property
    def output_every(self) -> int:
        """Steps between the ends of every averaged output (profile blocks, thermo rows):
        checkpoints fall on its multiples, so a resumed run continues without a gap."""
        return self.profile_every or self.thermo_every

    @property
    def checkpoint_every(self) -> int:
        unit = self.output_every
        return unit * max(1, round(self._every("checkpoint") / unit))

    def to_dict(self) -> dict:
        out = dataclasses.asdict(self)
        if not self.allow_unstable:
            del out["allow_unstable"]  # absent unless set, so ordinary scenes keep their hashes
        for name in _UNSET_OMITTED:
            if out.get(name, 0) is None:
                del out[name]
        if not self.extra_commands:
            del out["extra_commands"]  # likewise: absent while empty
        else:
            out["extra_commands"] = list(self.extra_commands)
        if self.numerics == RECORDED_NUMERICS:
            del out["numerics"]  # likewise: the first runs' deck settings keep every scene's hash
        out["kind"] = self.kind
        return out

    # Checks that every kind makes the same way (called from its __post_init__).
    def _check_numerics(self) -> None:
        if not isinstance(self.numerics, Numerics):
            raise InputError(f"numerics: expected lmpgran.Numerics, got {type(self.numerics).__name__}")

    def _check_run_settings(self) -> None:
        """The seed, timestep, material and extra commands."""
        checked = check_extra_commands(self.extra_commands)
        object.__setattr__(self, "extra_commands", tuple(extra.text for extra in checked))
        integer("seed", self.seed, 1)
        f = number("dt_fraction", self.dt_fraction)
        if self.allow_unstable is True:
            require("dt_fraction", self.dt_fraction, 0 < f <= UNSTABLE_DT_FRACTION,
                    f"in (0, {UNSTABLE_DT_FRACTION:g}] of the collision time")
        else:
            fmax = 1.0 / MIN_STEPS_PER_COLLISION
            require("dt_fraction", self.dt_fraction, 0 < f <= fmax,
                    f"in (0, {fmax:g}] of the collision time (larger steps are unstable)")
        if not isinstance(self.material, Material):
            raise InputError(f"material: expected a Material, got {type(self.material).__name__}")

    def _check_target(self, factor: float) -> None:
        """A run to a precision: ``target_error`` a relative error (a fraction or "0.5%"), and
        the cap ``max_<length_field>`` only with it, at least the length, by default ``factor``
        x the length (fixed now, so that extending the length keeps the cap)."""
        cap, field = self.max_length_field, self.length_field
        length = getattr(self, field)
        if self.target_error is None:
            if getattr(self, cap) is not None:
                raise InputError(f"{cap}: only with target_error (a run to a precision), got {getattr(self, cap)!r}")
            return
        object.__setattr__(self, "target_error", fraction("target_error", self.target_error))
        if getattr(self, cap) is None:
            object.__setattr__(self, cap, factor * length)
        given = getattr(self, cap)
        m = number(cap, given)
        require(cap, given, m >= length, f">= {field}={length:g}")
        object.__setattr__(self, cap, m)

    def _check_lengths(self) -> None:
        """The run's length, and a run to a precision's cap, within LAMMPS's step count."""
        self._check_step_limit(self.length_field, self.progress_total)
        if self.max_length is not None:
            self._check_step_limit(self.max_length_field, self.max_length)

    def _check_step_limit(self, length_name: str, length: float) -> None:
        steps = self.steps_for(length)
        if steps > LAMMPS_INT_MAX:
            raise InputError(f"{length_name}: {length:g} needs {steps} steps, above LAMMPS's 2^31")
        # Every output interval is a LAMMPS integer too (thermo_strain -> thermo_every, ...).
        intervals = {"thermo": self.thermo_every, "dump": self.dump_every, "profile": self.profile_every,
                     "contact": self.contact_every, "checkpoint": self.checkpoint_every}
        for output, every in intervals.items():
            if every is not None and every > LAMMPS_INT_MAX:
                raise InputError(f"{output}_{length_name}: {self.interval(output):g} is {every} steps, above "
                                 "LAMMPS's 2^31; give an interval shorter than the run")
