"""Hard cases: each gives a finite answer or a clear error, never NaN and never a hang."""
import numpy as np
import pytest

from lmpgran.continuum import (ConvergenceError, LocalRheology, MODELS, cases, cluster,
                               cooperative, local)
from lmpgran.errors import InputError

MU0 = 0.26
NONLOCAL = [cooperative, cluster]


def assert_clean(r):
    assert np.all(np.isfinite(r.I)) and np.all(r.I >= 0)
    assert np.all(np.isfinite(r.shear_rate))
    assert not np.any(np.isnan(r.length))
    assert not np.isnan(r.mean_length)


@pytest.mark.parametrize("model", MODELS.values())
def test_below_yield_everywhere_is_no_flow(model):
    y = np.linspace(0, 30, 200)
    r = model(y, 0.2 - 0.1 * y / 30, np.ones_like(y))
    assert_clean(r)
    assert np.all(r.I == 0)
    assert np.all(np.isfinite(r.length))  # xi = A d / sqrt(mu0 - mu) is finite here


def test_at_yield_everywhere_is_no_flow_for_the_cooperative_model():
    y = np.linspace(0, 10, 50)
    r = cooperative(y, np.full_like(y, MU0), np.ones_like(y))
    assert np.all(r.I == 0)
    assert np.all(np.isinf(r.length)) and np.isinf(r.mean_length)


@pytest.mark.parametrize("model", NONLOCAL)
def test_at_yield_over_a_region(model):
    """mu = mu0 on 10 <= y <= 20: xi is infinite there, and f'' = 0 makes f linear."""
    y = np.linspace(0, 30, 301)
    mu = np.where(y < 10, MU0 + 0.1 * (10 - y) / 10, MU0)
    mu = np.where(y > 20, MU0 - 0.05 * (y - 20) / 10, mu)
    r = model(y, mu, np.ones_like(y))
    assert_clean(r)
    assert r.I[0] > r.I[150] > 0
    region = (y >= 10) & (y <= 20)
    if model is cooperative:
        f = r.I[region] / MU0  # P = 1: f = gamma_dot / |mu| = I / mu0
        # f'' = 0 on the nodes, so f is linear and interpolates exactly onto the points y
        assert np.max(np.abs(np.diff(f, 2))) < 1e-10 * f.max()
        assert np.all(np.isinf(r.length[region]))
        assert np.isinf(r.mean_length)
    else:
        assert np.isfinite(r.mean_length)


@pytest.mark.parametrize("model", MODELS.values())
def test_crossing_mu0_at_and_between_points(model):
    """mu linear, crossing mu0 at y = 12: on a data point (n = 61, with |mu| - mu0 = 0 there
    exactly), between two (n = 62), and on a fine reference; all agree."""
    H = 30.0
    profile = lambda y: np.where(np.isclose(y, 12), MU0, MU0 + 0.1 * (12 - y) / H)
    fine = np.linspace(0, H, 6001)
    ref = model(fine, profile(fine), np.ones_like(fine))
    for n in (61, 62):
        y = np.linspace(0, H, n)
        mu = profile(y)
        assert (mu == MU0).any() == (n == 61)
        r = model(y, mu, np.ones_like(y))
        assert_clean(r)
        assert np.max(np.abs(r.I - np.interp(y, fine, ref.I))) < 1e-4 * ref.I.max()
        if model is not local:  # a node sits on the yield point
            assert np.min(np.abs(r.info["grid"] - 12)) < 1e-12
        if model is cooperative:
            assert np.isinf(r.length[mu == MU0]).all()


@pytest.mark.parametrize("model", NONLOCAL)
def test_crossing_mu0_a_hair_from_a_node(model):
    """Crossings 1e-13 from a node, or two crossings either side of a cell's midpoint."""
    y = np.linspace(0, 10, 1001)
    for y_c in (5.0 + 1e-13, 5.005 - 1e-13):
        mu = np.where(y < 5.005, MU0 + 0.1 * (y_c - y), MU0 - 0.1 * (y - 5.005 - 1e-13))
        r = model(y, mu, np.ones_like(y))
        assert_clean(r)
        assert np.all(np.diff(r.info["grid"]) > 0)


@pytest.mark.parametrize("n", [161, 160])  # centre on a point, and between two
@pytest.mark.parametrize("model", MODELS.values())
def test_sign_change_poiseuille(model, n):
    y, mu, P = cases.poiseuille(np.linspace(0, 80, n))
    r = model(y, mu, P)
    assert_clean(r)
    np.testing.assert_allclose(r.I, r.I[::-1], rtol=1e-6, atol=1e-12)  # symmetric
    np.testing.assert_allclose(r.shear_rate, -r.shear_rate[::-1], rtol=1e-6, atol=1e-12)
    assert np.all(np.sign(r.shear_rate[r.I > 0]) == np.sign(mu[r.I > 0]))
    if model is cluster:
        # l vanishes at the centre: the nearest points are close to the local law, I_l = 0.
        centre = np.argsort(np.abs(y - 40))[:2]
        assert np.all(r.length[centre] <= 0.5 + 1e-9)
        assert np.all(r.I[centre] < 1e-10)


@pytest.mark.parametrize("model", NONLOCAL)
def test_very_large_I_is_close_to_local(model):
    """I up to 1e4: lengths are tiny compared with the scale of mu(y), so the model is local."""
    y = np.linspace(0, 10, 500)
    mu = 1e4 * (1 + y / 10)
    r = model(y, mu, np.ones_like(y))
    assert_clean(r)
    np.testing.assert_allclose(r.I, local(y, mu, 1.0).I, rtol=1e-6)


@pytest.mark.parametrize("model", NONLOCAL)
def test_hundred_thousand_points(model):
    y, mu, P = cases.psg(np.linspace(0, 60, 100_000))
    r = model(y, mu, P)
    assert_clean(r)
    assert r.info["grid"].size == 100_000
    coarse = model(*cases.psg(np.linspace(0, 60, 2001)))
    assert np.max(np.abs(np.interp(y, coarse.y, coarse.I) - r.I)) < 1e-4 * r.I.max()


@pytest.mark.parametrize("model", MODELS.values())
def test_non_uniform_y(model):
    """Points crowded near the bottom wall give the same profile as a fine uniform run."""
    y = 60 * np.linspace(0, 1, 400) ** 2
    fine = np.linspace(0, 60, 20001)
    r, ref = model(*cases.psg(y)), model(*cases.psg(fine))
    assert_clean(r)
    np.testing.assert_allclose(r.I, np.interp(y, fine, ref.I), rtol=0, atol=2e-4 * ref.I.max())


def test_length_vanishes_at_both_walls():
    """With walls at both ends l(y_w) = 0: the model equation reduces to I = I_l there."""
    y, mu, P = cases.psg(np.linspace(0, 60, 601))
    r = cluster(y, mu, P)
    assert_clean(r)
    assert r.length[0] == 0 and r.length[-1] == 0
    I_l = local(y, mu, P).I
    assert r.I[0] == I_l[0] == 0 and r.I[-1] == pytest.approx(I_l[-1], rel=1e-12)
    np.testing.assert_allclose(r.length[1:5], y[1:5])  # l = distance to the wall near it


def test_walls_outside_the_profile():
    """Strip centres 0.25 .. H-0.25 with walls at 0 and H: l = 0.25 at the first strip."""
    y, mu, P = cases.psg()
    r = cluster(y, mu, P, walls=(0, 60))
    assert_clean(r)
    assert r.length[0] == pytest.approx(0.25)


def oscillating_case():
    """A fast layer (mu = 0.6) next to a deep creeping zone without a wall.

    In the creeping zone I decays over l/sqrt(24) = d/sqrt(24 I): a larger I shortens l and
    collapses I, a smaller one lengthens l and raises it. The plain substitution
    I -> l(I) -> I therefore jumps between two profiles instead of converging.
    """
    y = np.linspace(0, 100, 2000)
    return y, np.where(y < 10, 0.6, 0.1), np.ones_like(y)


def test_oscillating_substitution_converges_with_newton():
    y, mu, P = oscillating_case()
    probe = np.searchsorted(y, 25)
    I, history = local(y, mu, P).I, []
    for _ in range(8):
        I = cluster(y, mu, P, walls=(), I_given=I).I
        history.append(I[probe])
    # Plain substitution: I at y = 25 swings by many decades from one step to the next.
    swings = np.abs(np.diff(np.log10(np.maximum(history, 1e-300))))
    assert np.all(swings > 3), history
    r = cluster(y, mu, P, walls=())
    assert_clean(r)
    assert r.info["iterations"] <= 20
    # A fixed point: l taken from the solution reproduces the solution, up to interpolating
    # I between y and the internal grid (one of whose nodes sits on the yield point).
    again = cluster(y, mu, P, walls=(), I_given=r.I)
    np.testing.assert_allclose(again.I, r.I, rtol=1e-3)


def test_iteration_cap_raises_a_clear_error():
    y, mu, P = oscillating_case()
    with pytest.raises(ConvergenceError, match="max_iter=2"):
        cluster(y, mu, P, walls=(), max_iter=2)


def test_custom_law_parameters():
    y, mu, P = cases.psg(np.linspace(0, 60, 300))
    soft = LocalRheology(mu0=0.2, b=0.5)
    assert cluster(y, mu, P, law=soft).I.max() > cluster(y, mu, P).I.max()


GOOD = dict(y=np.linspace(0, 1, 5), mu=np.full(5, 0.3), P=np.ones(5))


@pytest.mark.parametrize("change, name", [
    (dict(y=[0, 0.5, 0.4, 0.8, 1.0]), "y"),  # unsorted
    (dict(y=[0, 0.5, 0.5, 0.8, 1.0]), "y"),  # duplicate
    (dict(y=[0, np.nan, 0.5, 0.8, 1.0]), "y"),
    (dict(y=[0, 1]), "y"),  # too short
    (dict(mu=[0.3, 0.3, np.nan, 0.3, 0.3]), "mu"),
    (dict(mu=[0.3] * 4), "mu"),  # mismatched length
    (dict(P=[1, 1, 0, 1, 1]), "P"),
    (dict(P=-1.0), "P"),
    (dict(P=[1, 1, 1]), "P"),
    (dict(d=0.0), "d"),
    (dict(rho=np.inf), "rho"),
])
@pytest.mark.parametrize("model", MODELS.values())
def test_bad_input_is_one_line_naming_the_argument(model, change, name):
    args = {**GOOD, **change}
    with pytest.raises(InputError) as err:
        model(**args)
    message = str(err.value)
    assert message.startswith(f"{name} ") and "\n" not in message


@pytest.mark.parametrize("model, change, name", [
    (cooperative, dict(A=-0.4), "A"),
    (cooperative, dict(n=2), "n"),
    (cluster, dict(n=10.5), "n"),
    (cluster, dict(I_given=[0.1, 0.1, -0.1, 0.1, 0.1]), "I_given"),
    (cluster, dict(I_given=[0.1, 0.1]), "I_given"),
    (cluster, dict(walls=[0.0, np.nan]), "walls"),
    (cluster, dict(max_iter=0), "max_iter"),
])
def test_bad_model_options(model, change, name):
    with pytest.raises(InputError, match=f"^{name} "):
        model(**GOOD, **change)
