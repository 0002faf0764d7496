"""The report's verdicts rest on what the evidence carries (issue 23): runs are independent
samples, a fit without degrees of freedom decides nothing, "similar" is an equivalence with a
stated margin, α uses only points that do not move with the box, and ⟨ξ⟩ stays finite on a
noisy profile that crosses μ0."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import integrate

from lmpgran.analysis.clusters import cluster_table, fit_length_scaling, local_slopes, mean_length_estimate
from lmpgran.continuum.models import cooperative
from lmpgran.errors import InputError
from lmpgran.report import Claim, judge, verdicts
from lmpgran import fmt
from lmpgran.report.measure import alpha_from_points, box_exponent, finite_size_points, plane_shear_prefactor
from lmpgran.stats import estimate, mean_over_runs


# ---- runs are independent samples -------------------------------------------------------------

def test_mean_over_runs_does_not_depend_on_the_order_of_the_runs():
    # Sorted values look like a drifting series to a time-series estimator (g > 1); as runs they are not.
    values = np.linspace(0.3, 1.1, 12)
    shuffled = np.random.default_rng(3).permutation(values)
    a, b = mean_over_runs(values), mean_over_runs(shuffled)
    assert a.error == pytest.approx(b.error, rel=1e-12) and a.mean == pytest.approx(b.mean)
    assert estimate(values, warn=False).error > 1.5 * estimate(shuffled, warn=False).error  # the old bug
    # The standard error widened to a t interval: 2σ is the 95 % interval of 12 runs.
    t95 = 2.2009852
    assert a.error == pytest.approx(values.std(ddof=1) / math.sqrt(12) * t95 / 1.959964, rel=1e-6)
    assert a.n_eff == 12 and a.inefficiency == 1.0


def test_mean_over_runs_needs_three_runs_for_an_error_bar():
    assert math.isnan(mean_over_runs([0.2, 0.4]).error)
    assert mean_over_runs([0.2, 0.4, np.nan]).n_eff == 2  # a nan run is counted out, not averaged


# ---- one verdict rule ---------------------------------------------------------------------------

def test_a_fit_with_no_degrees_of_freedom_is_unresolved():
    # Two points: a line through them fits exactly and its error bar measures nothing.
    two = fit_length_scaling([0.05, 0.1], [108.0, 9.2], errors=[67.0, 0.9])
    assert two.dof == 0 and math.isnan(two.alpha_err)
    assert judge(two.alpha, 0.9, 0.5, dof=two.dof) == "unresolved"  # even with an error bar given
    assert Claim("α (cutoff ℓc)", 3.56, 0.9, 0.5, dof=0).verdict == "unresolved"
    assert Claim("α (cutoff ℓc)", 3.56, 0.9, 0.5).verdict == "disagree"  # what the old report said


def test_similar_is_an_equivalence_with_a_margin():
    # Inside the margin at 2σ: equivalent; wholly outside: not; straddling it: unresolved.
    assert judge(0.02, 0.02, 0.0, "≈", margin=0.1) == "agree"
    assert judge(0.3, 0.05, 0.0, "≈", margin=0.1) == "disagree"
    assert judge(0.08, 0.02, 0.0, "≈", margin=0.1) == "unresolved"
    # An exact-equality test calls a tiny, well-measured difference a disagreement; the equivalence does not.
    assert judge(0.0656, 0.02, 0.0) == "disagree" and judge(0.0656, 0.01, 0.0, "≈", margin=0.1) == "agree"
    # An error bar as wide as the paper's value agrees with anything: unresolved, not agree.
    assert judge(0.0, 8.9, 1.0) == "unresolved" and judge(0.7, 0.49, 1.0) == "agree"
    assert judge(0.7, 0.5, 1.0) == "unresolved" and judge(3.0, 0.9, 1.0) == "disagree"
    with pytest.raises(InputError, match="margin"):
        judge(0.0, 0.1, 0.0, "≈")


def test_the_verdicts_table_names_what_was_left_out():
    claim = Claim("α", 0.4, 0.02, 0.5, note="3 points", left_out="I = 0.002: lower bound", dof=1)
    row = verdicts([claim]).iloc[0]
    assert row["verdict"] == "disagree" and row["left out"] == "I = 0.002: lower bound"
    assert row["ours"] == "0.400 ± 0.020"
    # In the report, a left-out list that repeats the row above's is said once.
    same = Claim("β", 0.4, 0.02, 0.5, note="3 points", left_out="I = 0.002: lower bound", dof=1)
    other = Claim("γ", 0.4, 0.02, 0.5, note="3 points", left_out="pf-80-a: does not flow", dof=1)
    from lmpgran.report.verdicts import section_verdicts

    text = "\n".join(section_verdicts([claim, same, other, Claim("δ", 0.4, 0.02, 0.5)], {}))
    cells = [line.split(" | ")[-1] for line in text.splitlines() if line.startswith("| ") and line[2] in "αβγδ"]
    assert cells == ["I = 0.002: lower bound |", "as above |", "pf-80-a: does not flow |", " |"]


# ---- α and the box ------------------------------------------------------------------------------

def _runs(alpha=0.5, k=0.8, noise=0.02):
    """⟨ℓ⟩_w = k/I^α, cut at 0.44 of the box side (box side √N), at two sizes per I."""
    rows = []
    for I in (0.0005, 0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1):
        for grains in (1000, 4000):
            ell = min(k / I ** alpha, 0.44 * math.sqrt(grains))
            rows.append({"I": I, "grains": grains, "ell_grain": ell, "ell_grain_err": noise * ell})
    return pd.DataFrame(rows)


def test_alpha_uses_only_the_points_that_do_not_move_with_the_box():
    runs = _runs()
    naive = fit_length_scaling(*(runs[runs["grains"] == 4000][c] for c in ("I", "ell_grain")),
                               errors=runs[runs["grains"] == 4000]["ell_grain_err"])
    assert naive.alpha < 0.48 and naive.chi2_dof > 1  # the capped point flattens α
    points = finite_size_points(runs)
    # k/I^0.5 > 0.44·√1000 = 13.9 below I ≈ 0.0033: those points move with the box.
    assert list(points["use"]) == [False, False, False, True, True, True, True, True]
    assert all(points[~points["use"]]["status"].str.startswith("lower bound"))
    # The box exponent d ln⟨ℓ⟩_w / d ln L: 1 where the box (side ∝ √N) cuts the length at both sizes
    # (the lowest I), 0 where it cuts neither, in between where it cuts the smaller box only; its
    # error bar is the two 2 % errors over the lever ln(L2/L1) = ln 2.
    error = math.hypot(0.02, 0.02) / math.log(2)
    small, large = (runs[runs["grains"] == n].set_index("I")["ell_grain"] for n in (1000, 4000))
    expected = [fmt.estimate(math.log(large[I] / small[I]) / math.log(2), error) for I in small.index]
    assert list(points["box_exponent"]) == expected
    assert expected[0] == fmt.estimate(1.0, error) and expected[-1] == fmt.estimate(0.0, error)
    assert box_exponent(10.0, 0.5, 4000, 10.0, 0.5, 16000) == pytest.approx((0.0, math.hypot(0.05, 0.05) / math.log(2)))
    fit = alpha_from_points(points).fit
    assert fit.alpha == pytest.approx(0.5, abs=1e-9) and fit.dof == 3


def test_the_cluster_prefactor_from_plane_shear_uses_the_converged_points_and_says_a_bad_law():
    """k in ⟨ℓ⟩_w = k d/√I (α held at 1/2): exact on a law with α = 1/2 (the box-cut points left
    out, or they would pull k down); on a law with α = 0.8 the points scatter about any k, and
    the error bar grows by √(χ²/dof)."""
    found = plane_shear_prefactor(finite_size_points(_runs(alpha=0.5, k=0.8)))
    assert (found.k, found.points) == (pytest.approx(0.8, rel=1e-12), 5) and found.reduced_chi2 < 1e-20
    # The weighted mean of ln(ℓ√I) with 2 % errors on 5 points: 0.02/√5 in ln k.
    assert found.error == pytest.approx(0.8 * 0.02 / math.sqrt(5), rel=1e-9)
    steep = plane_shear_prefactor(finite_size_points(_runs(alpha=0.8, k=0.05)))
    assert steep.reduced_chi2 > 100 and steep.error > 10 * found.error / 0.8 * steep.k
    assert "± inflated" in steep.text() and "± inflated" not in found.text()
    assert plane_shear_prefactor(finite_size_points(_runs()).assign(use=False)) is None


def test_local_slopes_compare_one_box_size_only():
    # 1000 grains at the two lowest I, 4000 above: a slope across the two sizes would read the
    # box's cut as physics (the medium report once printed -0.83 between I = 0.001 and 0.002).
    runs = _runs()
    mixed = runs[(runs["grains"] == 1000) & (runs["I"] <= 0.001) | (runs["grains"] == 4000) & (runs["I"] > 0.001)]
    slopes = alpha_from_points(finite_size_points(mixed), mixed).slopes
    assert [(n, a) for n, a, *_ in slopes] == [(1000, 0.0005)] + [(4000, I) for I in (0.002, 0.005, 0.01, 0.02, 0.05)]
    # Uncut intervals give the law's α exactly; cut ones give 0 (the cap does not change with I).
    for grains, low, high, alpha, _ in slopes:
        cut = 0.8 / high ** 0.5 > 0.44 * math.sqrt(grains)
        assert alpha == pytest.approx(0.0 if cut else 0.5, abs=1e-9)


def test_a_point_run_at_one_size_is_not_used():
    runs = _runs()
    points = finite_size_points(runs[~((runs["I"] == 0.1) & (runs["grains"] == 1000))])
    assert not points[points["I"] == 0.1]["use"].item()
    assert points[points["I"] == 0.1]["status"].item() == "not checked: one size run"


def test_alpha_error_is_inflated_by_the_scatter():
    I = np.array([0.005, 0.01, 0.02, 0.05, 0.1])
    ell = 0.8 / I ** 0.5 * np.array([1.1, 0.9, 1.1, 0.9, 1.1])  # 10 % scatter, 1 % error bars
    fit = fit_length_scaling(I, ell, errors=0.01 * ell)
    # Equal relative error bars: inflated by √(χ²/dof), the weighted fit's ± is that of the scatter.
    scatter = fit_length_scaling(I, ell)
    assert fit.chi2_dof > 50
    assert fit.alpha_err == pytest.approx(scatter.alpha_err, rel=1e-9)
    assert fit_length_scaling(I, ell, errors=0.5 * ell).alpha_err > scatter.alpha_err  # never deflated


def test_local_slopes_show_curvature():
    I = np.array([0.001, 0.01, 0.1])
    ell = np.array([10.0, 10.0 / 10 ** 0.35, 10.0 / 10 ** 0.35 / 10 ** 0.5])
    slopes = local_slopes(I, ell, 0.01 * ell)
    assert [round(s[2], 6) for s in slopes] == [0.35, 0.5]
    assert slopes[0][3] == pytest.approx(math.hypot(0.01, 0.01) / math.log(10))


# ---- one cluster table --------------------------------------------------------------------------

def test_cluster_table_reduces_the_cluster_lengths_once():
    frames = [np.array([1.7, 2.0, 4.0]), np.array([]), np.array([3.0])]
    table = cluster_table(frames)
    assert list(table.frames["n_clusters"]) == [3, 0, 1]
    assert table.frames["mean_length"].iloc[0] == pytest.approx(7.7 / 3)
    assert table.frames["mean_length_per_grain"].iloc[0] == pytest.approx((1.7**3 + 8 + 64) / (1.7**2 + 4 + 16))
    assert math.isnan(table.frames["mean_length"].iloc[1])
    assert table.ell_grain.mean == mean_length_estimate(frames, "grain", warn=False).mean
    assert math.isnan(cluster_table([np.array([])]).ell_grain.mean)  # no cluster: nan, not an error


# ---- ⟨ξ⟩ across μ0 ------------------------------------------------------------------------------

def _quad_mean_xi(y, mu, mu0=0.26, A=0.41):
    """The same integral by adaptive quadrature, split at every node and root of |μ| − μ0."""
    g = np.abs(mu) - mu0
    roots = [y[i] + (y[i + 1] - y[i]) * g[i] / (g[i] - g[i + 1]) for i in range(len(y) - 1) if g[i] * g[i + 1] < 0]
    edges = np.union1d(y, roots)
    total = sum(integrate.quad(lambda s: 1 / np.sqrt(abs(abs(np.interp(s, y, mu)) - mu0)), a, b, limit=200)[0]
                for a, b in zip(edges[:-1], edges[1:]))
    return A * total / (y[-1] - y[0])


def test_mean_xi_is_finite_on_a_noisy_profile_that_crosses_mu0():
    rng = np.random.default_rng(1)
    y = np.linspace(0, 30, 61)
    crossings = 0
    for _ in range(40):
        mu = 0.26 + 0.05 * (y / 30 - 0.5) + rng.normal(0, 0.01, y.size)
        crossings += np.sum(np.diff(np.sign(np.abs(mu) - 0.26)) != 0)
        result = cooperative(y, mu, np.ones_like(y))
        assert np.isfinite(result.mean_length)
        assert result.mean_length == pytest.approx(_quad_mean_xi(y, mu), rel=1e-6)
    assert crossings > 100  # the profiles cross μ0 many times, often within one grid cell


# ---- ⟨ξ⟩ and ⟨ℓ⟩ per run, against the null model --------------------------------------------

def _wall_run(height=60.0, mu_err=0.0, I_err_factor=0.1, mu_noise=0.0, seed=0):
    from lmpgran.continuum import cases, compare

    y, mu, P = cases.psg(H=height)
    profile = cases.synthetic_profile(y, mu, P, scatter=0.0)
    rng = np.random.default_rng(seed)
    profile["mu"] = profile["mu"] + mu_noise * rng.standard_normal(len(profile))
    profile["sigma_xy"] = -profile["mu"] * profile["P"]
    profile = profile.assign(mu_err=mu_err, sigma_xy_err=mu_err, sigma_yy_err=mu_err,
                             I_err=I_err_factor * profile["I"])
    return compare(profile, walls=(0, height))


def test_the_null_model_is_the_measurement_on_a_force_balance_profile():
    from lmpgran.report.measure import length_scales

    exact = length_scales(_wall_run(mu_err=0.0))
    assert exact.null_ratio == pytest.approx(exact.ratio, rel=1e-9)  # nothing beyond the momentum balance
    assert exact.xi_err < 1e-12 * exact.xi and exact.ell_err < 1e-12 * exact.ell  # no μ error: no spread (round-off)
    noisy = length_scales(_wall_run(mu_err=0.005, mu_noise=0.005))
    assert noisy.xi_err > 0 and noisy.ratio_err > 0
    assert noisy.null_ratio == pytest.approx(exact.ratio, rel=0.05)  # the straight lines see through the noise


def test_quick_and_full_rows_are_not_pooled_and_runs_that_do_not_flow_are_named():
    from lmpgran.report.measure import length_scales
    from lmpgran.report.walls import flowing_runs, one_per_row, xi_ell_claim

    runs = [("psg-60-a-quick", _wall_run(20.0)), ("psg-60-a", _wall_run(60.0)),
            ("psg-30-a", _wall_run(30.0)), ("pf-80-a-quick", _wall_run(20.0, I_err_factor=1.0))]
    flowing, not_flowing = flowing_runs(runs)
    assert list(not_flowing) == ["pf-80-a-quick"] and "does not flow" in not_flowing["pf-80-a-quick"]
    heights = {"psg-60-a-quick": 20.0, "psg-60-a": 60.0, "psg-30-a": 30.0, "pf-80-a-quick": 20.0}
    rows, not_pooled = one_per_row(flowing, heights)
    assert [label for label, _ in rows] == ["psg-60-a", "psg-30-a"]
    assert "not pooled with psg-60-a" in not_pooled["psg-60-a-quick"]
    scales = {label: length_scales(c) for label, c in rows}
    claim = xi_ell_claim(scales, {**not_flowing, **not_pooled})
    assert claim.value == pytest.approx(np.mean([math.log10(s.ratio) for s in scales.values()]))
    assert math.isnan(claim.error) and claim.verdict == "unresolved"  # two rows: no error bar over runs
    assert "pf-80-a-quick" in claim.left_out and "psg-60-a-quick" in claim.left_out
    assert claim.relation == "≈" and claim.margin == pytest.approx(math.log10(2))


# ---- a report in docs/ comes from a clean tree --------------------------------------------------

def test_reproduce_refuses_a_dirty_tree_into_docs(tmp_path):
    import subprocess

    from lmpgran.report import check_clean

    def git(*args):
        subprocess.run(["git", "-C", str(tmp_path), *args], check=True, capture_output=True)

    git("init", "-q")
    (tmp_path / "docs").mkdir()
    (tmp_path / "code.py").write_text("x = 1\n")
    git("add", "code.py")
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "one")
    assert check_clean(tmp_path / "docs" / "report", False, tmp_path)["dirty"] is False
    (tmp_path / "code.py").write_text("x = 2\n")
    with pytest.raises(InputError, match="--allow-dirty"):
        check_clean(tmp_path / "docs" / "report", False, tmp_path)
    assert check_clean(tmp_path / "docs" / "report", True, tmp_path)["dirty"] is True
    assert check_clean(tmp_path / "elsewhere", False, tmp_path)["dirty"] is True  # outside docs/: allowed


# ---- each strip scored by its own error bar --------------------------------------------------------

def test_a_resolved_creeping_strip_is_scored_and_an_unsheared_one_is_not():
    from lmpgran.continuum import cases, compare

    y, mu, P = cases.psg(H=30.0)
    profile = cases.synthetic_profile(y, mu, P, scatter=0.0)
    creeping = int(np.argmin(profile["I"]))
    I_err = 0.6 * profile["I"].median() * np.ones(len(profile))  # noisy strips set a high median
    I_err[creeping] = 0.1 * profile["I"].iloc[creeping]  # slow, but resolved at 10σ
    profile = profile.assign(I_err=I_err, strain=10.0)
    # Twice the median error would drop it: it lies below that floor.
    assert profile["I"].iloc[creeping] < 2 * np.median(I_err)
    assert compare(profile).profile["scored"].iloc[creeping]
    profile.loc[creeping, "strain"] = 4.0  # has not seen the paper's strain of 5
    assert not compare(profile).profile["scored"].iloc[creeping]
    profile.loc[creeping, ["strain", "I_err"]] = [10.0, profile["I"].iloc[creeping]]  # 1σ: not resolved
    assert not compare(profile).profile["scored"].iloc[creeping]


def test_a_report_over_unfinished_runs_writes_nothing(tmp_path):
    """reproduce refuses, naming the runs, before any figure or report.md is written."""
    from lmpgran.errors import InputError
    from lmpgran.report.build import reproduce
    from lmpgran.report.plans import QUICK

    out = tmp_path / "out"
    with pytest.raises(InputError, match=r"not finished"):
        reproduce(out, plan=QUICK, run=False, accuracy=False, progress=False)
    assert not (out / "report.md").exists() and not (out / "figures").exists()


def test_refuse_unfinished_names_the_runs(tmp_path):
    from lmpgran.errors import InputError
    from lmpgran.report.build import refuse_unfinished
    from lmpgran.study import load_study

    study = load_study(Path(__file__).resolve().parent.parent / "workflows" / "quick.toml", tmp_path)
    with pytest.raises(InputError, match=r"^reproduce: 6 run\(s\) of the plan are not finished \(quick/.* and 1 more\)"):
        refuse_unfinished([study])


def test_the_cluster_length_claims_are_made_for_each_jamming_threshold():
    # Inside a wall flow the paper's threshold (the whole layer's mean relative speed) and the
    # strip's own mean give different lengths: each gets its k and its cap claim; a reference
    # that could not be fitted is said in words and makes no claim.
    from types import SimpleNamespace

    from lmpgran.report.walls import cluster_length_claims

    def fit(k, cap, chi2_dof=1.0):
        return SimpleNamespace(k=k, k_err=0.05, lower_bound=False, n_capped=3, cap_ratio=cap, cap_ratio_err=0.02,
                               chi2_dof=chi2_dof, dof=15, inefficiency=1.5)

    measured = {"psg-60-a": (None, {"global": fit(0.23, 5.0, chi2_dof=940.0), "strip": fit(0.69, 1.0, chi2_dof=11.0)}),
                "pf-80-a": (None, {"global": "too few strips", "strip": fit(0.71, 0.98)})}
    claims = {c.name: c for c in cluster_length_claims(measured)}
    strip_k = claims["k of ℓ = k d/√I, measured inside the wall flows (strip threshold)"]
    assert strip_k.note.endswith("psg-60-a, pf-80-a") and strip_k.verdict == "unresolved"  # two runs: no ± over runs
    assert strip_k.value == pytest.approx(0.70)
    glob = claims["the cap: ⟨ℓ⟩_w / cap in the capped strips (global threshold)"]
    assert glob.value == 5.0 and glob.note == "1 run(s): psg-60-a" and len(claims) == 4
    # The law min(k d/√I, cap) is rejected only where it fits no run (global: its one run, at
    # χ²/dof = 940); under the strip threshold it fits pf-80-a, so the claim stands on k.
    global_k = claims["k of ℓ = k d/√I, measured inside the wall flows (global threshold)"]
    assert global_k.verdict == "disagree" and global_k.rejected.startswith("psg-60-a: min(k d/√I, cap) does not fit")
    assert strip_k.rejected == ""
    # The cap must hold in every flow: pooled over runs (5.0 and 1.0 ± 0.02) it may look fine,
    # but one run 200σ above it rejects it; within 2.2σ (2σ for the pair of runs) it holds.
    strip_cap = claims["the cap: ⟨ℓ⟩_w / cap in the capped strips (strip threshold)"]
    assert strip_cap.rejected == "" and strip_cap.verdict == "unresolved"  # two runs: no ± over runs
    assert glob.verdict == "disagree" and glob.rejected.startswith("fails in 1 of 1 runs (each at 2σ")
    from lmpgran.report.verdicts import fails_in

    assert fails_in({"a": (1.04, 0.02), "b": (1.0, 0.02)}, 1.0, "r") == ""  # 2.0σ < 2.24σ for two runs
    assert fails_in({"a": (1.05, 0.02), "b": (1.0, 0.02)}, 1.0, "r").startswith("fails in 1 of 2 runs (each at 2.2σ")


def test_a_law_that_does_not_fit_its_points_disagrees_whatever_its_inflated_error_bar():
    """α = 0.43 ± 0.05 'agrees' with 0.5 only because its error bar was inflated by √(χ²/dof):
    a power law with χ²/dof = 66 over 3 dof (p ~ 1e-42) is rejected, and the claim disagrees,
    saying why. A fit within its error bars is not rejected; correlated residuals (g) count as
    fewer points, which makes the rejection harder, not easier."""
    from lmpgran.report.verdicts import MISFIT_P, misfit

    why = misfit(66.0, 3, "a power law")
    assert why == "a power law does not fit its points: χ²/dof = 66 over 3 dof (p < 1e-16)."
    assert misfit(6.0, 3, "law").endswith("(p = 0.0004 < 0.001).")
    claim = Claim("α", 0.426, 0.047, 0.5, dof=3, rejected=why)
    assert claim.verdict == "disagree" and verdicts([claim]).iloc[0]["cause"].startswith("a power law does not fit")
    assert Claim("α", 0.426, 0.047, 0.5, dof=3, rejected=misfit(1.2, 3, "a power law")).verdict == "agree"
    # The threshold: χ² = 16.27 over 3 dof has p = 0.001.
    assert misfit(16.4 / 3, 3, "law") and not misfit(16.1 / 3, 3, "law") and MISFIT_P == 1e-3
    assert misfit(11.0, 15, "law") and not misfit(2.5, 15, "law", inefficiency=5.0)
    assert misfit(float("nan"), 0, "law") == "" and misfit(5.0, None, "law") == ""
