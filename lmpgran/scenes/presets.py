"""The paper's Table 1 wall-flow runs as named presets, each with a scaled-down variant.

Names are ``<geometry>-<H/d>-<letter>``, the letters in Table 1's row order: ``psg-60-a`` is the
first plane-shear-with-gravity row (H = 60d, v_w sqrt(rho/P_w) = 0.316, rho g d/P_w = 0.0095).
The gravity number is read as rho g d / P_w (Table 1 prints it g sqrt(rho/P_w)/d; see
:class:`lmpgran.scenes.ShearWithGravity`).

Full presets run for ``FULL_TIME`` (a strain of 5 for layers sheared at 1e-3 after the
transient), with strip profiles in blocks of ``PROFILE_TIME``.

Scaled-down variants (``quick=True``, ``lmpgran run NAME --quick``) use H = ``QUICK_HEIGHT``
and a run of ``QUICK_TIME``. The scaling rule keeps the stresses and shear rates of the full run:

* rho g H / P_w is held, so sigma(y/H)/P_w and mu(y/H) are the full run's: the scaled gravity
  number is rho g d/P_w * H / H_quick;
* v_w d / H is held (PSG), so the wall-driven shear rate, and hence I, are the full run's: the
  scaled wall velocity is v_w * H_quick / H;
* E/P_w, the material and the timestep are unchanged.

What it cannot hold is H over the cooperativity length: thin layers are more nonlocal, so a
scaled run creeps (or stops) where the full one flows slowly. Use scaled runs for tests and
small machines, the full ones for the paper's profiles.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from ..errors import InputError
from . import Material, Poiseuille, ShearWithGravity

FULL_TIME = 5000.0
PROFILE_TIME = 50.0
CHECKPOINT_TIME = 250.0
QUICK_HEIGHT = 20.0
QUICK_TIME = 1000.0
QUICK_PROFILE_TIME = 20.0


@dataclass(frozen=True)
class Row:
    """One row of Table 1: geometry, H/d, 10^3 P_w/E, v_w sqrt(rho/P_w), rho g d / P_w."""

    geometry: str
    height: float
    pressure_over_modulus: float
    wall_velocity: float | None
    gravity_number: float


TABLE_1 = {
    "psg-60-a": Row("psg", 60, 0.4, 0.316, 0.0095),
    "psg-60-b": Row("psg", 60, 0.4, 0.791, 0.0126),
    "psg-30-a": Row("psg", 30, 0.4, 0.316, 0.019),
    "psg-30-b": Row("psg", 30, 0.4, 0.791, 0.019),
    "pf-80-a": Row("pf", 80, 1.0, None, 0.01),
    "pf-80-b": Row("pf", 80, 1.0, None, 0.0125),
    "pf-40-a": Row("pf", 40, 1.0, None, 0.036),
    "pf-40-b": Row("pf", 40, 1.0, None, 0.024),
}
PRESETS = tuple(TABLE_1)


def preset(name: str, *, quick: bool = False, **overrides) -> ShearWithGravity | Poiseuille:
    """The scene of a Table 1 preset (``quick``: its scaled-down variant).

    ``overrides`` replace scene fields (for example ``time`` or ``dump_time``) after scaling.
    """
    if name not in TABLE_1:
        raise InputError(f"preset: unknown preset {name!r}; valid: {', '.join(PRESETS)}")
    row = TABLE_1[name]
    fields = dict(
        height=float(row.height),
        gravity_number=row.gravity_number,
        time=FULL_TIME,
        profile_time=PROFILE_TIME,
        checkpoint_time=CHECKPOINT_TIME,
        # Table 1 gives 10^3 P_w/E; with P_w = 1 the modulus is E = 10^3 / that.
        material=Material(youngs_modulus=1e3 / row.pressure_over_modulus),
    )
    if row.geometry == "psg":
        fields["wall_velocity"] = row.wall_velocity
    if quick:
        ratio = QUICK_HEIGHT / row.height
        fields.update(height=QUICK_HEIGHT, gravity_number=row.gravity_number / ratio,
                      time=QUICK_TIME, profile_time=QUICK_PROFILE_TIME)
        if row.geometry == "psg":
            fields["wall_velocity"] = row.wall_velocity * ratio
    fields.update(overrides)
    cls = ShearWithGravity if row.geometry == "psg" else Poiseuille
    try:
        return cls(**fields)
    except TypeError as exc:  # an override that is not a field of the scene
        allowed = ", ".join(f.name for f in dataclasses.fields(cls))
        raise InputError(f"preset {name}: {exc}; allowed: {allowed}") from None


def table() -> list[dict]:
    """One row per preset (full and scaled-down) for listings."""
    rows = []
    for name, row in TABLE_1.items():
        full, quick = preset(name), preset(name, quick=True)
        rows.append({
            "name": name,
            "geometry": row.geometry.upper(),
            "H/d": row.height,
            "1e3 P_w/E": row.pressure_over_modulus,
            "v_w sqrt(rho/P_w)": row.wall_velocity,
            "rho g d/P_w": row.gravity_number,
            "grains": full.flow_grains,
            "steps": full.steps,
            "quick H/d": quick.height,
            "quick v_w": quick.wall_velocity,
            "quick rho g d/P_w": quick.gravity_number,
            "quick grains": quick.flow_grains,
            "quick steps": quick.steps,
        })
    return rows
