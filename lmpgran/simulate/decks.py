"""Scene -> LAMMPS deck text: the scene kind's template with its context and what every deck has.

The template and its context come from the scene's kind (lmpgran.simulate.kinds); the Jinja2
environment, the ``lmp`` filter and the packing deck from lmpgran.simulate.templating.
"""
from __future__ import annotations

from dataclasses import dataclass

from ..errors import InputError
from ..rundir import CHECKPOINTS, DECK_NAME, PACKING_DATA
from ..rundir.dumps import CONTACT_COLUMNS  # noqa: F401  (the dump's columns, next to its commands)
from ..scenes import Scene
from .extensions import SECTION_MARK, check_against_deck, deck_lines, extras_of
from .kinds import scene_kind
from .templating import contact_context, lmp_number, render, render_packing_deck, safe_file_name  # noqa: F401


@dataclass(frozen=True)
class Deck:
    """A rendered deck: ``text`` is standalone (ends with ``run``); ``setup`` stops before it."""

    text: str
    setup: str
    steps: int


def contact_dump_commands(every: int, *, fresh: bool = True) -> str:
    """The contact network dump of the plane-shear deck, for small hand-built test decks."""
    return render("_contact_output.j2", fresh=fresh, **contact_context(every))


def render_deck(scene: Scene, *, packing: str = PACKING_DATA, restart: str | None = None) -> Deck:
    """Render the standalone LAMMPS deck of a scene.

    ``packing`` is the data file to start from; with ``restart`` the deck continues from a
    checkpoint instead (fresh-start commands such as the velocity ramp are left out).

    The scene's ``extra_commands`` go in their own section after lmpgran's commands, once
    checked against the deck (no ID or file of lmpgran's: an InputError naming the command);
    a resumed deck appends to their files (lmpgran.simulate.extensions).
    """
    extras = extras_of(scene)
    if not extras:
        return _render(scene, packing=packing, restart=restart, extra_commands=[])
    # The IDs of lmpgran's own deck, fresh and resumed (a resume defines shear_resumed, ...).
    plain = [_render(scene, packing=packing, restart=r, extra_commands=[]).setup
             for r in (None, restart or CHECKPOINTS[0])]
    check_against_deck(extras, plain)
    deck = _render(scene, packing=packing, restart=restart,
                   extra_commands=deck_lines(extras, fresh=restart is None))
    if SECTION_MARK not in deck.setup:
        raise InputError(f"extra_commands: the deck template of the scene kind {scene.kind!r} has no section "
                         "for them (include _extra_commands.j2 before its run section)")
    return deck


def _render(scene: Scene, *, packing: str, restart: str | None, extra_commands: list[str]) -> Deck:
    kind = scene_kind(scene)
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
        extra_commands=extra_commands,
        **kind.deck_context(scene),
    )
    return Deck(
        text=render(kind.template, run_section=True, **context),
        setup=render(kind.template, run_section=False, **context),
        steps=scene.steps,
    )
