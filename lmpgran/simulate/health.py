"""A numerical health watch for running simulations.

Each check reads the live LAMMPS instance and raises :class:`SimulationError` naming the cause
in one line, so that a blow-up stops the run while its last good checkpoint is still on disk.
All checks are collective (every MPI rank computes the same answer from gathered data), so the
ranks stop together rather than deadlocking.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from ..errors import SimulationError

#: Largest overlap, in mean diameters, that a healthy dense flow shows (P/E ~ 1e-3 at the
#: paper's E = 1000 P; the worst contacts reach a few times that).
MAX_OVERLAP = 0.1
#: Largest kinetic energy per grain, over the scene's expected scale (its ``kinetic_scale``,
#: a grain at the confining velocity sqrt(P/rho) or the wall speed): measured at most ~1 (the
#: wall flows' start-up, plane shear at I = 0.3), while a blow-up grows without bound.
MAX_KINETIC_RATIO = 100.0


def box_matrix(lmp) -> tuple[np.ndarray, np.ndarray]:
    """The 2D cell matrix H (columns a, b) and origin of the current (possibly tilted) box."""
    lo, hi, xy, _yz, _xz, _periodic, _changed = lmp.extract_box()
    h = np.array([[hi[0] - lo[0], xy], [0.0, hi[1] - lo[1]]])
    return h, np.array(lo[:2])


def largest_overlap(positions: np.ndarray, radii: np.ndarray, h: np.ndarray, origin: np.ndarray,
                    periodic_y: bool = True) -> float:
    """Largest (r_i + r_j - |r_ij|) over all pairs, in a periodic tilted cell, or 0.

    Fractional coordinates map the tilted cell onto a rectangle, where cKDTree's periodic
    search works; a tilt up to half the box length stretches distances by at most ~1.3, so the
    search radius is widened by that factor and true distances are measured back in real space.
    """
    if len(positions) < 2:
        return 0.0
    frac = np.linalg.solve(h, (positions - origin).T).T
    frac[:, 0] %= 1.0
    if periodic_y:
        frac[:, 1] %= 1.0
    length, height = np.diag(h)
    rect = frac * [length, height]
    if periodic_y:
        boxsize = [length, height]
    else:  # walls: no wrap in y, so give y a period far larger than the layer
        rect[:, 1] -= rect[:, 1].min()
        boxsize = [length, 2 * rect[:, 1].max() + 10]
    rect = np.minimum(rect, np.nextafter(boxsize, 0))  # cKDTree wants data in [0, boxsize)
    stretch = 1.0 + abs(h[0, 1]) / height + 0.05
    tree = cKDTree(rect, boxsize=boxsize)
    pairs = tree.query_pairs(2 * radii.max() * stretch, output_type="ndarray")
    if len(pairs) == 0:
        return 0.0
    dfrac = frac[pairs[:, 1]] - frac[pairs[:, 0]]
    dfrac[:, 0] -= np.round(dfrac[:, 0])
    if periodic_y:
        dfrac[:, 1] -= np.round(dfrac[:, 1])
    distance = np.linalg.norm(dfrac @ h.T, axis=1)
    overlap = radii[pairs[:, 0]] + radii[pairs[:, 1]] - distance
    return float(max(overlap.max(), 0.0))


def check(lmp, *, natoms: int, youngs_modulus: float, dt_fraction: float, periodic_y: bool = True,
          kinetic_scale: float | None = None) -> dict:
    """Raise SimulationError if the run is unhealthy; else return what was measured.

    With ``kinetic_scale`` the deck must define ``ke_per_grain`` (current at this step).
    """
    now = lmp.get_natoms()
    if now != natoms:
        raise SimulationError(f"lost atoms: {natoms - now} of {natoms} left the box")
    x = np.ctypeslib.as_array(lmp.gather_atoms("x", 1, 3)).reshape(-1, 3)[:, :2]
    radius = np.ctypeslib.as_array(lmp.gather_atoms("radius", 1, 1))
    if not np.isfinite(x).all():
        raise SimulationError(
            f"NaN positions: timestep too large for E={youngs_modulus:g} (dt_fraction={dt_fraction:g}), "
            "or a grain centre exactly on a wall"
        )
    h, origin = box_matrix(lmp)
    overlap = largest_overlap(x, radius, h, origin, periodic_y=periodic_y)
    if overlap > MAX_OVERLAP:
        raise SimulationError(
            f"timestep too large for E={youngs_modulus:g}: overlap {overlap:.2f} d "
            f"(dt_fraction={dt_fraction:g}; healthy runs stay below {MAX_OVERLAP:g} d)"
        )
    measured = {"max_overlap": overlap}
    if kinetic_scale is not None:
        ke = lmp.extract_variable("ke_per_grain")
        if not math.isfinite(ke) or ke > MAX_KINETIC_RATIO * kinetic_scale:
            raise SimulationError(
                f"kinetic energy {ke:.3g} per grain is {ke / kinetic_scale:.3g}x its expected scale "
                f"{kinetic_scale:.3g}: the run is blowing up (timestep too large for "
                f"E={youngs_modulus:g}? dt_fraction={dt_fraction:g})"
            )
        measured["kinetic_energy"] = ke
    return measured
