"""`lmpgran reproduce`: the paper's results from real runs, in one Markdown report with figures.

Every number in the report is measured in its output directory. The report opens with the
verdicts (each of the paper's claims: our value, its error bar, agree, disagree or unresolved
at 2σ, and the points it rests on) and a one-paragraph summary; the measurements and the
machinery follow.
"""
from __future__ import annotations

import json
import time
from pathlib import Path

import pandas as pd

from ..analysis import figures as analysis_figures
from ..analysis.clusters import fit_length_scaling, fit_size_distribution
from ..continuum import fit_local
from ..continuum.rheology import fit_rheology, select_rheology
from ..errors import InputError
from ..provenance import __version__, git_state, version_matches
from ..rundir import DUMP_FILE, RUN_RECORD, read_scene, write_text
from ..simulate.results import result_of
from ..study import run_complete
from .machinery import describe_cost, run_cost, section_accuracy, section_provenance, section_scene_needs
from .measure import AlphaFit, alpha_from_points, cutoff_scaling, finite_size_points, plane_shear_clusters, \
    plane_shear_prefactor, wall_comparisons
from .plans import PAPER, PAPER_I_RANGE, PROFILE_RUN, QUICK, Plan, case_of, plan_studies, profile_run, run_studies
from .shear import (section_alpha, section_cluster_sizes, section_contacts, section_fig1, section_fig2,
                    section_fig4, section_finite_size, section_rheology)
from .verdicts import Claim, misfit, ranking_claims, read_causes, section_verdicts
from .walls import (cluster_length_claims, flowing_runs, is_flow_check, section_flow_checks, measure_cluster_lengths, measure_length_scales, one_per_row,
                    section_calibration, section_cluster_lengths, section_prediction, section_walls,
                    section_xi_over_ell, xi_ell_claim)

#: The lmpgran checkout: a report written into its docs/ must come from a clean tree.
CHECKOUT = Path(__file__).resolve().parents[2]


def check_clean(out: Path, allow_dirty: bool, checkout: Path = CHECKOUT) -> dict:
    """The checkout's git state; refuses (InputError) to write into its ``docs/`` from a tree with
    uncommitted changes unless ``allow_dirty``, since such a report cannot be regenerated."""
    state = git_state(checkout)
    inside_docs = Path(out).resolve().is_relative_to((checkout / "docs").resolve())
    if inside_docs and state["dirty"] and not allow_dirty:
        raise InputError(f"--out: {out} is inside {checkout / 'docs'} and the checkout has uncommitted changes; "
                         "commit them first (a report in docs/ must name the commit that makes it again), "
                         "or pass --allow-dirty")
    return state


def _where(root: Path, out: Path) -> str:
    """Where a study's jobs are, as the report says it: relative to the report, never absolute
    (and through a symbolic link, if ``out/study/<name>`` is one to the runs of another directory)."""
    try:
        return f"jobs in `{Path(root).absolute().relative_to(Path(out).absolute())}/jobs`"
    except ValueError:
        return "jobs in the study's own root"


def _version_at(state: dict) -> str:
    """The installed version, with a space, when it was built from the checkout's commit; else
    nothing (an editable install keeps the version of the commit it was installed at)."""
    return f"{__version__} " if version_matches(__version__, state["commit"]) else ""


def rheology_claims(rheology: pd.DataFrame) -> list[Claim]:
    """μ0 and b of the paper's line over its I range (dof: runs − 2)."""
    low, high = float(rheology["I"].min()), float(rheology["I"].max())
    try:
        line = fit_rheology(rheology["I"], rheology["mu"], rheology["mu_err"], form="line", I_range=PAPER_I_RANGE)
        best, _ = select_rheology(rheology["I"], rheology["mu"], rheology["mu_err"], I_range=PAPER_I_RANGE)
    except InputError as exc:
        return [Claim(name, float("nan"), float("nan"), PAPER[name], note=str(exc)) for name in ("mu0", "b")]
    note = (f"a line over the paper's range 5e-4 ≤ I ≤ 0.1; runs span {low:.2g}–{high:.2g} ({line.n} runs); "
            f"the forms' AIC chooses: {best}")
    return [Claim("μ0", line.mu0, line.mu0_err, PAPER["mu0"], note=note, dof=line.n - 2),
            Claim("b", line.b, line.b_err, PAPER["b"], note=note, dof=line.n - 2)]


def alpha_claims(alpha: AlphaFit, alpha_cutoff) -> list[Claim]:
    used = alpha.points[alpha.points["use"]]
    unused = alpha.points[~alpha.points["use"]]
    fit = alpha.fit
    claims = [Claim("α (grain-weighted ⟨ℓ⟩, finite-size rule)", fit.alpha if fit else float("nan"),
                    fit.alpha_err if fit else float("nan"), PAPER["alpha"], dof=fit.dof if fit else 0,
                    note=f"{len(used)} points where ⟨ℓ⟩_w agrees at the two largest sizes"
                         + (f" (I = {', '.join(f'{i:.3g}' for i in used['I'])})" if len(used) else ""),
                    left_out="; ".join(f"I = {r['I']:.3g}: {r['status']}" for _, r in unused.iterrows()),
                    rejected=misfit(fit.chi2_dof, fit.dof, "a power law ⟨ℓ⟩_w ∝ I^−α") if fit else "")]
    claims.append(Claim("α (cutoff ℓc)", alpha_cutoff.alpha if alpha_cutoff else float("nan"),
                        alpha_cutoff.alpha_err if alpha_cutoff else float("nan"), PAPER["alpha"],
                        dof=alpha_cutoff.dof if alpha_cutoff else 0,
                        note=f"{alpha_cutoff.dof + 2} runs with a resolved cutoff" if alpha_cutoff
                        else "fewer than two resolved cutoffs",
                        rejected=misfit(alpha_cutoff.chi2_dof, alpha_cutoff.dof, "a power law ℓc ∝ I^−α")
                        if alpha_cutoff else ""))
    return claims


def size_fit_or_none(lengths):
    try:
        return fit_size_distribution(lengths)
    except InputError:  # too few clusters for a fit: the points are plotted alone
        return None


def refuse_unfinished(studies) -> None:
    """An InputError naming the plan's unfinished runs, before any part of a report is written."""
    missing = [f"{study.name}/{job.label}" for study in studies for job in study.jobs if not run_complete(job)]
    if missing:
        shown = ", ".join(missing[:5]) + (f" and {len(missing) - 5} more" if len(missing) > 5 else "")
        raise InputError(f"reproduce: {len(missing)} run(s) of the plan are not finished ({shown}); no report "
                         "was written: run them (lmpgran study run FILE, or reproduce without --full), then "
                         "build the report again")


def reproduce(out: str | Path, *, plan: Plan = QUICK, workers: int = 2, run: bool = True,
              accuracy: bool = True, progress: bool = True, studies=None, allow_dirty: bool = False) -> Path:
    """Run (or collect) everything behind the paper's results; write ``out/report.md``.

    ``studies`` (loaded studies, e.g. a submission's manifest) replace the plan's study files;
    the report is then built from their finished jobs in place. Rerunning skips the finished
    runs and resumes the killed ones, so a plan may run in pieces. Writing into the checkout's
    ``docs/`` needs a clean tree, or ``allow_dirty`` (:func:`check_clean`).
    """
    out = Path(out)
    state = check_clean(out, allow_dirty)
    started = time.perf_counter()
    studies = studies if studies is not None else plan_studies(plan, out)
    studies = run_studies(plan, out, workers=workers, run=run, progress=progress, studies=studies)
    refuse_unfinished(studies)  # no report from part of the runs: every verdict names its runs
    figures = out / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    jobs_done = [job for study in studies for job in study.jobs if run_complete(job)]
    if plan.profile_case is None:
        fig1 = profile_run(plan, out, progress=progress)
    else:
        fig1 = next((result_of(j.directory) for j in jobs_done if case_of(j) == plan.profile_case), None)
        if fig1 is None:
            raise InputError(f"study: no finished {plan.profile_case!r} job for Fig. 1")
    plane = [j for j in jobs_done if j.scene.kind == "plane-shear"]
    rheology_dirs = [j.directory for j in plane if case_of(j) == plan.rheology_case]
    shear_dirs = [j.directory for j in plane if case_of(j) in plan.cluster_cases]
    wall_jobs = [j for j in jobs_done if j.scene.kind != "plane-shear" and not is_flow_check(j.label)]
    flow_checks = [j for j in jobs_done if j.scene.kind != "plane-shear" and is_flow_check(j.label)]

    body = section_fig1(fig1, figures)
    sweep = plane_shear_clusters(shear_dirs)
    rheology = sweep if rheology_dirs == shear_dirs else plane_shear_clusters(rheology_dirs)
    fit = fit_local(rheology["I"].to_numpy(), rheology["mu"].to_numpy(), rheology["mu_err"].to_numpy())
    body += section_fig2(sweep, figures)
    # Every plane-shear run once (the rheology and cluster cases may share runs).
    everything = (sweep if rheology is sweep else
                  pd.concat([rheology, sweep], ignore_index=True).drop_duplicates(subset="dir", ignore_index=True))
    body += section_finite_size(everything)
    rheology_lines, fitted = section_rheology(rheology)
    fitted_law = fitted.law if fitted is not None else None
    body += rheology_lines + section_contacts(rheology_dirs, figures)
    size_fits = [size_fit_or_none(lengths) for lengths in sweep["lengths"]]
    sizes = sorted(set(sweep["grains"]))
    named = [(f"I = {r['I']:.3g}" + (f", {r['grains']} grains" if len(sizes) > 1 else ""), r["lengths"], f)
             for (_, r), f in zip(sweep.iterrows(), size_fits)]
    analysis_figures.cluster_pdf([n for n, (_, r) in zip(named, sweep.iterrows()) if r["grains"] == sizes[-1]]
                                 if len(sizes) > 1 else named, figures / "fig4a_cluster_pdf.png")
    scaling = {per: fit_length_scaling(sweep["I"], sweep[f"ell_{per}"], errors=sweep[f"ell_{per}_err"])
               for per in ("grain", "cluster")}
    if len(sizes) > 1:  # one series per box size, each with its own fit
        per_size = {f"⟨ℓ⟩_w, {n} grains": sweep[sweep["grains"] == n] for n in sizes}
        analysis_figures.length_vs_inertial_number(
            {label: runs["I"] for label, runs in per_size.items()},
            {label: (runs["ell_grain"], fit_length_scaling(runs["I"], runs["ell_grain"], errors=runs["ell_grain_err"])
                     if len(runs) >= 2 else None) for label, runs in per_size.items()},
            figures / "fig4b_mean_length.png", errors={label: runs["ell_grain_err"] for label, runs in per_size.items()})
    else:
        analysis_figures.length_vs_inertial_number(
            sweep["I"], {"⟨ℓ⟩ weighted by grains": (sweep["ell_grain"], scaling["grain"]),
                         "⟨ℓ⟩ over clusters": (sweep["ell_cluster"], scaling["cluster"])},
            figures / "fig4b_mean_length.png",
            errors={"⟨ℓ⟩ weighted by grains": sweep["ell_grain_err"], "⟨ℓ⟩ over clusters": sweep["ell_cluster_err"]})
    # The caption's law is fitted on the runs of the table it sits under (not the rheology sweep).
    sweep_fit = fit if rheology is sweep else fit_local(*(sweep[c].to_numpy() for c in ("I", "mu", "mu_err")))
    body += section_fig4(sweep, scaling, sweep_fit)
    alpha = alpha_from_points(finite_size_points(everything), everything)
    body += section_alpha(alpha) + section_cluster_sizes(sweep, size_fits, figures)

    # Figs. 6-8 and the length scales: flowing runs, one per Table 1 row for the ⟨ξ⟩/⟨ℓ⟩ claim.
    comparisons, no_profile = wall_comparisons([(j.label, j.directory) for j in wall_jobs], fitted_law)
    heights = {j.label: j.scene.height for j in wall_jobs}
    flowing, not_flowing = flowing_runs(comparisons)
    scales = measure_length_scales(flowing)
    per_row, not_pooled = one_per_row(flowing, heights)
    left_out = {**no_profile, **not_flowing}
    body += section_flow_checks(flow_checks) + section_walls(comparisons, left_out, scales, figures)
    body += section_calibration(comparisons, fitted)
    body += section_xi_over_ell(scales, heights, {**left_out, **not_pooled})
    inside = measure_cluster_lengths(flowing, {j.label: j.directory for j in wall_jobs})
    body += section_cluster_lengths(inside, alpha.fit or scaling["grain"], figures)
    body += section_prediction(rheology, per_row, plan.calibration_rows, fitted.form if fitted else "line",
                               plane_shear_prefactor(alpha.points))

    claims = (rheology_claims(rheology) + alpha_claims(alpha, cutoff_scaling(sweep, size_fits))
              + [xi_ell_claim({label: scales[label] for label, _ in per_row}, {**left_out, **not_pooled})]
              + ranking_claims(per_row, {**not_flowing, **not_pooled}) + cluster_length_claims(inside))
    tail = section_scene_needs()
    accuracy_dir = out / "accuracy"
    if accuracy:
        tail += section_accuracy(accuracy_dir, plan.accuracy, figures)
    # The plan's own runs only: its studies' jobs (wherever they live), the separate Fig. 1 run and
    # the speed-against-error runs; never another plan's jobs that share this directory.
    own = [job.rundir.record_file for job in jobs_done]
    own += [out / PROFILE_RUN / RUN_RECORD] if plan.profile_case is None else []
    own += list(accuracy_dir.rglob(RUN_RECORD)) if accuracy else []
    paths = {p.resolve() for p in own if p.is_file()}
    records = [json.loads(p.read_text()) for p in paths]
    cost = run_cost(records)
    tail += ["", f"Cost: {describe_cost(cost)}; this report took {time.perf_counter() - started:.0f} s to build, "
                 "reusing the runs already finished here."]
    archived = [p for p in paths if read_scene(p.parent).dump_every is not None and not (p.parent / DUMP_FILE).exists()]
    if archived:
        tail += ["", f"{len(archived)} of the {len(paths)} runs are archived copies (`lmpgran archive`): their "
                     "snapshots were measured where they ran, and those kept measurements are what this report read."]
    tail += section_provenance(records)
    commit = (state["commit"] or "no commit")[:12] + (" (dirty)" if state["dirty"] else "")
    head = [f"# lmpgran reproduction of Kharel & Rognon ({plan.name})", "",
            f"lmpgran {_version_at(state)}at commit {commit}. Every number below was measured from the runs of "
            + ", ".join(f"study {s.name} ({_where(s.root, out)})" for s in studies)
            + f"; {describe_cost(cost)}."]
    lines = head + section_verdicts(claims, read_causes(out)) + body + tail
    report = out / "report.md"
    write_text(report, "\n".join(lines) + "\n")
    return report

