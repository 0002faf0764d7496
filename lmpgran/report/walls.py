"""The report's wall sections: Figs. 6-8 against the three models, the calibration of A and k,
and ⟨ξ⟩, ⟨ℓ⟩ per run against the paper's guide and the force-balance null model."""
from __future__ import annotations

import math
import re
from pathlib import Path

import matplotlib.pyplot as plt
from matplotlib.ticker import NullFormatter
import numpy as np
import pandas as pd

from .. import fmt
from ..analysis.cluster_strips import REFERENCES
from ..continuum import LocalRheology, calibrate, fit_nonlocal, predict
from ..continuum.calibrate import UNBOUNDED_ABOVE, law_share_of_error
from ..continuum import figures as model_figures
from ..continuum.compare import REGIONS, SCORE_STRAIN
from ..continuum.lengths import fit_cluster_length
from ..errors import InputError
from ..simulate.results import result_of
from ..stats import estimate, mean_over_runs
from .markdown import table
from .measure import CLUSTER_STRIP_WIDTH, flows, length_scales, wall_cluster_lengths
from .plans import PAPER
from .verdicts import Claim, fails_in, judge, misfit

#: "Similar" for ⟨ξ⟩ and ⟨ℓ⟩ (Sect. 4, Fig. 8) as an equivalence: log10(⟨ξ⟩/⟨ℓ⟩) within a factor
#: of 2 (±0.3 dex) of the paper's guide for the eye, ⟨ξ⟩ = ⟨ℓ⟩/√24.
XI_ELL_MARGIN_DEX = math.log10(2.0)
GUIDE_DEX = math.log10(PAPER["xi_over_ell"])


#: A wall case labelled ``<row>-flows`` is a short check that the row flows at all (e.g.
#: pf-80-a, whose stopping height is estimated near 64d): reported on its own, never scored.
FLOW_CHECK_SUFFIX = "-flows"


def is_flow_check(label: str) -> bool:
    return label.endswith(FLOW_CHECK_SUFFIX)


def section_flow_checks(jobs) -> list[str]:
    """Each short flow check: the layer's mean velocity over its second half and its last
    quarter, each with its error bar, and what they say at 2σ: stopped (the last quarter's vx
    within 2σ of 0), slowing down (below the second half's), or flowing."""
    if not jobs:
        return []
    rows = []
    for job in jobs:
        result = result_of(job.directory)
        time, vx = result.thermo["time"].to_numpy(float), result.thermo["vx"].to_numpy(float)
        half, quarter = (estimate(vx[time >= f * time[-1]], warn=False) for f in (0.5, 0.75))
        slowing = judge(half.mean - quarter.mean, math.hypot(half.error, quarter.error), 0.0) == "disagree" \
            and quarter.mean < half.mean
        state = ("stopped" if judge(quarter.mean, quarter.error, 0.0) == "agree" else
                 "slowing down" if slowing else "flowing")
        rows.append({"check": job.label, "H/d": job.scene.height, "time": fmt.number(result.record["scene"]["time"], 4),
                     "mean vx, second half": fmt.estimate(half.mean, half.error),
                     "mean vx, last quarter": fmt.estimate(quarter.mean, quarter.error), "state at 2σ": state})
    return ["", "## Flow checks", "",
            "Short runs made first, to see whether a row flows at all at its full height before its long run "
            "(a layer below its stopping height stops). They are not scored.", "", table(pd.DataFrame(rows))]


def row_of(label: str) -> str:
    """The Table 1 row of a wall run: its label without the ``-quick`` of the scaled-down version."""
    return re.sub(r"-quick$", "", label)


def flowing_runs(comparisons) -> tuple[list, dict[str, str]]:
    """The wall runs that flow, and those that do not, named with why (:func:`.measure.flows`)."""
    kept, left = [], {}
    for label, c in comparisons:
        if flows(c.profile):
            kept.append((label, c))
        else:
            left[label] = "does not flow (fewer than half its strips have I resolved at 2σ)"
    return kept, left


def one_per_row(comparisons, heights: dict[str, float]) -> tuple[list, dict[str, str]]:
    """One run per Table 1 row, the tallest, so that the quick and full versions of a row are not
    pooled; the others are named."""
    best, left = {}, {}
    for label, c in comparisons:
        row = row_of(label)
        if row not in best or heights.get(label, 0) > heights.get(best[row][0], 0):
            if row in best:
                left[best[row][0]] = f"not pooled with {label}, the taller run of row {row}"
            best[row] = (label, c)
        else:
            left[label] = f"not pooled with {best[row][0]}, the taller run of row {row}"
    return list(best.values()), left


def section_walls(comparisons, left_out: dict[str, str], scales: dict, figures: Path) -> list[str]:
    """Figs. 6-7 per run, the model errors, and Fig. 8 of the flowing runs with error bars."""
    lines = ["", "## Figs. 6–8: wall flows against the local, cooperative and cluster models", ""]
    if not comparisons:
        return lines + ["No wall run with profiles is finished here."]
    rows = []
    for label, comparison in comparisons:
        model_figures.profiles_figure(comparison, [label], figures / f"fig67_{label}.png")
        lines.append(f"![{label}](figures/fig67_{label}.png)")
        for model, err in comparison.errors.iterrows():
            rows.append({"run": label, "law": err["law"], "model": model, "log_rms": err["log_rms"],
                         **{f"log_rms {r}": err[f"log_rms_{r}"] for r in REGIONS},
                         "strips (wall/flow/creep)": "/".join(str(int(err[f"n_{r}"])) for r in REGIONS),
                         "rel_L2": err["rel_l2"], "mean_length": err["mean_length"]})
    shown = [(label, c) for label, c in comparisons if label in scales]
    model_figures.mean_lengths_figure([c for _, c in shown], [label for label, _ in shown],
                                      figures / "fig8_mean_lengths.png",
                                      errors=[(scales[label].xi_err, scales[label].ell_err) for label, _ in shown])
    lines += ["", "Log error RMS of log10(I_model/I_DEM) of each model, under the paper's law and the law fitted "
              "on this material's plane-shear runs, over the strips each scored by its own error bar: a strip "
              f"counts when its I is resolved at 2σ and it has seen a strain of at least {SCORE_STRAIN:g} (the "
              "paper's); all of them, those within 2d of a wall, the flowing ones (|μ| > 0.26) and the creeping "
              "ones (|μ| ≤ 0.26). The relative L2 error weighs only the fastest strips.", "",
              table(pd.DataFrame(rows)), "", "![Fig. 8](figures/fig8_mean_lengths.png)", "",
              "Fig. 8: ⟨ℓ⟩ against ⟨ξ⟩ of the flowing runs, with error bars from the strips' μ errors, and the "
              "paper's guide for the eye ⟨ξ⟩ = ⟨ℓ⟩/√24."]
    if left_out:
        lines += ["", "Left out of Fig. 8: " + "; ".join(f"{k}: {v}" for k, v in left_out.items()) + "."]
    return lines


def section_calibration(comparisons, fitted=None) -> list[str]:
    """The cooperative A and the cluster prefactor k fitted on all wall profiles at once, under
    the paper's law and under ``fitted`` (the LocalFit of the plane-shear runs), whose own
    uncertainty is carried into A and k (:func:`lmpgran.continuum.calibrate.law_share_of_error`)."""
    if not comparisons:
        return []
    profiles = [c.profile.drop(columns=["scored", "region"]) for _, c in comparisons]
    laws = {"paper": (LocalRheology(PAPER["mu0"], PAPER["b"]), None)}
    if fitted is not None:
        laws["fitted"] = (fitted.law, fitted)
    rows = []
    for law_name, (law, local) in laws.items():
        for model, paper in (("cooperative", 0.41), ("cluster", 1.0)):
            def fit_under(law, model=model):
                return fit_nonlocal(profiles, model=model, law=law)
            try:
                f = fit_under(law)
                share = 0.0 if local is None else law_share_of_error(local, f.value, fit_under)
            except Exception as exc:  # a fit that cannot run is reported, not hidden
                rows.append({"law": law_name, "model": model, "fitted": f"failed: {exc}"})
                continue
            error = math.hypot(f.error, share)
            rows.append({"law": law_name, "model": model, "parameter": f.parameter, "paper": paper,
                         "fitted": fmt.estimate(f.value, error),
                         "of which the law's": fmt.number(share, 2) if local is not None else "exact",
                         "verdict": "at the search bound: not resolved" if f.at_bound else
                                    f"unresolved: {UNBOUNDED_ABOVE}"
                                    if math.isinf(error) else judge(f.value, error, paper),
                         "log_rms at fit": f.log_rms, "strips": f.n_layers, "g": f.inefficiency})
    return ["", "## Calibrating the nonlocal models on these wall runs", "",
            f"A (cooperative) and k in ℓ = k d/√I (cluster), fitted in log space on all {len(profiles)} wall "
            "profiles at once over the scored strips; error bars from the residual scatter, inflated by the "
            "statistical inefficiency g of the residuals along y, and, under the fitted law, the law's own "
            "uncertainty carried through (A and k move with μ0, which sets where the flow creeps). Where ℓ is "
            "capped by the distance to a wall or to μ = 0 at every strip, I(y) does not depend on k: a fitted "
            "k is then only a lower bound.", "",
            table(pd.DataFrame(rows))]


def measure_length_scales(comparisons) -> dict:
    """⟨ξ⟩, ⟨ℓ⟩ with error bars and the null model, per run (:func:`.measure.length_scales`)."""
    return {label: length_scales(c) for label, c in comparisons}


def xi_ell_claim(scales: dict, left_out: dict[str, str]) -> Claim:
    """"⟨ξ⟩ and ⟨ℓ⟩ appear to be similar" (Sect. 4) as an equivalence: the mean over runs (one per
    row, flowing) of log10(⟨ξ⟩/⟨ℓ⟩) within ±XI_ELL_MARGIN_DEX of the guide ⟨ξ⟩ = ⟨ℓ⟩/√24."""
    values = {label: math.log10(s.ratio) for label, s in scales.items() if s.ratio > 0 and math.isfinite(s.ratio)}
    dropped = {label: "⟨ξ⟩/⟨ℓ⟩ not finite (|μ| = μ0 over a whole interval makes ⟨ξ⟩ infinite)"
               for label in scales if label not in values}
    mean = mean_over_runs(list(values.values()))
    out = {**left_out, **dropped}
    return Claim("log10(⟨ξ⟩/⟨ℓ⟩) (similar: within a factor 2 of the guide 1/√24)", mean.mean, mean.error, GUIDE_DEX,
                 "≈", f"{len(values)} flowing wall runs, one per row: {', '.join(values)}",
                 margin=XI_ELL_MARGIN_DEX, left_out="; ".join(f"{k}: {v}" for k, v in out.items()))


def section_xi_over_ell(scales: dict, heights: dict[str, float], left_out: dict[str, str]) -> list[str]:
    """⟨ξ⟩ and ⟨ℓ⟩ per run with error bars, beside the null model and the √24 guide."""
    if not scales:  # said, not dropped: which runs there were and why none is measured
        why = "; ".join(f"{k}: {v}" for k, v in left_out.items()) or "no wall run in this report"
        return ["", "## ⟨ξ⟩ and ⟨ℓ⟩ per wall run", "", f"Not measured: no wall run has a flowing profile ({why})."]
    rows = []
    for label, s in scales.items():
        rows.append({"run": label, "H/d": heights.get(label), "⟨ξ⟩": fmt.estimate(s.xi, s.xi_err),
                     "⟨ℓ⟩": fmt.estimate(s.ell, s.ell_err), "⟨ξ⟩/⟨ℓ⟩": fmt.estimate(s.ratio, s.ratio_err),
                     "null model ⟨ξ⟩/⟨ℓ⟩": fmt.number(s.null_ratio, 3),
                     "guide 1/√24": fmt.number(PAPER["xi_over_ell"], 3),
                     "within a factor 2 of the guide": judge(math.log10(s.ratio), s.ratio_err / (s.ratio * math.log(10)),
                                                             GUIDE_DEX, "≈", margin=XI_ELL_MARGIN_DEX)
                     if s.ratio > 0 and s.ratio_err > 0 else "unresolved"})
    lines = ["", "## ⟨ξ⟩ and ⟨ℓ⟩ per wall run", "",
             "The paper (Sect. 4, Fig. 8) says the two averages \"appear to be similar\" and draws ⟨ξ⟩ = ⟨ℓ⟩/√24 "
             "as a guide for the eye; 1/√24 is not a measured value. With ℓ capped at the walls and at μ = 0, "
             "⟨ℓ⟩ is nearly geometry (L/4 in PSG, L/8 in PF when capped everywhere) while ⟨ξ⟩ does not depend on "
             "H, so the ratio falls as 1/H by definition. The null model applies the same definitions to the "
             "run's force-balance profile (shear stress and pressure each the straight line the momentum "
             "balance makes them, μ = τ/P): where the measured ratio equals the null model's, the ratio says "
             "nothing about clusters. ⟨ξ⟩ integrates the divergence at |μ| = μ0 analytically (exact for the "
             "piecewise-linear μ(y)); it is infinite only where |μ| = μ0 over a whole interval, and such a run is "
             "named below, not dropped. Error bars: "
             "a parametric bootstrap over the strips' μ error bars (strips drawn independently).", "",
             table(pd.DataFrame(rows))]
    if left_out:
        lines += ["", "Left out of the claim: " + "; ".join(f"{k}: {v}" for k, v in left_out.items()) + "."]
    return lines


def _k_text(fit) -> str:
    if fit.lower_bound:
        return f"≥ {fmt.number(fit.k, 2)} (every strip capped)"
    return fmt.estimate(fit.k, fit.k_err)


def _capped_length(strips: pd.DataFrame, k: float, alpha: float) -> np.ndarray:
    """k d/I^α at each strip's I, capped as the cluster model caps it (the cap where I = 0)."""
    with np.errstate(divide="ignore"):
        return np.minimum(k / strips["I"].to_numpy(float) ** alpha, strips["cap"].to_numpy(float))


def _plane_shear_ratio(strips: pd.DataFrame, scaling) -> tuple[float, float]:
    """Weighted mean of measured ⟨ℓ⟩_w over the plane-shear ⟨ℓ⟩_w = k d/I^α at the strip's I,
    capped as the model caps it, over every strip; with its error."""
    predicted = _capped_length(strips, scaling.k, scaling.alpha)
    ratio = strips["ell"].to_numpy() / predicted
    weights = (predicted / strips["ell_err"].to_numpy()) ** 2
    return float(np.sum(weights * ratio) / weights.sum()), float(np.sqrt(1 / weights.sum()))


def _length_figure(label, lengths: dict, fits: dict, scaling, path: Path) -> None:
    """Measured ⟨ℓ⟩_w(y) per jamming reference, each with its own fitted min(k d/√I, cap) in its
    colour, beside the cap, the paper's k = 1 and the plane-shear law at the local I."""
    fig, ax = plt.subplots(figsize=(5.5, 4.5), constrained_layout=True)
    strips = None
    for (reference, found), marker, colour in zip(lengths.items(), "os", ("C0", "C1")):
        ax.errorbar(found["ell_w"], found["y"], xerr=found["ell_w_err"], fmt=marker, ms=3, capsize=1.5,
                    color=colour, label=f"measured ⟨ℓ⟩_w ({reference} mean speed)")
        fit = fits.get(reference)
        if isinstance(fit, str):  # not fitted: said in the table
            continue
        strips = fit.strips
        if not fit.lower_bound:
            ax.plot(strips["model"], strips["y"], "-", color=colour, lw=1.2,
                    label=f"min(k d/√I, cap) fitted on it, k = {fit.k:.2f}")
    # The cap as a wide grey band beneath: where a capped law runs along it, both stay visible.
    ax.plot(strips["cap"], strips["y"], "-", color="0.8", lw=5, zorder=0, label="cap: distance to wall or μ = 0")
    ax.plot(_capped_length(strips, 1.0, 0.5), strips["y"], "--", color="C2", label="the paper's k = 1")
    if scaling is not None:
        ax.plot(_capped_length(strips, scaling.k, scaling.alpha), strips["y"], "-.", color="C4",
                label=f"plane shear ⟨ℓ⟩_w = {scaling.k:.2f} d/I^{scaling.alpha:.2f}, capped")
    ax.set_xscale("log")
    low, high = ax.get_xlim()  # plain 1-2-5 labels: a log axis over a decade or so has one or none
    ticks = [t * 10.0**e for e in range(-1, 4) for t in (1, 2, 5) if low <= t * 10.0**e <= high]
    ax.set_xticks(ticks, labels=[f"{t:g}" for t in ticks])
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.set_xlabel("cluster length / d")
    ax.set_ylabel("y / d")
    ax.set_title(label, loc="left")
    ax.legend(fontsize=7)
    fig.savefig(path, dpi=130)
    plt.close(fig)


def measure_cluster_lengths(comparisons, directories: dict[str, Path]) -> dict:
    """Per flowing wall run with snapshots: the measured ⟨ℓ⟩_w(y) per reference and the fit of k
    on each (:func:`lmpgran.continuum.lengths.fit_cluster_length`), or why it was not fitted."""
    out = {}
    for label, comparison in comparisons:
        profile = comparison.profile.drop(columns=["scored", "region"])
        lengths = wall_cluster_lengths(directories[label], comparison.profile)
        if lengths is None:
            continue
        fits = {}
        for reference, found in lengths.items():
            try:
                fits[reference] = fit_cluster_length(found, profile)
            except InputError as exc:
                fits[reference] = str(exc)
        out[label] = (lengths, fits)
    return out


def section_cluster_lengths(measured: dict, scaling, figures: Path) -> list[str]:
    """Measured ⟨ℓ⟩_w(y) inside the wall flows against the model's ℓ(y) = min(k d/√I, cap): k
    fitted per run, whether the cap holds, and the plane-shear sizes at the local I."""
    lines = ["", "## The cluster length inside the wall flows", "",
             "The cluster model takes the nonlocal length of a wall flow to be the plane-shear cluster size at the "
             "local I, capped at the distance to the nearest wall or zero of μ, ℓ(y) = min(k d/√I(y), cap(y)); the "
             "paper never measures it there. Here the jammed clusters of each steady snapshot are found as in plane "
             "shear and each grain of a cluster carries its length ℓ = d√n into the strip of its centre "
             f"(strips of {CLUSTER_STRIP_WIDTH:g}d; a cluster crossing a strip edge counts in each strip it has grains "
             "in). A triplet jams when its |Δv|max is below the mean relative speed of neighbour pairs, taken over "
             "the whole layer (the paper's choice, 'global') or over the triplet's strip ('strip', the local "
             "mean); both are shown. k is fitted on the measured ⟨ℓ⟩_w(y) over the strips whose I is resolved at "
             "2σ (only the strips where the model is not capped depend on k; error inflated by √(χ²/dof) and by "
             "the residuals' inefficiency g along y); 'measured/cap' is the weighted mean over the capped strips "
             "(the cap holds when it is not above 1); 'measured/plane shear' divides by the plane-shear fit "
             "⟨ℓ⟩_w = k d/I^α of this report's cluster runs at the strip's I, capped."]
    if not measured:
        return lines + ["", "No flowing wall run here wrote snapshots (dump_time), so ℓ(y) is not measured."]
    rows = []
    for label, (lengths, fits) in measured.items():
        if not all(isinstance(fit, str) for fit in fits.values()):
            _length_figure(label, lengths, fits, scaling, figures / f"ell_y_{label}.png")
        for reference, fit in fits.items():
            if isinstance(fit, str):
                rows.append({"run": label, "reference": reference, "k": f"not fitted: {fit}"})
                continue
            ratio = _plane_shear_ratio(fit.strips, scaling) if scaling is not None else (math.nan, math.nan)
            rows.append({"run": label, "reference": reference, "snapshots": lengths["global"].attrs.get("snapshots"),
                         "k": _k_text(fit), "χ²/dof": fmt.number(fit.chi2_dof, 2),
                         "strips free/capped": f"{fit.n_free}/{fit.n_capped}",
                         "measured/cap": fmt.estimate(fit.cap_ratio, fit.cap_ratio_err) if fit.n_capped else "-",
                         "capped strips above the cap at 2σ": fit.cap_exceeded if fit.n_capped else "-",
                         "measured/plane shear": fmt.estimate(*ratio)})
    lines += ["", table(pd.DataFrame(rows))]
    lines += [f"![ℓ(y) {label}](figures/ell_y_{label}.png)" for label, (_, fits) in measured.items()
              if not all(isinstance(fit, str) for fit in fits.values())]
    return lines


def cluster_length_claims(measured: dict) -> list[Claim]:
    """Per jamming reference (:data:`~lmpgran.analysis.cluster_strips.REFERENCES`: the paper's
    global mean speed, and the strip's own): k of ℓ = k d/√I measured inside the wall flows (mean
    over runs) against the paper's k = 1, and the cap (measured/cap over the capped strips)
    against 1."""
    claims = []
    for reference in REFERENCES:
        fits = {label: f[reference] for label, (_, f) in measured.items()
                if not isinstance(f.get(reference, "missing"), str)}
        if not fits:
            continue
        resolved = {label: f for label, f in fits.items() if not f.lower_bound}
        bounds = {label: f"k ≥ {f.k:.2g}: every strip capped" for label, f in fits.items() if f.lower_bound}
        capped = {label: f for label, f in fits.items() if f.n_capped}
        k = _over_runs([(f.k, f.k_err) for f in resolved.values()])
        # The claim is the law min(k d/√I, cap): it fails where it fits no run's ⟨ℓ⟩_w(y).
        misfits = {label: misfit(f.chi2_dof, f.dof, "min(k d/√I, cap)", f.inefficiency) for label, f in resolved.items()}
        cap = _over_runs([(f.cap_ratio, f.cap_ratio_err) for f in capped.values()])
        claims += [Claim(f"k of ℓ = k d/√I, measured inside the wall flows ({reference} threshold)", *k, 1.0,
                         note=(f"{len(resolved)} flowing wall run(s) with snapshots, one k each: "
                               f"{', '.join(resolved)}" if resolved else "no run with a strip the model leaves uncapped"),
                         left_out="; ".join(f"{a}: {b}" for a, b in bounds.items()),
                         rejected=" ".join(f"{label}: {why}" for label, why in misfits.items())
                         if misfits and all(misfits.values()) else ""),
                   Claim(f"the cap: ⟨ℓ⟩_w / cap in the capped strips ({reference} threshold)", *cap, 1.0,
                         note=f"{len(capped)} run(s): {', '.join(capped)}" if capped else "no capped strip",
                         # The model caps ℓ in every flow: a flow where it fails rejects it.
                         rejected=fails_in({label: (f.cap_ratio, f.cap_ratio_err) for label, f in capped.items()},
                                           1.0, "measured/cap"))]
    return claims


def _over_runs(values: list[tuple[float, float]]) -> tuple[float, float]:
    """One number from independent runs: their mean and standard error (lmpgran.stats), or a
    single run's own value and error bar; nan without runs."""
    if len(values) == 1:
        return values[0]
    found = mean_over_runs([v for v, _ in values])
    return found.mean, found.error


def _lowest(errors: pd.Series) -> str:
    """The model of the lowest log error, or "-" when none is scored."""
    scored = errors.astype(float).dropna()
    return str(scored.idxmin()) if len(scored) else "-"


def section_prediction(rheology: pd.DataFrame, per_row: list, calibration_rows: tuple[str, ...], form: str,
                       prefactor=None) -> list[str]:
    """Calibrate once, predict the rest: μ(I) on the plane-shear runs, A and k on
    ``calibration_rows``, then every other full-height row's I(y) with no refit
    (:func:`lmpgran.continuum.calibrate`, :func:`~lmpgran.continuum.predict`); and the cluster
    model once more with k not fitted but measured on plane shear (``prefactor``,
    :func:`.measure.plane_shear_prefactor`), the model as the paper builds it."""
    lines = ["", "## Calibrate once, predict the rest", ""]
    profiles = {label: c.profile.drop(columns=["scored", "region"]) for label, c in per_row
                if row_of(label) == label}  # full-height rows only
    missing = [row for row in calibration_rows if row not in profiles]
    held_out = {label: p for label, p in profiles.items() if label not in calibration_rows}
    if missing or not held_out:
        why = (f"calibration row(s) {', '.join(missing)} not run at full height here" if missing
               else "no full-height row is left to predict")
        return lines + [f"Not done: {why}."]
    points, rows_used = rheology[["I", "mu", "mu_err"]], {row: profiles[row] for row in calibration_rows}
    try:
        calibration = calibrate(points, rows_used, form=form)
        frame = predict(calibration, held_out).table()
        measured_k = None
        if prefactor is not None:
            measured_k = calibrate(points, rows_used, form=form, given={"k": (prefactor.k, prefactor.error)})
            frame["cluster, k from plane shear"] = predict(measured_k, held_out).table()["cluster"]
    except InputError as exc:  # said, not hidden: e.g. too few scored strips to fit A and k on
        return lines + [f"Not done: {exc}."]
    models = [m for m in ("local", "cooperative", "cluster", "cluster, k from plane shear") if m in frame]
    rows = [{"held-out row": row, **{m: fmt.number(frame.loc[row, m], 3) for m in models},
             "best": _lowest(frame.loc[row, models]), "scored strips": int(frame.loc[row, "n_layers"])}
            for row in frame.index]
    with_k = ("" if measured_k is None else
              f" The last model column is the cluster model with k not fitted on any wall row but measured on "
              f"plane shear, ⟨ℓ⟩_w = k d/√I (α held at the model's 1/2): {prefactor.text()}; on the calibration "
              f"rows it scores a log error of {fmt.number(measured_k.cluster.log_rms, 3)} against "
              f"{fmt.number(calibration.cluster.log_rms, 3)} at the fitted k.")
    return lines + [
        f"The local law ({form}, weighted) is fitted on the {len(rheology)} plane-shear runs; A (cooperative) and k "
        f"(cluster) on {', '.join(calibration_rows)} together, under that law: "
        f"{calibration.parameter_text('cooperative')}, {calibration.parameter_text('cluster')}. Then the other "
        "full-height rows are "
        "predicted with no refit; each cell is the log error, the RMS of log10(I_model/I_DEM) over the row's "
        "scored strips (lower is better)." + with_k, "", table(pd.DataFrame(rows))]
