"""Test-suite guard for Python children of a test (put on PYTHONPATH by tests/conftest.py).

While a test WITHOUT the ``lammps`` marker runs, conftest sets LMPGRAN_TEST_LAMMPS_FORBIDDEN to
its node id. A child process (``python -m lmpgran.cli ...``, an MPI rank) that then imports
the ``lammps`` module writes that id to LMPGRAN_TEST_LAMMPS_REPORT and gets an ImportError;
conftest fails the test with the reason. Outside the test suite this file is never on the path.
"""
import os
import sys

_FORBIDDEN = os.environ.get("LMPGRAN_TEST_LAMMPS_FORBIDDEN")


class _NoLammps:
    """A meta-path finder that refuses the ``lammps`` package."""

    def find_spec(self, name, path=None, target=None):
        if name != "lammps" and not name.startswith("lammps."):
            return None
        report = os.environ.get("LMPGRAN_TEST_LAMMPS_REPORT")
        if report:
            with open(report, "a", encoding="utf-8") as fh:
                fh.write(f"{_FORBIDDEN}\t{' '.join(sys.argv)}\n")
        raise ImportError(f"the test {_FORBIDDEN} starts LAMMPS in a child process but has no "
                          f"@pytest.mark.lammps marker (tests/conftest.py)")


if _FORBIDDEN:
    sys.meta_path.insert(0, _NoLammps())
