"""Plane shear's pressure control at low I: the y barostat (fix nph/sphere, dilating every
grain affinely) holds Pyy = P while the box height does not drift against the shear.

In a Lees-Edwards box L_x is fixed and the grains' area A is constant, so the height is
L_y = A / (phi L_x) and the control's strain rate is eps_yy = d ln L_y / dt = -d ln phi / dt.
"""
import numpy as np
import pytest

from lmpgran.simulate.engine import run
from lmpgran.scenes import PlaneShear
from lmpgran.stats import Estimate, estimate, statistical_inefficiency

from _seed import seed
from _stats import assert_equivalent

#: I = 5e-4 on 200 grains through a strain of 0.2, thermo rows every 5e-4 of strain; the first
#: 0.05 is the start-up (the packing compacts under shear).
LOW_I = PlaneShear(grains=200, inertial_number=5e-4, strain=0.2, transient_strain=0.05,
                   thermo_strain=0.0005, seed=seed(1))


def _height_drift(strain: np.ndarray, log_height: np.ndarray) -> Estimate:
    """Slope d ln L_y / d strain = eps_yy / shear rate by least squares, with its standard error
    from the residuals' statistical inefficiency (they are correlated in time) and n_eff."""
    x = strain - strain.mean()
    slope, intercept = np.polyfit(x, log_height, 1)
    residuals = log_height - (slope * x + intercept)
    g = statistical_inefficiency(residuals)
    error = float(np.sqrt(g) * residuals.std(ddof=2) / np.sqrt((x**2).sum()))
    return Estimate(float(slope), error, g, len(x) / g)


@pytest.mark.lammps
def test_low_inertial_number_holds_the_pressure_without_straining_the_box(tmp_path):
    """Claims (TOST at the suite's ALPHA, false alarm <= 1e-3 each): once steady the height does
    not drift, |eps_yy| under half the shear rate: a height control that strains the box at the
    order of the shear rate fails. (Per thermo row the affine barostat breathes at about 0.3
    shear rates rms; the drift's error bar is 0.02-0.035 on n_eff ~ 7 at offsets 0-2, so this run
    resolves no finer: a tenth of the rate would need a run ~10 times longer.) Pyy holds P to
    1 % (gain 1 held it within 0.5 %; σ ~ 4e-5); so I is the imposed one to 1 % (I ∝ 1 /
    sqrt(Pyy), the same rows)."""
    result = run(LOW_I, tmp_path / "r", progress=False)
    thermo = result.thermo[result.thermo["strain"] > LOW_I.transient_strain]
    drift = _height_drift(thermo["strain"].to_numpy(), -np.log(thermo["phi"].to_numpy()))
    pyy = estimate(thermo["Pyy"].to_numpy(), warn=False)
    print(f"\nheight drift {drift}, Pyy {pyy}, I {result.inertial_number}")
    assert_equivalent(drift, 0.0, 0.5, claim="d ln L_y / d strain once steady")
    assert_equivalent(pyy, LOW_I.pressure, 0.01 * LOW_I.pressure, claim="steady Pyy")
    assert_equivalent(result.inertial_number, 5e-4, 0.01 * 5e-4, claim="steady I")
