"""`lmpgran study ...`: run a study file locally, submit it to Slurm (or write PBS scripts),
follow it, and collect its results. See docs/hpc.md."""
from __future__ import annotations

import json
import sys
from pathlib import Path

from ..checks import integer
from ..study.cost import PROFILE_COST
from . import add_ranks, add_workers, output_path, plus_minus, positive_integer, positive_number


def register(subparsers) -> None:
    p = subparsers.add_parser("study", help="run, submit, follow and collect a study (workflows/*.toml)")
    sub = p.add_subparsers(dest="study_command", metavar="ACTION", required=True)

    def action(name: str, help: str, func, *, study: bool = True):
        a = sub.add_parser(name, help=help)
        if study:
            a.add_argument("file", type=Path, nargs="?",
                           help="a study file (workflows/*.toml) or a submission's jobs.json "
                                "(default: the one in the working directory)")
            a.add_argument("--root", type=output_path, help="where the study's jobs live (default: studies/<name>)")
            a.add_argument("--override", action="append", default=[], metavar="KEY=VALUE",
                           help="set a scene parameter on every job that has it (repeatable), "
                                "e.g. --override strain=0.05; validated like the study file")
        a.set_defaults(func=func)
        return a

    r = action("run", "run every unfinished job on this machine, in a process pool", _run)
    r.add_argument("--local", action="store_true",
                   help="run here, the only choice of study run (for a cluster: study submit)")
    add_workers(r, type=int, help="jobs run at once (default: cores / --ranks)")
    add_ranks(r, type=int, default=1, help="MPI ranks per job")
    r.add_argument("--only", action="append", default=[], metavar="LABEL",
                   help="run only the jobs whose label (or hash) matches this shell pattern "
                        "(repeatable), e.g. --only 'pf-80-*'")
    r.add_argument("--no-progress", action="store_true", help="no progress bar")

    s = action("submit", "write the batch scripts and queue them (sims array -> analysis -> aggregation)",
               _submit)
    s.add_argument("--scheduler", choices=["slurm", "pbs"], default="slurm", help="batch system")
    s.add_argument("--partition", help="partition (queue) of every job (default: the site's)")
    s.add_argument("--account", help="account charged for every job (default: the site's)")
    s.add_argument("--time", help="limit per simulation task, minutes or [D-]HH:MM:SS "
                                  "(default: twice the estimate of the longest job)")
    s.add_argument("--nodes", type=positive_integer, help="nodes per simulation (default: the scheduler's)")
    s.add_argument("--ranks", type=int, metavar="R",
                   help="MPI ranks per simulation (Slurm's --ntasks; default: the study's [resources] ranks)")
    s.add_argument("--module", dest="modules", action="append", default=[], metavar="NAME",
                   help="module to load in every job (repeatable)")
    s.add_argument("--lammps-cmd", metavar="CMD",
                   help="run the standalone deck with the site's LAMMPS, e.g. 'srun lmp'")
    s.add_argument("--launcher", metavar="CMD",
                   help="run lmpgran's in-process runner under CMD (default with --ranks > 1: 'srun --mpi=pmi2')")
    s.add_argument("--python", default=sys.executable, help="python with lmpgran, as seen on the nodes")
    s.add_argument("--max-parallel", type=positive_integer, metavar="N", help="array tasks running at once")
    s.add_argument("--rate", type=positive_number, help="atom-steps/s per core for the time estimate")
    s.add_argument("--dry-run", action="store_true", help="print the scripts; write and queue nothing")

    st = action("status", "done, running, failed and pending jobs; the log tail of failed ones", _status)
    st.add_argument("--lines", type=int, default=8, help="log lines shown per failed job")

    action("collect", "merge the jobs' results into tables (results/<kind>.csv) and figures", _collect)
    action("analyze", "run the analysis steps of every finished job", _analyze)

    e = action("estimate", "predicted core-hours per job from scene sizes and measured atom-steps/s",
               _estimate)
    e.add_argument("--rate", type=positive_number,
                   help="atom-steps/s per core (default: the median of the study's finished runs, "
                        "else the reference machine's)")
    e.add_argument("--cores", type=int, default=1, help="also print the wall time on this many cores (ideal scaling)")
    add_workers(e, type=positive_integer, default=None,
                help="jobs run at once, as `study run --workers` (default: cores / the study's ranks)")

    t = action("task", "run one job (what each batch array task calls)", _task)
    t.add_argument("index", help="the job's index in the study (or its hash)")
    t.add_argument("--lammps-cmd", metavar="CMD", help="run the standalone deck with this LAMMPS command")
    t.add_argument("--launcher", metavar="CMD", help="run lmpgran's in-process runner under CMD")
    add_ranks(t, type=int, default=1, help="MPI ranks")


def _open(args):
    from ..study.points import open_study, parse_overrides

    return open_study(args.file, args.root, parse_overrides(args.override))


def _run(args) -> int:
    from ..study import run_local
    from ..study.state import run_complete

    study = _open(args)
    failed = run_local(study, workers=args.workers, ranks=args.ranks, progress=not args.no_progress,
                       only=args.only)
    _print_results(study)
    done = sum(run_complete(job) for job in study.jobs)
    print(f"{study.name}: {done} of {len(study.jobs)} jobs done; "
          f"tables in {study.root / 'results'}")
    for label, error in failed.items():
        print(f"  failed: {label}: {error}")
    return 3 if failed else 0


#: Columns of the results table printed at the end of `study run`, when the jobs have them.
RESULT_COLUMNS = ("mu", "phi", "I", "ell", "top_wall_shear", "local_log_rms", "cooperative_log_rms",
                  "cluster_log_rms")


def results_table(table) -> str:
    """A collected table as text: label, the varied parameters, results as mean ± error."""
    shown = {"job": table["label"]}
    for column in table.columns:
        if column.startswith("scene."):
            shown[column.removeprefix("scene.")] = table[column].map(lambda v: f"{v:g}" if isinstance(v, float) else str(v))
    for name in RESULT_COLUMNS:
        if name in table:
            errors = table[f"{name}_err"] if f"{name}_err" in table else [None] * len(table)
            shown[name] = [plus_minus(m, e) if m == m and m is not None else "-" for m, e in zip(table[name], errors)]
    if "core_seconds" in table:
        shown["core-h"] = table["core_seconds"].map(lambda v: f"{v / 3600:.2g}" if v == v else "-")
    rows = [dict(zip(shown, values)) for values in zip(*shown.values())]
    widths = {k: max(len(k), *(len(str(r[k])) for r in rows)) for k in shown}
    lines = ["  ".join(k.ljust(widths[k]) for k in shown)]
    lines += ["  ".join(str(r[k]).ljust(widths[k]) for k in shown) for r in rows]
    return "\n".join(line.rstrip() for line in lines)


def _print_results(study) -> None:
    from ..study import collect

    for kind, table in collect(study, write=False, figures=False).items():
        if len(table):
            print(f"== {kind}")
            print(results_table(table))


def _submit(args) -> int:
    from ..study.schedulers import BatchOptions, new_submission_dir, render, submit
    from ..study import ATOM_STEPS_PER_CORE_SECOND

    study = _open(args)
    options = BatchOptions(
        scheduler=args.scheduler, partition=args.partition, account=args.account, time=args.time,
        nodes=args.nodes, ranks=args.ranks, modules=args.modules, lammps_cmd=args.lammps_cmd,
        launcher=args.launcher, python=args.python, max_parallel=args.max_parallel,
        rate=args.rate or ATOM_STEPS_PER_CORE_SECOND,
    )
    if args.dry_run:
        for name, text in render(study, options, new_submission_dir(study)).items():
            print(f"# ===== {name} =====")
            print(text, end="")
        return 0
    record = submit(study, options)
    print(f"{study.name}: queued {record['tasks']} simulation task(s) as {record['simulations']}, "
          f"analysis {record['analysis']}, aggregation {record['aggregation']}")
    print(f"scripts and logs in {record['submission']}; follow with: lmpgran study status {study.source}")
    return 0


def _status(args) -> int:
    from ..study.schedulers import batch_job_states, latest_submission, queued_jobs
    from ..study import job_states, last_log_lines

    study = _open(args)
    record = latest_submission(study)
    states = job_states(study, queued_jobs(record) if record else None)
    counts = {s: 0 for s in ("done", "running", "failed", "pending")}
    width = max((len(j.label) for j in study.jobs), default=5)
    print(f"study {study.name}: {len(study.jobs)} jobs in {study.root}")
    for job in study.jobs:
        state = states[job.key]
        counts[state.state] += 1
        print(f"  {state.state:<8} {job.label:<{width}}  {job.key}  {state.detail}")
    print("  " + ", ".join(f"{n} {s}" for s, n in counts.items()))
    if record:
        print(f"latest submission ({record['submission']}):")
        for what, text in batch_job_states(record).items():
            print(f"  {what:<12} {text}")
    for job in study.jobs:
        if states[job.key].state == "failed":
            print(f"\nfailed: {job.label} ({job.directory})")
            for line in last_log_lines(job, args.lines):
                print(f"  {line}")
    return 0


def _collect(args) -> int:
    import pandas as pd

    from ..study import collect

    study = _open(args)
    tables = collect(study)
    with pd.option_context("display.width", 200, "display.max_columns", 30, "display.precision", 4):
        for kind, table in tables.items():
            print(f"== {kind} ({int(table['done'].sum())} of {len(table)} done) -> "
                  f"{study.root / 'results' / (kind + '.csv')}")
            print(table.drop(columns=["job"]).to_string(index=False))
    return 0


def _analyze(args) -> int:
    from ..study import analyze

    study = _open(args)
    done, missing, failed = analyze(study)
    print(f"{study.name}: analysed {done} job(s)" + (f"; not done: {', '.join(missing)}" if missing else ""))
    for label, error in failed.items():
        print(f"  analysis failed: {label}: {error}")
    return 3 if failed else 0


def _estimate(args) -> int:
    from ..study import cost_table
    from ..study.cost import cores, makespan, measured_rates, rate_text

    integer("--cores", args.cores)
    study = _open(args)
    rate, measured = (args.rate, 0) if args.rate else measured_rates(study.root)
    table = cost_table(study, rate)
    source = ("given" if args.rate else f"medians of {measured} finished job(s), per scene kind" if measured
              else "the reference machine's; no finished job here yet")
    kinds = {job.scene.kind for job in study.jobs}
    print(f"study {study.name}: {len(table)} jobs at {rate_text(rate, kinds)} atom-steps/s per core ({source}; "
          f"runs with profiles x{PROFILE_COST:g})")
    cols = ["label", "grains", "steps", "atom_steps", "core_hours", "remaining_core_hours"]
    if "measured_core_hours" in table:
        cols.append("measured_core_hours")
    print(table[cols].to_string(index=False, float_format=lambda x: f"{x:.4g}"))
    total = table["core_hours"].sum()
    ranks = study.resources.get("ranks", 1)
    print(f"total {total:.4g} core-hours; {total / args.cores:.4g} h wall on {args.cores} core(s) "
          f"(ideal scaling; excludes packing preparation)")
    print(f"longest job {table['core_hours'].max():.4g} core-hours: {table['core_hours'].max() / ranks:.4g} h "
          f"on the study's {ranks} rank(s) per job")
    workers = args.workers or max(1, cores() // ranks)
    left = table["remaining_core_hours"][table["remaining_core_hours"] > 0]
    wall = makespan(left / ranks, workers) * max(1.0, workers * ranks / cores())
    print(f"study run --workers {workers}: about {wall:.3g} h wall for the {len(left)} job(s) not done "
          f"({left.sum():.4g} core-hours after their checkpoints; {workers} x {ranks} rank(s) on {cores()} core(s))")
    if "measured_core_hours" in table:
        done = table.dropna(subset=["measured_core_hours"])
        ratio = done["measured_core_hours"].sum() / done["core_hours_as_run"].sum()
        print(f"measured on the {len(done)} done job(s): {done['measured_core_hours'].sum():.4g} core-hours, "
              f"{ratio:.2f}x the estimate for the lengths they ran")
    return 0


def _task(args) -> int:
    from ..study import run_job

    study = _open(args)
    result = run_job(study.job(args.index), lammps_cmd=args.lammps_cmd, launcher=args.launcher,
                     ranks=args.ranks)
    print(json.dumps({"job": result.workdir.name, "steady": result.record.get("steady", {})}))
    return 0
