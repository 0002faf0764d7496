"""Small hand-built LAMMPS decks for the tests: a periodic 2D box for discs, the contact law of
every deck (the step of a restart file is lmpgran.simulate.checkpoints.checkpoint_step)."""
from lmpgran.simulate.templating import SKIN, render


def disc_box(xlo: float, xhi: float, ylo: float, yhi: float) -> str:
    """A bi-periodic 2D box for discs (atom_style sphere, one atom type), as the decks use."""
    return f"""
units lj
dimension 2
atom_style sphere
boundary p p p
newton off
region box block {float(xlo)!r} {float(xhi)!r} {float(ylo)!r} {float(yhi)!r} -0.5 0.5
create_box 1 box
"""


def contact_commands(material, timestep: float) -> str:
    """The contact law and disc integration of every deck (its includes), for hand-built decks."""
    context = dict(m=material, skin=SKIN, timestep=timestep, fresh=True)
    return render("_contacts.j2", **context) + "\n" + render("_discs.j2", **context)
