"""The speed-against-error studies (lmpgran.report.accuracy): shifts, their error bars, and what is proven.

Known answers: the reference row's shift is zero with no error; a shift's error is the two
runs' errors in quadrature; a setting is proven within a tolerance only when its shift plus
twice that error is inside it, for mu and for phi.
"""
import math
from pathlib import Path

import pandas as pd
import pytest

from lmpgran.report import accuracy

TINY = accuracy.AccuracyPreset(
    grains=200, timestep_fractions=(1 / 10,), reference_fraction=1 / 20, inertial_numbers=(0.1,),
    strain={0.1: 0.4}, sizes=(200,), size_strain=0.4, contact_fractions=(1 / 20,),
    target_error={0.1: 0.2}, max_strain={0.1: 0.8})


def _table(rows):
    base = {"I": 0.1, "phi": 0.8, "phi_err": 0.0004, "core_s_per_strain": 1.0}
    return pd.DataFrame([{**base, **row} for row in rows])


def test_shifts_are_relative_to_the_reference_with_errors_in_quadrature():
    table = _table([
        {"dt_fraction": 0.01, "reference": True, "mu": 0.30, "mu_err": 0.0006, "core_s_per_strain": 4.0},
        {"dt_fraction": 0.02, "reference": False, "mu": 0.303, "mu_err": 0.0008, "core_s_per_strain": 2.0},
    ])
    out = accuracy._compare(table, table.iloc[0])
    assert out["dmu_rel"].tolist() == pytest.approx([0.0, 0.01])
    assert out["dmu_rel_err"].tolist() == pytest.approx([0.0, math.hypot(0.0006, 0.0008) / 0.30])
    assert out["cost_ratio"].tolist() == pytest.approx([1.0, 0.5])
    assert out["dmu_significant"].tolist() == [False, True]


def test_cheapest_proven_setting_needs_its_two_sigma_bound_inside_the_tolerance():
    reference = {"setting": "t_c/100", "reference": True, "mu": 0.300, "mu_err": 0.0006, "core_s_per_strain": 4.0}
    rows = [reference,
            # 0.5 % shift, 0.24 % error of the difference: 0.5 + 2*0.24 < 1 %, proven.
            {"setting": "t_c/50", "reference": False, "mu": 0.3015, "mu_err": 0.0004, "core_s_per_strain": 2.0},
            # no shift, but a 0.8 % error: not proven, though cheaper.
            {"setting": "t_c/20", "reference": False, "mu": 0.300, "mu_err": 0.0024, "core_s_per_strain": 0.8}]
    table = accuracy._compare(_table(rows), _table(rows).iloc[0])
    pick = accuracy.cheapest_within(table, "setting", 0.01)
    assert pick["setting"] == "t_c/50" and pick["cost_ratio"] == pytest.approx(0.5)
    assert pick["cheapest_unproven"].startswith("t_c/20")
    # A phi shift outside the tolerance rules a setting out as well.
    rows[1] = {**rows[1], "phi": 0.82}
    table = accuracy._compare(_table(rows), _table(rows).iloc[0])
    assert accuracy.cheapest_within(table, "setting", 0.01)["setting"] == "t_c/100"


@pytest.mark.lammps
@pytest.mark.filterwarnings("ignore::lmpgran.stats.FewSamplesWarning")
def test_knob_studies_share_runs_and_run_to_the_preset_precision(tmp_path):
    speeds = accuracy.contact_law_speeds(tmp_path / "speed", 200, steps=300, repeat=1)
    assert set(speeds) == {"granular", "hooke/history"} and min(speeds.values()) > 0
    assert accuracy.contact_law_speeds(tmp_path / "speed", 200) == pytest.approx(speeds)  # kept, not remeasured
    steps = accuracy.timestep_study(tmp_path / "runs", TINY, speeds=speeds)
    laws = accuracy.contact_law_study(tmp_path / "runs", TINY, speeds=speeds)
    # pair granular at the default t_c/50 is not in the timestep study here; t_c/20 is shared.
    names = sorted(p.name for p in Path(tmp_path / "runs").iterdir())
    assert names == ["I0.1-granular-tc10", "I0.1-granular-tc20", "I0.1-granular-tc50", "I0.1-hooke-history-tc20"]
    ref = steps[steps["reference"]].iloc[0]
    assert ref["dt_fraction"] == pytest.approx(1 / 20)
    assert ref["dmu_rel"] == 0 and ref["dmu_rel_err"] == 0 and ref["cost_ratio"] == 1
    other = steps[~steps["reference"]].iloc[0]
    assert other["dmu_rel_err"] > 0 and other["strain"] >= 0.4
    # Same law, twice the timestep: half the steps per strain, so half the cost.
    assert other["cost_ratio"] == pytest.approx(0.5, rel=1e-6)
    assert list(laws["contact_law"]) == ["granular", "hooke/history"]
    record = accuracy.knob_run(tmp_path / "runs", TINY, 0.1, 1 / 10).record
    assert record["precision"]["target_error"] == pytest.approx(0.2)
    recs = accuracy.recommendations({"timestep": steps, "contact_law": laws,
                                     "continuum_grid": accuracy.continuum_grid_study(nodes=(101,), reference_nodes=801,
                                                                                     repeat=1)})
    assert [r["knob"] for r in recs][:2] == ["timestep at I=0.1", "contact law at I=0.1"]
    figure = accuracy.cost_error_figure({"timestep": steps, "contact_law": laws}, tmp_path / "cost.png")
    assert figure.stat().st_size > 10_000
