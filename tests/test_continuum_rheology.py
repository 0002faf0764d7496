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


# ---- the three forms ----------------------------------------------------------------------

from lmpgran.continuum.rheology import (FORMS, JopRheology, PowerRheology,  # noqa: E402
                                        fit_rheology, select_rheology)

TRUTH = {"line": dict(mu0=0.26, b=1.1), "jop": dict(mu_s=0.26, mu_2=0.65, I0=0.3),
         "power": dict(mu0=0.26, c=0.63, n=0.74)}
I_POINTS = np.logspace(np.log10(5e-4), 0, 12)


@pytest.mark.parametrize("form", list(FORMS))
def test_each_form_inverts_and_is_zero_below_yield(form):
    law = FORMS[form][0](**TRUTH[form])
    assert law.I([0.1, -0.2, law.mu0]).tolist() == [0.0, 0.0, 0.0]
    np.testing.assert_allclose(law.I(law.mu(I_POINTS)), I_POINTS, rtol=1e-10)
    np.testing.assert_allclose(law.I(-law.mu(I_POINTS)), I_POINTS, rtol=1e-10)


def test_jop_law_has_no_I_above_mu2_and_rejects_bad_parameters():
    assert np.isinf(JopRheology(0.26, 0.65, 0.3).I(0.7))
    with pytest.raises(InputError, match="^mu_2 "):
        JopRheology(0.26, 0.2, 0.3)
    with pytest.raises(InputError, match="^n "):
        PowerRheology(0.26, 0.6, 0.0)
    with pytest.raises(InputError, match="^form"):
        fit_rheology(I_POINTS, I_POINTS, form="cubic")


@pytest.mark.parametrize("form", list(FORMS))
def test_each_form_recovers_exact_parameters_from_noiseless_data(form):
    law = FORMS[form][0](**TRUTH[form])
    fit = fit_rheology(I_POINTS, law.mu(I_POINTS), 1e-3, form=form)
    for name, value in TRUTH[form].items():
        assert fit.values[name] == pytest.approx(value, rel=1e-6), name
    assert fit.chi2 == pytest.approx(0.0, abs=1e-8) and fit.dof == 12 - len(TRUTH[form])
    assert fit.law.mu0 == pytest.approx(0.26, rel=1e-6)


@pytest.mark.parametrize("form", list(FORMS))
def test_error_bars_cover_the_truth_at_the_nominal_rate(form):
    """300 noisy realisations: each parameter is within 1 sigma of the truth 68.3% of the time
    (binomial sd 2.7%, so 4 sd is 57%-79%) and chi^2/dof averages 1."""
    law = FORMS[form][0](**TRUTH[form])
    rng = np.random.default_rng(7)
    sigma = 0.002
    hits, chi2_dof = {k: 0 for k in TRUTH[form]}, []
    for _ in range(300):
        mu = law.mu(I_POINTS) + sigma * rng.standard_normal(I_POINTS.size)
        fit = fit_rheology(I_POINTS, mu, sigma, form=form)
        chi2_dof.append(fit.chi2_dof)
        for k, v in TRUTH[form].items():
            hits[k] += abs(fit.values[k] - v) < fit.errors[k]
    for k, count in hits.items():
        assert 0.57 < count / 300 < 0.79, (k, count / 300)
    assert np.mean(chi2_dof) == pytest.approx(1.0, abs=0.1)


def test_fit_on_an_I_range_and_selection_of_the_supported_form():
    power = PowerRheology(**TRUTH["power"])
    rng = np.random.default_rng(1)
    mu = power.mu(I_POINTS) + 0.001 * rng.standard_normal(I_POINTS.size)
    best, fits = select_rheology(I_POINTS, mu, 0.001)
    assert best in ("power", "jop") and fits["line"].chi2_dof > 10 * fits[best].chi2_dof
    # A straight line through the points of one decade alone is all they support.
    low = fit_rheology(I_POINTS, mu, 0.001, I_range=(0.01, 0.1))
    assert low.n == int(((I_POINTS > 0.01) & (I_POINTS <= 0.1)).sum())
    assert low.I_range[0] > 0.01 and low.I_range[1] <= 0.1
    line = FORMS["line"][0]()
    best, _ = select_rheology(I_POINTS, line.mu(I_POINTS) + 0.001 * rng.standard_normal(12), 0.001)
    assert best == "line"
