"""The report's closing sections: what each deck holds and why, speed against error, what the
runs cost, and which code made them."""
from __future__ import annotations

from pathlib import Path

import pandas as pd

from ..provenance import environment, version_matches
from ..scenes import PlaneShear
from ..scenes.presets import preset
from ..simulate.decks import render_deck
from ..study.rows import provenance_columns
from . import accuracy
from .markdown import table
from .measure import plane_shear_clusters


def scene_needs() -> pd.DataFrame:
    """Every fix and compute of each scene's deck, with the comment that says why it is there."""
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


def section_scene_needs() -> list[str]:
    return ["", "## Model only what a scene needs", "",
            "The fixes and computes of each scene's deck, and the deck section (its comment) that holds them:",
            "", table(scene_needs())]


def run_cluster_length(result) -> tuple[float, float, list]:
    """⟨ℓ⟩_w of one run with its error and the per-snapshot lengths (the accuracy study's hook)."""
    row = plane_shear_clusters([result.workdir]).iloc[0]
    return row["ell_grain"], row["ell_grain_err"], row["lengths"]


def section_accuracy(out: Path, preset_name: str, figures: Path | None = None) -> list[str]:
    preset_ = {"quick": accuracy.QUICK, "medium": accuracy.MEDIUM, "full": accuracy.FULL}[preset_name]
    tables = accuracy.run_all(out, preset_, cluster_lengths=run_cluster_length)
    shown = ["setting", "strain", "mu", "mu_err", "mu_n_eff", "phi", "phi_err", "dmu_rel", "dmu_rel_err",
             "dphi_rel", "dphi_rel_err", "cost_ratio"]

    def knob_table(name: str) -> str:
        found = tables[name].copy()
        law = found["contact_law"] + " at " if "contact_law" in found else ""
        found.insert(0, "setting", law + found["dt_fraction"].map(accuracy.format_fraction))
        return table(found[["I", *shown]])

    lines = ["", "## Speed against error", "",
             "Each knob was measured on this machine; shifts are relative to the reference row (its "
             "own shift is zero by definition), with the one-sigma error of the difference, and `cost_ratio` "
             "is core-seconds per unit strain over the reference's."
             + (f" Every run went to a precision target on μ (relative error {', '.join(f'{100 * v:g} % at I = {k:g}' for k, v in preset_.target_error.items())}; "
                "the costliest rows looser), so that the shifts are resolved to the error given."
                if preset_.target_error else ""), "",
             "### Timestep (fraction of the smallest pair's collision time)", "", knob_table("timestep"),
             "", "### Contact law", "", knob_table("contact_law")]
    if figures is not None:
        accuracy.cost_error_figure(tables, figures / "accuracy_cost_error.png")
        lines += ["", "![cost against error](figures/accuracy_cost_error.png)"]
    lines += ["", "### Deck settings (neighbour skin, newton, atom sorting)", "",
              "They change only the order of floating-point sums: each reproduces the default run's thermo to "
              "its 6 printed digits until chaos amplifies round-off (tests/test_numerics.py), so they cannot "
              "shift μ or φ; their speed is measured in benchmarks/bench_numerics.py (docs/accuracy.md).",
              "", "### System size", "", table(tables["size"]),
              "", "### Sampling window (one run)", "", table(tables["sampling"]),
              "", f"The error bar scales as window^{tables['sampling'].attrs['error_exponent']:.2f}; independent "
              "blocks give -0.5. A flatter or positive exponent means the blocks of the shorter windows are "
              "shorter than the correlation strain, so their error bars are underestimates; a drift of μ "
              "between windows means the run was still approaching steady state.",
              "", "### Number of snapshots (the largest run's dump)", "",
              table(tables["snapshots"]) if "snapshots" in tables else "(no cluster analysis)",
              "", "### Continuum grid", "", table(tables["continuum_grid"]), "",
              "### Cheapest settings proven within tolerance", ""]
    lines += [table(pd.DataFrame(accuracy.recommendations(tables))), "",
              "'Proven': the shifts of μ and φ, plus twice their error bars, are within the tolerance. "
              "`cheapest_unproven` is the cheaper setting that was not, with its measured shift. "
              "The reproduction's own runs use the defaults (t_c/50 and `pair granular`); the continuum "
              "solvers use at least 1001 nodes."]
    return lines


def run_cost(records: list[dict]) -> dict:
    """What the runs took: their number, run time and core-hours, every execution counted."""
    wall = sum(r.get("provenance", {}).get("wall_seconds", r["wall_seconds"]) for r in records)
    core_hours = sum(r.get("core_seconds", r["wall_seconds"] * r.get("ranks", 1)) for r in records) / 3600
    return {"runs": len(records), "wall_minutes": wall / 60, "core_hours": core_hours}


def describe_cost(cost: dict) -> str:
    return (f"the {cost['runs']} runs behind this report took {cost['wall_minutes']:.1f} min of run time summed "
            f"over runs ({cost['core_hours']:.2f} core-hours, every execution of each run counted)")


def section_provenance(records: list[dict]) -> list[str]:
    """Which code made the numbers: the runs of each lmpgran commit and LAMMPS version, their
    summed core time (every execution of a resumed run), and this report's own environment."""
    made = pd.DataFrame([provenance_columns(r) for r in records])
    if made.empty:
        return []
    # A version that names another commit than the run's is an editable install's: say so.
    made["lmpgran_version"] = [v if version_matches(v, c) else "editable install"
                               for v, c in zip(made["lmpgran_version"], made["commit"])]
    made["commit"] = made["commit"].fillna("unknown").str[:12]
    made["dirty"] = made["dirty"].map({True: "yes", False: "no"}).fillna("unknown")
    made["core_hours"] = made["core_seconds"].fillna(0) / 3600
    groups = made.groupby(["lmpgran_version", "commit", "dirty", "lammps_version"], dropna=False)
    summed = groups.agg(runs=("core_hours", "size"), core_hours=("core_hours", "sum")).reset_index()
    here = environment()
    mine, commit = here["lmpgran"]["version"], here["lmpgran"]["commit"]
    libraries = ", ".join(f"{name} {version}" for name, version in here["libraries"].items())
    return ["", "## Provenance", "",
            "Every run above was made by one of these lmpgran commits (\"dirty\": with uncommitted "
            "changes) and LAMMPS versions; each run's run.json holds its full record "
            "(`provenance`: versions, host, command line, packing key, seeds, executions).", "",
            table(summed.rename(columns={"lmpgran_version": "lmpgran", "lammps_version": "LAMMPS",
                                         "core_hours": "core-hours"})), "",
            f"This report: lmpgran {mine if version_matches(mine, commit) else '(editable install)'} at "
            f"{commit or 'no commit'}"
            f"{' (dirty)' if here['lmpgran']['dirty'] else ''}, Python {here['python']}, {libraries}, "
            f"on {here['host']['name']} at {here['timestamp']}."]
