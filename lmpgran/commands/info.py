"""`lmpgran info`: the environment lmpgran runs in (its provenance), and where LAMMPS was found."""
from __future__ import annotations

import json

from ..provenance import environment


def register(subparsers) -> None:
    p = subparsers.add_parser("info", help="lmpgran, LAMMPS and library versions, MPI support and paths")
    p.add_argument("--json", action="store_true", help="print the provenance record as JSON")
    p.set_defaults(func=_run)


def _run(args) -> int:
    found = environment()
    if args.json:
        print(json.dumps(found, indent=2))
        return 0
    code, lammps = found["lmpgran"], found["lammps"]
    state = "" if code["commit"] is None else f" ({code['commit'][:12]}{', dirty' if code['dirty'] else ''})"
    print(f"lmpgran               {code['version']}{state}")
    print(f"LAMMPS version        {lammps['version']}")
    print(f"MPI support           {'yes' if lammps['mpi_support'] else 'no'}")
    print(f"lammps module         {lammps['lammps_module']}")
    print(f"MPI library           {lammps['mpi_library']}")
    print(f"lmp executable        {lammps['lmp']}")
    print(f"mpirun                {lammps['mpirun']}")
    for style, ok in lammps["styles"].items():
        print(f"{style:<22}{'yes' if ok else 'MISSING'}")
    print(f"packages              {' '.join(lammps['packages'])}")
    print(f"Python                {found['python']}")
    for name, version in found["libraries"].items():
        print(f"{name:<22}{version}")
    print(f"host                  {found['host']['name']} ({found['host']['cpus']} CPUs)")
    return 0
