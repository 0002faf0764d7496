"""compare(), the mean lengths, the figures and the `lmpgran models` commands."""
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest

from lmpgran.cli import main
from lmpgran.continuum import cases, cluster, compare, cooperative
from lmpgran.continuum.figures import mean_lengths_figure, profiles_figure
from lmpgran.errors import InputError

A, MU0 = 0.41, 0.26


def test_mean_xi_is_finite_through_the_divergence():
    """mu = mu0 + D y/H: <xi> = (1/H) int A d / sqrt(D y/H) dy = 2 A d / sqrt(D), exactly,
    though xi(0) is infinite; the same with mu0 crossed mid-cell (|mu - mu0| is a V)."""
    H, D = 20.0, 0.1
    y = np.linspace(0, H, 101)
    r = cooperative(y, MU0 + D * y / H, 1.0, n=101)
    assert np.isinf(r.length[0])
    assert r.mean_length == pytest.approx(2 * A / np.sqrt(D), rel=1e-12)
    y = np.linspace(-H, H, 100)  # mu0 at y = 0, half way between two nodes
    r = cooperative(y, MU0 + D * y / H, 1.0, n=100)
    assert np.all(np.isfinite(r.length))
    assert r.mean_length == pytest.approx(2 * A / np.sqrt(D), rel=1e-12)


def test_mean_ell_with_a_uniform_I():
    """I = I0 between walls: l = min(l0, distance to the wall), <l> = l0 - l0^2/H."""
    H, I0 = 30.0, 0.04  # l0 = 5
    y = np.linspace(0, H, 3001)
    r = cluster(y, np.full_like(y, 0.3), 1.0, I_given=np.full_like(y, I0))
    assert r.mean_length == pytest.approx(5 - 25 / H, rel=1e-9)


@pytest.fixture
def psg_profile():
    y, mu, P = cases.psg()
    return cases.synthetic_profile(y, mu, P, scatter=0.0, floor=0.0)


def test_compare_scores_the_model_that_made_the_profile_as_exact(psg_profile):
    result = compare(psg_profile, walls=(0, 60))
    errors = result.errors
    assert list(errors.index) == ["local", "cooperative", "cluster"]
    assert errors.loc["cooperative", "rel_l2"] < 1e-12
    assert errors.loc["cooperative", "log_rms"] < 1e-12
    # The local law misses the creeping layers: I_l = 0 there, scored at the noise floor.
    assert errors.loc["local", "log_rms"] > 0.5
    assert (errors["n_layers"] == (psg_profile["I"] > 1e-5).sum()).all()
    assert result.mean_xi == errors.loc["cooperative", "mean_length"] > 0
    assert result.mean_ell == errors.loc["cluster", "mean_length"] > 0
    assert result.results["cluster"].length[0] == pytest.approx(0.25)


def test_compare_drops_empty_strips_and_sorts(psg_profile):
    shuffled = psg_profile.sample(frac=1.0, random_state=1).reset_index(drop=True)
    shuffled.loc[3, "mu"] = np.nan
    result = compare(shuffled, models=("cooperative",))
    assert len(result.profile) == len(psg_profile) - 1
    assert result.mean_ell is None and result.mean_xi > 0


def test_compare_takes_an_in_situ_profile_of_abs_mu():
    """mu = |sigma_xy|/sigma_yy (as the wall runs' profiles gave it before the sign convention),
    no P column: P comes from sigma_yy and the sign of -sigma_xy restores the sign change of mu."""
    y, mu, P = cases.poiseuille()
    signed = cases.synthetic_profile(y, mu, P)
    in_situ = signed.drop(columns="P").assign(mu=np.abs(mu))
    a, b = compare(signed, walls=(0, 80)), compare(in_situ, walls=(0, 80))
    pd.testing.assert_frame_equal(a.errors, b.errors)
    assert b.results["cluster"].length[np.argmin(np.abs(y - 40))] <= 0.25


def test_compare_bad_input(psg_profile):
    with pytest.raises(InputError, match="^profile is missing column"):
        compare(psg_profile.drop(columns=["P", "sigma_yy"]))
    with pytest.raises(InputError, match="^models"):
        compare(psg_profile, models=("gradient",))
    with pytest.raises(InputError, match="^noise_floor"):
        compare(psg_profile, noise_floor=0)
    with pytest.raises(InputError, match="^profile must be"):
        compare(psg_profile.to_dict())


def test_figures_are_written(tmp_path, psg_profile):
    y, mu, P = cases.poiseuille()
    runs = [compare(psg_profile, walls=(0, 60)),
            compare(cases.synthetic_profile(y, mu, P), walls=(0, 80))]
    fig = profiles_figure(runs, labels=["PSG", "PF"], path=tmp_path / "fig6.png")
    assert [ax.get_xscale() for ax in fig.axes] == ["linear", "log", "log"]
    styles = {line.get_linestyle() for line in fig.axes[1].lines}
    assert {":", "--", "-"} <= styles
    fig8 = mean_lengths_figure(runs, labels=["PSG", "PF"], path=tmp_path / "fig8.png")
    slope_line = fig8.axes[0].lines[-1].get_xydata()
    assert slope_line[1, 1] == pytest.approx(np.sqrt(24) * slope_line[1, 0])
    for name in ("fig6.png", "fig8.png"):
        assert (tmp_path / name).read_bytes()[:4] == b"\x89PNG"
    plt.close("all")


def test_cli_solve_compare_and_fit(tmp_path, capsys, psg_profile):
    assert main(["models", "solve", "--case", "psg", "--csv", str(tmp_path / "s.csv")]) == 0
    out = capsys.readouterr().out
    assert "cooperative" in out and "cluster" in out
    assert set(pd.read_csv(tmp_path / "s.csv").columns) >= {"y", "I_cluster", "length_cluster"}
    psg_profile.to_csv(tmp_path / "p.csv", index=False)
    assert main(["models", "compare", str(tmp_path / "p.csv"), "--walls", "0", "60",
                 "--plot", str(tmp_path / "p.png")]) == 0
    assert "<xi>" in capsys.readouterr().out
    pd.DataFrame({"I": [0.001, 0.01, 0.1], "mu": [0.261, 0.271, 0.37]}).to_csv(
        tmp_path / "runs.csv", index=False)
    assert main(["models", "fit", str(tmp_path / "runs.csv")]) == 0
    assert "mu0 = 0.2599 +- 0.0001" in capsys.readouterr().out
    assert main(["models", "compare", str(tmp_path / "missing.csv")]) == 2
    assert "cannot read" in capsys.readouterr().err


# ---- fair scoring: floor, roughness, regions, two laws ------------------------------------

from lmpgran.continuum import LocalRheology, measure_noise_floor  # noqa: E402


def test_regions_are_set_by_wall_distance_then_by_yield(psg_profile):
    result = compare(psg_profile, walls=(0, 60), noise_floor=1e-12)
    y, mu = psg_profile["y"].to_numpy(), psg_profile["mu"].to_numpy()
    region = result.profile["region"].to_numpy()
    near = (y < 2) | (y > 58)
    assert near.sum() == 8 and np.all(region[near] == "near_wall")
    assert np.array_equal(region[~near] == "creeping", np.abs(mu[~near]) <= 0.26)
    row = result.errors.loc["cooperative"]
    assert row["n_near_wall"] + row["n_flowing"] + row["n_creeping"] == row["n_layers"]
    assert row["n_creeping"] == int((~near & (np.abs(mu) <= 0.26)).sum()) > 0
    for reg in ("near_wall", "flowing", "creeping"):
        assert row[f"log_rms_{reg}"] < 1e-12
    # The local law misses the creeping layers above all: I_l = 0 there.
    local = result.errors.loc["local"]
    assert local["log_rms_creeping"] > 10 * local["log_rms_flowing"] > 0


def test_strips_in_the_wall_roughness_are_never_scored(psg_profile):
    marked = psg_profile.assign(in_roughness=psg_profile["y"] < 1.0)
    marked.loc[marked["in_roughness"], "I"] = 1e3  # garbage where the wall grains are
    result = compare(marked, walls=(0, 60))
    assert result.errors.loc["cooperative", "log_rms"] < 1e-12
    assert result.errors.loc["cooperative", "n_layers"] == compare(psg_profile).errors.loc[
        "cooperative", "n_layers"] - 2
    assert not result.profile.loc[result.profile["in_roughness"], "scored"].any()
    also = psg_profile.assign(scored=psg_profile["y"] >= 1.0)
    also.loc[~also["scored"], "I"] = 1e3
    assert compare(also, walls=(0, 60)).errors.loc["cooperative", "log_rms"] < 1e-12


def test_noise_floor_from_the_strips_sheared_against_the_stress():
    """Three strips shear against the stress, with I = 1, 2 and 2 (x 1e-3): the noise sd is
    their RMS, sqrt(3) x 1e-3, and the floor twice that."""
    y = np.arange(10) + 0.5
    I = np.array([5e-2, 2e-2, 1e-2, 5e-3, 1e-3, 2e-3, 2e-3, 4e-3, 6e-3, 9e-3])
    sign = np.array([1, 1, 1, 1, -1, -1, -1, 1, 1, 1])
    # Compressive-positive stresses: sigma_xy < 0 where the shear rate is > 0.
    profile = pd.DataFrame(dict(y=y, mu=0.3, P=1.0, sigma_xy=-0.3, shear_rate=sign * I, I=I))
    assert measure_noise_floor(profile) == (pytest.approx(2 * np.sqrt(3) * 1e-3), "sign")
    result = compare(profile, models=("local",))
    assert result.floor_source == "sign"
    assert result.errors.loc["local", "n_layers"] == int((I > 2 * np.sqrt(3) * 1e-3).sum())
    errs = profile.assign(I_err=np.linspace(1e-3, 3e-3, 10))
    assert measure_noise_floor(errs) == (pytest.approx(2 * 2e-3), "I_err")
    assert measure_noise_floor(profile.drop(columns="shear_rate")) == (1e-5, "default")


def test_every_model_is_scored_under_each_law(psg_profile):
    fitted = LocalRheology(0.27, 1.0)
    both = compare(psg_profile, walls=(0, 60), laws={"paper": LocalRheology(), "fitted": fitted})
    assert list(both.errors["law"]) == ["paper"] * 3 + ["fitted"] * 3
    alone = compare(psg_profile, walls=(0, 60))
    pd.testing.assert_frame_equal(both.errors[both.errors["law"] == "paper"], alone.errors)
    single = compare(psg_profile, walls=(0, 60), law=fitted)
    given = single.errors.drop(columns="law")
    pd.testing.assert_frame_equal(given, both.errors[both.errors["law"] == "fitted"]
                                  .drop(columns="law"))
    assert set(single.errors["law"]) == {"given"}
    assert both.results is both.by_law["paper"]
    with pytest.raises(InputError, match="^laws"):
        compare(psg_profile, laws={})
