"""calibrate() then predict() (issue 24 item 5): the law, A and k fitted once, on plane-shear
points and two manufactured Table 1 rows, then the other rows predicted with no refit.

Every row is made by a model at a known constant (A = 0.3 or k = 1.5) under a known law, from
the force-balance stress profiles of lmpgran.continuum.cases, so each answer is known. The
PSG rows' top-wall stress ratio stands in for their wall speed (0.36 for "-a", 0.40 for "-b").
"""
import numpy as np
import pandas as pd
import pytest

from lmpgran.continuum import (Calibration, LocalRheology, Prediction, calibrate, cases, cluster,
                               compare, cooperative, predict)
from lmpgran.errors import InputError

TRUTH = LocalRheology(mu0=0.27, b=1.2)
A, K = 0.3, 1.5
#: |fit - truth| < Z error: a false alarm once in 1000 (two-sided normal).
Z = 3.29
ROWS = {"psg-60-a": cases.psg(H=60, g=0.0095), "psg-60-b": cases.psg(H=60, g=0.0126, mu_top=0.40),
        "psg-30-a": cases.psg(H=30, g=0.019), "psg-30-b": cases.psg(H=30, g=0.019, mu_top=0.40),
        "pf-80-a": cases.poiseuille(H=80, g=0.01), "pf-80-b": cases.poiseuille(H=80, g=0.0125),
        "pf-40-a": cases.poiseuille(H=40, g=0.036), "pf-40-b": cases.poiseuille(H=40, g=0.024)}
WALLS = {name: (0.0, float(name.split("-")[1])) for name in ROWS}  # one mapping for both calls
CALIBRATION_ROWS = ("psg-30-a", "pf-40-a")


def plane_shear(sigma=0.0, seed=0):
    """Eight plane-shear points on the true law, 5e-4 <= I <= 0.1, with noise sigma on mu."""
    I = np.geomspace(5e-4, 0.1, 8)
    mu = TRUTH.mu(I) + sigma * np.random.default_rng(seed).standard_normal(I.size)
    return (I, mu, sigma) if sigma else (I, mu)


def manufactured(model, scatter=0.0, seed=0):
    """(calibration rows, held-out rows): every row's I(y) from ``model`` at A or k, with
    log-normal scatter, as name -> strip profile."""
    rows = {}
    for i, (name, (y, mu, P)) in enumerate(ROWS.items()):
        constant = dict(A=A) if model is cooperative else dict(k=K, walls=WALLS[name])
        rows[name] = cases.synthetic_profile(y, mu, P, scatter=scatter, floor=0.0, seed=seed + i,
                                             model=model, law=TRUTH, **constant)
    held = {name: p for name, p in rows.items() if name not in CALIBRATION_ROWS}
    return {name: rows[name] for name in CALIBRATION_ROWS}, held


@pytest.fixture(scope="module")
def exact():
    """Noise-free cooperative rows, and the calibration on their two calibration rows."""
    rows, held = manufactured(cooperative)
    return calibrate(plane_shear(), rows, walls=WALLS), rows, held


def test_noise_free_data_give_the_law_A_and_k_exactly(exact):
    cal, rows, _ = exact
    assert isinstance(cal, Calibration) and cal.rows == CALIBRATION_ROWS
    assert (cal.law.mu0, cal.law.b) == pytest.approx((TRUTH.mu0, TRUTH.b), rel=1e-12)  # round-off
    assert cal.cooperative.value == pytest.approx(A, rel=1e-8)  # least_squares' own tolerance
    assert cal.law_errors == {"A": 0.0, "k": 0.0}  # an exact law lends no error
    assert not any(cal.at_bound.values())
    k_rows, _ = manufactured(cluster)
    assert calibrate(plane_shear(), k_rows, walls=WALLS).cluster.value == pytest.approx(K, rel=1e-8)
    # The points as a summary table (what fit_rheology also takes) give the same law.
    I, mu = plane_shear()
    assert calibrate(pd.DataFrame(dict(I=I, mu=mu)), rows, walls=WALLS).local.values == cal.local.values


def test_noisy_data_give_the_truth_within_z_error_bars():
    """Noise 0.002 on mu, 0.1 in ln I per strip: every constant within Z of its own error bar,
    the errors of A and k including what the law's uncertainty adds."""
    points = plane_shear(sigma=0.002, seed=5)
    cal = calibrate(points, manufactured(cooperative, scatter=0.1, seed=40)[0], walls=WALLS)
    for name, truth in (("mu0", TRUTH.mu0), ("b", TRUTH.b)):
        assert abs(cal.local.values[name] - truth) < Z * cal.local.errors[name], name
    assert abs(cal.cooperative.value - A) < Z * cal.errors["A"]
    # The law's share is carried: A moves with mu0, which sets where the flow creeps.
    assert cal.law_errors["A"] > 0 and cal.errors["A"] > cal.cooperative.error
    cal_k = calibrate(points, manufactured(cluster, scatter=0.1, seed=60)[0], walls=WALLS)
    assert abs(cal_k.cluster.value - K) < Z * cal_k.errors["k"]
    assert cal_k.errors["k"] < 0.2 * K  # k is resolved on these two rows, not only bounded


@pytest.mark.parametrize("model", [cooperative, cluster])
def test_the_model_that_made_the_held_out_rows_predicts_them_best(model):
    rows, held = manufactured(model)
    prediction = predict(calibrate(plane_shear(), rows, walls=WALLS), held, walls=WALLS)
    assert isinstance(prediction, Prediction)
    table = prediction.table()
    assert list(table.index) == list(held) and table.index.name == "row"
    assert list(table.columns) == ["local", "cooperative", "cluster", "n_layers", "at_bound"]
    assert (table["n_layers"] > 40).all() and (table["at_bound"] == "").all()
    assert (table[model.__name__] < 1e-8).all()  # no noise, no refit: the truth
    assert set(prediction.best.values()) == {model.__name__}
    others = table[[m for m in ("local", "cooperative", "cluster") if m != model.__name__]]
    assert (others.min(axis=1) > 1e-3).all()


def test_with_noise_the_cooperative_rows_are_still_predicted_best_at_the_noise_level():
    rows, held = manufactured(cooperative, scatter=0.1, seed=80)
    table = predict(calibrate(plane_shear(), rows, walls=WALLS), held, walls=WALLS).table()
    assert (table[["local", "cluster"]].min(axis=1) > table["cooperative"]).all()
    noise = 0.1 / np.log(10)  # the scatter itself, in log10
    assert table["cooperative"].to_numpy() == pytest.approx(noise, rel=0.3)


def test_predict_scores_are_compare_at_the_calibrated_constants(exact):
    cal, _, held = exact
    prediction = predict(cal, {"pf-80-a": held["pf-80-a"]}, walls=WALLS)
    direct = compare(held["pf-80-a"], law=cal.law, walls=WALLS["pf-80-a"], A=cal.cooperative.value,
                     k=cal.cluster.value)
    for model in ("local", "cooperative", "cluster"):
        assert prediction.log_rms["pf-80-a"][model] == direct.errors.loc[model, "log_rms"]
    assert prediction.n_layers["pf-80-a"] == direct.errors["n_layers"].iloc[0]


def test_bad_input_is_one_line_naming_the_parameter(exact):
    cal, rows, held = exact
    points = plane_shear()
    I, mu = points
    cases_ = [
        (lambda: calibrate(points, {}), "^profiles: give at least one row"),
        (lambda: calibrate(points, list(rows.values())), "^profiles must be a mapping"),
        (lambda: calibrate(points, {"x": rows["psg-30-a"].drop(columns="I")}),
         r"^profiles\['x'\]: profile is missing column\(s\) I"),
        (lambda: calibrate(points, {"x": rows["psg-30-a"].assign(I=0.0)}, walls={"x": (0, 30)}),
         "^profiles: need at least 2 strips above the noise floor"),
        (lambda: calibrate(points, rows, walls={"psg-30-a": (0, 30)}), r"^walls: no entry for row\(s\) \['pf-40-a'\]"),
        (lambda: calibrate(points, rows, walls=[(0, 30), (0, 40)]), "^walls must be a mapping"),
        (lambda: calibrate(points, rows, bounds={"gradient": (0.1, 1)}), "^bounds: unknown model"),
        (lambda: calibrate(points, rows, bounds=(1.0, 0.5)), "^bounds must be"),
        (lambda: calibrate(points, rows, bounds=3), "^bounds must be"),
        (lambda: calibrate((I[:2], mu[:2]), rows), "^plane_shear: I: the line form needs at least 3 runs"),
        (lambda: calibrate(points, rows, form="cubic"), "^form: 'cubic' not allowed"),
        (lambda: predict("psg-30-a", held), "^calibration must be what calibrate"),
        (lambda: predict(cal, {}), "^profiles: give at least one row"),
        (lambda: predict(cal, held, walls={"psg-60-a": (0, 60)}), r"^walls: no entry for row\(s\)"),
    ]
    for call, message in cases_:
        with pytest.raises(InputError, match=message) as caught:
            call()
        assert "\n" not in str(caught.value), message


def test_a_calibration_row_is_not_a_prediction(exact):
    cal, rows, held = exact
    with pytest.raises(InputError, match="^profiles: 'psg-30-a' is a calibration row"):
        predict(cal, {**held, "psg-30-a": rows["psg-30-a"]}, walls=WALLS)
    # Renamed, its data still give it away.
    with pytest.raises(InputError, match="^profiles: 'pf-40-c' holds the data of calibration row 'pf-40-a'"):
        predict(cal, {"pf-40-c": rows["pf-40-a"].copy()}, walls={"pf-40-c": (0, 40)})


def test_a_fit_at_a_bound_is_flagged_in_the_prediction():
    """Searched above the truth (A = 0.3 in [0.5, 10]), A ends on the bound 0.5: every view of
    the prediction says it is a bound, not a value; k, fitted inside its bounds, is not flagged."""
    rows, held = manufactured(cooperative)
    cal = calibrate(plane_shear(), rows, walls=WALLS, bounds={"cooperative": (0.5, 10.0)})
    assert cal.at_bound == {"cooperative": True, "cluster": False}
    assert cal.bounds == {"cooperative": (0.5, 10.0), "cluster": (0.01, 10.0)}
    prediction = predict(cal, held, walls=WALLS)
    note = "A at its lower bound 0.5: a bound, not a value"
    assert (prediction.table()["at_bound"] == note).all()
    assert note in prediction._repr_html_() and note in repr(prediction) and note in repr(cal)
    assert "k = " in prediction._repr_html_()  # k is shown as a value
    assert (prediction.table()["cooperative"] > 0.01).all()  # scored at the bound, and it shows


def test_a_k_that_no_profile_depends_on_says_its_error_is_unbounded():
    """Calibrated on pf-80-a alone, where ℓ is capped by the walls and the centre at every y, I(y)
    does not depend on k: the calibration says so in words, not as '± inf'."""
    _, held = manufactured(cluster)
    cal = calibrate(plane_shear(), {"pf-80-a": held["pf-80-a"]}, walls=WALLS)
    assert np.isinf(cal.errors["k"])
    assert "its error not bounded above" in cal.parameter_text("cluster") and "inf" not in cal.parameter_text("cluster")
    assert "cooperative" not in cal.notes()  # A is fitted to a finite error bar


def test_a_k_measured_elsewhere_is_scored_not_fitted():
    """given={"k": ...}: the cluster k is not fitted; at the true k the manufactured rows are
    met exactly (log error 0, held out too), at a wrong k they are not, and the calibration says
    the k is given, with its own error bar and none from the law."""
    rows, held = manufactured(cluster)
    right = calibrate(plane_shear(), rows, walls=WALLS, given={"k": (K, 0.05)})
    assert right.cluster.given and not right.cooperative.given
    assert (right.cluster.value, right.errors["k"], right.law_errors["k"]) == (K, 0.05, 0.0)
    assert right.cluster.log_rms == pytest.approx(0.0, abs=1e-9)
    assert "given" in right.notes()["cluster"] and "1.5" in right.parameter_text("cluster")
    assert predict(right, held, walls=WALLS).table()["cluster"].max() == pytest.approx(0.0, abs=1e-9)
    # The same A is fitted as without it: only the named constant is taken as given.
    assert right.cooperative.value == pytest.approx(calibrate(plane_shear(), rows, walls=WALLS).cooperative.value)
    wrong = calibrate(plane_shear(), rows, walls=WALLS, given={"k": 0.5})
    assert wrong.cluster.value == 0.5 and wrong.errors["k"] == 0.0
    # Not every row can tell: where the cap binds in every strip (pf-80-a here) I(y) hardly
    # depends on k, which is why k is better measured from cluster sizes than fitted on I(y).
    assert predict(wrong, held, walls=WALLS).table()["cluster"].max() > 0.1
    for given, names in (({"kk": 1.0}, "unknown parameter 'kk'"), ({"k": "big"}, "k must be a number"),
                         ({"k": -1.0}, "k: a given value must be finite and > 0"), ([1.0], "given must be a mapping")):
        with pytest.raises(InputError, match=names):
            calibrate(plane_shear(), rows, walls=WALLS, given=given)
