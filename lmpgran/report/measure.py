"""The measurements behind the report, from finished runs: per plane-shear run μ, φ, I and the
cluster statistics; α with its finite-size rule; each wall run against the three models; the
length scales ⟨ξ⟩ and ⟨ℓ⟩ with error bars and their force-balance null model."""
from __future__ import annotations

import math
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pandas as pd

from .. import fmt
from ..analysis import StripProfiles
from ..analysis.cluster_strips import REFERENCES, ClusterLengthProfile
from ..analysis.clusters import JammedClusters, LengthScaling, cluster_table, fit_length_scaling, local_slopes
from ..analysis.contacts import ContactNetwork
from ..analysis.profiles import read_profiles
from ..continuum import LocalRheology, compare
from ..continuum.compare import measured
from ..continuum.models import cluster, mean_xi
from ..rundir import RunDir, read_scene
from ..rundir.dumps import load, steady_from_time
from ..rundir.measured import kept_measurement
from ..simulate.kinds import scene_kind
from ..simulate.results import steady_frames
from ..stats import inverse_variance_mean
from .plans import PAPER
from .verdicts import judge

#: Relative tolerance on I for two runs to count as the same state point.
SAME_I = 0.05
#: Draws of the parametric bootstrap of ⟨ξ⟩ and ⟨ℓ⟩ over the strips' μ error bars.
LENGTH_DRAWS = 40
#: A wall run flows when at least this fraction of its flowing strips has I resolved at 2σ.
FLOWING_FRACTION = 0.5
#: Width in d of the strips of the cluster length inside a wall flow: clusters are several d
#: across, and each strip must hold enough jammed grains per snapshot.
CLUSTER_STRIP_WIDTH = 2.0


#: The versions of the measurements kept beside each run (lmpgran.rundir.measured): raise one
#: when what it computes changes, and every kept copy is measured again from its dump.
JAMMED_CLUSTERS, CONTACT_NETWORK, WALL_CLUSTER_LENGTHS, STRIP_KINEMATICS = 1, 1, 1, 1


def jammed_cluster_lengths(directory: Path) -> list[np.ndarray]:
    """The jammed-cluster lengths of each steady snapshot of a plane-shear run, kept beside it."""
    run_dir = RunDir(directory)

    def compute(_where):
        universe = load(run_dir.dump)
        lengths = JammedClusters(universe.atoms).run(frames=steady_frames(universe, run_dir.record())).results.lengths
        frame = np.concatenate([np.full(len(x), i) for i, x in enumerate(lengths)]) if lengths else np.zeros(0, int)
        pooled = np.concatenate([np.ravel(x) for x in lengths]) if lengths else np.zeros(0)
        return {"lengths": pd.DataFrame({"frame": frame.astype(int), "length": pooled.astype(float)}),
                "snapshots": len(lengths)}

    kept = kept_measurement(directory, "jammed_clusters", JAMMED_CLUSTERS, compute, needs=(run_dir.dump,))
    table = kept["lengths"]
    by_frame = table.groupby("frame")["length"]
    return [by_frame.get_group(i).to_numpy() if i in by_frame.groups else np.zeros(0)
            for i in range(int(kept["snapshots"]))]


def plane_shear_clusters(job_dirs: list[Path]) -> pd.DataFrame:
    """Per plane-shear run: I, mu, phi (with errors), whether it is steady, and the jammed-cluster
    lengths with both ⟨ℓ⟩ (lmpgran.analysis.clusters.cluster_table)."""
    rows = []
    for directory in job_dirs:
        record = RunDir(directory).record()
        lengths = jammed_cluster_lengths(directory)
        table = cluster_table(lengths)
        row = {"dir": directory, "grains": record["scene"]["grains"], "snapshots": len(lengths),
               "lengths": lengths, "steady": record.get("transient", {}).get("steady", True)}
        for per in ("cluster", "grain"):
            ell = table.estimate(per)
            row[f"ell_{per}"], row[f"ell_{per}_err"] = ell.mean, ell.error
        for name in ("I", "mu", "phi"):
            row[name] = record["steady"][name]["mean"]
            row[f"{name}_err"] = record["steady"][name]["error"]
        rows.append(row)
    return pd.DataFrame(rows).sort_values("I").reset_index(drop=True)


# ---- α: the finite-size rule ------------------------------------------------------------------

def state_points(runs: pd.DataFrame) -> list[list[pd.Series]]:
    """The runs grouped by state point (I within SAME_I of the group's first), each group's runs
    by size, smallest first."""
    groups = []
    for _, run in runs.sort_values("I").iterrows():
        if groups and abs(run["I"] / groups[-1][0]["I"] - 1) <= SAME_I:
            groups[-1].append(run)
        else:
            groups.append([run])
    return [sorted(group, key=lambda r: r["grains"]) for group in groups]


def box_exponent(ell_small: float, err_small: float, grains_small: int, ell_large: float, err_large: float,
                 grains_large: int) -> tuple[float, float]:
    """β = d ln⟨ℓ⟩_w / d ln L between two box sizes (L ∝ √grains at one φ), with its error bar
    (first order in the two relative errors). A length the box sets grows as L (β = 1); one it
    does not set stays (β = 0). Its error bar says how strongly two sizes that agree rule the
    box out: the shorter the lever ln(L2/L1), the weaker."""
    lever = 0.5 * math.log(grains_large / grains_small)
    beta = math.log(ell_large / ell_small) / lever
    return beta, math.hypot(err_small / ell_small, err_large / ell_large) / lever


def finite_size_points(runs: pd.DataFrame) -> pd.DataFrame:
    """⟨ℓ⟩_w per inertial number at the largest size run, and whether it may enter α.

    A point is used only if ⟨ℓ⟩_w agrees (at 2σ, :func:`~.verdicts.judge`) at the two largest
    sizes run at that I: a cluster the box cuts short makes ⟨ℓ⟩_w grow with the box. Otherwise
    it is a lower bound of the unbounded system's ⟨ℓ⟩_w; a point run at one size only is not
    checked, and not used.
    """
    rows = []
    for by_size in state_points(runs):
        large = by_size[-1]
        row = {"I": large["I"], "grains": int(large["grains"]), "ell": large["ell_grain"],
               "ell_err": large["ell_grain_err"]}
        smaller = [r for r in by_size if r["grains"] < large["grains"]]
        if not smaller:
            row.update(compared="", use=False, status="not checked: one size run")
        else:
            other = smaller[-1]
            diff = large["ell_grain"] - other["ell_grain"]
            err = math.hypot(large["ell_grain_err"], other["ell_grain_err"])
            verdict = judge(diff, err, 0.0)
            beta, beta_err = box_exponent(other["ell_grain"], other["ell_grain_err"], other["grains"],
                                          large["ell_grain"], large["ell_grain_err"], large["grains"])
            row.update(compared=f"{int(other['grains'])} grains: {other['ell_grain']:.3g}",
                       box_exponent=fmt.estimate(beta, beta_err), use=verdict == "agree",
                       status="used" if verdict == "agree" else
                       f"lower bound: moves with box size ({verdict} at 2σ)")
        rows.append(row)
    return pd.DataFrame(rows)


class AlphaFit(NamedTuple):
    """α from the points that pass the finite-size rule, and the local slopes at each box size."""

    fit: LengthScaling | None
    points: pd.DataFrame
    slopes: list  # (grains, I from, I to, local α, its error)


class ClusterPrefactor(NamedTuple):
    """k in ⟨ℓ⟩_w = k d/√I, the cluster model's law with α held at 1/2, from plane shear."""

    k: float
    error: float  # inflated by √(χ²/dof) when above 1
    reduced_chi2: float
    points: int

    def text(self) -> str:
        return (f"k = {fmt.estimate(self.k, self.error)} from {self.points} plane-shear points"
                + (f" (χ²/dof = {fmt.number(self.reduced_chi2, 2)}, ± inflated)" if self.reduced_chi2 > 1 else ""))


def plane_shear_prefactor(points: pd.DataFrame) -> ClusterPrefactor | None:
    """k of the cluster model measured on plane shear: the weighted mean of ln(⟨ℓ⟩_w √I / d) over
    the points that pass the finite-size rule (:func:`finite_size_points`), its error inflated
    by √(χ²/dof) when the points scatter more than their error bars (a law that is not I^−1/2);
    None with fewer than two such points."""
    used = points[points["use"]] if len(points) else points
    if len(used) < 2:
        return None
    ell = used["ell"].to_numpy(float)
    found = inverse_variance_mean(np.log(ell * np.sqrt(used["I"].to_numpy(float))),
                                  used["ell_err"].to_numpy(float) / ell, scale_by_scatter=True)
    k = math.exp(found.mean)
    return ClusterPrefactor(k, k * found.error, found.reduced_chi2, found.points)


def alpha_from_points(points: pd.DataFrame, runs: pd.DataFrame | None = None) -> AlphaFit:
    """The weighted power-law fit ⟨ℓ⟩_w = k d/I^α over the used points (its ± inflated by
    √(χ²/dof) when above 1), and the local slope per interval of I between the ``runs`` of one
    box size (a slope across two sizes would mix the box's cut with the physics)."""
    used = points[points["use"]]
    fit = (fit_length_scaling(used["I"], used["ell"], errors=used["ell_err"]) if len(used) >= 2 else None)
    slopes = []
    if runs is not None:
        for grains, same in runs.groupby("grains", sort=True):
            if len(same) >= 2:
                slopes += [(int(grains), *s) for s in local_slopes(same["I"], same["ell_grain"], same["ell_grain_err"])]
    return AlphaFit(fit, points, slopes)


def cutoff_scaling(sweep: pd.DataFrame, size_fits: list) -> LengthScaling | None:
    """α from the cutoffs ℓc ∝ I^−α of the runs whose cutoff is resolved (error bar below ℓc),
    weighted by their error bars, at the largest size run at each I; None with fewer than two
    such runs (two give dof = 0)."""
    largest = {str(group[-1]["dir"]) for group in state_points(sweep)}
    cutoffs = [(row["I"], f.cutoff, f.cutoff_err) for (_, row), f in zip(sweep.iterrows(), size_fits)
               if f and f.cutoff_err < f.cutoff and str(row["dir"]) in largest]
    if len(cutoffs) < 2:
        return None
    I, ell, err = map(np.array, zip(*cutoffs))
    return fit_length_scaling(I, ell, errors=err)


# ---- wall runs ------------------------------------------------------------------------------

def flows(profile: pd.DataFrame) -> bool:
    """Whether a wall run flows: at least :data:`FLOWING_FRACTION` of its flowing strips have I
    resolved at 2σ (the others creep below their own error bar)."""
    I, err = profile["I"].to_numpy(float), profile["I_err"].to_numpy(float) if "I_err" in profile else None
    if err is None:
        return bool(np.any(I > 0))
    return bool(np.mean(I > 2 * err) >= FLOWING_FRACTION)


def wall_comparisons(job_dirs: list[tuple[str, Path]], fitted_law=None):
    """Each wall run's measured profile against the three models (Figs. 6-8), scored under the
    paper's law and, when given, the material's fitted law; and the runs left out, with why."""
    out, left_out = [], {}
    for label, directory in job_dirs:
        profile = read_profiles(directory)
        if profile is None:
            left_out[label] = "no strip profiles"
            continue
        flowing = profile[profile["flow"]].reset_index(drop=True)
        laws = {"paper": LocalRheology(PAPER["mu0"], PAPER["b"])}
        if fitted_law is not None:
            laws["fitted"] = fitted_law
        out.append((label, compare(flowing, laws=laws)))
    return out, left_out


class LengthScales(NamedTuple):
    """⟨ξ⟩ and ⟨ℓ⟩ of one wall run (the paper's definitions on its measured μ(y)), with error
    bars, and what the same definitions give on its force-balance profile (the null model)."""

    xi: float
    xi_err: float
    ell: float
    ell_err: float
    ratio: float
    ratio_err: float
    null_xi: float
    null_ell: float

    @property
    def null_ratio(self) -> float:
        return self.null_xi / self.null_ell


def _lengths(y, mu, P, law, A: float) -> tuple[float, float]:
    return mean_xi(y, mu, law.mu0, A, 1.0), cluster(y, mu, P, law=law).mean_length


def force_balance_mu(y, profile: pd.DataFrame) -> np.ndarray:
    """μ(y) as the momentum balance makes it: the shear stress and the pressure are linear in y
    in a steady layer (gravity and wall forces only), so each is replaced by its weighted
    straight line through the measured strips, and μ = τ/P."""
    def line(column):
        values = profile[column].to_numpy(float)
        err = profile[f"{column}_err"].to_numpy(float) if f"{column}_err" in profile else np.ones_like(values)
        weighted = np.isfinite(err) & (err > 0)
        if not weighted.any():  # no error bars (an exact profile): every strip counts alike
            err, weighted = np.ones_like(values), np.ones(values.size, bool)
        ok = np.isfinite(values) & weighted
        slope, intercept = np.polyfit(y[ok], values[ok], 1, w=1 / err[ok])
        return slope * y + intercept
    return -line("sigma_xy") / line("sigma_yy")


def length_scales(comparison, law=None, A: float = 0.41, draws: int = LENGTH_DRAWS, seed: int = 0) -> LengthScales:
    """⟨ξ⟩, ⟨ℓ⟩ and their ratio for one wall run, with error bars from a parametric bootstrap
    over the strips' μ error bars (each strip drawn independently; ``draws`` draws, fixed
    ``seed``), and the null model on the force-balance μ(y) (:func:`force_balance_mu`)."""
    law = law or LocalRheology(PAPER["mu0"], PAPER["b"])
    m = measured(comparison.profile)
    xi, ell = _lengths(m.y, m.mu, m.P, law, A)
    mu_err = m.data["mu_err"].to_numpy(float) if "mu_err" in m.data else np.zeros_like(m.mu)
    mu_err = np.where(np.isfinite(mu_err), mu_err, 0.0)
    rng = np.random.default_rng(seed)
    samples = np.array([_lengths(m.y, m.mu + rng.normal(0.0, 1.0, m.mu.size) * mu_err, m.P, law, A)
                        for _ in range(draws)])
    xi_err, ell_err = samples.std(axis=0, ddof=1)
    ratio_err = float(np.std(samples[:, 0] / samples[:, 1], ddof=1))
    null_mu = np.sign(m.mu) * np.abs(force_balance_mu(m.y, m.data)) if "sigma_xy" in m.data else m.mu
    null_xi, null_ell = _lengths(m.y, null_mu, m.P, law, A)
    return LengthScales(xi, float(xi_err), ell, float(ell_err), xi / ell, ratio_err, null_xi, null_ell)


def contact_network(directory: Path) -> dict | None:
    """I and the contact network over a plane-shear run's steady snapshots (each ± from
    lmpgran.stats), kept beside the run; None for a run without a contact dump."""
    run_dir = RunDir(directory)
    if read_scene(directory).contact_every is None:
        return None

    def compute(_where):
        record = run_dir.record()
        universe = load(run_dir.dump)
        res = ContactNetwork(universe.atoms, run_dir.contacts).run(frames=steady_frames(universe, record)).results
        row = {"I": record["steady"]["I"]["mean"], "frames": len(res.per_frame)}
        for name, key in (("Z", "Z"), ("Z_nr", "Z_nr"), ("rattler_fraction", "rattlers"), ("anisotropy", "a"),
                          ("direction", "θ_F (°)"), ("mean_force", "⟨f⟩")):
            row[key], row[f"{key}_err"] = float(res[name].mean), float(res[name].error)
        row["n_eff"] = float(res["Z"].n_eff)
        return row

    return kept_measurement(directory, "contact_network", CONTACT_NETWORK, compute,
                            needs=(run_dir.dump, run_dir.contacts))


def contact_network_against_I(job_dirs: list[Path]) -> tuple[pd.DataFrame, int]:
    """Per plane-shear run with a contact dump, :func:`contact_network`; and how many runs had
    no contact dump."""
    rows = [row for row in map(contact_network, job_dirs) if row is not None]
    skipped = len(job_dirs) - len(rows)
    return pd.DataFrame(rows).sort_values("I").reset_index(drop=True) if rows else pd.DataFrame(), skipped


def strip_kinematics(directory: Path) -> tuple[pd.DataFrame, int]:
    """The velocity-gradient strips (:class:`~lmpgran.analysis.StripProfiles`) of a plane-shear
    run's steady snapshots, and how many snapshots (Fig. 1d), kept beside the run."""
    run_dir = RunDir(directory)

    def compute(_where):
        universe = load(run_dir.dump)
        frames = steady_frames(universe, run_dir.record())
        return {"profile": StripProfiles(universe.atoms).run(frames=frames).results.profile, "snapshots": len(frames)}

    kept = kept_measurement(directory, "strip_kinematics", STRIP_KINEMATICS, compute, needs=(run_dir.dump,))
    return kept["profile"], int(kept["snapshots"])


def _wall_cluster_profile(directory: Path) -> dict:
    """:func:`wall_cluster_lengths` in the box's frame, as kept beside the run."""
    run_dir = RunDir(directory)

    def compute(_where):
        universe = load(run_dir.dump)
        start = steady_from_time(run_dir.record()) or 0.0
        times = universe.trajectory.steps * universe.trajectory.timestep
        frames = np.flatnonzero(times >= start)
        if frames.size == 0:
            return {"snapshots": 0}
        grains = universe.select_atoms("type 1")
        out = {reference: ClusterLengthProfile(grains, width=CLUSTER_STRIP_WIDTH, reference=reference,
                                               shear_rate=0.0).run(frames=frames).results.profile
               for reference in REFERENCES}
        return {**out, "snapshots": int(frames.size)}

    return kept_measurement(directory, "wall_cluster_lengths", WALL_CLUSTER_LENGTHS, compute, needs=(run_dir.dump,))


def wall_cluster_lengths(directory: Path, profile: pd.DataFrame) -> dict[str, pd.DataFrame] | None:
    """⟨ℓ⟩_w(y) of a wall run's steady snapshots (:class:`~lmpgran.analysis.ClusterLengthProfile`
    on the flowing grains, type 1), with the jamming threshold from the whole layer's mean
    relative speed ("global", the paper's) and from each strip's ("strip"); y moved into the
    strip profile's frame (from the bottom wall's centre line). None for a run without snapshots
    (or none in its steady window)."""
    if read_scene(directory).dump_every is None:
        return None
    kept = _wall_cluster_profile(directory)
    if not kept["snapshots"]:
        return None
    offset = float((profile["y_box"] - profile["y"]).iloc[0])
    out = {reference: kept[reference].assign(y=kept[reference]["y"] - offset) for reference in REFERENCES}
    out["global"].attrs["snapshots"] = int(kept["snapshots"])
    return out


def keep_measurements(directory: Path) -> list[str]:
    """Measure and keep, beside a finished run, what a report reads from its dumps that does not
    depend on the report's choice of runs (lmpgran.rundir.measured): a plane shear's jammed
    clusters, its contact network and, with stress strips, its strip kinematics; a wall flow's
    ⟨ℓ⟩_w(y). The names kept (Fig. 2's maps are kept only where a report drew them)."""
    scene = read_scene(directory)
    if scene.dump_every is None:
        return []
    if not scene_kind(scene).homogeneous:
        _wall_cluster_profile(directory)
        return ["wall_cluster_lengths"]
    jammed_cluster_lengths(directory)
    kept = ["jammed_clusters"]
    if contact_network(directory) is not None:
        kept.append("contact_network")
    if scene.profile_every is not None:
        strip_kinematics(directory)
        kept.append("strip_kinematics")
    return kept
