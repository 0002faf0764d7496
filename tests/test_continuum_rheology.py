"""The local mu(I) law and its fit."""
import numpy as np
import pandas as pd
import pytest
from scipy.optimize import curve_fit

from lmpgran.continuum import LocalRheology, fit_local
from lmpgran.errors import InputError


def test_law_is_zero_below_yield_and_inverts_above():
    law = LocalRheology(0.26, 1.1)
    assert law.I([0.0, 0.1, 0.26, -0.2]).tolist() == [0.0, 0.0, 0.0, 0.0]
    assert law.I(0.37) == pytest.approx(0.1)
    assert law.I(-0.37) == pytest.approx(0.1)  # mu is signed, I is a magnitude
    I = np.logspace(-4, 0, 9)
    np.testing.assert_allclose(law.I(law.mu(I)), I, rtol=1e-12)


def test_law_rejects_bad_parameters():
    with pytest.raises(InputError, match="^b "):
        LocalRheology(0.26, 0.0)
    with pytest.raises(InputError, match="^mu0 "):
        LocalRheology(float("nan"))
    with pytest.raises(InputError, match="^I "):
        LocalRheology().mu(-1e-3)


def test_fit_recovers_the_law_with_honest_errors():
    rng = np.random.default_rng(3)
    I = np.logspace(np.log10(5e-4), -1, 12)
    sigma = np.full(I.size, 0.004)
    mu = 0.26 + 1.1 * I + sigma * rng.standard_normal(I.size)
    fit = fit_local(I, mu, sigma)
    assert abs(fit.mu0 - 0.26) < 3 * fit.mu0_err
    assert abs(fit.b - 1.1) < 3 * fit.b_err
    # Same numbers as scipy's curve_fit with absolute sigma.
    popt, pcov = curve_fit(lambda x, a, b: a + b * x, I, mu, sigma=sigma, absolute_sigma=True)
    np.testing.assert_allclose([fit.mu0, fit.b], popt, rtol=1e-9)
    np.testing.assert_allclose([fit.mu0_err, fit.b_err], np.sqrt(np.diag(pcov)), rtol=1e-6)
    # Without sigma the errors come from the scatter, as curve_fit's default.
    fit = fit_local(I, mu)
    popt, pcov = curve_fit(lambda x, a, b: a + b * x, I, mu)
    np.testing.assert_allclose([fit.mu0_err, fit.b_err], np.sqrt(np.diag(pcov)), rtol=1e-6)
    assert fit.law == LocalRheology(fit.mu0, fit.b)


def test_fit_takes_a_summary_table_and_skips_runs_that_do_not_flow():
    table = pd.DataFrame({"I": [0.0, 0.001, 0.01, 0.1], "mu": [0.2, 0.2611, 0.271, 0.37],
                          "mu_err": [0.01, 0.001, 0.001, 0.001]})
    fit = fit_local(table)
    assert fit.n == 3
    assert fit.mu0 == pytest.approx(0.26, abs=2e-3)
    assert fit.b == pytest.approx(1.1, abs=2e-2)


@pytest.mark.parametrize("args, name", [
    (([0.1, 0.2], [0.3]), "I and mu"),
    (([0.1, np.nan, 0.2], [0.3, 0.3, 0.3]), "I"),
    (([0.1, 0.2], [0.3, 0.4]), "I"),  # two runs and no sigma: no scatter to estimate errors
    (([0.1, 0.2, 0.3], [0.3, 0.4, 0.5], [0.1, 0.0, 0.1]), "sigma"),
])
def test_fit_bad_input_names_the_argument(args, name):
    with pytest.raises(InputError, match=f"^{name}"):
        fit_local(*args)


def test_fit_takes_a_list_of_runs():
    from types import SimpleNamespace

    runs = [SimpleNamespace(I=I, mu=0.26 + 1.1 * I, mu_err=1e-3) for I in (0.001, 0.01, 0.1)]
    fit = fit_local(runs)
    assert (fit.mu0, fit.b) == (pytest.approx(0.26), pytest.approx(1.1))
    assert fit.mu0_err == pytest.approx(fit_local([0.001, 0.01, 0.1],
                                                  [0.2611, 0.271, 0.37], 1e-3).mu0_err)
    fit = fit_local([{"I": 0.001, "mu": 0.2611}, {"I": 0.01, "mu": 0.271},
                     {"I": 0.1, "mu": 0.37}])
    assert fit.b == pytest.approx(1.1)
