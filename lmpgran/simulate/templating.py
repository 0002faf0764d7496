"""The Jinja2 environment over ``templates/``, the values it lets into a deck, and the packing deck.

Every value reaches a deck through the ``lmp`` filter (finite numbers only) or as a checked
file name, so nothing a user types can add a command to a deck.
"""
from __future__ import annotations

import math
import numbers
import re
from importlib import resources
from pathlib import Path

import jinja2

from ..errors import InputError
from ..provenance import __version__
from ..rundir import CONTACT_DUMP
from ..rundir.dumps import CONTACT_COLUMNS
from ..scenes import PlaneShear

#: Neighbour skin of the packing preparation and of hand-built test decks, in d (a run's is its
#: scene's numerics.skin): fixed, so that a packing does not depend on the settings of the run
#: that uses it.
SKIN = 0.3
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


def _template_source(name: str) -> str:
    # A kind defined outside lmpgran names its template by absolute path (names come from code,
    # never from a scene file); its includes (_contacts.j2, ...) are lmpgran's.
    if Path(name).is_absolute():
        return Path(name).read_text()
    return resources.files("lmpgran.templates").joinpath(name).read_text()


def _environment() -> jinja2.Environment:
    env = jinja2.Environment(
        loader=jinja2.FunctionLoader(_template_source),
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
        autoescape=False,
    )
    env.filters["lmp"] = lmp_number
    return env


_ENV = _environment()


def render(template: str, **context) -> str:
    """One template of ``templates/`` with ``context`` (and lmpgran's version)."""
    return _ENV.get_template(template).render(version=__version__, **context)


def contact_context(every: int | None) -> dict:
    """What the contact network dump (``_contact_output.j2``) needs."""
    return dict(contact_every=every, contact_dump=CONTACT_DUMP, contact_columns=CONTACT_COLUMNS)


def render_packing_deck(scene: PlaneShear, *, initial: str, chunk: int) -> str:
    """The compression deck of the packing preparation (runs are issued by the caller)."""
    return render(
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
