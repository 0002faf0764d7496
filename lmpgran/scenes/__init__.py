"""Scenes: what to simulate, as validated dataclasses in dimensionless units.

Three scenes, registered in SCENES by their ``kind``: ``plane-shear`` (:class:`PlaneShear`,
Lees-Edwards), ``psg`` (:class:`ShearWithGravity`) and ``pf`` (:class:`Poiseuille`), the last
two between rough walls with the groups of the paper's Table 1 (see ``lmpgran.scenes.presets``).
Each is a frozen dataclass on the shared run schedule (``lmpgran.scenes.schedule``), with its
grain ``material`` and deck ``numerics`` (``lmpgran.scenes.material``), and the extra LAMMPS
commands a researcher adds to its deck, ``extra_commands`` (``lmpgran.scenes.extras``).

Units: mean grain diameter d = 1, grain density rho = 1, reference pressure P = 1, so times are
in d*sqrt(rho/P) and stresses (force per length, in 2D) in P. The inertial number is
I = gamma_dot * d / sqrt(P / rho).

Scenes are inert data: validation and the run schedule (steps, intervals) only. What a scene
kind needs to run (its deck, start, thermo columns, steady report) is its SceneKind, in
lmpgran.simulate.kinds. Numbers are stored as floats, so PlaneShear(pressure=1) and
PlaneShear(pressure=1.0) are one scene with one identity (lmpgran.identity).
"""
from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path
from typing import Protocol

from ..errors import InputError
from ..geometry import PROFILE_BIN, PROFILE_SUBSTRIPS
from .extras import ExtraCommand, check_extra_commands
from .material import BAROSTAT_PHI, CONTACT_LAWS, RECORDED_NUMERICS, Material, Numerics
from .plane_shear import MAX_STRAIN_FACTOR, MIN_GRAINS, PlaneShear
from .schedule import (LAMMPS_INT_MAX, MAX_TARGET_ERROR, MIN_STEPS_PER_COLLISION, PRIVATE_FIELDS, SCENES,
                       UNSTABLE_DT_FRACTION, Schedule, register_scene)
from .wall_flows import MAX_TIME_FACTOR, MAX_WALL_STEP, Poiseuille, ShearWithGravity, WallFlow

__all__ = ["BAROSTAT_PHI", "CONTACT_LAWS", "ExtraCommand", "LAMMPS_INT_MAX", "RECORDED_NUMERICS", "MAX_STRAIN_FACTOR", "MAX_TARGET_ERROR", "MAX_TIME_FACTOR", "MAX_WALL_STEP", "MIN_GRAINS",
           "MIN_STEPS_PER_COLLISION", "PRIVATE_FIELDS", "PROFILE_BIN", "PROFILE_SUBSTRIPS", "SCENES",
           "UNSTABLE_DT_FRACTION", "Material", "Numerics", "PlaneShear", "Poiseuille", "Scene", "Schedule",
           "ShearWithGravity", "WallFlow", "check_extra_commands", "load_scene", "read_toml", "register_scene", "scene_from_dict"]


class Scene(Protocol):
    """What the rest of lmpgran may ask of any scene (every kind has all of it).

    The optional capabilities are None (or zero) on a kind that lacks them: ``target_error``,
    ``max_strain`` or ``max_time`` (a run to a precision; ``max_length`` is the one of the
    scene's ``length_field``), ``transient_strain`` (a given transient),
    ``analysis_every`` (in-situ analysis), ``contact_every`` (contact dumps), ``lees_edwards``
    (a sheared periodic box) and ``gravity_vector`` (a body force, (0, 0) without gravity).
    """

    kind: str
    length_field: str
    seed: int
    dt_fraction: float
    material: Material
    numerics: Numerics
    extra_commands: tuple[str, ...]
    allow_unstable: bool
    target_error: float | None
    max_strain: float | None
    max_time: float | None
    max_length_field: str
    max_length: float | None
    transient_strain: float | None
    lees_edwards: dict | None
    gravity_vector: tuple[float, float]
    collision_time: float
    timestep: float
    steps: int
    max_steps: int
    thermo_every: int
    dump_every: int | None
    profile_every: int | None
    contact_every: int | None
    analysis_every: int | None
    output_every: int
    checkpoint_every: int
    kinetic_scale: float
    progress_total: float
    progress_per_step: float

    def steps_for(self, length: float) -> int: ...

    def interval(self, output: str) -> float | None: ...

    def to_dict(self) -> dict: ...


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
    """Read a scene from a TOML file (an empty one is an error, not the default scene)."""
    data = read_toml(path, "scene file")
    if not data:
        raise InputError(f"scene file: {path} sets no parameters; give at least kind = "
                         f"one of {', '.join(SCENES)}")
    return scene_from_dict(data, where=str(path))
