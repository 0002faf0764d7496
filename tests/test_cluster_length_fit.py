"""k of the cluster model's length ℓ(y) = min(k d/√I, cap), fitted to measured ⟨ℓ⟩_w(y) (issue 24)."""
import numpy as np
import pandas as pd
import pytest

from lmpgran.continuum.lengths import cluster_length, fit_cluster_length
from lmpgran.errors import InputError

#: |z| beyond which a true value counts as missed: a false alarm in 0.27 % of draws per check.
Z = 3.0


def _profile(height=40.0, strips=40, I_top=0.05):
    """A PSG-like layer: μ falling linearly to below μ0 at the bottom, I from the paper's law."""
    y = (np.arange(strips) + 0.5) * height / strips
    mu = 0.5 - 0.3 * y / height
    I = np.clip((mu - 0.26) / 1.1, 0.0, None) + 1e-4
    return pd.DataFrame({"y": y, "mu": mu, "P": np.ones(strips), "I": I, "I_err": 0.02 * I})


@pytest.mark.parametrize("draw", range(5))
def test_the_fit_recovers_k_within_its_error_bar(draw, seed):
    rng = np.random.default_rng(seed(100 + draw))
    profile = _profile()
    k_true = 2.0
    y = np.linspace(1.0, 39.0, 20)
    I = np.interp(y, profile["y"], profile["I"])
    true = cluster_length(y, np.interp(y, profile["y"], profile["mu"]), I, k=k_true, walls=(0.0, 40.0))
    err = 0.05 * true
    lengths = pd.DataFrame({"y": y, "ell_w": true + rng.normal(0, 1, y.size) * err, "ell_w_err": err})
    fit = fit_cluster_length(lengths, profile, walls=(0.0, 40.0))
    assert fit.n_free >= 5 and fit.n_capped >= 1 and not fit.lower_bound
    assert abs(fit.k - k_true) <= Z * fit.k_err
    assert fit.k_err < 0.1 * k_true  # the test resolves k
    assert abs(fit.cap_ratio - 1.0) <= Z * fit.cap_ratio_err  # the cap holds by construction


def test_a_layer_capped_everywhere_bounds_k_from_below(seed):
    """Clusters as long as the distance to the nearest wall, in a slow layer: any k above the
    one that caps every strip fits as well, so k is a lower bound and the cap holds."""
    rng = np.random.default_rng(seed(7))
    profile = _profile().assign(I=1e-3, I_err=1e-5)
    y = np.linspace(1.0, 39.0, 20)
    cap = np.minimum(y, 40.0 - y)
    lengths = pd.DataFrame({"y": y, "ell_w": cap * (1 + 0.02 * rng.normal(0, 1, y.size)), "ell_w_err": 0.02 * cap})
    fit = fit_cluster_length(lengths, profile, walls=(0.0, 40.0))
    assert fit.n_free == 0 and fit.lower_bound and np.isnan(fit.k_err)
    assert np.isclose(fit.k, np.max(cap * np.sqrt(1e-3)))  # the smallest k that caps every strip
    assert abs(fit.cap_ratio - 1.0) <= Z * fit.cap_ratio_err


def test_cluster_length_is_the_free_length_capped_at_walls_and_mu_zero():
    y = np.linspace(0.5, 9.5, 10)
    mu = np.where(y < 5, 0.4, -0.4)  # a sign change at y = 5
    ell = cluster_length(y, mu, np.full(10, 0.01), k=1.0, walls=(0.0, 10.0))
    assert np.allclose(ell, np.minimum(10.0, np.minimum(np.minimum(y, 10 - y), np.abs(y - 5))))


def test_too_few_strips_or_missing_columns_say_so():
    profile = _profile()
    with pytest.raises(InputError, match="ell_w_err"):
        fit_cluster_length(pd.DataFrame({"y": [1.0], "ell_w": [1.0]}), profile)
    with pytest.raises(InputError, match="at least 2 strips"):
        fit_cluster_length(pd.DataFrame({"y": [10.0], "ell_w": [3.0], "ell_w_err": [0.1]}), profile)
