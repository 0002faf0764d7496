"""The seed offset of the test suite: every LAMMPS-running test takes its seeds from here.

``LMPGRAN_TEST_SEED`` (an integer >= 0, default 0) shifts every seed of the suite to another
set of realisations. The physics tests state claims that hold for any trajectory, with a
stated false-alarm rate (``tests/_stats.py``), so the suite passes at any offset; CI runs the
``lammps``-marked tests at offset 0 and at offset 1 (``.ci/run``).
"""
from __future__ import annotations

import os

#: Seeds of one offset lie in [SPAN * offset + 1, SPAN * (offset + 1)): offsets never share one.
SPAN = 1000


def offset() -> int:
    """``LMPGRAN_TEST_SEED`` as an integer (0 when unset)."""
    text = os.environ.get("LMPGRAN_TEST_SEED", "0").strip() or "0"
    try:
        value = int(text)
    except ValueError:
        raise ValueError(f"LMPGRAN_TEST_SEED: expected an integer >= 0, got {text!r}") from None
    if value < 0:
        raise ValueError(f"LMPGRAN_TEST_SEED: expected an integer >= 0, got {value}")
    return value


def seed(base: int) -> int:
    """The seed a test asks for as ``base`` (1 <= base < SPAN), moved by the suite's offset."""
    if not 1 <= int(base) < SPAN:
        raise ValueError(f"seed base {base}: must be in [1, {SPAN})")
    return int(base) + SPAN * offset()
