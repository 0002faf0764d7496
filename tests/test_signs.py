"""One sign convention for mu and the shear stress (docs/physics.md): tau = -sigma_xy and
mu = tau/sigma_yy have the sign of the shear rate, in every scene kind, its profiles, its wall
stresses, the synthetic profiles and the models that compare runs on them."""
import numpy as np
import pytest

from lmpgran.continuum import cases, compare
from lmpgran.simulate.engine import run
from lmpgran.scenes import PlaneShear, Poiseuille, ShearWithGravity

from _seed import seed

#: Strips sheared well above the noise: |shear rate| above this fraction of the largest.
SHEARED = 0.2


def sheared(profile):
    """The flowing strips whose shear rate is clearly non-zero."""
    flow = profile[profile["flow"]] if "flow" in profile else profile
    rate = flow["shear_rate"].abs()
    return flow[rate > SHEARED * rate.max()]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("signs")
    scenes = {
        # The packing of the other tests' tiny plane shear (grains 200, seed 3): made once.
        "plane-shear": PlaneShear(grains=200, inertial_number=0.1, strain=1.5, transient_strain=0.3,
                                  profile_strain=0.25, seed=seed(3)),
        "psg": ShearWithGravity(height=10, wall_velocity=0.5, time=40, profile_time=5, seed=seed(6)),
        "pf": Poiseuille(height=10, gravity_number=0.2, time=60, profile_time=5, seed=seed(6)),  # flowing
    }
    return {kind: run(scene, root / kind, progress=False) for kind, scene in scenes.items()}


@pytest.mark.lammps
def test_plane_shear_mu_is_positive_for_a_positive_shear_rate(runs):
    result = runs["plane-shear"]
    assert result.record["lees_edwards"]["shear_rate"] > 0
    assert result.mu.mean > 0 and (result.thermo["mu"] > 0).mean() > 0.9
    strips = result.profiles
    assert (strips["mu"] > 0).all() and (strips["sigma_xy"] < 0).all()
    np.testing.assert_allclose(strips["mu"], -strips["sigma_xy"] / strips["sigma_yy"])


@pytest.mark.lammps
@pytest.mark.parametrize("kind", ["psg", "pf"])
def test_wall_profiles_mu_has_the_sign_of_the_shear_rate(runs, kind):
    strips = sheared(runs[kind].profiles)
    assert len(strips) >= 4
    assert (np.sign(strips["mu"]) == np.sign(strips["shear_rate"])).all()
    np.testing.assert_allclose(strips["mu"], -strips["sigma_xy"] / strips["sigma_yy"])
    if kind == "psg":  # the top wall slides along +x: the whole layer shears positively
        assert (strips["shear_rate"] > 0).all()
    else:  # both signs, each on its side of the centre line
        assert (strips["shear_rate"] > 0).any() and (strips["shear_rate"] < 0).any()


@pytest.mark.lammps
def test_wall_shear_stress_is_tau_at_each_wall(runs):
    psg, pf = runs["psg"].steady, runs["pf"].steady
    # PSG: tau uniform and positive. PF: positive where the shear rate is (the bottom), negative
    # at the top.
    assert psg["top_wall_shear"].mean > 0 and psg["bottom_wall_shear"].mean > 0
    assert pf["bottom_wall_shear"].mean > 0 > pf["top_wall_shear"].mean


@pytest.mark.lammps
@pytest.mark.parametrize("kind", ["psg", "pf"])
def test_models_shear_in_the_direction_of_the_measured_flow(runs, kind):
    profile = runs[kind].profiles
    flowing = profile[profile["flow"]].reset_index(drop=True)
    result = compare(flowing, models=("local", "cooperative"))
    measured = result.profile
    strips = np.flatnonzero(measured["shear_rate"].abs() > SHEARED * measured["shear_rate"].abs().max())
    model = result.results["cooperative"].shear_rate[strips]
    assert (np.sign(model) == np.sign(measured["shear_rate"].to_numpy()[strips])).all()


def test_synthetic_profiles_follow_the_convention():
    for y, mu, P in (cases.psg(), cases.poiseuille()):
        profile = cases.synthetic_profile(y, mu, P)
        moving = profile[profile["shear_rate"].abs() > 0]
        assert (np.sign(moving["mu"]) == np.sign(moving["shear_rate"])).all()
        np.testing.assert_allclose(profile["mu"], -profile["sigma_xy"] / profile["sigma_yy"])
        result = compare(profile, models=("cooperative",))
        assert (np.sign(result.results["cooperative"].shear_rate[moving.index])
                == np.sign(moving["shear_rate"])).all()
