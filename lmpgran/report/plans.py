"""What a reproduction runs: its plans (studies and cases), their cost, and running them.

The runs come from the declarative studies in ``workflows/``: ``quick.toml`` (plus one
plane-shear run at I = 0.01 with in-situ stress strips for Fig. 1), ``medium.toml`` (sized to
about 90 minutes on 2 cores), ``paper_size.toml`` (the paper's sizes, pooled with the medium
study: run into the medium's output directory, it reuses every medium run) and ``full.toml`` (on
a cluster, through ``lmpgran study submit``), whose Fig. 1 run is a case of the study.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from ..errors import InputError
from ..scenes import PlaneShear
from ..simulate.engine import run
from ..study import cost_table, load_study, run_complete, run_local
from ..study.cost import ATOM_STEPS_PER_CORE_SECOND, makespan, measured_rates, rate_text

#: The paper's I range for the mu(I) fits, with 1 % of slack at each end: a run set at an end
#: measures I to within its error bar of it (0.10003 for I = 0.1 here), and stays inside.
PAPER_I_RANGE = (5e-4 * 0.99, 0.1 * 1.01)
#: The paper's values that the report checks (Kharel & Rognon: mu(I) fit, Fig. 4b, Fig. 8's
#: guide for the eye ⟨ξ⟩ = ⟨ℓ⟩/√24).
PAPER = {"mu0": 0.26, "b": 1.1, "alpha": 0.5, "xi_over_ell": 1 / math.sqrt(24)}


@dataclass(frozen=True)
class Plan:
    """What a reproduction runs: its studies, which of their cases (job labels up to the first
    comma) give mu(I), the cluster sizes (one case or several, pooled over box sizes) and Fig. 1,
    and the Fig. 1 run when no case does."""

    name: str
    studies: tuple[str, ...]
    profile_grains: int
    profile_strain: float
    accuracy: str  # the accuracy preset (lmpgran.report.accuracy): "quick", "medium" or "full"
    rheology_case: str = "ps"
    cluster_cases: tuple[str, ...] = ("ps",)
    profile_case: str | None = None  # None: the separate Fig. 1 run of profile_run
    #: The Table 1 rows A and k are calibrated on before the other full-height rows are predicted.
    calibration_rows: tuple[str, ...] = ("psg-30-a", "pf-40-a")
    #: Atom-steps/s per core of the printed estimate (lmpgran.study.cost).
    rate: float = ATOM_STEPS_PER_CORE_SECOND


QUICK = Plan("quick", ("quick.toml",), profile_grains=1000, profile_strain=3.0, accuracy="quick")
MEDIUM = Plan("medium", ("medium.toml",), profile_grains=1000, profile_strain=3.0, accuracy="medium",
              cluster_cases=("clusters",), profile_case="fig1")
PAPER_SIZE = Plan("paper-size", ("medium.toml", "paper_size.toml"), profile_grains=1000, profile_strain=3.0,
                  accuracy="medium", cluster_cases=("clusters", "alpha"), profile_case="fig1")
FULL = Plan("full", ("full.toml",), profile_grains=10_000, profile_strain=50.0, accuracy="full",
            profile_case="fig1")
PLANS = {plan.name: plan for plan in (QUICK, MEDIUM, PAPER_SIZE, FULL)}


def workflow(name: str) -> Path:
    """A study file: a path, or the name of one shipped with lmpgran (``workflows/``)."""
    if Path(name).is_file():
        return Path(name)
    path = resources.files("lmpgran.workflows").joinpath(name)
    if not path.is_file():
        raise InputError(f"workflow: no study file {name!r} is shipped with lmpgran")
    return Path(str(path))


def case_of(job) -> str:
    """The case a study job belongs to: its label up to the first comma (the sweep values)."""
    return job.label.split(",")[0]


def plan_studies(plan: Plan, out: Path) -> list:
    """The plan's studies, with their jobs under ``out/study/<file stem>``."""
    return [load_study(workflow(name), root=Path(out) / "study" / Path(name).stem) for name in plan.studies]


def plan_estimate(plan: Plan, studies: list, workers: int) -> dict:
    """The predicted cost of the plan's unfinished runs: core-hours (what is left after each
    run's newest checkpoint) at the speeds of the studies' finished runs, per scene kind
    (:func:`lmpgran.study.cost.measured_rates`; ``plan.rate`` before any has finished), and
    the wall time on ``workers`` cores, the longest run first as ``study run`` takes them
    (:func:`lmpgran.study.cost.makespan`)."""
    rate, measured = measured_rates([study.root for study in studies], plan.rate)
    tables = [cost_table(study, rate) for study in studies]
    hours = [h for table in tables for h in table["core_hours"]]
    todo = [h for table in tables for h in table["remaining_core_hours"] if h > 0]
    remaining = float(sum(todo))
    kinds = {job.scene.kind for study in studies for job in study.jobs}
    return {"jobs": len(hours), "unfinished": len(todo), "rate": rate, "kinds": kinds, "measured_runs": measured,
            "core_hours": float(sum(hours)), "remaining_core_hours": remaining,
            "wall_hours": makespan(todo, workers), "workers": workers}


def describe_estimate(cost: dict) -> str:
    return (f"estimate: {cost['unfinished']} of {cost['jobs']} runs to go, {cost['remaining_core_hours']:.2f} "
            f"core-hours ({cost['core_hours']:.2f} for the whole study), about {60 * cost['wall_hours']:.0f} min "
            f"of wall time on {cost['workers']} core(s), at {rate_text(cost['rate'], cost['kinds'])} atom-steps/s per core ("
            + (f"medians of {cost['measured_runs']} finished run(s)" if cost["measured_runs"] else "the reference machine's")
            + "; lmpgran.study.cost; packings, analysis and the speed-against-error study come on top)")


def run_studies(plan: Plan, out: Path, *, workers: int, run: bool, progress: bool, studies=None):
    """Load (and, with ``run``, run locally) the plan's studies under ``out/study``; ``studies``
    (already loaded, e.g. a submission's manifest) replace the plan's files."""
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


#: The run directory of Fig. 1 under a report's output, when no case of the plan gives it.
PROFILE_RUN = "fig1-run"


def profile_run(plan: Plan, out: Path, *, progress: bool):
    """Fig. 1: plane shear at I = 0.01 with stress strips and snapshots."""
    strain = plan.profile_strain
    scene = PlaneShear(grains=plan.profile_grains, inertial_number=0.01, strain=strain,
                       profile_strain=strain / 12, dump_strain=strain / 30, checkpoint_strain=strain / 3)
    return run(scene, Path(out) / PROFILE_RUN, resume=True, progress=progress)
