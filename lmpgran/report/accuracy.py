"""Speed against error: what each numerical knob of a plane-shear run costs and what it changes.

Each study runs the same plane shear (same packing, same seed) at several settings of one knob,
on this machine in one go, and tabulates the cost (atom-steps, wall seconds) against the change
of the steady mu and phi from a reference setting, with the statistical error bars of both so
that a shift is only called real when it exceeds twice their combined error.

The studies are pure functions of an output directory and a size preset; finished runs are
reused (``run(..., resume=True)``), so a study interrupted half-way continues where it stopped.
"""
from __future__ import annotations

import math
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from ..analysis.clusters import mean_length_estimate
from ..continuum import cases
from ..continuum.models import cluster, cooperative
from ..rundir import atomic
from ..scenes import CONTACT_LAWS, Material, PlaneShear
from ..simulate import processes as lifeline
from ..simulate.engine import execute, prepare_run_directory, run
from ..simulate.results import RunResult
from ..stats import estimate


@dataclass(frozen=True)
class AccuracyPreset:
    """Sizes of the accuracy studies. ``quick`` fits a 2-core machine in minutes.

    Per inertial number (a dict, or one value for all): ``timestep_fractions`` and the
    ``reference_fraction`` they are compared with; ``strain`` the run length, or with
    ``target_error`` the first length tried of a run to that relative error of mu (lmpgran.
    precision), capped at ``max_strain`` (``row_targets``: looser targets of single rows).
    ``contact_fractions``: the timesteps at which
    `gran/hooke/history` is run against `pair granular` at the default timestep.
    """

    grains: int
    timestep_fractions: tuple[float, ...] | dict
    reference_fraction: float | dict
    inertial_numbers: tuple[float, ...]
    strain: dict  # inertial number -> strain
    sizes: tuple[int, ...]
    size_strain: float
    contact_fractions: tuple[float, ...] = (PlaneShear.dt_fraction,)
    target_error: dict | None = None
    max_strain: dict | None = None
    #: (I, dt_fraction) -> a looser target for the costliest rows.
    row_targets: dict = field(default_factory=dict)


def _at(value, inertial: float):
    return value[inertial] if isinstance(value, dict) else value


QUICK = AccuracyPreset(
    grains=500,
    timestep_fractions=(1 / 10, 1 / 20, 1 / 50, 1 / 100),
    reference_fraction=1 / 200,
    inertial_numbers=(0.1, 0.01),
    strain={0.1: 4.0, 0.01: 2.0},
    sizes=(900, 2500, 10_000),
    size_strain=3.0,
)
FULL = AccuracyPreset(
    grains=2500,
    timestep_fractions=(1 / 10, 1 / 20, 1 / 50, 1 / 100),
    reference_fraction=1 / 200,
    inertial_numbers=(0.1, 0.01),
    strain={0.1: 20.0, 0.01: 10.0},
    sizes=(900, 2500, 10_000),
    size_strain=20.0,
)
#: Every shift resolved to <= 0.5 % (one sigma) in mu: each run goes to a relative error of
#: 0.25 % (I = 0.1) or 0.35 % (I = 0.01), so that the error of a difference of two is at most
#: 0.35-0.5 %. Sized to about 1.4 core-hours on an idle machine: at I = 0.01 the reference is today's t_c/50, and
#: t_c/100 runs to 0.7 % only (at 0.35 % it alone would cost 0.6 core-hours); the timestep's
#: convergence to t_c/200 is resolved at I = 0.1, where collisions are the most violent.
MEDIUM = AccuracyPreset(
    grains=1000,
    timestep_fractions={0.1: (1 / 10, 1 / 20, 1 / 50, 1 / 200), 0.01: (1 / 10, 1 / 20, 1 / 100)},
    reference_fraction={0.1: 1 / 100, 0.01: 1 / 50},
    inertial_numbers=(0.1, 0.01),
    strain={0.1: 10.0, 0.01: 10.0},
    sizes=(900, 2500, 10_000),
    size_strain=3.0,
    contact_fractions=(1 / 50, 1 / 20),
    target_error={0.1: 0.0025, 0.01: 0.0035},
    max_strain={0.1: 120.0, 0.01: 60.0},
    # The costliest rows resolve their shift to about 0.6-0.8 % instead.
    row_targets={(0.1, 1 / 200): 0.005, (0.01, 1 / 100): 0.007},
)


def _row(result: RunResult, speeds: dict | None = None, **knob) -> dict:
    """A run's steady mu and phi and its cost per unit strain: its steps per strain times its
    grains over its contact law's measured speed (``speeds``, from :func:`contact_law_speeds`,
    measured side by side), or, without ``speeds``, its own core-seconds (which count whatever
    else shared the machine while it ran)."""
    rec = result.record
    strain = float(result.thermo["strain"].iloc[-1])
    steps_per_strain = 1.0 / (rec["lees_edwards"]["shear_rate"] * rec["timestep"])
    law = rec["scene"]["material"]["contact_law"]
    own = rec.get("provenance", {}).get("core_seconds", rec["wall_seconds"]) / strain
    return {
        **knob,
        "steps_per_strain": steps_per_strain,
        "strain": strain,
        "core_s_per_strain": steps_per_strain * rec["scene"]["grains"] / speeds[law] if speeds else own,
        "measured_core_s": own * strain,
        "mu": result.mu.mean,
        "mu_err": result.mu.error,
        "mu_n_eff": result.mu.n_eff,
        "phi": result.phi.mean,
        "phi_err": result.phi.error,
    }


def contact_law_speeds(out: Path, grains: int, *, steps: int = 2000, repeat: int = 3) -> dict[str, float]:
    """Atom-steps per core-second of each contact law, measured side by side: the same plane
    shear (I = 0.1) for ``steps`` steps, the laws alternating, the best of ``repeat`` kept. A
    step costs the same at any timestep, so these and the steps per strain give every knob
    run's cost. Kept in ``out/speeds.csv`` and reused, so a resumed study does not remeasure."""

    out = Path(out)
    saved = out / "speeds.csv"
    if saved.exists():
        return pd.read_csv(saved).set_index("contact_law")["atom_steps_per_s"].to_dict()
    probe = PlaneShear(grains=grains, inertial_number=0.1)
    strain = steps * probe.shear_rate_value * probe.timestep
    templates = {law: prepare_run_directory(
        PlaneShear(grains=grains, inertial_number=0.1, strain=strain, transient_strain=0.0, thermo_strain=strain / 10,
                   checkpoint_strain=10 * strain, material=Material(contact_law=law)),
        out / f"speed-{law.replace('/', '-')}") for law in CONTACT_LAWS}
    best = dict.fromkeys(CONTACT_LAWS, 0.0)
    for _ in range(repeat):
        for law, template in templates.items():
            trial = out / "speed-trial"
            shutil.rmtree(trial, ignore_errors=True)
            shutil.copytree(template, trial)
            started = time.perf_counter()
            execute(trial, progress=False)
            best[law] = max(best[law], grains * steps / (time.perf_counter() - started))
    shutil.rmtree(out / "speed-trial", ignore_errors=True)
    for template in templates.values():
        shutil.rmtree(template, ignore_errors=True)
    with atomic(saved) as tmp:
        pd.DataFrame({"contact_law": list(best), "atom_steps_per_s": list(best.values())}).to_csv(tmp, index=False)
    return best


def _compare(table: pd.DataFrame, reference: pd.Series) -> pd.DataFrame:
    """Add shifts from the reference row, their error, and whether they exceed twice it."""
    table = table.copy()
    is_reference = table["reference"].astype(bool)
    for q in ("mu", "phi"):
        shift = table[q] - reference[q]
        sigma = np.hypot(table[f"{q}_err"], reference[f"{q}_err"]).where(~is_reference, 0.0)
        table[f"d{q}_rel"] = shift / reference[q]
        table[f"d{q}_rel_err"] = sigma / abs(reference[q])
        table[f"d{q}_significant"] = np.abs(shift) > 2 * sigma
    table["cost_ratio"] = table["core_s_per_strain"] / reference["core_s_per_strain"]
    return table


def knob_run(out: Path, preset: AccuracyPreset, inertial: float, fraction: float, law: str = "granular", *,
             ranks: int = 1, progress: bool = False) -> RunResult:
    """One plane shear of the accuracy studies: its directory names its I, contact law and
    timestep, so the timestep and contact-law studies share the runs they have in common."""
    strain = preset.strain[inertial]
    precision = {}
    if preset.target_error is not None:
        target = preset.row_targets.get((inertial, fraction), preset.target_error[inertial])
        precision = dict(target_error=target, max_strain=preset.max_strain[inertial])
    scene = PlaneShear(grains=preset.grains, inertial_number=inertial, strain=strain, dt_fraction=fraction,
                       checkpoint_strain=strain, material=Material(contact_law=law), **precision)
    name = f"I{inertial:g}-{law.replace('/', '-')}-tc{1 / fraction:.0f}"
    return run(scene, out / name, resume=True, ranks=ranks, progress=progress)


def timestep_study(out: Path, preset: AccuracyPreset = QUICK, *, ranks: int = 1,
                   progress: bool = False, speeds: dict | None = None) -> pd.DataFrame:
    """Steady mu and phi against the timestep (fraction of the collision time), per I."""
    rows = []
    for inertial in preset.inertial_numbers:
        reference = _at(preset.reference_fraction, inertial)
        for fraction in (*_at(preset.timestep_fractions, inertial), reference):
            result = knob_run(out, preset, inertial, fraction, ranks=ranks, progress=progress)
            rows.append(_row(result, speeds, I=inertial, dt_fraction=fraction, reference=fraction == reference))
    table = pd.DataFrame(rows)
    parts = [_compare(group, group[group["reference"]].iloc[0]) for _, group in table.groupby("I", sort=False)]
    return pd.concat(parts, ignore_index=True)


def contact_law_study(out: Path, preset: AccuracyPreset = QUICK, *, ranks: int = 1,
                      progress: bool = False, speeds: dict | None = None) -> pd.DataFrame:
    """`pair granular` (exact e for every pair) at the default timestep against
    `gran/hooke/history` (mass-scaled damping) at each of ``contact_fractions``."""
    rows = []
    default = PlaneShear.dt_fraction
    for inertial in preset.inertial_numbers:
        settings = [("granular", default)] + [("hooke/history", f) for f in preset.contact_fractions]
        for law, fraction in settings:
            result = knob_run(out, preset, inertial, fraction, law, ranks=ranks, progress=progress)
            rows.append(_row(result, speeds, I=inertial, contact_law=law, dt_fraction=fraction,
                             reference=law == "granular"))
    table = pd.DataFrame(rows)
    parts = [_compare(group, group[group["reference"]].iloc[0]) for _, group in table.groupby("I", sort=False)]
    return pd.concat(parts, ignore_index=True)


def size_runs(out: Path, preset: AccuracyPreset = QUICK, *, ranks: int = 1, progress: bool = False,
              dump_strain: float | None = 0.25) -> list[RunResult]:
    """Plane shear at I = 0.1 for each system size (dumped, for the cluster-size shift)."""
    results = []
    for grains in preset.sizes:
        scene = PlaneShear(grains=grains, inertial_number=0.1, strain=preset.size_strain,
                           dump_strain=dump_strain,
                           checkpoint_strain=preset.size_strain)
        results.append(run(scene, out / f"size-N{grains}", resume=True, ranks=ranks, progress=progress))
    return results


def size_study(results: list[RunResult]) -> pd.DataFrame:
    """mu and its error bar against N; the largest system is the reference."""
    table = pd.DataFrame([_row(r, grains=r.record["scene"]["grains"]) for r in results])
    table["reference"] = table["grains"] == table["grains"].max()
    return _compare(table, table[table["reference"]].iloc[0])


def sampling_study(result: RunResult, fractions=(1 / 8, 1 / 4, 1 / 2, 1.0)) -> pd.DataFrame:
    """The error bar of mu against the length of the steady sampling window of one run.

    Each window is the last part of the steady span, so that a slow approach to steady state
    shows up as a drift of the mean between windows rather than hiding in the shortest one.
    """
    start = result.record["transient"]["strain"]
    steady = result.thermo[result.thermo["strain"] >= start]
    span = result.record["scene"]["strain"] - start
    rows = []
    for fraction in fractions:
        window = steady.iloc[-max(2, int(round(len(steady) * fraction))):]
        mu = estimate(window["mu"].to_numpy(), warn=False)
        rows.append({"window_strain": span * fraction, "samples": len(window), "mu": mu.mean,
                     "mu_err": mu.error, "mu_err_rel": mu.error / mu.mean, "mu_n_eff": mu.n_eff})
    table = pd.DataFrame(rows)
    # Beyond the correlation strain the error bar falls as window^-1/2; the fitted exponent checks it.
    slope = np.polyfit(np.log(table["window_strain"]), np.log(table["mu_err"]), 1)[0]
    table.attrs["error_exponent"] = float(slope)
    return table


def snapshot_study(lengths, steps=(8, 4, 2, 1), per: str = "grain") -> pd.DataFrame:
    """The error bar of <l> against the number of snapshots (every k-th one of a run's frames).

    ``lengths`` is the per-frame list of cluster lengths (JammedClusters.results.lengths).
    """
    rows = []
    for k in steps:
        frames = lengths[::k]
        ell = mean_length_estimate(frames, per=per)
        rows.append({"snapshots": len(frames), "every": k, "ell": ell.mean, "ell_err": ell.error,
                     "ell_n_eff": ell.n_eff})
    return pd.DataFrame(rows)


def cheapest_within(table: pd.DataFrame, knob: str, tolerance: float, quantities=("mu", "phi")) -> dict:
    """The cheapest setting proven within ``tolerance`` (relative) of the reference row.

    Proven: for every quantity the shift's 2-sigma bound, |shift| + 2 sigma, is at most the
    tolerance (the reference itself always is). When a cheaper setting is not proven, its
    shift is given as measured, with the error bar that kept it from being proven.
    """
    table = table.assign(
        proven=np.all([table[f"d{q}_rel"].abs() + 2 * table[f"d{q}_rel_err"] <= tolerance for q in quantities], axis=0))
    best = table[table["proven"]].sort_values("cost_ratio").iloc[0]
    cheapest = table.sort_values("cost_ratio").iloc[0]
    out = {"knob": knob, "setting": best[knob], "cost_ratio": float(best["cost_ratio"]), "tolerance": tolerance}
    for q in quantities:
        out[f"d{q}"] = f"{100 * best[f'd{q}_rel']:+.2f} ± {100 * best[f'd{q}_rel_err']:.2f} %"
    if cheapest[knob] != best[knob]:
        out["cheapest_unproven"] = (f"{cheapest[knob]}: dmu {100 * cheapest['dmu_rel']:+.2f} ± "
                                    f"{100 * cheapest['dmu_rel_err']:.2f} %, cost {cheapest['cost_ratio']:.2f}x")
    else:
        out["cheapest_unproven"] = ""
    return out


def cost_error_figure(tables: dict[str, pd.DataFrame], path: Path, tolerance: float = 0.01) -> Path:
    """Shift of mu from the reference against the cost per unit strain, one point per setting
    (timestep and contact law) with its one-sigma error bar; a panel per I."""
    inertials = list(dict.fromkeys(tables["timestep"]["I"]))
    fig, axes = plt.subplots(1, len(inertials), figsize=(4.8 * len(inertials), 4), squeeze=False,
                             constrained_layout=True)
    for ax, inertial in zip(axes[0], inertials):
        ax.axhspan(-100 * tolerance, 100 * tolerance, color="0.9", label=f"±{100 * tolerance:g} %")
        for name, marker, label in (("timestep", "o", "pair granular, t_c/k"), ("contact_law", "s", "gran/hooke/history")):
            table = tables[name][tables[name]["I"] == inertial]
            if name == "contact_law":
                table = table[table["contact_law"] != "granular"]
            ax.errorbar(table["cost_ratio"], 100 * table["dmu_rel"], yerr=100 * table["dmu_rel_err"], fmt=marker,
                        capsize=2, label=label)
            for _, row in table.iterrows():
                ax.annotate(format_fraction(row["dt_fraction"]), (row["cost_ratio"], 100 * row["dmu_rel"]),
                            textcoords="offset points", xytext=(4, 4), fontsize=7)
        ax.set_xscale("log")
        ticks = [t for t in (0.05, 0.1, 0.2, 0.5, 1, 2, 5) if ax.get_xlim()[0] <= t <= ax.get_xlim()[1]]
        ax.set_xticks(ticks, [f"{t:g}" for t in ticks])
        ax.xaxis.set_minor_locator(plt.NullLocator())
        ax.set_xlabel("core-seconds per unit strain / the reference's")
        ax.set_ylabel(r"$\Delta\mu/\mu$ from the reference (%)")
        ax.set_title(f"I = {inertial:g}", loc="left")
        ax.legend(fontsize=8)
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return Path(path)


def format_fraction(fraction: float) -> str:
    return f"t_c/{round(1 / fraction)}" if not math.isclose(fraction, 0) else "0"


__all__ = [
    "QUICK", "MEDIUM", "FULL", "AccuracyPreset", "knob_run", "timestep_study", "contact_law_study", "size_runs",
    "size_study", "sampling_study", "cheapest_within", "recommendations", "cost_error_figure", "format_fraction",
]


def continuum_grid_study(nodes=(101, 201, 401, 801, 1601, 3201), reference_nodes: int = 51_201,
                         repeat: int = 20) -> pd.DataFrame:
    """Error of the nonlocal models against grid size, and their time per solve (PSG, PF)."""
    rows = []
    for geometry, (y, mu, P) in (("PSG H=60", cases.psg()), ("PF H=80", cases.poiseuille())):
        for model in (cooperative, cluster):
            reference = model(y, mu, P, n=reference_nodes).I
            scale = np.abs(reference).max()
            for n in nodes:
                started = time.perf_counter()
                for _ in range(repeat):
                    result = model(y, mu, P, n=n)
                seconds = (time.perf_counter() - started) / repeat
                rows.append({"geometry": geometry, "model": model.__name__, "nodes": n,
                             "max_rel_error": float(np.abs(result.I - reference).max() / scale),
                             "ms_per_solve": 1e3 * seconds})
    return pd.DataFrame(rows)


def knob_settings(preset: AccuracyPreset) -> list[tuple[float, float, str]]:
    """Every (I, dt_fraction, contact law) the timestep and contact-law studies run, once each."""
    settings = []
    for inertial in preset.inertial_numbers:
        reference = _at(preset.reference_fraction, inertial)
        settings += [(inertial, f, "granular") for f in (*_at(preset.timestep_fractions, inertial), reference)]
        settings += [(inertial, PlaneShear.dt_fraction, "granular")]
        settings += [(inertial, f, "hooke/history") for f in preset.contact_fractions]
    return list(dict.fromkeys(settings))


def _knob_task(out: Path, preset: AccuracyPreset, setting: tuple, ranks: int) -> None:
    knob_run(out, preset, *setting, ranks=ranks)


def run_knobs(out: Path, preset: AccuracyPreset, *, workers: int = 1, ranks: int = 1) -> None:
    """Run (or resume) every knob run, ``workers`` at a time, costliest first."""
    settings = sorted(knob_settings(preset), key=lambda s: -(preset.max_strain or preset.strain)[s[0]] / (s[0] * s[1]))
    with lifeline.worker_pool(workers) as pool:
        for future in [pool.submit(_knob_task, out, preset, s, ranks) for s in settings]:
            future.result()


def run_all(out: Path, preset: AccuracyPreset = QUICK, *, ranks: int = 1, progress: bool = False,
            cluster_lengths=None, workers: int = 1) -> dict[str, pd.DataFrame]:
    """Every accuracy study, written as CSV files in ``out``; returns the tables by name.

    ``cluster_lengths(result) -> (mean, error, per-frame lengths)`` measures <l> from a run's
    dump (for the finite-size shift and the snapshot study); without it those are left out.
    With ``workers`` > 1 the knob runs go first, that many at once.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if workers > 1:
        run_knobs(out / "runs", preset, workers=workers, ranks=ranks)
    speeds = contact_law_speeds(out, preset.grains)
    tables = {
        "timestep": timestep_study(out / "runs", preset, ranks=ranks, progress=progress, speeds=speeds),
        "contact_law": contact_law_study(out / "runs", preset, ranks=ranks, progress=progress, speeds=speeds),
    }
    sizes = size_runs(out / "runs", preset, ranks=ranks, progress=progress)
    size_table = size_study(sizes)
    if cluster_lengths is not None:
        measured = [cluster_lengths(r) for r in sizes]
        size_table["ell"] = [m[0] for m in measured]
        size_table["ell_err"] = [m[1] for m in measured]
        size_table["dell_rel"] = size_table["ell"] / size_table["ell"].iloc[-1] - 1
        tables["snapshots"] = snapshot_study(measured[-1][2])
    tables["size"] = size_table
    tables["sampling"] = sampling_study(max(sizes, key=lambda r: r.record["scene"]["grains"]))
    tables["continuum_grid"] = continuum_grid_study()
    for name, table in tables.items():
        with atomic(out / f"{name}.csv") as tmp:
            table.to_csv(tmp, index=False)
    return tables


def recommendations(tables: dict[str, pd.DataFrame], mu_tolerance: float = 0.01,
                    model_tolerance: float = 1e-3) -> list[dict]:
    """The cheapest setting of each knob proven to keep mu and phi within tolerance."""
    out = []
    for inertial, group in tables["timestep"].groupby("I", sort=False):
        pick = cheapest_within(group.assign(setting=group["dt_fraction"].map(format_fraction)), "setting",
                               mu_tolerance)
        out.append({**pick, "knob": f"timestep at I={inertial:g}"})
    for inertial, group in tables["contact_law"].groupby("I", sort=False):
        settings = [f"{law} at {format_fraction(f)}" for law, f in zip(group["contact_law"], group["dt_fraction"])]
        pick = cheapest_within(group.assign(setting=settings), "setting", mu_tolerance)
        out.append({**pick, "knob": f"contact law at I={inertial:g}"})
    grid = tables["continuum_grid"]
    for (geometry, model), group in grid.groupby(["geometry", "model"]):
        ok = group[group["max_rel_error"] <= model_tolerance].sort_values("nodes")
        setting = int(ok["nodes"].iloc[0]) if len(ok) else None
        out.append({"knob": f"{model} grid ({geometry})", "setting": setting, "tolerance": model_tolerance,
                    "dmu": f"max error {ok['max_rel_error'].iloc[0]:.2g}" if len(ok) else "none within"})
    return out
