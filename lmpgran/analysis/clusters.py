"""Kinematically jammed triplets and their clusters (Kharel & Rognon, section 2.2).

Triplets are Delaunay triangles. A triplet k is jammed when its largest pair relative speed
|Δv^k|max is below ⟨|Δv|⟩, the mean over every neighbour pair of the frame. Jammed triplets
that share a side join into one cluster; a cluster of n distinct grains has the length
ℓ_m = d·√n, d the mean grain diameter.

Statistics: the mean cluster length is grain-weighted by default (the length of the cluster a
jammed grain belongs to, :func:`mean_length`), with the plain per-cluster mean beside it; its
error bar comes from the per-snapshot sums through :mod:`lmpgran.stats`
(:func:`mean_length_estimate`); the size PDF is fitted as a power law with an exponential
cutoff by maximum likelihood (:func:`fit_size_distribution`); ℓ ∝ I^−α is fitted across runs
(:func:`fit_length_scaling`), for ⟨ℓ⟩ or for the cutoff ℓc.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pandas as pd
from MDAnalysis.analysis.results import ResultsGroup
from scipy import integrate, optimize, sparse
from scipy.sparse.csgraph import connected_components

from ..errors import InputError
from ..rundir.dumps import POSITIONS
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


def jammed_clusters(triangulation: Triangulation, threshold=None) -> FrameClusters:
    """Jammed triplets and cluster sizes of one triangulated frame.

    ``threshold``: the speed below which a triplet's |Δv|max is jammed, one per triplet (for a
    local ⟨|Δv|⟩ in a wall flow, :mod:`.cluster_strips`); by default the paper's ⟨|Δv|⟩ of the
    whole frame."""
    tri = triangulation
    t = tri.triangles
    v = tri.velocities[t]
    pair_speeds = np.linalg.norm(v - np.roll(v, -1, axis=1), axis=2)
    dv_max = pair_speeds.max(axis=1)
    _, dv = tri.edge_vectors()
    mean_speed = float(np.linalg.norm(dv, axis=1).mean())
    jammed = dv_max < (mean_speed if threshold is None else threshold)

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

    @staticmethod
    def frame_values(triangulation, frame) -> FrameClusters:
        return jammed_clusters(triangulation)

    def _store(self, found: FrameClusters):
        self.results.sizes.append(found.sizes)
        self.results.triangles.append(found.triangles)
        self.results.dv_max.append(found.dv_max.astype(np.float32))
        self.results.jammed.append(found.jammed)
        self.results.labels.append(found.labels)
        self.results.jammed_fraction[self._frame_index] = found.jammed.mean()
        self.results.mean_relative_speed[self._frame_index] = found.mean_relative_speed

    def _conclude(self):
        self.results.update(cluster_results(self.results.sizes, self.diameter))


def cluster_results(sizes, diameter: float) -> dict:
    """The results of :class:`JammedClusters` derived from the per-frame cluster sizes: the
    lengths, and their :func:`cluster_table` (``table``)."""
    lengths = [diameter * np.sqrt(s) for s in sizes]
    return {"sizes": sizes, "diameter": diameter, "lengths": lengths, "table": cluster_table(lengths)}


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


#: The power of ℓ that weighs each cluster in a mean: one per cluster, n ∝ ℓ² per grain.
WEIGHT_POWER = {"cluster": 0, "grain": 2}


def _weight_power(per: str) -> int:
    if per not in WEIGHT_POWER:
        raise InputError(f"per: {per!r} not allowed; choose 'grain' or 'cluster'")
    return WEIGHT_POWER[per]


def mean_length(lengths, per: str = "grain") -> float:
    """⟨ℓ⟩ over every cluster of every frame (a list of per-frame arrays, or one array).

    ``per="grain"`` (the default) weights each cluster by its n grains (n ∝ ℓ²): the length
    of the cluster a jammed grain belongs to, Σℓ³/Σℓ². It follows the large clusters and
    scales as d/√I. ``per="cluster"`` is the plain mean over clusters, Σℓ/N; the smallest
    clusters (single triplets) dominate it, which pins it near the minimum size.
    """
    p = _weight_power(per)
    pooled = _pooled(lengths)
    if pooled.size == 0:
        raise InputError("lengths: no clusters to average")
    return float((pooled ** (p + 1)).sum() / (pooled ** p).sum())


def mean_length_estimate(lengths, per: str = "grain", *, warn: bool = True) -> Estimate:
    """⟨ℓ⟩ of a run with its error bar; ``lengths`` is one array per snapshot, in time order.

    ⟨ℓ⟩ = Σ_t a_t / Σ_t b_t with a_t = Σ ℓ^(p+1) and b_t = Σ ℓ^p over the clusters of snapshot
    t (p = 2 per grain, 0 per cluster). Snapshots are correlated in time, so the error is that
    of a ratio of means, :func:`lmpgran.stats.ratio_estimate` of the per-snapshot sums.
    """
    p = _weight_power(per)
    frames = [np.ravel(x) for x in lengths]
    if not sum(x.size for x in frames):
        raise InputError("lengths: no clusters to average")
    numerator = [float((x ** (p + 1)).sum()) for x in frames]
    denominator = [float((x ** p).sum()) for x in frames]
    return ratio_estimate(numerator, denominator, warn=warn, name=f"<l> per {per}")


class ClusterTable(NamedTuple):
    """The cluster statistics of a run, reduced once for every caller (CLI, studies, in-situ
    analysis, report): ``frames`` has one row per snapshot (``n_clusters``, ``mean_length``
    over clusters and ``mean_length_per_grain``, nan without clusters), ``ell_grain`` and
    ``ell_cluster`` are ⟨ℓ⟩ over the run with their snapshot-correlated error bars."""

    frames: pd.DataFrame
    ell_grain: Estimate
    ell_cluster: Estimate

    def estimate(self, per: str = "grain") -> Estimate:
        _weight_power(per)
        return self.ell_grain if per == "grain" else self.ell_cluster


def cluster_table(lengths) -> ClusterTable:
    """:class:`ClusterTable` of per-snapshot cluster lengths (one array per snapshot, in time
    order). Without any cluster the run's ⟨ℓ⟩ are nan, not an error."""
    frames = [np.ravel(x).astype(float) for x in lengths]

    def per_frame(x, p):
        return float((x ** (p + 1)).sum() / (x ** p).sum()) if x.size else np.nan

    table = pd.DataFrame({"n_clusters": [x.size for x in frames],
                          "mean_length": [per_frame(x, WEIGHT_POWER["cluster"]) for x in frames],
                          "mean_length_per_grain": [per_frame(x, WEIGHT_POWER["grain"]) for x in frames]})
    if not sum(x.size for x in frames):
        return ClusterTable(table, Estimate(np.nan, np.nan), Estimate(np.nan, np.nan))
    return ClusterTable(table, mean_length_estimate(frames, "grain", warn=False),
                        mean_length_estimate(frames, "cluster", warn=False))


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
    clusters: int = 0  # how many clusters (n >= min_grains) the fit used


def fit_size_distribution(lengths, diameter: float = 1.0,
                          min_grains: int = MIN_CLUSTER_GRAINS) -> SizeFit:
    """Maximum-likelihood fit of P(ℓ) ∝ ℓ^−β · exp(−ℓ/ℓc) to cluster lengths.

    Sizes are integers n ≥ ``min_grains`` with ℓ = d·√n (smaller clusters are left out), so the
    fit is on the discrete law P(n) ∝ ℓ^−β · exp(−ℓ/ℓc) · dℓ/dn ∝ ℓ^−(β+1) · exp(−ℓ/ℓc),
    normalised over n ≥ ``min_grains``. Errors are from the inverse Hessian of the
    log-likelihood, which treats clusters as independent; clusters of consecutive snapshots
    that share grains make them a lower bound. When the data do not bound ℓc (ℓc beyond
    100 ℓmax, or a flat likelihood: a pure power law) ``cutoff_err`` is inf and ``beta_err``
    is the error at that ℓc.
    """
    if int(min_grains) != min_grains or min_grains < MIN_CLUSTER_GRAINS:
        raise InputError(f"min_grains must be an integer >= {MIN_CLUSTER_GRAINS}, got {min_grains}")
    n = np.rint((_pooled(lengths) / diameter) ** 2).astype(np.int64)
    n = n[n >= min_grains]
    if n.size < 10:
        raise InputError(f"lengths: need at least 10 clusters of >= {min_grains} grains for a fit, "
                         f"got {n.size}")
    counts = np.bincount(n)
    support = np.arange(int(min_grains), max(2 * n.max(), 1000) + 1)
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
    beta, cutoff = best.x[0], np.exp(best.x[1])
    # A cutoff far beyond the largest cluster leaves the likelihood flat in ln ℓc: the data do
    # not bound it, and its error is infinite (a pseudo-inverse would report 0).
    flat = cutoff > 100 * ell_obs.max() or np.linalg.eigvalsh(hessian).min() <= 1e-9 * np.abs(hessian).max()
    if flat:
        beta_err = 1.0 / np.sqrt(hessian[0, 0]) if hessian[0, 0] > 0 else np.inf
        return SizeFit(float(beta), float(beta_err), float(cutoff), float("inf"), int(n.size))
    cov = np.linalg.inv(hessian)
    return SizeFit(float(beta), float(np.sqrt(cov[0, 0])), float(cutoff),
                   float(cutoff * np.sqrt(cov[1, 1])), int(n.size))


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
    chi2_dof: float = float("nan")  # with errors given; nan otherwise
    dof: int = 0  # points - 2: a fit with none has no error bar that measures anything


def fit_length_scaling(inertial_numbers, mean_lengths, diameter: float = 1.0,
                       errors=None) -> LengthScaling:
    """Fit ℓ = k·d / I^α across runs, a straight line in log-log; α and k with standard errors.

    ``mean_lengths`` may be ⟨ℓ⟩ (either mean) or the cutoffs ℓc of the size PDFs. With
    ``errors`` (their standard errors) the fit is weighted by σ_lnℓ = error/ℓ, with χ²/dof
    reported; when χ²/dof exceeds 1 the points scatter more than their error bars allow (a
    curved ℓ(I), or error bars too small), and the errors are inflated by √(χ²/dof). Without
    them the errors come from the scatter of the points (ordinary least squares). With 2 points
    (``dof`` = 0) there is no error bar: nan.
    """
    I = np.asarray(inertial_numbers, dtype=float)
    ell = np.asarray(mean_lengths, dtype=float)
    if I.shape != ell.shape or I.size < 2:
        raise InputError("inertial_numbers: need one mean length per inertial number, at least 2 runs")
    if (I <= 0).any() or (ell <= 0).any():
        raise InputError("inertial_numbers: I and ⟨ℓ⟩ must be > 0 for a log-log fit")
    x, y = np.log(I), np.log(ell / diameter)
    X = np.column_stack([np.ones_like(x), -x])  # ln ℓ/d = ln k − α ln I
    if errors is None:
        w = np.ones_like(x)
    else:
        sigma = np.broadcast_to(np.asarray(errors, dtype=float), I.shape) / ell
        if not np.all(np.isfinite(sigma) & (sigma > 0)):
            raise InputError("errors must be finite and > 0")
        w = 1.0 / sigma**2
    normal = X.T @ (w[:, None] * X)
    coef = np.linalg.solve(normal, X.T @ (w * y))
    chi2 = float(np.sum(w * (y - X @ coef) ** 2))
    dof = I.size - 2
    reduced = chi2 / dof if dof > 0 else float("nan")
    if dof == 0:
        scale = float("nan")
    elif errors is None:
        scale = reduced
    else:
        scale = max(1.0, reduced)
    cov = np.linalg.inv(normal) * scale
    k = float(np.exp(coef[0]))
    return LengthScaling(float(coef[1]), float(np.sqrt(cov[1, 1])), k, float(k * np.sqrt(cov[0, 0])),
                         reduced if errors is not None else float("nan"), dof)


def local_slopes(inertial_numbers, mean_lengths, errors) -> list[tuple[float, float, float, float]]:
    """α between each pair of neighbouring inertial numbers, −Δln ℓ/Δln I, with its error from
    the two points' errors: (I_low, I_high, α, error) per interval, so that a curved ℓ(I) shows."""
    order = np.argsort(inertial_numbers)
    I, ell, err = (np.asarray(v, dtype=float)[order] for v in (inertial_numbers, mean_lengths, errors))
    out = []
    for a, b in zip(range(len(I) - 1), range(1, len(I))):
        span = np.log(I[b] / I[a])
        alpha = -np.log(ell[b] / ell[a]) / span
        out.append((float(I[a]), float(I[b]), float(alpha), float(np.hypot(err[a] / ell[a], err[b] / ell[b]) / span)))
    return out
