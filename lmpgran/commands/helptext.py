"""Help lines of the scene flags: meaning, unit and default (the default read from the scene)."""
from __future__ import annotations

import dataclasses

from ..scenes import MAX_STRAIN_FACTOR, MAX_TIME_FACTOR, Material, PlaneShear
from ..simulate.precision import CORE_FRACTION

# Units: grain diameter d = 1, grain density rho = 1, pressure P = 1 (docs: Units).
_SCENE = {
    "grains": ("number of grains", ""),
    "inertial_number": ("inertial number I = gamma_dot d / sqrt(P/rho); or give --shear-rate", ""),
    "shear_rate": ("shear rate gamma_dot, instead of --I", "1/time"),
    "pressure": ("normal pressure Pyy held by the barostat", "P"),
    "strain": ("total shear strain of the run", "strain"),
    "transient_strain": ("start-up strain left out of the steady averages", "strain"),
    "thermo_strain": ("interval between thermo samples", "strain"),
    "dump_strain": ("interval between dumped snapshots", "strain"),
    "contact_strain": ("interval between contact-network dumps", "strain"),
    "analysis_strain": ("interval of in-situ analysis (gradient, clusters, profiles)", "strain"),
    "analysis_grains": ("keep per-grain F every K-th in-situ sample", "samples"),
    "checkpoint_strain": ("interval between checkpoints", "strain"),
    "seed": ("random seed of the packing and velocities; the same seed repeats a run exactly", ""),
    "dt_fraction": ("timestep as a fraction of the smallest pair's collision time t_c", "t_c"),
    "target_error": ("run until the relative standard error of mu (plane shear), or of I in every strip "
                     f"of a wall flow's flowing core (a preset: I >= {CORE_FRACTION:g} of its largest), is at most this, "
                     "e.g. 1%", ""),
    "max_strain": ("longest strain a --precision run of plane shear may reach", "strain"),
    "max_time": ("longest time a --precision run of a wall preset may reach", "d sqrt(rho/P)"),
}
_NONE = {
    "transient_strain": "detected on the mu series",
    "dump_strain": "no dump",
    "contact_strain": "none",
    "analysis_strain": "none",
    "analysis_grains": "none",
    "target_error": "a fixed length: --strain, or the preset's time",
    "max_strain": f"{MAX_STRAIN_FACTOR:g} x --strain",
    "max_time": f"{MAX_TIME_FACTOR:g} x the preset's time",
}
_MATERIAL = {
    "youngs_modulus": ("Young's modulus E of the grains", "P"),
    "restitution": ("normal restitution coefficient e", ""),
    "friction": ("sliding friction coefficient mu_g", ""),
    "polydispersity": ("diameters uniform in [1-p, 1+p]", "d"),
}


def _defaults(cls) -> dict:
    out = {}
    for f in dataclasses.fields(cls):
        if f.default is not dataclasses.MISSING:
            out[f.name] = f.default
    return out


def _line(text: str, unit: str, default) -> str:
    if default is None:
        shown = "none"
    elif isinstance(default, (int, float)):
        shown = f"{default:,}" if isinstance(default, int) else f"{default:g}"
    else:
        shown = str(default)
    unit = f" [{unit}]" if unit else ""
    return f"{text}{unit} (default: {shown})".replace("%", "%%")


def scene_help(field: str) -> str:
    """The help of the plane-shear (or run-to-a-precision) flag that sets ``field``."""
    text, unit = _SCENE[field]
    default = _defaults(PlaneShear).get(field)
    if field == "inertial_number":
        default = 0.1  # set when neither I nor the shear rate is given
    return _line(text, unit, _NONE.get(field, default) if default is None else default)


def material_help(field: str) -> str:
    text, unit = _MATERIAL[field]
    return _line(text, unit, _defaults(Material)[field])
