"""`lmpgran reproduce` and `lmpgran bench accuracy`: the paper's results, and speed against error."""
from __future__ import annotations

from pathlib import Path

from ..checks import integer_text
from ..errors import InputError
from . import add_ranks, add_workers, output_path


def register(subparsers) -> None:
    r = subparsers.add_parser("reproduce", help="run or collect everything behind the paper's results; "
                                                "write a Markdown report with figures")
    size = r.add_mutually_exclusive_group()
    size.add_argument("--quick", action="store_true", help="reduced sizes for 2 cores (the default)")
    size.add_argument("--medium", action="store_true",
                      help="workflows/medium.toml: the paper's numbers settled in about 90 min on 2 cores "
                           "(prints its estimate first; rerun to resume)")
    size.add_argument("--paper-size", action="store_true",
                      help="workflows/paper_size.toml pooled with medium.toml: alpha from 10 000-grain boxes "
                           "and the four tallest Table 1 rows at full height (several hours on 2 cores; give "
                           "the medium's --out to reuse its runs; prints its estimate first; rerun to resume)")
    size.add_argument("--full", action="store_true",
                      help="the paper's sizes, from studies already run (e.g. through `lmpgran study submit`)")
    size.add_argument("--study", type=Path, metavar="FILE",
                      help="build the report from the finished jobs of this study file or submission "
                           "manifest (jobs.json), in place, with the layout its [analysis] report names; "
                           "runs nothing (what a study's aggregation job calls)")
    r.add_argument("--out", type=output_path, required=True, help="output directory (runs, figures, report.md)")
    add_workers(r, default="2", help="local runs at once (quick)")
    r.add_argument("--no-accuracy", action="store_true", help="leave out the speed-against-error study")
    r.add_argument("--allow-dirty", action="store_true",
                   help="write into the checkout's docs/ although it has uncommitted changes (the report "
                        "then names a commit that cannot make it again)")
    r.add_argument("--no-progress", action="store_true", help="no progress bars")
    r.set_defaults(func=_reproduce)

    b = subparsers.add_parser("bench", help="measured benchmarks")
    sub = b.add_subparsers(dest="bench_command", metavar="WHAT", required=True)
    a = sub.add_parser("accuracy", help="cost against error of the timestep, contact law, size, "
                                        "sampling and continuum grid")
    a.add_argument("--out", type=output_path, required=True, help="output directory of the accuracy study")
    size = a.add_mutually_exclusive_group()
    size.add_argument("--medium", action="store_true",
                      help="every run to a precision target on mu, so each shift is resolved to <= 0.5 %% "
                           "(about 1.4 core-hours on an idle machine; resumable)")
    size.add_argument("--full", action="store_true", help="larger systems and longer runs")
    a.add_argument("--workers", metavar="K", default="1", help="knob runs at once (default 1)")
    add_ranks(a)
    a.set_defaults(func=_accuracy)


def _count(flag: str, text: str) -> int:
    return integer_text(f"--{flag}", text)


def _reproduce(args) -> int:
    from ..report import FULL, MEDIUM, PAPER_SIZE, PLANS, QUICK, check_clean, describe_estimate, plan_estimate, plan_studies, reproduce

    workers = _count("workers", args.workers)
    if args.study is not None:
        from ..study import open_study

        study = open_study(args.study)
        if study.report is None:
            raise InputError(f"--study: {args.study} names no report layout ([analysis] report = "
                             f"one of {', '.join(PLANS)})")
        report = reproduce(args.out, plan=PLANS[study.report], workers=workers, run=False,
                           accuracy=not args.no_accuracy, progress=not args.no_progress, studies=[study],
                           allow_dirty=args.allow_dirty)
        print(f"wrote {report}")
        return 0
    plan = FULL if args.full else MEDIUM if args.medium else PAPER_SIZE if args.paper_size else QUICK
    check_clean(args.out, args.allow_dirty)  # before the runs, not after them
    studies = plan_studies(plan, args.out)
    print(f"lmpgran reproduce --{plan.name}: {describe_estimate(plan_estimate(plan, studies, workers))}",
          flush=True)
    report = reproduce(args.out, plan=plan, workers=workers, run=not args.full,
                       accuracy=not args.no_accuracy, progress=not args.no_progress, studies=studies,
                       allow_dirty=args.allow_dirty)
    print(f"wrote {report}")
    return 0


def _accuracy(args) -> int:
    from ..report import accuracy
    from ..report.machinery import run_cluster_length

    preset = accuracy.FULL if args.full else accuracy.MEDIUM if args.medium else accuracy.QUICK
    tables = accuracy.run_all(args.out, preset, ranks=_count("ranks", args.ranks), progress=True,
                              cluster_lengths=run_cluster_length, workers=_count("workers", args.workers))
    accuracy.cost_error_figure(tables, args.out / "cost_error.png")
    for name, table in tables.items():
        print(f"\n== {name} ==\n{table.to_string(index=False)}")
    print("\ncheapest settings proven within tolerance (|shift| + 2 sigma, for mu and phi):")
    for rec in accuracy.recommendations(tables):
        unproven = f"; cheaper but unproven: {rec['cheapest_unproven']}" if rec.get("cheapest_unproven") else ""
        print(f"  {rec['knob']}: {rec['setting']} (dmu {rec['dmu']}{unproven})")
    print(f"\ntables in {args.out}")
    return 0
