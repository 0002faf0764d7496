"""fit_nonlocal: A and k recovered from profiles the models themselves made, plus noise."""
import numpy as np
import pytest

from lmpgran.continuum import cases, cluster, cooperative, fit_nonlocal
from lmpgran.errors import InputError


def _profiles(model, scatter, seed, **options):
    """A PSG and a PF profile (H = 30 and 40, g of Table 1) from a model, with log-normal noise."""
    out = []
    for k, (y, mu, P) in enumerate((cases.psg(H=30, g=0.019), cases.poiseuille(H=40, g=0.024))):
        out.append(cases.synthetic_profile(y, mu, P, scatter=scatter, floor=0.0, seed=seed + k, model=model,
                                           **options))
    return out, [(0, 30), (0, 40)]


def _free_layer():
    """A layer without walls whose mu rises linearly from 0.24 to 0.36 over 60 d: l = k d/sqrt(I)
    is uncapped (up to H) everywhere, so I(y) depends on k."""
    y = (np.arange(120) + 0.5) * 0.5
    return y, 0.24 + 0.12 * y / 60, np.ones_like(y)


@pytest.mark.parametrize("model, name, truth", [("cooperative", "A", 0.3), ("cluster", "k", 1.5)])
def test_noiseless_profiles_give_the_exact_value(model, name, truth):
    y, mu, P = _free_layer()
    function = cooperative if model == "cooperative" else cluster
    extra = {"walls": ()} if model == "cluster" else {}
    profile = cases.synthetic_profile(y, mu, P, scatter=0.0, floor=0.0, model=function,
                                      **{name: truth}, **extra)
    fit = fit_nonlocal(profile, model=model, walls=[()])
    assert fit.parameter == name
    assert fit.value == pytest.approx(truth, rel=1e-6)
    assert fit.log_rms < 1e-6 and not fit.at_bound
    # Searched where the truth is not, the fit ends on the bound and says so.
    assert fit_nonlocal(profile, model=model, walls=[()], bounds=(2 * truth, 10)).at_bound


def test_cooperative_A_is_recovered_within_its_error_bar_from_noisy_profiles():
    """A PSG (H = 30) and a PF (H = 40) profile of Table 1, fitted together."""
    profiles, walls = _profiles(cooperative, 0.1, 11, A=0.3)
    fit = fit_nonlocal(profiles, model="cooperative", walls=walls)
    print(f"A = {fit.value:.4f} ± {fit.error:.4f} (g = {fit.inefficiency:.2f}, "
          f"{fit.n_layers} strips, log error {fit.log_rms:.4f})")
    assert abs(fit.value - 0.3) < 2 * fit.error
    assert fit.error < 0.01  # the noise of 0.1 in ln I over ~140 strips pins A to a few %
    assert fit.log_rms == pytest.approx(0.1 / np.log(10), rel=0.15)  # the noise itself
    assert len(fit.comparisons) == 2


def test_cluster_k_is_recovered_within_its_error_bar_from_noisy_profiles():
    """The free layer and a PSG run (H = 60) fitted together."""
    out = []
    for k, ((y, mu, P), w) in enumerate(((_free_layer(), ()), (cases.psg(), (0, 60)))):
        out.append(cases.synthetic_profile(y, mu, P, scatter=0.1, seed=21 + k, model=cluster,
                                           k=1.5, walls=w))
    fit = fit_nonlocal(out, model="cluster", walls=[(), (0, 60)])
    print(f"k = {fit.value:.4f} ± {fit.error:.4f} (g = {fit.inefficiency:.2f}, "
          f"{fit.n_layers} strips, log error {fit.log_rms:.4f})")
    assert abs(fit.value - 1.5) < 2 * fit.error
    assert fit.error < 0.1


def test_k_is_not_identifiable_where_the_cluster_length_is_capped_everywhere():
    """Poiseuille H = 80: l = distance to a wall or to the centre at every y (I is too small
    for k d/sqrt(I) to be the shorter), so I(y) does not depend on k and the fit says so."""
    y, mu, P = cases.poiseuille()
    p = cases.synthetic_profile(y, mu, P, scatter=0.1, model=cluster, k=1.5, walls=(0, 80))
    fit = fit_nonlocal(p, model="cluster", walls=[(0, 80)])
    assert np.isinf(fit.error)


def test_error_bars_cover_the_truth_over_realisations():
    """100 noisy PSG profiles: A within 1 sigma 68% of the time (binomial sd 4.7%, so 3 sd is
    54%-82%; the factor g of pymbar averages about 1.15 on these, so the bars are a little wide)."""
    y, mu, P = cases.psg(H=30, g=0.019)
    hits = 0
    for seed in range(100):
        p = cases.synthetic_profile(y, mu, P, scatter=0.1, seed=100 + seed, A=0.3)
        fit = fit_nonlocal(p, walls=[(0, 30)])
        hits += abs(fit.value - 0.3) < fit.error
    assert 0.54 < hits / 100 < 0.82


def test_fit_nonlocal_bad_input():
    y, mu, P = cases.psg(H=30, g=0.019)
    p = cases.synthetic_profile(y, mu, P)
    with pytest.raises(InputError, match="^model"):
        fit_nonlocal(p, model="gradient")
    with pytest.raises(InputError, match="^walls"):
        fit_nonlocal(p, walls=[(0, 30), (0, 30)])
    with pytest.raises(InputError, match="^bounds"):
        fit_nonlocal(p, bounds=(1, 0.5))
    with pytest.raises(InputError, match="^profile"):
        fit_nonlocal([])
