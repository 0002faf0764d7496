"""`lmpgran info`: what LAMMPS this environment has, and where it was found."""
from __future__ import annotations

import json

from ..lammps_env import info


def register(subparsers) -> None:
    p = subparsers.add_parser("info", help="LAMMPS version, packages, MPI support and paths")
    p.add_argument("--json", action="store_true", help="print as JSON")
    p.set_defaults(func=_run)


def _run(args) -> int:
    found = info()
    if args.json:
        print(json.dumps(found, indent=2))
        return 0
    print(f"LAMMPS version        {found['lammps_version']}")
    print(f"MPI support           {'yes' if found['mpi_support'] else 'no'}")
    print(f"lammps module         {found['lammps_module']}")
    print(f"MPI library           {found['mpi_library']}")
    print(f"lmp executable        {found['lmp']}")
    print(f"mpirun                {found['mpirun']}")
    for style, ok in found["styles"].items():
        print(f"{style:<22}{'yes' if ok else 'MISSING'}")
    print(f"packages              {' '.join(found['packages'])}")
    return 0
