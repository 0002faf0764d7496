"""Kinematically jammed triplets and their clusters (Kharel & Rognon, section 2.2).

Triplets are Delaunay triangles. A triplet k is jammed when its largest pair relative speed
|Δv^k|max is below ⟨|Δv|⟩, the mean over every neighbour pair of the frame. Jammed triplets
that share a side join into one cluster; a cluster of n distinct grains has the length
ℓ_m = d·√n, d the mean grain diameter.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
from MDAnalysis.analysis.results import ResultsGroup
from scipy import integrate, optimize, sparse, stats
from scipy.sparse.csgraph import connected_components

from ..errors import InputError
from ..io import POSITIONS
from ..stats import Estimate, ratio_estimate
from .neighbours import TriangulatedAnalysis, Triangulation

MIN_CLUSTER_GRAINS = 3  # one triplet


class FrameClusters(NamedTuple):
    sizes: np.ndarray  # grains per cluster
    triangles: np.ndarray  # (T, 3) grain indices of every triplet
    dv_max: np.ndarray  # |Δv|max of every triplet
    jammed: np.ndarray  # bool mask over triplets
    labels: np.ndarray  # cluster of every triplet, -1 if not jammed
    mean_relative_speed: float  # ⟨|Δv|⟩ over neighbour pairs


def jammed_clusters(triangulation: Triangulation) -> FrameClusters:
    """Jammed triplets and cluster sizes of one triangulated frame."""
    tri = triangulation
    t = tri.triangles
    v = tri.velocities[t]
    pair_speeds = np.linalg.norm(v - np.roll(v, -1, axis=1), axis=2)
    dv_max = pair_speeds.max(axis=1)
    _, dv = tri.edge_vectors()
    mean_speed = float(np.linalg.norm(dv, axis=1).mean())
    jammed = dv_max < mean_speed

    jammed_t = t[jammed]
    m = len(jammed_t)
    labels = np.full(len(t), -1, dtype=np.int32)
    if m == 0:
        sizes = np.zeros(0, dtype=np.int64)
    else:
        # A side shared by two jammed triplets links them.
        keys = tri.triangle_edge_keys(jammed_t).ravel()
        which = np.repeat(np.arange(m), 3)
        order = np.argsort(keys, kind="stable")
        keys, which = keys[order], which[order]
        shared = keys[1:] == keys[:-1]
        links = sparse.coo_matrix(
            (np.ones(shared.sum()), (which[:-1][shared], which[1:][shared])), shape=(m, m)
        )
        n_clusters, label = connected_components(links, directed=False)
        # n counts distinct grains: a grain in several triplets of a cluster counts once.
        member = np.unique(np.repeat(label, 3) * tri.n + tri.owner[jammed_t].ravel())
        sizes = np.bincount(member // tri.n, minlength=n_clusters)
        labels[jammed] = label
    return FrameClusters(sizes, tri.owner[t].astype(np.int32), dv_max, jammed, labels, mean_speed)


class JammedClusters(TriangulatedAnalysis):
    """Jammed triplets and clusters over a trajectory.

    Parameters
    ----------
    atomgroup : MDAnalysis.AtomGroup
        The grains.
    shear_rate : float, optional
        Lees-Edwards shear rate; defaults to the one :func:`lmpgran.load` found.

    Results
    -------
    sizes, lengths : list of arrays, one per frame
        Grains n and length ℓ_m = d·√n of every cluster.
    jammed_fraction : (n_frames,)
        Fraction of triplets that are jammed.
    mean_relative_speed : (n_frames,)
        ⟨|Δv|⟩, the jamming threshold.
    triangles, dv_max, jammed, labels : list of arrays, one per frame
        Triplets as atomgroup indices, their |Δv|max, the jammed mask and the cluster of each
        triplet (-1 when not jammed), for plotting.
    diameter : float
        Mean grain diameter d (mean of 2·radius).

    Runs with ``backend="multiprocessing"`` (or ``"dask"``) and ``n_workers``.
    """

    def __init__(self, atomgroup, shear_rate=None, **kwargs):
        super().__init__(atomgroup, shear_rate, **kwargs)
        self.diameter = mean_diameter(atomgroup)

    def _get_aggregator(self):
        per_frame = {key: ResultsGroup.flatten_sequence for key in ("sizes", "triangles", "dv_max", "jammed", "labels")}
        per_frame.update(jammed_fraction=ResultsGroup.ndarray_hstack, mean_relative_speed=ResultsGroup.ndarray_hstack)
        return ResultsGroup(lookup=per_frame)

    def _prepare(self):
        super()._prepare()
        for key in ("sizes", "triangles", "dv_max", "jammed", "labels"):
            self.results[key] = []
        self.results.jammed_fraction = np.empty(self.n_frames)
        self.results.mean_relative_speed = np.empty(self.n_frames)

    def _single_frame(self):
        found = jammed_clusters(self._triangulation())
        self.results.sizes.append(found.sizes)
        self.results.triangles.append(found.triangles)
        self.results.dv_max.append(found.dv_max.astype(np.float32))
        self.results.jammed.append(found.jammed)
        self.results.labels.append(found.labels)
        self.results.jammed_fraction[self._frame_index] = found.jammed.mean()
        self.results.mean_relative_speed[self._frame_index] = found.mean_relative_speed

    def _conclude(self):
        self.results.diameter = self.diameter
        self.results.lengths = [self.diameter * np.sqrt(s) for s in self.results.sizes]


def mean_diameter(atomgroup) -> float:
    """d: the mean of 2·radius, from the dump's radius column or the topology's radii."""
    ts = atomgroup.universe.trajectory.ts
    if POSITIONS in ts.data:
        radius = ts.data["radius"][atomgroup.ix]
    elif hasattr(atomgroup, "radii"):
        radius = atomgroup.radii
    else:
        raise InputError("atomgroup: no grain radii (dump the radius column, or set u.add_TopologyAttr('radii'))")
    return float(2.0 * np.mean(radius))


# --------------------------------------------------------------------------------------------
# Statistics over many frames and runs


def _pooled(lengths) -> np.ndarray:
    if isinstance(lengths, np.ndarray):
        return lengths.ravel()
    return np.concatenate([np.ravel(x) for x in lengths]) if len(lengths) else np.zeros(0)


def mean_length(lengths, per: str = "cluster") -> float:
    """⟨ℓ⟩ over every cluster of every frame (a list of per-frame arrays, or one array).

    ``per="cluster"`` averages over clusters; ``per="grain"`` weights each cluster by its n
    grains (n ∝ ℓ²), the length of the cluster a jammed grain belongs to. Small clusters
    dominate the first; the second follows the large ones.
    """
    pooled = _pooled(lengths)
    if pooled.size == 0:
        raise InputError("lengths: no clusters to average")
    if per == "cluster":
        return float(pooled.mean())
    if per == "grain":
        return float((pooled**3).sum() / (pooled**2).sum())
    raise InputError(f"per: {per!r} not allowed; choose 'cluster' or 'grain'")


def mean_length_estimate(lengths, per: str = "cluster") -> Estimate:
    """:func:`mean_length` of a per-frame list of cluster lengths, with its correlated error
    (frames are equally spaced snapshots; :func:`lmpgran.stats.ratio_estimate` of the per-frame
    sums behind the pooled mean)."""
    if per not in ("cluster", "grain"):
        raise InputError(f"per: {per!r} not allowed; choose 'cluster' or 'grain'")
    frames = [np.ravel(x) for x in lengths]
    if not sum(x.size for x in frames):
        raise InputError("lengths: no clusters to average")
    power = 0 if per == "cluster" else 2  # weight of a cluster: 1, or its n ∝ ℓ²
    numerator = [float((x ** (power + 1)).sum()) for x in frames]
    denominator = [float((x ** power).sum()) for x in frames]
    return ratio_estimate(numerator, denominator, name=f"<l> per {per}")


def size_pdf(lengths, bins: int = 20, diameter: float = 1.0):
    """PDF of cluster lengths ℓ pooled over frames, on log-spaced bins.

    Sizes are whole numbers of grains, so bin edges sit at ℓ = d·√(n + ½): each bin holds
    whole sizes and small bins do not alternate between empty and full. Returns the bin
    centres (geometric) and the probability density in ℓ; empty bins are NaN.
    """
    pooled = _pooled(lengths)
    if pooled.size == 0:
        raise InputError("lengths: no clusters for a PDF")
    n = np.rint((pooled / diameter) ** 2)
    n_edges = np.unique(np.floor(np.geomspace(n.min() - 0.5, n.max() + 0.5, bins + 1)) + 0.5)
    n_edges = np.union1d(n_edges, [n.min() - 0.5, n.max() + 0.5])
    edges = diameter * np.sqrt(n_edges)
    pdf, edges = np.histogram(diameter * np.sqrt(n), bins=edges, density=True)
    return np.sqrt(edges[1:] * edges[:-1]), np.where(pdf > 0, pdf, np.nan)


class SizeFit(NamedTuple):
    beta: float
    beta_err: float
    cutoff: float  # ℓc
    cutoff_err: float


def fit_size_distribution(lengths, diameter: float = 1.0) -> SizeFit:
    """Maximum-likelihood fit of P(ℓ) ∝ ℓ^−β · exp(−ℓ/ℓc) to cluster lengths.

    Sizes are integers n ≥ 3 with ℓ = d·√n, so the fit is on the discrete law
    P(n) ∝ ℓ^−β · exp(−ℓ/ℓc) · dℓ/dn ∝ ℓ^−(β+1) · exp(−ℓ/ℓc). Errors are from the inverse
    Hessian of the log-likelihood.
    """
    n = np.rint((_pooled(lengths) / diameter) ** 2).astype(np.int64)
    if n.size < 10:
        raise InputError(f"lengths: need at least 10 clusters for a fit, got {n.size}")
    counts = np.bincount(n)
    support = np.arange(MIN_CLUSTER_GRAINS, max(2 * n.max(), 1000) + 1)
    ell_support = diameter * np.sqrt(support)
    observed = np.flatnonzero(counts)
    ell_obs, weight = diameter * np.sqrt(observed), counts[observed]

    def log_f(ell, beta, cutoff):
        return -(beta + 1) * np.log(ell) - ell / cutoff

    def nll(params):
        beta, log_cutoff = params
        cutoff = np.exp(log_cutoff)
        head = np.exp(log_f(ell_support, beta, cutoff))
        # Tail beyond the explicit sum, as an integral over n (dn = 2ℓ dℓ / d²).
        tail, _ = integrate.quad(
            lambda ell: np.exp(log_f(ell, beta, cutoff)) * 2 * ell / diameter**2,
            ell_support[-1] + 0.5 * diameter / np.sqrt(support[-1]), np.inf,
        )
        return -(weight * log_f(ell_obs, beta, cutoff)).sum() + n.size * np.log(head.sum() + tail)

    start = np.array([1.0, np.log(max(np.mean(ell_obs), diameter))])
    best = optimize.minimize(nll, start, method="Nelder-Mead", options={"xatol": 1e-6, "fatol": 1e-8, "maxiter": 4000})
    hessian = _hessian(nll, best.x)
    cov = np.linalg.pinv(hessian)
    beta, cutoff = best.x[0], np.exp(best.x[1])
    return SizeFit(float(beta), float(np.sqrt(cov[0, 0])), float(cutoff), float(cutoff * np.sqrt(cov[1, 1])))


def _hessian(f, x, step=1e-4):
    x = np.asarray(x, dtype=float)
    h = np.empty((len(x), len(x)))
    for i in range(len(x)):
        for j in range(len(x)):
            ei, ej = np.eye(len(x))[i] * step, np.eye(len(x))[j] * step
            h[i, j] = (f(x + ei + ej) - f(x + ei - ej) - f(x - ei + ej) + f(x - ei - ej)) / (4 * step**2)
    return h


class LengthScaling(NamedTuple):
    alpha: float
    alpha_err: float
    k: float
    k_err: float


def fit_length_scaling(inertial_numbers, mean_lengths, diameter: float = 1.0) -> LengthScaling:
    """Fit ⟨ℓ⟩ = k·d / I^α across runs (least squares in log-log); α and k with standard errors."""
    I = np.asarray(inertial_numbers, dtype=float)
    ell = np.asarray(mean_lengths, dtype=float)
    if I.shape != ell.shape or I.size < 2:
        raise InputError("inertial_numbers: need one mean length per inertial number, at least 2 runs")
    if (I <= 0).any() or (ell <= 0).any():
        raise InputError("inertial_numbers: I and ⟨ℓ⟩ must be > 0 for a log-log fit")
    fit = stats.linregress(np.log(I), np.log(ell / diameter))
    k = float(np.exp(fit.intercept))
    if I.size == 2:
        return LengthScaling(float(-fit.slope), float("nan"), k, float("nan"))
    return LengthScaling(float(-fit.slope), float(fit.stderr), k, float(k * fit.intercept_stderr))
