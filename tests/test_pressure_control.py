"""Plane shear's pressure control at low I: the y barostat (fix nph/sphere, dilating every
grain affinely) holds Pyy = P while the box height does not drift against the shear.

In a Lees-Edwards box L_x is fixed and the grains' area A is constant, so the height is
L_y = A / (phi L_x) and the control's strain rate is eps_yy = d ln L_y / dt = -d ln phi / dt.
"""
import numpy as np
import pytest

from lmpgran.simulate.engine import run
from lmpgran.scenes import PlaneShear
from lmpgran.stats import estimate, statistical_inefficiency

#: I = 5e-4 on 200 grains through a strain of 0.2, thermo rows every 5e-4 of strain; the first
#: 0.05 is the start-up (the packing compacts under shear).
LOW_I = PlaneShear(grains=200, inertial_number=5e-4, strain=0.2, transient_strain=0.05,
                   thermo_strain=0.0005, seed=1)


def _height_drift(strain: np.ndarray, log_height: np.ndarray) -> tuple[float, float]:
    """Slope d ln L_y / d strain = eps_yy / shear rate by least squares, with its standard error
    from the residuals' statistical inefficiency (they are correlated in time)."""
    x = strain - strain.mean()
    slope, intercept = np.polyfit(x, log_height, 1)
    residuals = log_height - (slope * x + intercept)
    g = statistical_inefficiency(residuals)
    return slope, float(np.sqrt(g) * residuals.std(ddof=2) / np.sqrt((x**2).sum()))


@pytest.mark.lammps
def test_low_inertial_number_holds_the_pressure_without_straining_the_box(tmp_path):
    result = run(LOW_I, tmp_path / "r", progress=False)
    thermo = result.thermo[result.thermo["strain"] > LOW_I.transient_strain]
    # Once steady the height does not drift: |eps_yy| is under a tenth of the shear rate at 2 sigma.
    # (Per thermo row the affine barostat breathes at about 0.3 shear rates rms around it.)
    slope, error = _height_drift(thermo["strain"].to_numpy(), -np.log(thermo["phi"].to_numpy()))
    assert abs(slope) + 2 * error <= 0.1, (slope, error)
    pyy = estimate(thermo["Pyy"].to_numpy())
    assert pyy.error < 0.005 and abs(pyy.mean - LOW_I.pressure) <= 2 * pyy.error
    assert result.inertial_number.mean == pytest.approx(5e-4, rel=0.01)
