"""The contact network of each frame: coordination number, fabric, force distribution, stress.

The contacts are LAMMPS's own (``compute property/local patom1 patom2`` and ``compute
pair/local dist dx dy force p1 p2``, both with ``cutoff radius``, written by ``dump local``;
see templates/_contact_output.j2 and ``PlaneShear(contact_strain=...)``). :class:`ContactNetwork`
runs over a Universe from :func:`lmpgran.load` and matches each of its frames to the contact
frame of the same timestep.

Definitions (2D discs):

- A contact is a pair of overlapping grains, r_ij < r_i + r_j; z_i counts grain i's contacts.
- Coordination number Z = mean z_i over the grains (2 N_c / N when every grain is counted).
- Rattlers are grains with fewer than ``min_contacts`` = 2 contacts (with friction, two
  contacts can hold a grain), removed *iteratively*: removing a rattler takes one contact
  from each partner, which may make it a rattler in turn, until none is left. Z_nr is the
  mean contact count of the remaining grains among themselves. Grains outside the analysed
  group (wall grains) hold their contacts and are never removed.
- Fabric F_ab = <n_a n_b> over contacts, n = (x_i - x_j)/|x_i - x_j| (trace 1). Its
  anisotropy a = 2 (λ1 - λ2)/(λ1 + λ2) = 4 sqrt((F_xx - F_yy)²/4 + F_xy²)/(F_xx + F_yy) is the
  amplitude of the contact-normal density E(θ) = [1 + a cos 2(θ - θ_F)]/π on [0, π)
  (Rothenburg & Bathurst 1989), and θ_F = ½ atan2(2 F_xy, F_xx - F_yy), in (-90°, 90°], is
  the major principal direction (meaningless when a is near 0). A hexagonal and a square
  lattice both give a = 0.
- P(f/<f>): each frame's normal forces f divided by that frame's mean <f>, pooled over the
  frames into a histogram that integrates to 1.
- Contact stress σ_ab = (1/A) Σ_c d_a f_b with d = x_i - x_j and f the whole contact force on
  i (normal and tangential), A the box area: LAMMPS's virial pressure tensor (compressive
  positive, like the thermo's Pxx, Pyy, Pxy).
- Per strip (``width``): a grain belongs to the strip of its centre; a strip's Z, Z_nr, fabric
  and <f> are over its grains' contacts (a contact between two strips counts in both).
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pandas as pd
from MDAnalysis.analysis.base import AnalysisBase
from MDAnalysis.lib.mdamath import triclinic_vectors

from ..checks import integer
from ..errors import InputError
from ..rundir.dumps import CONTACT_COLUMNS, POSITIONS, LocalDump, read_local_dump
from ..stats import estimate, mean_over_time

#: What each column of the contact dump holds, in the deck's order (see lmpgran.simulate.decks); all
#: but ``dist`` (there for OVITO and for the overlaps) are read.
ROLES = ("id1", "id2", "dist", "dx", "dy", "fn", "ftx", "fty")
DEFAULT_COLUMNS = {role: name for role, name in zip(ROLES, CONTACT_COLUMNS) if role != "dist"}
#: Rattlers have fewer contacts than this (2D frictional discs).
RATTLER_CONTACTS = 2
#: Histogram of f/<f>: bins of 0.1 up to 6 <f>.
FORCE_BINS = np.linspace(0.0, 6.0, 61)
_PER_LABEL = ("Z", "Z_nr", "anisotropy", "direction", "mean_force")


class Network(NamedTuple):
    """Contact statistics of one frame, per label (strip), as arrays of the label count."""

    Z: np.ndarray
    Z_nr: np.ndarray
    rattler_fraction: np.ndarray
    fabric: np.ndarray  # (labels, 2, 2)
    anisotropy: np.ndarray
    direction: np.ndarray  # degrees
    mean_force: np.ndarray


def non_rattlers(first, second, n_grains, removable, min_contacts=RATTLER_CONTACTS):
    """Grains left once rattlers (fewer than ``min_contacts``) are removed iteratively.

    ``first``, ``second`` are the grain indices of each contact; only ``removable`` grains
    may be removed. Returns the kept mask and each grain's contacts among kept grains.
    """
    kept = np.ones(n_grains, dtype=bool)
    while True:
        live = kept[first] & kept[second]
        z = np.bincount(first[live], minlength=n_grains) + np.bincount(second[live], minlength=n_grains)
        drop = removable & kept & (z < min_contacts)
        if not drop.any():
            return kept, z
        kept &= ~drop


def fabric_anisotropy(fabric):
    """Anisotropy a = 2(λ1 - λ2)/(λ1 + λ2) and major direction θ_F (degrees) of 2x2 fabrics."""
    fabric = np.asarray(fabric, dtype=np.float64)
    fxx, fyy, fxy = fabric[..., 0, 0], fabric[..., 1, 1], fabric[..., 0, 1]
    with np.errstate(invalid="ignore", divide="ignore"):
        a = 4.0 * np.sqrt(0.25 * (fxx - fyy) ** 2 + fxy**2) / (fxx + fyy)
    direction = np.degrees(0.5 * np.arctan2(2.0 * fxy, fxx - fyy))
    return a, np.where(direction <= -90.0, direction + 180.0, direction)  # in (-90, 90]


def network(first, second, branch, force, labels, n_labels, min_contacts=RATTLER_CONTACTS) -> Network:
    """Z, Z_nr, fabric and <f> of one frame's contacts, per label.

    ``first``, ``second``: grain indices of each contact; ``branch``: (C, 2) x_i - x_j;
    ``force``: normal forces; ``labels``: each grain's label in [0, n_labels), or -1 for
    grains outside the analysed group (counted as partners, never as rattlers).
    """
    n = len(labels)
    member = labels >= 0
    kept, z_kept = non_rattlers(first, second, n, member, min_contacts)
    z = np.bincount(first, minlength=n) + np.bincount(second, minlength=n)

    def per_label(mask, weights=None):
        return np.bincount(labels[mask], weights=None if weights is None else weights[mask], minlength=n_labels)

    grains = per_label(member)
    kept_grains = per_label(member & kept)
    # Each end of a contact in the group is one incidence of its grain's label.
    ends = np.concatenate([first, second])
    end_label = labels[ends]
    inside = end_label >= 0
    unit = branch / np.linalg.norm(branch, axis=1)[:, None]
    nn = np.einsum("ca,cb->cab", unit, unit).reshape(-1, 4)
    nn, f = np.concatenate([nn, nn]), np.concatenate([force, force])
    count = np.bincount(end_label[inside], minlength=n_labels)
    fabric = np.stack([np.bincount(end_label[inside], weights=nn[inside, k], minlength=n_labels)
                       for k in range(4)], axis=1).reshape(n_labels, 2, 2)
    with np.errstate(invalid="ignore", divide="ignore"):
        fabric /= count[:, None, None]
        out = dict(
            Z=per_label(member, z.astype(float)) / grains,
            Z_nr=per_label(member & kept, z_kept.astype(float)) / kept_grains,
            rattler_fraction=1.0 - kept_grains / grains,
            mean_force=np.bincount(end_label[inside], weights=f[inside], minlength=n_labels) / count,
        )
    anisotropy, direction = fabric_anisotropy(fabric)
    return Network(fabric=fabric, anisotropy=anisotropy, direction=direction, **out)


def contact_stress(branch, normal_force, tangential_force, area):
    """σ_ab = (1/A) Σ_c d_a f_b, d = x_i - x_j, f = f_n d/|d| + f_t on i (compressive > 0)."""
    unit = branch / np.linalg.norm(branch, axis=1)[:, None]
    total = normal_force[:, None] * unit + tangential_force
    return np.einsum("ca,cb->ab", branch, total) / area


def force_pdf(ratios, bins=FORCE_BINS) -> pd.DataFrame:
    """Histogram of f/<f> normalised to integrate to 1 over all samples (values past the last
    edge count in the normalisation, not in a bin): columns f (bin centre), pdf, count."""
    ratios = np.asarray(ratios, dtype=np.float64)
    count, edges = np.histogram(ratios, bins=bins)
    width = np.diff(edges)
    return pd.DataFrame({"f": 0.5 * (edges[1:] + edges[:-1]), "pdf": count / (len(ratios) * width),
                         "count": count})


def _cell(ts):
    """Rows a, b, c of the frame's cell (lmpgran's reader keeps LAMMPS's exactly)."""
    return ts.data["box"] if "box" in ts.data else triclinic_vectors(ts.dimensions).astype(np.float64)


class ContactNetwork(AnalysisBase):
    """Coordination number, fabric, normal-force distribution and contact stress per frame.

    Parameters
    ----------
    atomgroup : MDAnalysis.AtomGroup
        The grains whose contacts are counted (leave wall grains out: they stay partners).
    contacts : str, Path or LocalDump
        The contact dump (``contacts.lammpstrj`` of a run with ``contact_strain``).
    width : float, optional
        Strip width in d for profiles across y (strips slice the first frame's height equally).
    min_contacts : int
        Rattlers have fewer contacts (2 for frictional discs).
    columns : dict, optional
        Column names of the dump by role (``id1 id2 dx dy fn ftx fty``) when it was not
        written by an lmpgran deck.

    Results
    -------
    per_frame : pandas.DataFrame, one row per frame with contacts: step, contacts, Z, Z_nr,
        rattler_fraction, anisotropy, direction (degrees), mean_force.
    fabric, stress : (frames, 2, 2) arrays.
    Z, Z_nr, rattler_fraction, anisotropy, direction, mean_force : lmpgran.stats.Estimate over
        the frames (time-correlated error bars).
    force_pdf : pandas.DataFrame f, pdf, count of P(f/<f>) pooled over the frames.
    force_outside : the fraction of f/<f> outside the histogram's [0, 6): the far tail, and
        tensile contacts (f < 0: the normal dashpot pulls while two grains separate).
    per_strip, profile : with ``width``: (frames, strips) arrays, and their time means with
        errors (columns y and, per quantity q, q and q_err).
    missing_steps : steps of the trajectory with no contact frame (left out).
    """

    def __init__(self, atomgroup, contacts, width=None, min_contacts=RATTLER_CONTACTS, columns=None,
                 **kwargs):
        super().__init__(atomgroup.universe.trajectory, **kwargs)
        self._ag = atomgroup
        self._contacts = contacts if isinstance(contacts, LocalDump) else read_local_dump(contacts)
        self._columns = {**DEFAULT_COLUMNS, **(columns or {})}
        absent = [name for name in self._columns.values() if name not in self._contacts.columns]
        if absent:
            raise InputError(f"contacts: {self._contacts.path} has no column(s) {', '.join(absent)} "
                             f"(found: {' '.join(self._contacts.columns)}); pass columns={{role: name}}")
        self.min_contacts = integer("min_contacts", min_contacts)
        self.strips = None
        if width is not None:
            if not np.isfinite(width) or width <= 0:
                raise InputError(f"width: strips must be > 0 d wide, got {width!r}")
            height = _cell(atomgroup.universe.trajectory.ts)[1][1]
            self.strips = max(1, int(round(height / width)))
        ids = atomgroup.universe.atoms.ids
        self._order = np.argsort(ids, kind="stable")
        self._ids = ids[self._order]

    def _prepare(self):
        self._rows, self._fabric, self._stress, self._ratios = [], [], [], []
        self._strip_rows, self._heights = [], []
        self.results.missing_steps = []

    def _grain_index(self, ids):
        ids = ids.astype(np.int64)
        at = np.minimum(np.searchsorted(self._ids, ids), len(self._ids) - 1)
        if not (self._ids[at] == ids).all():
            absent = ids[self._ids[at] != ids][0]
            raise InputError(f"contacts: grain id {absent} of the contact dump is not in the trajectory")
        return self._order[at]

    def _single_frame(self):
        ts = self._ts
        step = int(ts.data.get("step", ts.frame))
        table = self._contacts.at_step(step)
        if table is None:
            self.results.missing_steps.append(step)
            return
        c = {role: table[name] for role, name in self._columns.items()}
        first, second = self._grain_index(c["id1"]), self._grain_index(c["id2"])
        branch = np.column_stack([c["dx"], c["dy"]])
        n = self._ag.universe.atoms.n_atoms
        labels = np.full(n, -1, dtype=np.int64)
        labels[self._ag.ix] = 0
        whole = network(first, second, branch, c["fn"], labels, 1, self.min_contacts)
        self._rows.append({"step": step, "contacts": len(first), **{k: float(getattr(whole, k)[0])
                           for k in ("Z", "Z_nr", "rattler_fraction", "anisotropy", "direction", "mean_force")}})
        self._fabric.append(whole.fabric[0])
        box = _cell(ts)
        area = box[0][0] * box[1][1]
        self._stress.append(contact_stress(branch, c["fn"], np.column_stack([c["ftx"], c["fty"]]), area))
        touches = (labels[first] >= 0) | (labels[second] >= 0)
        self._ratios.append(c["fn"][touches] / whole.mean_force[0])
        if self.strips:
            y = ts.data.get(POSITIONS, ts.positions)[self._ag.ix, 1]
            height = float(box[1][1])
            labels[self._ag.ix] = np.clip(np.floor(np.mod(y, height) / height * self.strips), 0,
                                          self.strips - 1).astype(np.int64)
            self._strip_rows.append(network(first, second, branch, c["fn"], labels, self.strips,
                                            self.min_contacts))
            self._heights.append(height)

    def _conclude(self):
        if not self._rows:
            raise InputError(f"contacts: no frame of the trajectory has a contact frame of the same step "
                             f"(contact dump steps {self._contacts.steps[0]}..{self._contacts.steps[-1]})")
        table = pd.DataFrame(self._rows)
        self.results.per_frame = table
        self.results.fabric = np.array(self._fabric)
        self.results.stress = np.array(self._stress)
        for name in ("Z", "Z_nr", "rattler_fraction", "anisotropy", "direction", "mean_force"):
            self.results[name] = estimate(table[name].to_numpy(), name=name, warn=False)
        ratios = np.concatenate(self._ratios)
        self.results.force_pdf = force_pdf(ratios)
        self.results.force_outside = float(np.mean((ratios < FORCE_BINS[0]) | (ratios >= FORCE_BINS[-1])))
        if self.strips:
            per_strip = {q: np.array([getattr(s, q) for s in self._strip_rows]) for q in _PER_LABEL}
            self.results.per_strip = per_strip
            height = float(np.mean(self._heights))
            profile = {"y": (np.arange(self.strips) + 0.5) * height / self.strips}
            for q, values in per_strip.items():
                mean, error, _ = mean_over_time(values)
                profile[q], profile[f"{q}_err"] = mean, error
            self.results.profile = pd.DataFrame(profile)
