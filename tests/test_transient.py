"""The transient on real short runs (issue 23 item 8): detected on μ, φ and the normal stresses
together (the latest of their starts), never before strain 0.5, and a run with less than half
of it left after the transient is not called steady."""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from lmpgran.rundir.thermo import MIN_STEADY_FRACTION, TRANSIENT_FLOOR_STRAIN, steady_start, steady_state
from lmpgran.scenes import PlaneShear
from lmpgran.simulate.engine import run
from lmpgran.stats import detect_transient


def _thermo(strain, **signals):
    return pd.DataFrame({"step": np.arange(strain.size), "strain": strain, **signals})


def test_the_latest_signal_sets_the_start():
    # μ settles at once; φ relaxes until strain 1.2 (a known answer: an exponential ramp then noise).
    rng = np.random.default_rng(0)
    strain = np.linspace(0, 4, 400)
    phi = 0.800 + 0.004 * np.exp(-strain / 0.25) * (strain < 1.2) + rng.normal(0, 1e-4, strain.size)
    phi[strain < 1.2] += 0.004 * (1.2 - strain[strain < 1.2])
    thermo = _thermo(strain, mu=0.3 + rng.normal(0, 0.01, strain.size), phi=phi,
                     Pxx=1 + rng.normal(0, 0.01, strain.size), Pyy=1 + rng.normal(0, 0.01, strain.size))
    found = steady_start(thermo)
    assert found["signal"] == "phi" and found["strain"] == max(found["by_signal"].values())
    assert found["by_signal"]["mu"] < TRANSIENT_FLOOR_STRAIN < found["strain"]
    assert found["strain"] == pytest.approx(1.2, abs=0.15) and found["steady"]


def test_the_floor_and_the_refusal():
    rng = np.random.default_rng(1)
    strain = np.linspace(0, 0.8, 200)
    flat = {name: 1 + rng.normal(0, 0.01, strain.size) for name in ("mu", "phi", "Pxx", "Pyy")}
    found = steady_start(_thermo(strain, **flat))
    # Noise alone: every detection lands early; the floor holds the start at 0.5, leaving 3/8 < 1/2.
    assert found["signal"] == "floor" and found["strain"] == TRANSIENT_FLOOR_STRAIN
    assert found["steady_fraction"] == pytest.approx(0.375) and not found["steady"]


@pytest.mark.lammps
def test_short_real_runs(tmp_path):
    """A fresh 300-grain plane shear: μ alone calls it steady almost at once, the joint rule and
    the floor do not; cut at strain 0.8 it is refused."""
    long = run(PlaneShear(grains=300, inertial_number=0.1, strain=2.0, seed=5), tmp_path / "long", progress=False)
    record = long.record["transient"]
    mu_alone = detect_transient(long.thermo["mu"].to_numpy(), long.thermo["strain"].to_numpy()).at
    assert record["detected"] and record["strain"] >= max(TRANSIENT_FLOOR_STRAIN, mu_alone)
    assert record["strain"] == pytest.approx(max(TRANSIENT_FLOOR_STRAIN, *record["by_signal"].values()))
    assert set(record["by_signal"]) == {"mu", "phi", "Pxx", "Pyy"}
    assert record["steady"] and record["steady_fraction"] >= MIN_STEADY_FRACTION
    # The same run's first 0.8 strain: less than half of it is left after the floor.
    short = long.thermo[long.thermo["strain"] <= 0.8]
    _, cut = steady_state(short, transient_strain=None, shear_rate=long.record["lees_edwards"]["shear_rate"])
    assert not cut["steady"] and cut["warning"].startswith("not steady")
    refused = run(PlaneShear(grains=300, inertial_number=0.1, strain=0.8, seed=5), tmp_path / "short", progress=False)
    assert not refused.record["transient"]["steady"]
    assert "not steady" in refused.summary()
