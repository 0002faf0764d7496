"""The report's plane-shear sections: Fig. 1, Fig. 2, μ(I) in three forms, the contact network,
Fig. 4, the cluster sizes and α with its finite-size rule."""
from __future__ import annotations

import math
import shutil
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from .. import fmt
from ..analysis import figures as analysis_figures
from ..analysis.clusters import jammed_clusters
from ..analysis.kinematics import velocity_gradient, vorticity
from ..analysis.neighbours import triangulate
from ..continuum.rheology import select_rheology
from ..errors import InputError
from ..rundir import RunDir
from ..rundir.dumps import load
from ..rundir.measured import kept_file, kept_measurement
from ..simulate.results import transient_strain
from .markdown import table
from .measure import AlphaFit, contact_network_against_I, cutoff_scaling, state_points, strip_kinematics
from .plans import PAPER_I_RANGE
from .verdicts import judge, z_score

#: The versions of the measurements kept beside the runs (lmpgran.rundir.measured).
#: (Fig. 2's maps: only where a report draws them, so kept here, not by measure.keep_measurements.)
FIG2_MAPS = 1
#: F_xy/γ̇ is called homogeneous when every strip is within this fraction of γ̇ (2σ counted).
HOMOGENEOUS = 0.2


def section_fig1(result, figures: Path) -> list[str]:
    stress = result.profiles
    kinematics, snapshots = strip_kinematics(result.workdir)
    rate = result.record["lees_edwards"]["shear_rate"]
    fig, (ax_s, ax_f) = plt.subplots(1, 2, figsize=(9, 4.5), sharey=True, constrained_layout=True)
    for column, label in (("sigma_xx", r"$\sigma_{xx}$"), ("sigma_yy", r"$\sigma_{yy}$"), ("sigma_xy", r"$-\sigma_{xy}$")):
        values = -stress[column] if column == "sigma_xy" else stress[column]
        ax_s.errorbar(values, stress["y"], xerr=stress[f"{column}_err"], fmt="o-", ms=3, lw=0.8,
                      capsize=1.5, label=label)
    ax_s.set_xlabel("stress / P")
    ax_s.set_ylabel("y / d")
    ax_s.set_title("(c) stresses", loc="left")
    ax_s.legend()
    for column, marker, label in (("shear_rate", "o-", r"$F_{xy}/\dot\gamma$"), ("F_yx", "s-", r"$F_{yx}/\dot\gamma$")):
        ax_f.errorbar(kinematics[column] / rate, kinematics["y"], xerr=kinematics[f"{column}_err"] / rate,
                      fmt=marker, ms=3, lw=0.8, capsize=1.5, label=label)
    ax_f.set_xlabel(r"velocity gradient / $\dot\gamma$")
    ax_f.set_title("(d) velocity gradients", loc="left")
    ax_f.legend()
    fig.savefig(figures / "fig1cd_profiles.png", dpi=130)
    plt.close(fig)
    scene = result.record["scene"]
    # Homogeneous only if the measured strips say so: each within HOMOGENEOUS of 1 at 2σ.
    ratio = (kinematics["shear_rate"] / rate).to_numpy()
    ratio_err = (kinematics["shear_rate_err"] / abs(rate)).to_numpy()
    spread = float(np.nanmax(np.abs(ratio - 1) - 2 * ratio_err))
    shear = (f"every strip's F_xy/γ̇ is within {HOMOGENEOUS:g} of 1 at 2σ: the shear is homogeneous, as in the paper"
             if spread <= HOMOGENEOUS else
             f"F_xy/γ̇ ranges over {np.nanmin(ratio):.2f}–{np.nanmax(ratio):.2f} across strips: with these "
             f"{snapshots} snapshots the strips' shear rate is not shown homogeneous (the paper's Fig. 1d is)")
    return ["", "## Fig. 1(c–d): plane shear at I = 0.01", "",
            f"{scene['grains']} grains, strain {scene['strain']:g} (steady after {transient_strain(result.record):.3g}), "
            f"strips of about 0.5d averaged over {stress.attrs.get('blocks', '?')} blocks and {snapshots} snapshots.",
            f"Layer means: σxx = {stress['sigma_xx'].mean():.3f}, σyy = {stress['sigma_yy'].mean():.3f}, "
            f"−σxy = {-stress['sigma_xy'].mean():.3f} (P = 1); F_xy/γ̇ = {np.nanmean(ratio):.3f}, "
            f"F_yx/γ̇ = {kinematics['F_yx'].mean() / rate:.3f}. The normal stresses are equal; {shear}.", "",
            "![Fig. 1cd](figures/fig1cd_profiles.png)"]


def section_fig2(sweep: pd.DataFrame, figures: Path) -> list[str]:
    lines = ["", "## Fig. 2: velocity-gradient maps, jammed triplets and vorticity", ""]
    for _, row in sweep.iloc[[0, -1]].iterrows():
        run_dir = RunDir(row["dir"])

        def compute(where, run_dir=run_dir):
            universe = load(run_dir.dump)
            universe.trajectory[-1]
            rate = universe.trajectory.shear_rate
            tri = triangulate(universe.atoms, rate)
            F = velocity_gradient(tri)
            radius = universe.trajectory.ts.data["radius"]
            analysis_figures.gradient_maps(tri, radius, F, where / "gradients.png", shear_rate=rate)
            frame = jammed_clusters(tri)
            analysis_figures.triplet_map(tri, frame.dv_max, frame.jammed, where / "triplets.png")
            analysis_figures.vorticity_map(tri, radius, vorticity(F), where / "vorticity.png", shear_rate=rate)
            return {"jammed_fraction": float(frame.jammed.mean())}

        kept = kept_measurement(row["dir"], "fig2_maps", FIG2_MAPS, compute, needs=(run_dir.dump,))
        tag = f"I{row['I']:.2g}"
        for name in ("gradients", "triplets", "vorticity"):
            shutil.copyfile(kept_file(row["dir"], "fig2_maps", f"{name}.png"), figures / f"fig2_{name}_{tag}.png")
        lines += [f"I = {row['I']:.3g} (last snapshot, {row['grains']} grains; "
                  f"{100 * kept['jammed_fraction']:.0f}% of triplets jammed):", "",
                  f"![gradients](figures/fig2_gradients_{tag}.png)",
                  f"![triplets](figures/fig2_triplets_{tag}.png)",
                  f"![vorticity](figures/fig2_vorticity_{tag}.png)", ""]
    return lines


def fit_text(fit) -> str:
    """α of a length-scaling fit, or "not determined" for a fit without degrees of freedom."""
    if fit is None or fit.dof < 1:
        return fmt.NOT_DETERMINED + (" (2 points, no degrees of freedom)" if fit is not None else "")
    chi2 = f", χ²/dof = {fit.chi2_dof:.2g}" if math.isfinite(fit.chi2_dof) else ""
    return f"{fmt.estimate(fit.alpha, fit.alpha_err)} ({fit.dof + 2} points{chi2})"


def section_fig4(sweep: pd.DataFrame, scaling: dict, fit) -> list[str]:
    # I is set by the shear rate and the barostat: measured to a tiny error, printed to 3 digits.
    shown = sweep[["mu", "mu_err", "phi", "phi_err", "ell_grain", "ell_grain_err", "ell_cluster",
                   "ell_cluster_err", "snapshots", "grains"]]
    shown.insert(0, "I", [fmt.number(i, 3) for i in sweep["I"]])
    spread = float((sweep["I_err"] / sweep["I"]).max())
    return ["", "## μ(I), φ(I) and the cluster sizes (Fig. 4)", "", table(shown), "",
            f"I to 3 significant digits: its measured error is at most {100 * spread:.2g} % of I in these runs.", "",
            f"Local law fitted on the {len(sweep)} runs of this table ({', '.join(map(str, sorted(set(sweep['grains']))))} "
            f"grains): μ0 = {fmt.estimate(fit.mu0, fit.mu0_err)}, b = {fmt.estimate(fit.b, fit.b_err)}.", "",
            f"⟨ℓ⟩ = k d/I^α over every run of this table: weighted by grains, α = {fit_text(scaling['grain'])}; "
            f"averaged over clusters, α = {fit_text(scaling['cluster'])}. These fits use every point, box-limited "
            "or not; the α of the verdicts uses only the points that pass the finite-size rule (below). Single "
            "triplets dominate the plain cluster average, which flattens it; the grain-weighted mean is the size "
            "a grain is part of.", "",
            "![Fig. 4a](figures/fig4a_cluster_pdf.png)", "",
            "Fig. 4a: P(ℓ) of each run; lines are the maximum-likelihood fits over n ≥ 3 grains, normalised as "
            "the fit is and scaled by the share of clusters it covers.", "",
            "![Fig. 4b](figures/fig4b_mean_length.png)", "",
            "Fig. 4b: ⟨ℓ⟩ against I with error bars (snapshot-correlated, lmpgran.stats) and the fits over every "
            "point of this table" + (" (⟨ℓ⟩_w only, one series and fit per box size, and Fig. 4a at the largest "
                                     "size)." if sweep["grains"].nunique() > 1 else ".")]


def section_alpha(alpha: AlphaFit) -> list[str]:
    """The finite-size rule for α, its fit, and the local slopes."""
    points = alpha.points.assign(ell=[fmt.estimate(v, e) for v, e in zip(alpha.points["ell"], alpha.points["ell_err"])])
    slopes = pd.DataFrame([{"grains": n, "I from": a, "I to": b, "local α": fmt.estimate(s, e)}
                           for n, a, b, s, e in alpha.slopes])
    lines = ["", "## α and the box: which points may enter", "",
             "The paper claims α = 0.5 only \"as long as the cluster size remains smaller than the system "
             "size\". A point enters the fit only if ⟨ℓ⟩_w agrees at 2σ at the two largest sizes run at its I; "
             "otherwise it is a lower bound of the unbounded system's ⟨ℓ⟩_w, and a point run at one size is "
             "not checked. The weighted fit's ± is inflated by √(χ²/dof) when that exceeds 1. The box "
             "exponent β = Δln⟨ℓ⟩_w/Δln L between the two sizes (L ∝ √grains) says how strongly an agreement "
             "rules the box out: a length the box sets grows as L (β = 1), a free one does not (β = 0), and "
             "two sizes close together give β a wide error bar.", "",
             table(points.drop(columns=["ell_err", "use"]).rename(columns={"ell": "⟨ℓ⟩_w (largest size)",
                                                                          "compared": "next size",
                                                                          "box_exponent": "box exponent β"})), "",
             f"α from the points used: {fit_text(alpha.fit)}."]
    if not slopes.empty:
        lines += ["", "The local slope −Δln⟨ℓ⟩_w/Δln I between neighbouring I run at the same box size "
                      "(every run, box-limited or not; a curved ⟨ℓ⟩_w(I) shows as slopes that change along I, "
                      "a box-made cut as slopes that differ between sizes):", "", table(slopes)]
    return lines


def section_cluster_sizes(sweep: pd.DataFrame, size_fits: list, figures: Path) -> list[str]:
    """Both mean cluster lengths and the cutoff ℓc of the size PDF per run; α of ℓc; and, at each
    I run at several sizes, the PDFs of every size in one figure (a box-made cutoff moves out
    with the box)."""
    rows = []
    for (_, row), f in zip(sweep.iterrows(), size_fits):
        rows.append({"I": row["I"], "grains": row["grains"], "⟨ℓ⟩_w (grain-weighted)": fmt.estimate(row["ell_grain"], row["ell_grain_err"]),
                     "⟨ℓ⟩ per cluster": fmt.estimate(row["ell_cluster"], row["ell_cluster_err"]),
                     "β": fmt.estimate(f.beta, f.beta_err) if f else "-",
                     "ℓc": "-" if not f else fmt.estimate(f.cutoff, f.cutoff_err) if f.cutoff_err < f.cutoff
                     else "unresolved (no cutoff within the data)",
                     "clusters": f.clusters if f else 0})
    alpha_c = cutoff_scaling(sweep, size_fits)
    fit_of = {str(row["dir"]): f for (_, row), f in zip(sweep.iterrows(), size_fits)}
    by_size = []
    for group in state_points(sweep):
        if len(group) < 2:
            continue
        name = f"fig4a_sizes_I{group[-1]['I']:.2g}.png"
        analysis_figures.cluster_pdf([(f"{r['grains']} grains", r["lengths"], fit_of[str(r["dir"])]) for r in group],
                                     figures / name)
        by_size += [f"![P(ℓ) at I = {group[-1]['I']:.3g} for each size](figures/{name})", ""]
    if by_size:
        by_size = ["", "P(ℓ) at each size, per I run at several sizes: where the cutoff ℓc is made by the box, "
                       "it moves out as the box grows.", ""] + by_size
    return ["", "## Cluster-size statistics", "",
            "P(ℓ) ∝ ℓ^−β exp(−ℓ/ℓc) fitted by maximum likelihood on all clusters (n ≥ 3 grains); ⟨ℓ⟩ error "
            "bars from the snapshot series (lmpgran.stats, correlated in time).", "", table(pd.DataFrame(rows)), "",
            "α from ℓc ∝ I^−α (weighted by the ℓc error bars): "
            + (fit_text(alpha_c) if alpha_c is not None else
               "not determined (fewer than two runs with a resolved cutoff)") + "."
            + (" Only the largest size run at each I enters it." if len(set(sweep["grains"])) > 1 else "")] + by_size


def section_finite_size(runs: pd.DataFrame) -> list[str]:
    """⟨ℓ⟩_w and μ at every state point run at more than one size: each size's value, and each
    size against the next smaller one (difference, z, verdict at 2σ)."""
    rows = []
    for by_size in state_points(runs):
        for smaller, larger in zip(by_size, by_size[1:]):
            if smaller["grains"] == larger["grains"]:  # two seeds of one size: not a finite-size check
                continue
            for name, column in (("⟨ℓ⟩_w", "ell_grain"), ("μ", "mu")):
                diff = larger[column] - smaller[column]
                err = math.hypot(smaller[f"{column}_err"], larger[f"{column}_err"])
                rows.append({"I": fmt.number(larger["I"], 3), "quantity": name,
                             "grains": f"{int(smaller['grains'])} → {int(larger['grains'])}",
                             "smaller box": fmt.estimate(smaller[column], smaller[f"{column}_err"]),
                             "larger box": fmt.estimate(larger[column], larger[f"{column}_err"]),
                             "difference": fmt.estimate(diff, err), "z": round(z_score(diff, err, 0.0), 2),
                             "verdict": judge(diff, err, 0.0)})
    if not rows:
        return []
    return ["", "## Finite size: the same I at several sizes", "",
            "Each size against the next smaller one run at the same I: 'agree' means the difference is "
            "within 2σ of zero; a ⟨ℓ⟩_w that grows with the box is box-limited at the smaller size.", "",
            table(pd.DataFrame(rows))]


def section_rheology(sweep: pd.DataFrame):
    """The three forms of mu(I) over the paper's I range and over the range run; returns the
    report lines and the LocalFit of the form the runs support (over the range run)."""
    ranges = {"paper's range (5e-4 ≤ I ≤ 0.1)": PAPER_I_RANGE, "range run": (0.0, np.inf)}
    rows, fitted = [], None
    for name, I_range in ranges.items():
        try:
            best, fits = select_rheology(sweep["I"], sweep["mu"], sweep["mu_err"], I_range=I_range)
        except InputError as exc:
            rows.append({"I range": name, "form": "-", "parameters": str(exc)})
            continue
        for form, f in fits.items():
            degenerate = not all(math.isfinite(e) for e in f.errors.values()) or not math.isfinite(f.chi2_dof)
            rows.append({"I range": name, "form": form + (" (chosen)" if form == best else ""),
                         "parameters": fmt.NOT_DETERMINED + " (degenerate fit)" if degenerate else
                         ", ".join(f"{k} = {fmt.estimate(v, f.errors[k])}" for k, v in f.values.items()),
                         "runs": f.n, "χ²/dof": fmt.number(f.chi2_dof, 3), "AIC": fmt.number(f.aic, 3)})
        if I_range == ranges["range run"]:
            fitted = fits[best]
    lines = ["", "## Local rheology in three forms", "",
             "Weighted least squares on the plane-shear runs (μ error bars from lmpgran.stats): the paper's "
             "line μ0 + b I, Jop's μs + (μ2 − μs)/(1 + I0/I) and μ0 + c Iⁿ. The chosen form has the lowest "
             "AIC = χ² + 2k, a form with more parameters only if it beats every simpler one by more than 2. "
             "A fit whose parameters the runs do not bound says \"not determined\".",
             "", table(pd.DataFrame(rows))]
    if fitted is not None:
        described = ", ".join(f"{k} = {v:.3g}" for k, v in vars(fitted.law).items())
        lines += ["", f"The wall flows below are also scored with the law chosen over the range run: "
                      f"{type(fitted.law).__name__}({described})."]
    return lines, fitted


def section_contacts(job_dirs: list[Path], figures: Path) -> list[str]:
    found, skipped = contact_network_against_I(job_dirs)
    lines = ["", "## Contact network against I", "",
             "In the literature on 2D frictional discs, Z falls with I towards ≈ 3 in the slow limit and the "
             "fabric anisotropy grows with I; the table says how far these runs resolve that. Z counts the "
             "contacts per grain, Z without rattlers after removing grains with < 2 contacts (iteratively), "
             "a is the fabric anisotropy along θ_F, ⟨f⟩ the mean normal force (P d); each ± is one standard "
             "error over the steady snapshots from lmpgran.stats, n_eff that of Z."]
    if skipped:
        lines += ["", f"{skipped} of the {len(job_dirs)} μ(I) runs wrote no contact dump (no contact_strain) "
                      "and are left out."]
    if found.empty:
        return lines
    analysis_figures.contacts_vs_inertial_number(found, figures / "contacts_vs_I.png")
    shown = found.rename(columns={"frames": "snapshots", "Z_nr": "Z without rattlers",
                                  "Z_nr_err": "Z without rattlers_err", "rattlers": "rattler fraction",
                                  "rattlers_err": "rattler fraction_err"})
    return lines + ["", table(shown), "", "![Z and a against I](figures/contacts_vs_I.png)"]
