"""Per-grain velocity gradient from Voronoi neighbours (Kharel & Rognon, section 2.1).

For grain i with Voronoi neighbours j, branch vectors l = x_j − x_i and relative velocities
v = v_j − v_i:

    F^i = <l ⊗ l>^-1 · <l ⊗ v>,   written so that F[a, b] = ∂v_a/∂x_b,

so a simple shear v_x = γ̇·y gives F[x, y] = γ̇. The vorticity is the paper's
ω = ½(F_xy − F_yx), +γ̇/2 in that shear.
"""
from __future__ import annotations

import numpy as np
from MDAnalysis.analysis.results import ResultsGroup

from .neighbours import TriangulatedAnalysis, Triangulation


def velocity_gradient(triangulation: Triangulation) -> np.ndarray:
    """(n, 2, 2) gradient F of every grain of one triangulated frame.

    A grain whose neighbours are all collinear has no defined gradient: NaN. It is computed
    once per triangulation and shared by the analyses of that frame (do not modify it).
    """
    if "F" not in triangulation.shared:
        triangulation.shared["F"] = _velocity_gradient(triangulation)
    return triangulation.shared["F"]


def _velocity_gradient(triangulation: Triangulation) -> np.ndarray:
    n = triangulation.n
    l, v = triangulation.edge_vectors()
    # Both ends of an edge get the same l⊗l and l⊗v: (−l)⊗(−l) = l⊗l.
    ends = np.concatenate([triangulation.edges[:, 0], triangulation.owner[triangulation.edges[:, 1]]])

    def total(weights):
        return np.bincount(ends, weights=np.tile(weights, 2), minlength=n)

    mxx, mxy, myy = total(l[:, 0] ** 2), total(l[:, 0] * l[:, 1]), total(l[:, 1] ** 2)
    # N[b, a] = Σ l_b v_a
    nxx, nxy = total(l[:, 0] * v[:, 0]), total(l[:, 0] * v[:, 1])
    nyx, nyy = total(l[:, 1] * v[:, 0]), total(l[:, 1] * v[:, 1])
    with np.errstate(divide="ignore", invalid="ignore"):
        det = mxx * myy - mxy**2
        det = np.where(np.abs(det) > 1e-12 * (mxx * myy), det, np.nan)
        # X = M^-1 N has X[b, a] = ∂v_a/∂x_b; F is its transpose.
        F = np.empty((n, 2, 2))
        F[:, 0, 0] = (myy * nxx - mxy * nyx) / det
        F[:, 1, 0] = (myy * nxy - mxy * nyy) / det
        F[:, 0, 1] = (mxx * nyx - mxy * nxx) / det
        F[:, 1, 1] = (mxx * nyy - mxy * nxy) / det
    return F


def vorticity(F: np.ndarray) -> np.ndarray:
    """The paper's ω = ½(F_xy − F_yx) (positive for v_x = γ̇·y with γ̇ > 0)."""
    return 0.5 * (F[..., 0, 1] - F[..., 1, 0])


def mean_gradient(F: np.ndarray) -> np.ndarray:
    """F averaged over the grains of each frame (grains without a gradient left out)."""
    return np.nanmean(F, axis=-3)


def strain_rate(F: np.ndarray) -> np.ndarray:
    """Symmetric part ½(F + Fᵀ)."""
    return 0.5 * (F + np.swapaxes(F, -1, -2))


class VelocityGradient(TriangulatedAnalysis):
    """Per-grain velocity gradient F over a trajectory.

    Parameters
    ----------
    atomgroup : MDAnalysis.AtomGroup
        The grains (e.g. without wall grains).
    shear_rate : float, optional
        Lees-Edwards shear rate; defaults to the one :func:`lmpgran.load` found. Needed when
        the box is tilted.

    Results
    -------
    F : (n_frames, n_atoms, 2, 2)
        F[..., a, b] = ∂v_a/∂x_b, atoms in atomgroup order (id order for :func:`lmpgran.load`).
    vorticity : (n_frames, n_atoms)
        ½(F_xy − F_yx).
    strain_rate : (n_frames, n_atoms, 2, 2)
        ½(F + Fᵀ).
    mean_F : (n_frames, 2, 2)
        F averaged over the grains of each frame.
    ids : (n_atoms,)
        Atom ids.

    Runs with ``backend="multiprocessing"`` (or ``"dask"``) and ``n_workers``.
    """

    def _get_aggregator(self):
        return ResultsGroup(lookup={"F": ResultsGroup.ndarray_vstack})

    def _prepare(self):
        super()._prepare()
        self.results.F = np.empty((self.n_frames, self._ag.n_atoms, 2, 2))

    @staticmethod
    def frame_values(triangulation, frame) -> dict:
        return {"F": velocity_gradient(triangulation)}

    def _store(self, values):
        self.results.F[self._frame_index] = values["F"]

    def _conclude(self):
        self.results.update(gradient_results(self.results.F, self._ag.ids))


def gradient_results(F: np.ndarray, ids: np.ndarray) -> dict:
    """The results of :class:`VelocityGradient` derived from its per-grain F."""
    return {"F": F, "vorticity": vorticity(F), "strain_rate": strain_rate(F), "mean_F": mean_gradient(F),
            "ids": ids}
