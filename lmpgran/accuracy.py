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
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from .engine import run
from .outputs import RunResult
from .rundir import atomic
from .scenes import Material, PlaneShear
from .stats import estimate


@dataclass(frozen=True)
class AccuracyPreset:
    """Sizes of the accuracy studies. ``quick`` fits a 2-core machine in minutes."""

    grains: int
    timestep_fractions: tuple[float, ...]
    reference_fraction: float
    inertial_numbers: tuple[float, ...]
    strain: dict  # inertial number -> strain
    sizes: tuple[int, ...]
    size_strain: float
    contact_strain: float


QUICK = AccuracyPreset(
    grains=500,
    timestep_fractions=(1 / 10, 1 / 20, 1 / 50, 1 / 100),
    reference_fraction=1 / 200,
    inertial_numbers=(0.1, 0.01),
    strain={0.1: 4.0, 0.01: 2.0},
    sizes=(900, 2500, 10_000),
    size_strain=3.0,
    contact_strain=4.0,
)
FULL = AccuracyPreset(
    grains=2500,
    timestep_fractions=(1 / 10, 1 / 20, 1 / 50, 1 / 100),
    reference_fraction=1 / 200,
    inertial_numbers=(0.1, 0.01),
    strain={0.1: 20.0, 0.01: 10.0},
    sizes=(900, 2500, 10_000),
    size_strain=20.0,
    contact_strain=20.0,
)


def _row(result: RunResult, **knob) -> dict:
    rec = result.record
    return {
        **knob,
        "atom_steps": rec["steps_run"] * rec["scene"]["grains"],
        "wall_s": rec["wall_seconds"],
        "mu": result.mu.mean,
        "mu_err": result.mu.error,
        "phi": result.phi.mean,
        "phi_err": result.phi.error,
    }


def _compare(table: pd.DataFrame, reference: pd.Series) -> pd.DataFrame:
    """Add shifts from the reference row and whether they exceed twice the combined error."""
    table = table.copy()
    for q in ("mu", "phi"):
        shift = table[q] - reference[q]
        sigma = np.hypot(table[f"{q}_err"], reference[f"{q}_err"])
        table[f"d{q}_rel"] = shift / reference[q]
        table[f"d{q}_significant"] = np.abs(shift) > 2 * sigma
    table["cost_ratio"] = table["atom_steps"] / reference["atom_steps"]
    return table


def timestep_study(out: Path, preset: AccuracyPreset = QUICK, *, ranks: int = 1,
                   progress: bool = False) -> pd.DataFrame:
    """Steady mu and phi against the timestep (fraction of the collision time), per I."""
    rows = []
    for inertial in preset.inertial_numbers:
        strain = preset.strain[inertial]
        for fraction in (*preset.timestep_fractions, preset.reference_fraction):
            scene = PlaneShear(grains=preset.grains, inertial_number=inertial, strain=strain,
                               dt_fraction=fraction,
                               checkpoint_strain=strain)
            result = run(scene, out / f"timestep-I{inertial:g}-tc{1 / fraction:.0f}", resume=True,
                         ranks=ranks, progress=progress)
            rows.append(_row(result, I=inertial, dt_fraction=fraction,
                             reference=fraction == preset.reference_fraction))
    table = pd.DataFrame(rows)
    parts = [_compare(group, group[group["reference"]].iloc[0]) for _, group in table.groupby("I", sort=False)]
    return pd.concat(parts, ignore_index=True)


def contact_law_study(out: Path, preset: AccuracyPreset = QUICK, *, ranks: int = 1,
                      progress: bool = False) -> pd.DataFrame:
    """`pair granular` (exact e for every pair) against `gran/hooke/history` (mass-scaled damping)."""
    rows = []
    for inertial in preset.inertial_numbers:
        strain = preset.contact_strain if inertial >= 0.05 else preset.strain[inertial]
        for law in ("granular", "hooke/history"):
            scene = PlaneShear(grains=preset.grains, inertial_number=inertial, strain=strain,
                               checkpoint_strain=strain,
                               material=Material(contact_law=law))
            result = run(scene, out / f"contact-I{inertial:g}-{law.replace('/', '-')}", resume=True,
                         ranks=ranks, progress=progress)
            rows.append(_row(result, I=inertial, contact_law=law, reference=law == "granular"))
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
    from .analysis.clusters import mean_length_estimate

    rows = []
    for k in steps:
        frames = lengths[::k]
        ell = mean_length_estimate(frames, per=per)
        rows.append({"snapshots": len(frames), "every": k, "ell": ell.mean, "ell_err": ell.error,
                     "ell_n_eff": ell.n_eff})
    return pd.DataFrame(rows)


def cheapest_within(table: pd.DataFrame, knob: str, tolerance: float, quantity: str = "mu") -> dict:
    """The cheapest setting whose shift of ``quantity`` stays within ``tolerance`` (relative).

    A shift smaller than the run's own error bar cannot be told from zero: those settings are
    reported as 'within tolerance at the resolution of this study' and flagged unresolved.
    """
    rel = table[f"d{quantity}_rel"].abs()
    resolution = (table[f"{quantity}_err"] / table[quantity]).max()
    ok = table[(rel <= tolerance) | ~table[f"d{quantity}_significant"]]
    best = ok.sort_values("atom_steps").iloc[0]
    return {
        "knob": knob,
        "setting": best[knob],
        "shift": float(best[f"d{quantity}_rel"]),
        "tolerance": tolerance,
        "resolved": bool(resolution <= tolerance),
        "resolution": float(resolution),
    }


def format_fraction(fraction: float) -> str:
    return f"t_c/{round(1 / fraction)}" if not math.isclose(fraction, 0) else "0"


__all__ = [
    "QUICK", "FULL", "AccuracyPreset", "timestep_study", "contact_law_study", "size_runs", "size_study",
    "sampling_study", "cheapest_within", "format_fraction",
]


def continuum_grid_study(nodes=(101, 201, 401, 801, 1601, 3201), reference_nodes: int = 51_201,
                         repeat: int = 20) -> pd.DataFrame:
    """Error of the nonlocal models against grid size, and their time per solve (PSG, PF)."""
    import time

    from .continuum import cases
    from .continuum.models import cluster, cooperative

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


def run_all(out: Path, preset: AccuracyPreset = QUICK, *, ranks: int = 1, progress: bool = False,
            cluster_lengths=None) -> dict[str, pd.DataFrame]:
    """Every accuracy study, written as CSV files in ``out``; returns the tables by name.

    ``cluster_lengths(result) -> (mean, error, per-frame lengths)`` measures <l> from a run's
    dump (for the finite-size shift and the snapshot study); without it those are left out.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    tables = {
        "timestep": timestep_study(out / "runs", preset, ranks=ranks, progress=progress),
        "contact_law": contact_law_study(out / "runs", preset, ranks=ranks, progress=progress),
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
    """The cheapest setting of each knob that keeps its quantity within tolerance."""
    out = []
    for inertial, group in tables["timestep"].groupby("I"):
        pick = cheapest_within(group[~group["reference"]], "dt_fraction", mu_tolerance)
        out.append({**pick, "knob": f"timestep at I={inertial:g}", "setting": format_fraction(pick["setting"])})
    grid = tables["continuum_grid"]
    for (geometry, model), group in grid.groupby(["geometry", "model"]):
        ok = group[group["max_rel_error"] <= model_tolerance].sort_values("nodes")
        setting = int(ok["nodes"].iloc[0]) if len(ok) else None
        out.append({"knob": f"{model} grid ({geometry})", "setting": setting,
                    "shift": float(ok["max_rel_error"].iloc[0]) if len(ok) else float("nan"),
                    "tolerance": model_tolerance, "resolved": True, "resolution": 0.0})
    return out
