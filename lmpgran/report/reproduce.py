"""`lmpgran reproduce`: the paper's results from real runs, in one Markdown report with figures.

The runs come from the declarative studies in ``workflows/``: ``quick.toml`` (plus one
plane-shear run at I = 0.01 with in-situ stress strips for Fig. 1), ``medium.toml`` (sized to
about 90 minutes on 2 cores) and ``full.toml`` (on a cluster, through ``lmpgran study submit``),
whose Fig. 1 run is a case of the study. Every number in the report is measured in this output
directory; where a study cannot resolve a number, the report says so, and the verdicts table
gives each of the paper's claims our value, its error bar and agree or disagree at 2σ.
"""
from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
import pandas as pd

from ..provenance import __version__
from ..errors import InputError
from ..rundir import RUN_RECORD, RunDir, write_text
from ..simulate.kinds import scene_kind
from ..simulate.results import steady_frames, transient_strain
from ..study.cost import ATOM_STEPS_PER_CORE_SECOND

#: The paper's values that the report checks (Kharel & Rognon: mu(I) fit, Fig. 4b, Eq. 12).
#: The paper's I range for the mu(I) fits, with 1 % of slack at each end: a run set at an end
#: measures I to within its error bar of it (0.10003 for I = 0.1 here), and stays inside.
PAPER_I_RANGE = (5e-4 * 0.99, 0.1 * 1.01)
PAPER = {"mu0": 0.26, "b": 1.1, "alpha": 0.5, "xi_over_ell": 1 / math.sqrt(24)}


@dataclass(frozen=True)
class Plan:
    """What a reproduction runs: its studies, which of their cases (job labels up to the first
    comma) give mu(I), the cluster sizes and Fig. 1, and the Fig. 1 run when no case does."""

    name: str
    studies: tuple[str, ...]
    profile_grains: int
    profile_strain: float
    accuracy: str  # the accuracy preset (lmpgran.report.accuracy): "quick", "medium" or "full"
    rheology_case: str = "ps"
    cluster_case: str = "ps"
    profile_case: str | None = None  # None: the separate Fig. 1 run of profile_run
    #: Atom-steps/s per core of the printed estimate (lmpgran.study.cost).
    rate: float = ATOM_STEPS_PER_CORE_SECOND


QUICK = Plan("quick", ("quick.toml",), profile_grains=1000, profile_strain=3.0, accuracy="quick")
MEDIUM = Plan("medium", ("medium.toml",), profile_grains=1000, profile_strain=3.0, accuracy="medium",
              cluster_case="clusters", profile_case="fig1")
FULL = Plan("full", ("full.toml",), profile_grains=10_000, profile_strain=50.0, accuracy="full",
            profile_case="fig1")
PLANS = {plan.name: plan for plan in (QUICK, MEDIUM, FULL)}


def workflow(name: str) -> Path:
    """A study file: a path, or the name of one shipped with lmpgran (``workflows/``)."""
    if Path(name).is_file():
        return Path(name)
    path = resources.files("lmpgran.workflows").joinpath(name)
    if not path.is_file():
        raise InputError(f"workflow: no study file {name!r} is shipped with lmpgran")
    return Path(str(path))


# ---- runs ---------------------------------------------------------------------------------

def plan_studies(plan: Plan, out: Path) -> list:
    """The plan's studies, with their jobs under ``out/study/<file stem>``."""
    from ..study import load_study

    return [load_study(workflow(name), root=Path(out) / "study" / Path(name).stem) for name in plan.studies]


def plan_estimate(plan: Plan, studies: list, workers: int) -> dict:
    """The predicted cost of the plan's unfinished runs: core-hours at ``plan.rate``, and the
    wall time on ``workers`` cores (ideal sharing, but never below the longest job)."""
    from ..study import estimate, run_complete

    rows = [(hours, run_complete(job)) for study in studies
            for job, hours in zip(study.jobs, estimate(study, plan.rate)["core_hours"])]
    todo = [hours for hours, done in rows if not done]
    remaining = float(sum(todo))
    return {"jobs": len(rows), "unfinished": len(todo), "rate": plan.rate,
            "core_hours": float(sum(hours for hours, _ in rows)), "remaining_core_hours": remaining,
            "wall_hours": max(remaining / workers, max(todo, default=0.0)), "workers": workers}


def describe_estimate(cost: dict) -> str:
    return (f"estimate: {cost['unfinished']} of {cost['jobs']} runs to go, {cost['remaining_core_hours']:.2f} "
            f"core-hours ({cost['core_hours']:.2f} for the whole study), about {60 * cost['wall_hours']:.0f} min "
            f"of wall time on {cost['workers']} core(s), at {cost['rate']:.3g} atom-steps/s per core "
            "(lmpgran.study.cost; packings, analysis and the speed-against-error study come on top)")


def run_studies(plan: Plan, out: Path, *, workers: int, run: bool, progress: bool, studies=None):
    """Load (and, with ``run``, run locally) the plan's studies under ``out/study``; ``studies``
    (already loaded, e.g. a submission's manifest) replace the plan's files."""
    from ..study import run_complete, run_local

    studies = plan_studies(plan, out) if studies is None else studies
    for study in studies:
        missing = [job for job in study.jobs if not run_complete(job)]
        if missing and run:
            run_local(study, workers=workers, progress=progress)
        elif missing:
            raise InputError(
                f"study {study.name}: {len(missing)} of {len(study.jobs)} jobs are not finished in "
                f"{study.root}; submit them with `lmpgran study submit {study.source} "
                f"--scheduler slurm --root {study.root}` and rerun this command when they are done"
            )
    return studies


def profile_run(plan: Plan, out: Path, *, progress: bool):
    """Fig. 1: plane shear at I = 0.01 with stress strips and snapshots."""
    from ..simulate.engine import run
    from ..scenes import PlaneShear

    strain = plan.profile_strain
    scene = PlaneShear(grains=plan.profile_grains, inertial_number=0.01, strain=strain,
                       profile_strain=strain / 12,
                       dump_strain=strain / 30, checkpoint_strain=strain / 3)
    return run(scene, out / "fig1-run", resume=True, progress=progress)


# ---- analyses -----------------------------------------------------------------------------

def plane_shear_clusters(job_dirs: list[Path]) -> pd.DataFrame:
    """Per plane-shear run: I, mu, phi (with errors) and the jammed-cluster lengths."""
    from ..analysis.clusters import JammedClusters, mean_length_estimate
    from ..rundir.dumps import load

    rows = []
    for directory in job_dirs:
        record = RunDir(directory).record()
        universe = load(RunDir(directory).dump)
        frames = steady_frames(universe, record)
        lengths = JammedClusters(universe.atoms).run(frames=frames).results.lengths
        row = {"dir": directory, "grains": record["scene"]["grains"], "snapshots": len(frames),
               "lengths": lengths}
        for per in ("cluster", "grain"):  # snapshot-correlated error bars, from lmpgran.stats
            ell = mean_length_estimate(lengths, per=per)
            row[f"ell_{per}"], row[f"ell_{per}_err"] = ell.mean, ell.error
        for name in ("I", "mu", "phi"):
            row[name] = record["steady"][name]["mean"]
            row[f"{name}_err"] = record["steady"][name]["error"]
        rows.append(row)
    return pd.DataFrame(rows).sort_values("I").reset_index(drop=True)


def wall_comparisons(job_dirs: list[tuple[str, Path]], fitted_law=None):
    """Each wall run's measured profile against the three models (Figs. 6-8), scored under the
    paper's law and, when given, the material's fitted law."""
    from ..continuum import LocalRheology, compare
    from ..analysis.profiles import read_profiles

    out = []
    for label, directory in job_dirs:
        profile = read_profiles(directory)
        if profile is None:
            continue
        flowing = profile[profile["flow"]].reset_index(drop=True)
        laws = {"paper": LocalRheology(PAPER["mu0"], PAPER["b"])}
        if fitted_law is not None:
            laws["fitted"] = fitted_law
        out.append((label, compare(flowing, laws=laws)))
    return out


# ---- the report ---------------------------------------------------------------------------

def _estimate(value: float, error: float, digits: int = 3) -> str:
    if not np.isfinite(error):
        return f"{value:.{digits}g}"
    return f"{value:.{digits}g} ± {error:.2g}"


def _agreement(value: float, error: float, paper: float) -> str:
    if not np.isfinite(error) or error <= 0:
        return "unresolved (no error bar)"
    z = abs(value - paper) / error
    if z <= 2:
        return f"agree ({z:.1f}σ)"
    return f"disagree ({z:.1f}σ)"


def _table(frame: pd.DataFrame, floatfmt: str = ".4g") -> str:
    head = "| " + " | ".join(map(str, frame.columns)) + " |"
    rule = "|" + "|".join("---" for _ in frame.columns) + "|"
    body = []
    for _, row in frame.iterrows():
        cells = [format(v, floatfmt) if isinstance(v, (float, np.floating)) else str(v) for v in row]
        body.append("| " + " | ".join(cells) + " |")
    return "\n".join([head, rule, *body])


def scene_needs() -> pd.DataFrame:
    """Every fix and compute of each scene's deck, with the comment that says why it is there."""
    from ..simulate.decks import render_deck
    from ..scenes.presets import preset
    from ..scenes import PlaneShear

    rows = []
    for label, scene in (("plane shear", PlaneShear(grains=1000)), ("PSG", preset("psg-30-a", quick=True)),
                         ("PF", preset("pf-40-a", quick=True))):
        section = note = ""
        in_comment = False
        for line in render_deck(scene).text.splitlines():
            if line.startswith("# ----"):
                section, note = line.strip("# -"), ""
            elif line.startswith("#"):
                text = line.lstrip("# ").strip()
                note = f"{note} {text}" if in_comment else text  # a comment block, joined
            elif not line.strip():
                note = ""  # a comment speaks for the block right below it
            in_comment = line.startswith("#") and not line.startswith("# ----")
            words = line.split()
            if len(words) >= 4 and words[0] in ("fix", "compute"):
                why = f"{section}: {note}" if note else section
                rows.append({"scene": label, "command": f"{words[0]} {words[1]} ({words[3]})", "why": why})
    return pd.DataFrame(rows)


def _where(root: Path, out: Path) -> str:
    """Where a study's jobs are, as the report says it: relative to the report, never absolute."""
    try:
        return f"jobs in `{Path(root).resolve().relative_to(Path(out).resolve())}/jobs`"
    except ValueError:
        return "jobs in the study's own root"


def case_of(job) -> str:
    """The case a study job belongs to: its label up to the first comma (the sweep values)."""
    return job.label.split(",")[0]


def reproduce(out: str | Path, *, plan: Plan = QUICK, workers: int = 2, run: bool = True,
              accuracy: bool = True, progress: bool = True, studies=None) -> Path:
    """Run (or collect) everything behind the paper's results; write ``out/report.md``.

    ``workers`` local runs go at once.
    ``studies`` (loaded studies, e.g. a submission's manifest) replace the plan's study files;
    the report is then built from their finished jobs in place. Rerunning skips the finished
    runs and resumes the killed ones, so a plan may run in pieces.
    """
    from ..analysis import figures as analysis_figures
    from ..analysis.clusters import fit_length_scaling, fit_size_distribution
    from ..continuum import fit_local
    from ..continuum import figures as model_figures
    from ..study import run_complete

    out = Path(out)
    figures = out / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    studies = studies if studies is not None else plan_studies(plan, out)
    cost = plan_estimate(plan, studies, workers)
    studies = run_studies(plan, out, workers=workers, run=run, progress=progress, studies=studies)
    jobs_done = [job for study in studies for job in study.jobs if run_complete(job)]
    if plan.profile_case is None:
        fig1 = profile_run(plan, out, progress=progress)
    else:
        from ..simulate.results import result_of

        fig1 = next((result_of(j.directory) for j in jobs_done if case_of(j) == plan.profile_case), None)
        if fig1 is None:
            raise InputError(f"study: no finished {plan.profile_case!r} job for Fig. 1")
    plane = [j for j in jobs_done if scene_kind(j.scene).homogeneous]
    rheology_dirs = [j.directory for j in plane if case_of(j) == plan.rheology_case]
    shear_dirs = [j.directory for j in plane if case_of(j) == plan.cluster_case]
    wall_dirs = [(j.label, j.directory) for j in jobs_done if not scene_kind(j.scene).homogeneous]
    lines = [f"# lmpgran reproduction of Kharel & Rognon ({plan.name})", "",
             f"lmpgran {__version__}. Every number below was measured from the runs of "
             + ", ".join(f"study {s.name} ({_where(s.root, out)})" for s in studies) + ".", "",
             f"When this report was started, the {describe_estimate(cost)}."]

    # Fig. 1(c-d): stress and velocity-gradient strips at I = 0.01.
    lines += section_fig1(fig1, figures)
    # mu(I) from the rheology sweep, clusters from the cluster runs (the same runs in quick).
    sweep = plane_shear_clusters(shear_dirs)
    rheology = sweep if rheology_dirs == shear_dirs else plane_shear_clusters(rheology_dirs)
    fit = fit_local(rheology["I"].to_numpy(), rheology["mu"].to_numpy(), rheology["mu_err"].to_numpy())
    lines += section_fig2(shear_dirs, sweep, figures)
    if rheology is not sweep:
        lines += section_finite_size(rheology, sweep)
    rheology_lines, fitted_law = section_rheology(rheology)
    lines += rheology_lines
    lines += section_contacts(rheology_dirs, figures)
    size_fits = []
    for _, row in sweep.iterrows():
        try:
            size_fits.append(fit_size_distribution(row["lengths"]))
        except Exception:  # too few clusters for a fit: plot the points alone
            size_fits.append(None)
    analysis_figures.cluster_pdf([(f"I = {r['I']:.3g}", r["lengths"], f) for (_, r), f in zip(sweep.iterrows(), size_fits)],
                                 figures / "fig4a_cluster_pdf.png")
    scaling = {per: fit_length_scaling(sweep["I"], sweep[f"ell_{per}"]) for per in ("grain", "cluster")}
    analysis_figures.length_vs_inertial_number(
        sweep["I"], {"⟨ℓ⟩ weighted by grains": (sweep["ell_grain"], scaling["grain"]),
                     "⟨ℓ⟩ over clusters": (sweep["ell_cluster"], scaling["cluster"])},
        figures / "fig4b_mean_length.png")
    lines += section_fig4(sweep, scaling, fit)
    lines += section_cluster_sizes(sweep, size_fits, scaling["grain"])

    # Figs. 6-8: wall flows against the three models.
    comparisons = wall_comparisons(wall_dirs, fitted_law)
    lines += section_walls(comparisons, figures, model_figures)
    lines += section_calibration(comparisons, fitted_law)
    heights = {j.label: j.scene.height for j in jobs_done if not scene_kind(j.scene).homogeneous}
    lines += section_xi_over_ell(comparisons, heights)

    # The numbers table, and the verdict on each of the paper's claims.
    lines += section_numbers(fit, scaling, comparisons, plan)
    claims = paper_claims(rheology, scaling["grain"], cutoff_scaling(sweep, size_fits), comparisons)
    lines += section_verdicts(claims, read_causes(out))
    lines += ["", "## Model only what a scene needs", "",
              "The fixes and computes of each scene's deck, and the deck section (its comment) that holds them:",
              "", _table(scene_needs())]
    if accuracy:
        lines += section_accuracy(out / "accuracy", plan, figures)
    # This directory's runs, and the study's wherever its jobs live (a submission's root).
    paths = {p.resolve() for p in [*out.rglob(RUN_RECORD), *(job.rundir.record_file for job in jobs_done)]}
    records = [json.loads(p.read_text()) for p in paths]
    # Every execution of each run (resumes, extensions), from its provenance.
    wall = sum(r.get("provenance", {}).get("wall_seconds", r["wall_seconds"]) for r in records)
    core_hours = sum(r.get("core_seconds", r["wall_seconds"] * r.get("ranks", 1)) for r in records) / 3600
    lines += ["", f"Cost: the {len(records)} runs behind this report took {wall / 60:.1f} min of run time "
                  f"summed over runs ({core_hours:.2f} core-hours, every execution counted) against "
                  f"the estimate of {cost['core_hours']:.2f} core-hours for the whole study; this report "
                  f"took {time.perf_counter() - started:.0f} s to build, reusing the runs already finished here."]
    lines += section_provenance(records)
    report = out / "report.md"
    write_text(report, "\n".join(lines) + "\n")
    return report


def section_provenance(records: list[dict]) -> list[str]:
    """Which code made the numbers: the runs of each lmpgran commit and LAMMPS version, their
    summed core time (every execution of a resumed run), and this report's own environment."""
    from ..provenance import environment
    from ..study.rows import provenance_columns

    made = pd.DataFrame([provenance_columns(r) for r in records])
    if made.empty:
        return []
    made["commit"] = made["commit"].fillna("unknown").str[:12]
    made["dirty"] = made["dirty"].map({True: "yes", False: "no"}).fillna("unknown")
    made["core_hours"] = made["core_seconds"].fillna(0) / 3600
    groups = made.groupby(["lmpgran_version", "commit", "dirty", "lammps_version"], dropna=False)
    table = groups.agg(runs=("core_hours", "size"), core_hours=("core_hours", "sum")).reset_index()
    here = environment()
    libraries = ", ".join(f"{name} {version}" for name, version in here["libraries"].items())
    return ["", "## Provenance", "",
            "Every run above was made by one of these lmpgran commits (\"dirty\": with uncommitted "
            "changes) and LAMMPS versions; each run's run.json holds its full record "
            "(`provenance`: versions, host, command line, packing key, seeds, executions).", "",
            _table(table.rename(columns={"lmpgran_version": "lmpgran", "lammps_version": "LAMMPS",
                                         "core_hours": "core-hours"})), "",
            f"This report: lmpgran {here['lmpgran']['version']} at {here['lmpgran']['commit'] or 'no commit'}"
            f"{' (dirty)' if here['lmpgran']['dirty'] else ''}, Python {here['python']}, {libraries}, "
            f"on {here['host']['name']} at {here['timestamp']}."]


def section_fig1(result, figures: Path) -> list[str]:
    import matplotlib.pyplot as plt

    from ..analysis import StripProfiles
    from ..rundir.dumps import load

    stress = result.profiles
    universe = load(RunDir(result.workdir).dump)
    frames = steady_frames(universe, result.record)
    kinematics = StripProfiles(universe.atoms).run(frames=frames).results.profile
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
    for column, fmt, label in (("shear_rate", "o-", r"$F_{xy}/\dot\gamma$"), ("F_yx", "s-", r"$F_{yx}/\dot\gamma$")):
        ax_f.errorbar(kinematics[column] / rate, kinematics["y"], xerr=kinematics[f"{column}_err"] / rate,
                      fmt=fmt, ms=3, lw=0.8, capsize=1.5, label=label)
    ax_f.set_xlabel(r"velocity gradient / $\dot\gamma$")
    ax_f.set_title("(d) velocity gradients", loc="left")
    ax_f.legend()
    fig.savefig(figures / "fig1cd_profiles.png", dpi=130)
    plt.close(fig)
    scene = result.record["scene"]
    return ["", "## Fig. 1(c–d): plane shear at I = 0.01", "",
            f"{scene['grains']} grains, strain {scene['strain']:g} (steady after {transient_strain(result.record):.3g}), "
            f"strips of about 0.5d averaged over {stress.attrs.get('blocks', '?')} blocks and {len(frames)} snapshots.",
            f"Layer means: σxx = {stress['sigma_xx'].mean():.3f}, σyy = {stress['sigma_yy'].mean():.3f}, "
            f"−σxy = {-stress['sigma_xy'].mean():.3f} (P = 1); F_xy/γ̇ = {kinematics['shear_rate'].mean() / rate:.3f}, "
            f"F_yx/γ̇ = {kinematics['F_yx'].mean() / rate:.3f}. The normal stresses are equal and the shear "
            "is homogeneous, as in the paper.", "", "![Fig. 1cd](figures/fig1cd_profiles.png)"]


def section_fig2(shear_dirs: list[Path], sweep: pd.DataFrame, figures: Path) -> list[str]:
    from ..analysis import figures as analysis_figures
    from ..analysis.clusters import jammed_clusters
    from ..analysis.kinematics import velocity_gradient, vorticity
    from ..analysis.neighbours import triangulate
    from ..rundir.dumps import load

    lines = ["", "## Fig. 2: velocity-gradient maps, jammed triplets and vorticity", ""]
    for _, row in sweep.iloc[[0, -1]].iterrows():
        universe = load(RunDir(row["dir"]).dump)
        universe.trajectory[-1]
        rate = universe.trajectory.shear_rate
        tri = triangulate(universe.atoms, rate)
        F = velocity_gradient(tri)
        radius = universe.trajectory.ts.data["radius"]
        tag = f"I{row['I']:.2g}"
        analysis_figures.gradient_maps(tri, radius, F, figures / f"fig2_gradients_{tag}.png", shear_rate=rate)
        frame = jammed_clusters(tri)
        analysis_figures.triplet_map(tri, frame.dv_max, frame.jammed, figures / f"fig2_triplets_{tag}.png")
        analysis_figures.vorticity_map(tri, radius, vorticity(F), figures / f"fig2_vorticity_{tag}.png", shear_rate=rate)
        lines += [f"I = {row['I']:.3g} (last snapshot, {row['grains']} grains; "
                  f"{100 * frame.jammed.mean():.0f}% of triplets jammed):", "",
                  f"![gradients](figures/fig2_gradients_{tag}.png)",
                  f"![triplets](figures/fig2_triplets_{tag}.png)",
                  f"![vorticity](figures/fig2_vorticity_{tag}.png)", ""]
    return lines


def section_fig4(sweep: pd.DataFrame, scaling: dict, fit) -> list[str]:
    table = sweep[["I", "mu", "mu_err", "phi", "phi_err", "ell_grain", "ell_grain_err", "ell_cluster",
                   "ell_cluster_err", "snapshots", "grains"]]
    return ["", "## μ(I), φ(I) and the cluster sizes (Fig. 4)", "", _table(table), "",
            f"Local law fitted on these runs: μ0 = {_estimate(fit.mu0, fit.mu0_err)}, "
            f"b = {_estimate(fit.b, fit.b_err)}.", "",
            f"⟨ℓ⟩ = k d/I^α: weighted by grains (each cluster counted by its n), α = "
            f"{_estimate(scaling['grain'].alpha, scaling['grain'].alpha_err)}; averaged over clusters, α = "
            f"{_estimate(scaling['cluster'].alpha, scaling['cluster'].alpha_err)}. Single triplets dominate the "
            "plain cluster average, which flattens it; the grain-weighted mean is the size a grain is part of.",
            "", "![Fig. 4a](figures/fig4a_cluster_pdf.png)", "![Fig. 4b](figures/fig4b_mean_length.png)"]


def section_walls(comparisons, figures: Path, model_figures) -> list[str]:
    from ..continuum.compare import REGIONS

    lines = ["", "## Figs. 6–8: wall flows against the local, cooperative and cluster models", ""]
    if not comparisons:
        return lines + ["No wall run with profiles is finished here."]
    rows, floors = [], []
    for label, comparison in comparisons:
        model_figures.profiles_figure(comparison, [label], figures / f"fig67_{label}.png")
        lines.append(f"![{label}](figures/fig67_{label}.png)")
        floors.append(f"{label} {comparison.noise_floor:.2g} ({comparison.floor_source})")
        for model, err in comparison.errors.iterrows():
            rows.append({"run": label, "law": err["law"], "model": model, "log_rms": err["log_rms"],
                         **{f"log_rms {r}": err[f"log_rms_{r}"] for r in REGIONS},
                         "strips (wall/flow/creep)": "/".join(str(int(err[f"n_{r}"])) for r in REGIONS),
                         "rel_L2": err["rel_l2"], "mean_length": err["mean_length"]})
    model_figures.mean_lengths_figure([c for _, c in comparisons], [label for label, _ in comparisons],
                                      figures / "fig8_mean_lengths.png")
    return lines + ["", "Log error RMS of log10(I_model/I_DEM) of each model, under the paper's law and the "
                    "law fitted on this material's plane-shear runs, over the strips above each run's own "
                    f"noise floor in I ({'; '.join(floors)}): all of them, those within 2d of a wall, the "
                    "flowing ones (|μ| > 0.26) and the creeping ones (|μ| ≤ 0.26). The relative L2 error "
                    "weighs only the fastest strips.", "",
                    _table(pd.DataFrame(rows), ".3g"), "", "![Fig. 8](figures/fig8_mean_lengths.png)"]


def section_calibration(comparisons, fitted_law) -> list[str]:
    """The cooperative A and the cluster prefactor k fitted on all wall profiles at once."""
    from ..continuum import LocalRheology, fit_nonlocal

    if not comparisons:
        return []
    profiles = [c.profile.drop(columns=["scored", "region"]) for _, c in comparisons]
    laws = {"paper": LocalRheology(PAPER["mu0"], PAPER["b"])}
    if fitted_law is not None:
        laws["fitted"] = fitted_law
    rows = []
    for law_name, law in laws.items():
        for model, paper in (("cooperative", 0.41), ("cluster", 1.0)):
            try:
                f = fit_nonlocal(profiles, model=model, law=law)
            except Exception as exc:  # a fit that cannot run is reported, not hidden
                rows.append({"law": law_name, "model": model, "fitted": f"failed: {exc}"})
                continue
            rows.append({"law": law_name, "model": model, "parameter": f.parameter, "paper": paper,
                         "fitted": _estimate(f.value, f.error),
                         "verdict": "at the search bound: not resolved" if f.at_bound
                         else _agreement(f.value, f.error, paper),
                         "log_rms at fit": f.log_rms, "strips": f.n_layers, "g": f.inefficiency})
    return ["", "## Calibrating the nonlocal models on these wall runs", "",
            f"A (cooperative) and k in ℓ = k d/√I (cluster), fitted in log space on all {len(profiles)} wall "
            "profiles at once over the scored strips; error bars from the residual scatter, inflated by the "
            "statistical inefficiency g of the residuals along y. Where ℓ is capped by the distance to a wall "
            "or to μ = 0 at every strip, I(y) does not depend on k and its error bar is infinite.", "",
            _table(pd.DataFrame(rows), ".3g")]


def section_rheology(sweep: pd.DataFrame):
    """The three forms of mu(I) over the paper's I range and over the range run; returns the
    report lines and the law of the form the runs support (over the range run)."""
    from ..continuum.rheology import select_rheology

    ranges = {"paper's range (5e-4 ≤ I ≤ 0.1)": PAPER_I_RANGE, "range run": (0.0, np.inf)}
    rows, chosen, fitted_law = [], {}, None
    for name, I_range in ranges.items():
        try:
            best, fits = select_rheology(sweep["I"], sweep["mu"], sweep["mu_err"], I_range=I_range)
        except InputError as exc:
            rows.append({"I range": name, "form": "-", "parameters": str(exc)})
            continue
        chosen[name] = best
        for form, f in fits.items():
            rows.append({"I range": name, "form": form + (" (chosen)" if form == best else ""),
                         "parameters": ", ".join(f"{k} = {_estimate(v, f.errors[k])}" for k, v in f.values.items()),
                         "runs": f.n, "χ²/dof": f.chi2_dof, "AIC": f.aic})
        if I_range == ranges["range run"]:
            fitted_law = fits[best].law
    lines = ["", "## Local rheology in three forms", "",
             "Weighted least squares on the plane-shear runs (μ error bars from lmpgran.stats): the paper's "
             "line μ0 + b I, Jop's μs + (μ2 − μs)/(1 + I0/I) and μ0 + c Iⁿ. The chosen form has the lowest "
             "AIC = χ² + 2k, a form with more parameters only if it beats every simpler one by more than 2.",
             "", _table(pd.DataFrame(rows), ".3g")]
    if fitted_law is not None:
        described = ", ".join(f"{k} = {v:.3g}" for k, v in vars(fitted_law).items())
        lines += ["", f"The wall flows below are also scored with the law chosen over the range run: "
                      f"{type(fitted_law).__name__}({described})."]
    return lines, fitted_law


def contact_network_against_I(job_dirs: list[Path]) -> tuple[pd.DataFrame, int]:
    """Per plane-shear run with a contact dump: I and the contact network over its steady
    snapshots (each ± from lmpgran.stats); and how many runs had no contact dump."""
    from ..analysis.contacts import ContactNetwork
    from ..rundir.dumps import load

    rows, skipped = [], 0
    for directory in job_dirs:
        run_dir = RunDir(directory)
        if not run_dir.contacts.exists():
            skipped += 1
            continue
        record = run_dir.record()
        universe = load(run_dir.dump)
        res = ContactNetwork(universe.atoms, run_dir.contacts).run(frames=steady_frames(universe, record)).results
        row = {"I": record["steady"]["I"]["mean"], "frames": len(res.per_frame)}
        for name, key in (("Z", "Z"), ("Z_nr", "Z_nr"), ("rattler_fraction", "rattlers"), ("anisotropy", "a"),
                          ("direction", "θ_F (°)"), ("mean_force", "⟨f⟩")):
            row[key], row[f"{key}_err"] = res[name].mean, res[name].error
        row["n_eff"] = res["Z"].n_eff
        rows.append(row)
    return pd.DataFrame(rows).sort_values("I").reset_index(drop=True) if rows else pd.DataFrame(), skipped


def section_contacts(job_dirs: list[Path], figures: Path) -> list[str]:
    from ..analysis import figures as analysis_figures

    table, skipped = contact_network_against_I(job_dirs)
    lines = ["", "## Contact network against I", "",
             "In the literature on 2D frictional discs, Z falls with I towards ≈ 3 in the slow limit and the "
             "fabric anisotropy grows with I; the table says how far these runs resolve that. Z counts the "
             "contacts per grain, Z without rattlers after removing grains with < 2 contacts (iteratively), "
             "a is the fabric anisotropy along θ_F, ⟨f⟩ the mean normal force (P d); each ± is one standard "
             "error over the steady snapshots from lmpgran.stats, n_eff that of Z."]
    if skipped:
        lines += ["", f"{skipped} of the {len(job_dirs)} μ(I) runs wrote no contact dump (no contact_strain) "
                      "and are left out."]
    if table.empty:
        return lines
    analysis_figures.contacts_vs_inertial_number(table, figures / "contacts_vs_I.png")
    shown = pd.DataFrame({"I": table["I"], "snapshots": table["frames"]})
    for key in ("Z", "Z_nr", "rattlers", "a", "θ_F (°)", "⟨f⟩"):
        shown[key] = [_estimate(v, e) for v, e in zip(table[key], table[f"{key}_err"])]
    shown["n_eff"] = table["n_eff"]
    return lines + ["", _table(shown.rename(columns={"Z_nr": "Z without rattlers", "rattlers": "rattler fraction"}), ".3g"),
                    "", "![Z and a against I](figures/contacts_vs_I.png)"]


def cutoff_scaling(sweep: pd.DataFrame, size_fits: list):
    """α from the cutoffs ℓc ∝ I^−α of the runs whose cutoff is resolved (error bar below ℓc),
    weighted by their error bars; None with fewer than two such runs."""
    from ..analysis.clusters import fit_length_scaling

    cutoffs = [(row["I"], f.cutoff, f.cutoff_err) for (_, row), f in zip(sweep.iterrows(), size_fits)
               if f and f.cutoff_err < f.cutoff]
    if len(cutoffs) < 2:
        return None
    I, ell, err = map(np.array, zip(*cutoffs))
    return fit_length_scaling(I, ell, errors=err)


def section_cluster_sizes(sweep: pd.DataFrame, size_fits: list, alpha_grain) -> list[str]:
    """Both mean cluster lengths and the cutoff ℓc of the size PDF per run; α of ⟨ℓ⟩_w and of ℓc."""
    rows = []
    for (_, row), f in zip(sweep.iterrows(), size_fits):
        rows.append({"I": row["I"], "⟨ℓ⟩_w (grain-weighted)": _estimate(row["ell_grain"], row["ell_grain_err"]),
                     "⟨ℓ⟩ per cluster": _estimate(row["ell_cluster"], row["ell_cluster_err"]),
                     "β": _estimate(f.beta, f.beta_err) if f else "-",
                     "ℓc": "-" if not f else _estimate(f.cutoff, f.cutoff_err) if f.cutoff_err < f.cutoff
                     else "unresolved (no cutoff within the data)",
                     "clusters": f.clusters if f else 0})
    lines = ["", "## Cluster-size statistics", "",
             "P(ℓ) ∝ ℓ^−β exp(−ℓ/ℓc) fitted by maximum likelihood on all clusters (n ≥ 3 grains); ⟨ℓ⟩ error "
             "bars from the snapshot series (lmpgran.stats, correlated in time).", "", _table(pd.DataFrame(rows)), "",
             f"α from ⟨ℓ⟩_w ∝ I^−α: {_estimate(alpha_grain.alpha, alpha_grain.alpha_err)}."]
    alpha_c = cutoff_scaling(sweep, size_fits)
    if alpha_c is not None:
        lines[-1] += (f" α from ℓc ∝ I^−α (weighted by the ℓc error bars): "
                      f"{_estimate(alpha_c.alpha, alpha_c.alpha_err)}, χ²/dof = {alpha_c.chi2_dof:.2g}.")
    else:
        lines[-1] += " α from ℓc: fewer than two runs with a resolved cutoff (error bar below ℓc)."
    return lines


def section_numbers(fit, scaling: dict, comparisons, plan: Plan) -> list[str]:
    ratio = mean_over_runs([c.mean_xi / c.mean_ell for _, c in comparisons
                            if c.mean_xi and c.mean_ell and np.isfinite(c.mean_xi)])
    alpha = scaling["grain"]
    rows = [
        ("μ0", PAPER["mu0"], fit.mu0, fit.mu0_err),
        ("b", PAPER["b"], fit.b, fit.b_err),
        ("α (⟨ℓ⟩ ∝ I^-α, grain-weighted)", PAPER["alpha"], alpha.alpha, alpha.alpha_err),
        ("⟨ξ⟩/⟨ℓ⟩", PAPER["xi_over_ell"], ratio[0], ratio[1]),
    ]
    table = pd.DataFrame([{"quantity": q, "paper": p, "ours": v, "error bar": e,
                           "verdict": _agreement(v, e, p)} for q, p, v, e in rows])
    notes = ["", "## The paper's numbers against ours", "", _table(table), ""]
    if plan.name == "quick":
        notes.append("The quick study is reduced (1000 grains instead of 10,000, strains of 5 instead of 50, "
                     "I from 0.01 to 0.1 instead of 5·10⁻⁴ to 0.1, two short wall runs): α comes from one "
                     "decade of I and ⟨ξ⟩/⟨ℓ⟩ from two runs, so their error bars are wide or missing. μ0 and b "
                     "are resolved, but a straight line through 0.01 ≤ I ≤ 0.1 need not give the μ0 of a "
                     "fit that reaches I = 5·10⁻⁴, as the paper's does; the full study settles it. ⟨ξ⟩ and ⟨ℓ⟩ are the models' length scales on the measured stresses "
                     "(ξ = A d/√|μ−μ0|, ℓ = min(d/√I, distance to a wall or to μ = 0)).")
    return notes


def section_accuracy(out: Path, plan: Plan, figures: Path | None = None) -> list[str]:
    from . import accuracy

    preset = {"quick": accuracy.QUICK, "medium": accuracy.MEDIUM, "full": accuracy.FULL}[plan.accuracy]
    tables = accuracy.run_all(out, preset, cluster_lengths=_run_cluster_length)
    shown = ["setting", "strain", "mu", "mu_err", "mu_n_eff", "phi", "phi_err", "dmu_rel", "dmu_rel_err",
             "dphi_rel", "dphi_rel_err", "cost_ratio"]

    def knob_table(name: str) -> str:
        table = tables[name].copy()
        law = table["contact_law"] + " at " if "contact_law" in table else ""
        table.insert(0, "setting", law + table["dt_fraction"].map(accuracy.format_fraction))
        return _table(table[["I", *shown]])

    lines = ["", "## Speed against error", "",
             "Each knob was measured on this machine; shifts are relative to the reference row (its "
             "own shift is zero by definition), with the one-sigma error of the difference, and `cost_ratio` "
             "is core-seconds per unit strain over the reference's."
             + (f" Every run went to a precision target on μ (relative error {', '.join(f'{100 * v:g} % at I = {k:g}' for k, v in preset.target_error.items())}; "
                "the costliest rows looser), so that the shifts are resolved to the error given."
                if preset.target_error else ""), "",
             "### Timestep (fraction of the smallest pair's collision time)", "", knob_table("timestep"),
             "", "### Contact law", "", knob_table("contact_law")]
    if figures is not None:
        accuracy.cost_error_figure(tables, figures / "accuracy_cost_error.png")
        lines += ["", "![cost against error](figures/accuracy_cost_error.png)"]
    lines += ["", "### Deck settings (neighbour skin, newton, atom sorting)", "",
              "They change only the order of floating-point sums: each reproduces the default run's thermo to "
              "its 6 printed digits until chaos amplifies round-off (tests/test_numerics.py), so they cannot "
              "shift μ or φ; their speed is measured in benchmarks/bench_numerics.py (docs/accuracy.md).",
              "", "### System size", "", _table(tables["size"]),
              "", "### Sampling window (one run)", "", _table(tables["sampling"]),
              "", f"The error bar scales as window^{tables['sampling'].attrs['error_exponent']:.2f}; independent "
              "blocks give -0.5. A flatter or positive exponent means the blocks of the shorter windows are "
              "shorter than the correlation strain, so their error bars are underestimates; a drift of μ "
              "between windows means the run was still approaching steady state.",
              "", "### Number of snapshots (the largest run's dump)", "",
              _table(tables["snapshots"]) if "snapshots" in tables else "(no cluster analysis)",
              "", "### Continuum grid", "", _table(tables["continuum_grid"]), "",
              "### Cheapest settings proven within tolerance", ""]
    recs = pd.DataFrame(accuracy.recommendations(tables))
    lines += [_table(recs), "",
              "'Proven': the shifts of μ and φ, plus twice their error bars, are within the tolerance. "
              "`cheapest_unproven` is the cheaper setting that was not, with its measured shift. "
              "The reproduction's own runs use the defaults (t_c/50 and `pair granular`); the continuum "
              "solvers use at least 1001 nodes."]
    return lines


def _run_cluster_length(result) -> tuple[float, float, list]:
    row = plane_shear_clusters([result.workdir]).iloc[0]
    return row["ell_grain"], row["ell_grain_err"], row["lengths"]


def section_finite_size(small: pd.DataFrame, large: pd.DataFrame) -> list[str]:
    """⟨ℓ⟩_w and μ at the inertial numbers run at both sizes (the rheology sweep and the cluster runs)."""
    rows = []
    for _, a in small.iterrows():
        for _, b in large.iterrows():
            if abs(a["I"] / b["I"] - 1) > 0.05:
                continue
            for name, column in (("⟨ℓ⟩_w", "ell_grain"), ("μ", "mu")):
                diff, err = b[column] - a[column], math.hypot(a[f"{column}_err"], b[f"{column}_err"])
                rows.append({"I": b["I"], "quantity": name, f"{a['grains']} grains": _estimate(a[column], a[f"{column}_err"]),
                             f"{b['grains']} grains": _estimate(b[column], b[f"{column}_err"]),
                             "difference": _estimate(diff, err), "verdict": _agreement(diff, err, 0.0)})
    if not rows:
        return []
    return ["", "## Finite size: the same I at two sizes", "",
            "The rheology sweep against the cluster runs, where both ran the same I: 'agree' means the "
            "difference is within 2σ of zero.", "", _table(pd.DataFrame(rows))]


def xi_over_ell(comparisons) -> dict[str, float]:
    """⟨ξ⟩/⟨ℓ⟩ of each wall run (the models' length scales on its measured stresses)."""
    return {label: c.mean_xi / c.mean_ell for label, c in comparisons
            if c.mean_xi and c.mean_ell and np.isfinite(c.mean_xi) and np.isfinite(c.mean_ell)}


def section_xi_over_ell(comparisons, heights: dict[str, float]) -> list[str]:
    """⟨ξ⟩/⟨ℓ⟩ per Table 1 row at its own H, and its change with H between runs of one row at two
    heights (the scaled-down ``<row>-quick`` and the full row, which differ only in H)."""
    ratios = xi_over_ell(comparisons)
    if not ratios:
        return []
    rows = [{"run": label, "H/d": heights.get(label), "⟨ξ⟩/⟨ℓ⟩": value, "paper": PAPER["xi_over_ell"]}
            for label, value in ratios.items()]
    pairs = [{"row": full, "H/d (quick)": heights[quick], "⟨ξ⟩/⟨ℓ⟩ (quick)": ratios[quick],
              "H/d (full)": heights[full], "⟨ξ⟩/⟨ℓ⟩ (full)": ratios[full],
              "d ln(⟨ξ⟩/⟨ℓ⟩) / d ln H": math.log(ratios[full] / ratios[quick]) / math.log(heights[full] / heights[quick])}
             for full in ratios for quick in [f"{full}-quick"] if quick in ratios and heights[full] != heights[quick]]
    lines = ["", "## ⟨ξ⟩/⟨ℓ⟩ per wall run", "", _table(pd.DataFrame(rows), ".3g")]
    if pairs:
        lines += ["", "The same row at two heights (ρgH/P_w and v_w d/H held): how ⟨ξ⟩/⟨ℓ⟩ moves with H. "
                      "In PF, ⟨ξ⟩ depends only on the wall stress ratio while ⟨ℓ⟩ grows with H, so a ratio "
                      "that falls with H is the size effect of issue 14, not physics.", "",
                  _table(pd.DataFrame(pairs), ".3g")]
    return lines


# ---- the verdicts ----------------------------------------------------------------------------

#: What a disagreement's cause slot says until the cause is measured (DIR/causes.toml fills it).
CAUSE_TO_MEASURE = "to be measured: size, range, definition or physics"


@dataclass(frozen=True)
class Claim:
    """One of the paper's claims against our measurement.

    ``relation`` is ``"="`` (ours should equal ``paper``) or ``">"`` (ours should exceed it);
    ``note`` says what our value rests on.
    """

    name: str
    value: float
    error: float
    paper: float
    relation: str = "="
    note: str = ""


def judge(value: float, error: float, paper: float, relation: str = "=", sigmas: float = 2.0) -> str:
    """'agree', 'disagree' or 'unresolved' at ``sigmas`` error bars.

    ``"="``: agree when |value − paper| ≤ sigmas·error. ``">"``: agree when value − sigmas·error
    > paper, disagree when value + sigmas·error < paper, unresolved in between. Without a finite,
    positive error bar (or a finite value) nothing is resolved.
    """
    if relation not in ("=", ">"):
        raise InputError(f"relation: {relation!r} must be '=' or '>'")
    if not (np.isfinite(value) and np.isfinite(error) and error > 0):
        return "unresolved"
    if relation == "=":
        return "agree" if abs(value - paper) <= sigmas * error else "disagree"
    if value - sigmas * error > paper:
        return "agree"
    return "disagree" if value + sigmas * error < paper else "unresolved"


def verdicts(claims: list[Claim], causes: dict[str, str] | None = None) -> pd.DataFrame:
    """The verdicts table: per claim our value ± error, the paper's, z, agree/disagree at 2σ, and
    for a disagreement its measured cause (``causes`` by claim name, else a slot to fill)."""
    causes = causes or {}
    rows = []
    for c in claims:
        verdict = judge(c.value, c.error, c.paper, c.relation)
        z = abs(c.value - c.paper) / c.error if np.isfinite(c.error) and c.error > 0 else float("nan")
        rows.append({"claim": c.name, "ours": _estimate(c.value, c.error), "paper": f"{c.relation} {c.paper:.3g}"
                     if c.relation != "=" else f"{c.paper:.3g}", "z": z, "verdict": verdict,
                     "cause": causes.get(c.name, CAUSE_TO_MEASURE) if verdict == "disagree" else "",
                     "rests on": c.note})
    return pd.DataFrame(rows)


#: Fewer runs than this give no error bar over runs: a spread of two values says nothing.
MIN_RUNS = 3


def mean_over_runs(values) -> tuple[float, float]:
    """Mean of independent per-run values and its standard error (lmpgran.stats), widened by
    t(0.975, n−1)/1.96 so that the verdicts' 2σ is a 95 % interval for these few runs; with
    fewer than MIN_RUNS runs the error is nan and the claim stays unresolved."""
    from scipy.stats import norm, t

    from ..stats import estimate

    values = np.asarray([v for v in values if np.isfinite(v)], dtype=float)
    if len(values) < MIN_RUNS:
        return (float(values.mean()) if len(values) else float("nan")), float("nan")
    e = estimate(values, warn=False)
    return e.mean, e.error * float(t.ppf(0.975, len(values) - 1) / norm.ppf(0.975))


def ranking_claims(comparisons) -> list[Claim]:
    """The paper's ranking of the models (Sect. 4: both nonlocal models beat the local law, and the
    cluster model's errors are similar to the cooperative one's), per region and per law, as the
    mean over wall runs of the differences of their log errors."""
    from ..continuum.compare import REGIONS

    claims = []
    if not comparisons:
        return claims
    laws = list(dict.fromkeys(law for _, c in comparisons for law in c.errors["law"]))
    for law in laws:
        for region in REGIONS:
            column = f"log_rms_{region}"
            per_run = []
            for _, c in comparisons:
                e = c.errors[c.errors["law"] == law][column]
                per_run.append({m: float(e.get(m, np.nan)) for m in ("local", "cooperative", "cluster")})
            for name, a, b, paper, relation in (
                    ("local − cooperative", "local", "cooperative", 0.0, ">"),
                    ("local − cluster", "local", "cluster", 0.0, ">"),
                    ("cluster − cooperative", "cluster", "cooperative", 0.0, "=")):
                diffs = [r[a] - r[b] for r in per_run]
                value, error = mean_over_runs(diffs)
                n = int(np.isfinite(diffs).sum())
                claims.append(Claim(f"log error {name}, {region}, {law} law", value, error, paper, relation,
                                    f"{n} wall runs"))
    return claims


def paper_claims(rheology: pd.DataFrame, alpha_grain, alpha_cutoff, comparisons) -> list[Claim]:
    """Every claim of the verdicts table, from the measured tables and fits."""
    from ..continuum.rheology import fit_rheology, select_rheology

    claims = []
    low, high = float(rheology["I"].min()), float(rheology["I"].max())
    try:
        line = fit_rheology(rheology["I"], rheology["mu"], rheology["mu_err"], form="line", I_range=PAPER_I_RANGE)
        best, _ = select_rheology(rheology["I"], rheology["mu"], rheology["mu_err"], I_range=PAPER_I_RANGE)
        note = (f"a line over the paper's range 5e-4 ≤ I ≤ 0.1; runs span {low:.2g}–{high:.2g} ({line.n} runs); "
                f"the forms' AIC chooses: {best}")
        claims += [Claim("μ0", line.mu0, line.mu0_err, PAPER["mu0"], note=note),
                   Claim("b", line.b, line.b_err, PAPER["b"], note=note)]
    except InputError as exc:
        claims += [Claim(name, float("nan"), float("nan"), PAPER[name], note=str(exc)) for name in ("mu0", "b")]
    claims.append(Claim("α (grain-weighted ⟨ℓ⟩)", alpha_grain.alpha, alpha_grain.alpha_err, PAPER["alpha"],
                        note="the cluster runs"))
    claims.append(Claim("α (cutoff ℓc)", *(alpha_cutoff.alpha, alpha_cutoff.alpha_err) if alpha_cutoff
                        else (float("nan"), float("nan")), PAPER["alpha"],
                        note="runs with a resolved cutoff" if alpha_cutoff else "fewer than two resolved cutoffs"))
    ratios = xi_over_ell(comparisons)
    value, error = mean_over_runs(list(ratios.values()))
    claims.append(Claim("⟨ξ⟩/⟨ℓ⟩", value, error, PAPER["xi_over_ell"], note=f"mean over {len(ratios)} wall runs"))
    return claims + ranking_claims(comparisons)


def read_causes(out: Path) -> dict[str, str]:
    """The measured causes of disagreements, by claim name, from ``out/causes.toml`` if present."""
    from ..scenes import read_toml

    path = Path(out) / "causes.toml"
    if not path.is_file():
        return {}
    causes = read_toml(path, "causes file")
    bad = [k for k, v in causes.items() if not isinstance(v, str)]
    if bad:
        raise InputError(f"{path}: {bad[0]!r}: a cause must be a string")
    return causes


def section_verdicts(claims: list[Claim], causes: dict[str, str]) -> list[str]:
    return ["", "## Verdicts", "",
            "Each of the paper's claims against ours: agree or disagree at 2σ of our error bar ('>': ours must "
            "exceed the paper's value by 2σ; 'unresolved': neither, or fewer than 3 runs to give an error bar over runs). Ranking rows are means over the wall runs of "
            "the difference of two models' log errors in one region; error bars over runs from lmpgran.stats. "
            "A disagreement's cause comes from `causes.toml` in this directory once measured.", "",
            _table(verdicts(claims, causes), ".2g")]
