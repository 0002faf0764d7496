"""Scene -> LAMMPS deck text, rendered from the Jinja2 templates in ``templates/``.

Every value reaches a deck through the ``lmp`` filter (finite numbers only) or as a checked
file name, so nothing a user types can add a command to a deck.
"""
from __future__ import annotations

import math
import numbers
import re
from dataclasses import dataclass
from importlib import resources

import jinja2

from ..provenance import __version__
from ..errors import InputError
from ..geometry import PROFILE_BIN, PROFILE_SUBSTRIPS, WALL_GRAIN_DIAMETER
from ..rundir import CHECKPOINTS, CONTACT_DUMP, DECK_NAME, PACKING_DATA
from ..rundir.dumps import CONTACT_COLUMNS
from ..scenes import Material, PlaneShear, Poiseuille, Scene, ShearWithGravity
from ..scenes.walls import wall_layout

#: Neighbour skin of the packing preparation and of hand-built test decks, in d (a run's is its
#: scene's numerics.skin): fixed, so that a packing does not depend on the settings of the run
#: that uses it.
SKIN = 0.3
#: Steps between the samples of a wall scene's strip profiles (a divisor of every profile
#: block, which is whole thermo intervals, themselves multiples of 10 steps).
PROFILE_SAMPLE_EVERY = 5
#: Pressure control of the isotropic compression that prepares a packing.
COMPRESS_GAIN = 1.0
COMPRESS_MAX_RATE = 0.01
#: Viscous drag (per unit velocity) while preparing a packing: decay time ~ m/drag ~ 8.
SETTLE_DRAG = 0.1
#: Timestep of the preparation, in collision times: fixed, so a packing does not depend on the
#: timestep of the run that uses it.
PACKING_DT_FRACTION = 0.02

_SAFE_NAME = re.compile(r"^[A-Za-z0-9._/-]+$")


def lmp_number(value) -> str:
    """Format a finite number for a deck; anything else is refused."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
        raise InputError(f"deck value: expected a finite number, got {value!r}")
    if isinstance(value, numbers.Integral):
        return str(int(value))
    return f"{float(value):.12g}"


def safe_file_name(name: str, what: str = "file name") -> str:
    """A path fragment that can stand in a deck: letters, digits, '._/-', no spaces or newlines."""
    if not isinstance(name, str) or not _SAFE_NAME.match(name) or ".." in name.split("/"):
        raise InputError(f"{what}: {name!r} may only hold letters, digits and '._/-'")
    return name


def _environment() -> jinja2.Environment:
    env = jinja2.Environment(
        loader=jinja2.FunctionLoader(_template_source),
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
        autoescape=False,
    )
    env.filters["lmp"] = lmp_number
    return env


def _template_source(name: str) -> str:
    return resources.files("lmpgran.templates").joinpath(name).read_text()


_ENV = _environment()


@dataclass(frozen=True)
class Deck:
    """A rendered deck: ``text`` is standalone (ends with ``run``); ``setup`` stops before it."""

    text: str
    setup: str
    steps: int


def _render(template: str, **context) -> str:
    return _ENV.get_template(template).render(version=__version__, **context)


def contact_commands(material: Material, timestep: float) -> str:
    """The contact law and disc integration of every deck, for small hand-built test decks."""
    context = dict(m=material, skin=SKIN, timestep=timestep, fresh=True)
    return _render("_contacts.j2", **context) + "\n" + _render("_discs.j2", **context)


def contact_dump_commands(every: int, *, fresh: bool = True) -> str:
    """The contact network dump of the plane-shear deck, for small hand-built test decks."""
    return _render("_contact_output.j2", fresh=fresh, **_contact_context(every))


def _contact_context(every: int | None) -> dict:
    return dict(contact_every=every, contact_dump=CONTACT_DUMP, contact_columns=CONTACT_COLUMNS)


def _plane_shear_context(scene: PlaneShear) -> dict:
    return dict(
        rate=scene.shear_rate_value,
        dump_every=scene.dump_every,
        profile_every=scene.profile_every,
        strips=scene.strips,
        **_contact_context(scene.contact_every),
    )


def _wall_context(scene: ShearWithGravity | Poiseuille) -> dict:
    layout = wall_layout(scene)
    return dict(
        layout=layout,
        # The top wall's total push -P_w * L_x, and its mass as one rigid body.
        push=-scene.wall_pressure * scene.width,
        wall_grain_mass=scene.material.disc_mass(WALL_GRAIN_DIAMETER),
        top_wall_mass=layout.top_grains * scene.material.disc_mass(WALL_GRAIN_DIAMETER),
        # Gravity per unit mass (x, y): along +x in PF, along -y in PSG.
        gravity_x=scene.gravity if isinstance(scene, Poiseuille) else 0.0,
        gravity_y=0.0 if isinstance(scene, Poiseuille) else -scene.gravity,
        profile_every=scene.profile_every,
        dump_every=scene.dump_every,
        strip=PROFILE_BIN,
        fine_bin=PROFILE_BIN / PROFILE_SUBSTRIPS,
        profile_sample=PROFILE_SAMPLE_EVERY,
    )


#: Each scene's template and the context it needs beyond what every deck has.
_DECKS = {
    PlaneShear: ("plane_shear.lmp.j2", _plane_shear_context),
    ShearWithGravity: ("shear_gravity.lmp.j2", _wall_context),
    Poiseuille: ("poiseuille.lmp.j2", _wall_context),
}


def render_deck(scene: Scene, *, packing: str = PACKING_DATA, restart: str | None = None) -> Deck:
    """Render the standalone LAMMPS deck of a scene.

    ``packing`` is the data file to start from; with ``restart`` the deck continues from a
    checkpoint instead (fresh-start commands such as the velocity ramp are left out).
    """
    if type(scene) not in _DECKS:
        raise InputError(f"scene: expected one of {', '.join(c.__name__ for c in _DECKS)}, "
                         f"got {type(scene).__name__}")
    template, scene_context = _DECKS[type(scene)]
    context = dict(
        scene=scene,
        m=scene.material,
        timestep=scene.timestep,
        steps=scene.steps,
        thermo_every=scene.thermo_every,
        checkpoint_every=scene.checkpoint_every,
        skin=scene.numerics.skin,
        numerics=scene.numerics,
        fresh=restart is None,
        checkpoint_files=CHECKPOINTS[::-1] if restart == CHECKPOINTS[0] else CHECKPOINTS,
        packing=safe_file_name(packing, "packing"),
        restart=None if restart is None else safe_file_name(restart, "restart"),
        deck_name=DECK_NAME,
        **scene_context(scene),
    )
    return Deck(
        text=_render(template, run_section=True, **context),
        setup=_render(template, run_section=False, **context),
        steps=scene.steps,
    )


def render_packing_deck(scene: PlaneShear, *, initial: str, chunk: int) -> str:
    """The compression deck of the packing preparation (runs are issued by the caller)."""
    return _render(
        "packing.lmp.j2",
        grains=scene.grains,
        pressure=scene.pressure,
        m=scene.material,
        timestep=PACKING_DT_FRACTION * scene.collision_time,
        skin=SKIN,
        gain=COMPRESS_GAIN,
        max_rate=COMPRESS_MAX_RATE,
        drag=SETTLE_DRAG,
        fresh=True,
        initial=safe_file_name(initial, "initial"),
        chunk=int(chunk),
    )
