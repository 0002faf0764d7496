"""`lmpgran archive SOURCE DEST`: copy the finished runs under SOURCE without their bulk.

Each finished run is first measured as a report reads its dumps (lmpgran.report.measure.
keep_measurements, kept beside the run); then its records, profiles, costs and those measurements
are copied, and dumps, checkpoints and logs stay behind, so the copy is a few percent of the size.
A report built from the copy gives the same numbers. Copy an archive back into a fresh directory
to resume a study or reproduction there: its finished runs are not run again.
"""
from __future__ import annotations

from pathlib import Path

from . import output_path


def register(subparsers) -> None:
    p = subparsers.add_parser("archive", help="copy finished runs without dumps and checkpoints "
                                              "(a report from the copy gives the same numbers)")
    p.add_argument("source", type=Path, help="a directory of runs: a run, a study root or a reproduce --out")
    p.add_argument("destination", type=output_path, help="where the copy goes (same layout; finished runs "
                                                          "already there are left as they are)")
    p.set_defaults(func=_archive)


def _archive(args) -> int:
    from ..report.measure import keep_measurements
    from ..rundir import RunDir
    from ..rundir.measured import archive

    def measure(run: Path) -> None:
        if RunDir(run).dump.exists():  # a run from an archive keeps what it kept
            keep_measurements(run)

    done = archive(args.source, args.destination, measure=measure)
    print(f"archived {len(done['runs'])} finished run(s) into {args.destination}: {done['bytes'] / 1e6:.3g} MB "
          f"of their {done['source_bytes'] / 1e6:.3g} MB; {len(done['skipped'])} already there")
    if done["without_measurements"]:
        shown = ", ".join(str(p.relative_to(args.source)) for p in done["without_measurements"][:3])
        print(f"note: {len(done['without_measurements'])} of them keep no measurement ({shown}"
              f"{', ...' if len(done['without_measurements']) > 3 else ''}): a wall run without snapshots "
              "needs none; any other has lost its dump and cannot be reported from the copy")
    return 0
