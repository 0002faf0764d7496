"""The verdicts: each of the paper's claims against our measurement, judged by one function.

A claim is agreement or disagreement only at a resolution its error bar supports:
:func:`judge` says "unresolved" without a finite error bar, for a fit without degrees of
freedom, and for an equivalence whose 2σ interval straddles its margin.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from .. import fmt
from ..continuum.compare import REGIONS
from ..errors import InputError
from ..scenes import read_toml
from ..stats import family_sigmas, fit_chance, mean_over_runs
from .markdown import table

#: The relations a claim can state: ours equals the paper's ("="), exceeds it (">"), or is
#: equivalent to it within a stated margin ("≈").
RELATIONS = ("=", ">", "≈")
SIGMAS = 2.0
#: "Similar in magnitude" for two models' log errors (Sect. 4): within ±0.1 dex of each other.
SIMILAR_LOG_ERROR_DEX = 0.1
#: Ranking claims that the cluster model decides by construction, by (pair, region), and why.
BY_CONSTRUCTION = {("local − cluster", "near_wall"):
                   "within a distance z of a wall the model caps ℓ at z, so next to the walls the cluster model is "
                   "the local law by construction (their difference is the row's value, at any H): whether "
                   "clusters beat local there is not a question this model can answer"}
#: What a disagreement's cause slot says until the cause is measured (DIR/causes.toml fills it).
CAUSE_TO_MEASURE = "to be measured: size, range, definition or physics"
#: A fitted law is rejected when its χ² over its degrees of freedom is this improbable: one
#: false alarm in 1000 for a law that holds (stricter than 2σ, since the points' error bars
#: are themselves estimated from correlated samples).
MISFIT_P = 1e-3


def judge(value: float, error: float, paper: float, relation: str = "=", *, margin: float = 0.0,
          dof: int | None = None, sigmas: float = SIGMAS) -> str:
    """'agree', 'disagree' or 'unresolved' at ``sigmas`` error bars: the one verdict rule.

    ``"="``: agree when |value − paper| ≤ sigmas·error, else disagree; unresolved when the
    interval is as wide as a nonzero paper value itself (sigmas·error ≥ |paper|, e.g. k = 0.0 ±
    8.9 against 1): such a bar cannot tell the paper's value from zero. ``">"``: agree when
    value − sigmas·error > paper, disagree when value + sigmas·error < paper. ``"≈"`` (an
    equivalence): agree when the whole interval value ± sigmas·error lies within paper ± margin,
    disagree when it lies wholly outside, unresolved when it straddles the margin. Nothing is
    resolved without a finite value and a finite, positive error bar, nor by a fit with
    ``dof`` < 1 degrees of freedom (its error bar measures nothing).
    """
    if relation not in RELATIONS:
        raise InputError(f"relation: {relation!r} must be one of {', '.join(RELATIONS)}")
    if relation == "≈" and not (np.isfinite(margin) and margin > 0):
        raise InputError(f"margin: an equivalence needs a finite margin > 0, got {margin!r}")
    if dof is not None and dof < 1:
        return "unresolved"
    if not (np.isfinite(value) and np.isfinite(error) and error > 0):
        return "unresolved"
    low, high = value - sigmas * error, value + sigmas * error
    if relation == "=":
        if abs(value - paper) > sigmas * error:
            return "disagree"
        return "unresolved" if paper != 0 and sigmas * error >= abs(paper) else "agree"
    if relation == ">":
        return "agree" if low > paper else "disagree" if high < paper else "unresolved"
    if paper - margin <= low and high <= paper + margin:
        return "agree"
    return "disagree" if high < paper - margin or low > paper + margin else "unresolved"


def misfit(chi2_dof: float, dof: int | None, law: str, inefficiency: float = 1.0) -> str:
    """Why ``law`` does not describe the points it was fitted on, or "" when it may: its χ²
    (``chi2_dof`` × ``dof``) has a chance below :data:`MISFIT_P` under the law. Residuals
    correlated along the points (statistical inefficiency g > 1) count as dof/g independent ones,
    χ² scaled alike, which keeps the chance honest (larger)."""
    p = fit_chance(chi2_dof, dof, inefficiency)
    if not np.isfinite(p):
        return ""
    g = max(float(inefficiency), 1.0) if np.isfinite(inefficiency) else 1.0
    return (f"{law} does not fit its points: χ²/dof = {fmt.number(chi2_dof, 2)} over {dof} dof"
            + (f", residuals correlated (g = {fmt.number(g, 2)})" if g > 1 else "")
            + (f" (p = {p:.1g} < {MISFIT_P:g})." if p >= 1e-16 else " (p < 1e-16).") if p < MISFIT_P else "")


def fails_in(runs: dict[str, tuple[float, float]], paper: float, what: str) -> str:
    """The runs in which a claim meant to hold in every run fails, or "": each run's value
    against ``paper`` at 2σ for the family (Bonferroni: a 5 % chance of any false alarm over
    all the runs), as "pf-80-a: measured/cap = 1.302 ± 0.022, 14σ from 1"."""
    if not runs:
        return ""
    limit = family_sigmas(len(runs))  # SIGMAS' two-sided 5 %, shared among the runs
    failed = [f"{label}: {what} = {fmt.estimate(v, e)}, {abs(v - paper) / e:.2g}σ from {paper:g}"
              for label, (v, e) in runs.items() if np.isfinite(v) and np.isfinite(e) and e > 0
              and abs(v - paper) > limit * e]
    return (f"fails in {len(failed)} of {len(runs)} runs (each at {limit:.2g}σ, 5 % over the runs): "
            + "; ".join(failed) + ".") if failed else ""


def z_score(value: float, error: float, paper: float) -> float:
    return abs(value - paper) / error if np.isfinite(error) and error > 0 else float("nan")


@dataclass(frozen=True)
class Claim:
    """One of the paper's claims against our measurement.

    ``relation`` is one of :data:`RELATIONS` (``margin`` for "≈"); ``dof`` the degrees of
    freedom of the fit behind ``value`` (None: not a fit); ``note`` says which points it rests
    on and ``left_out`` which were left out, and why.
    """

    name: str
    value: float
    error: float
    paper: float
    relation: str = "="
    note: str = ""
    margin: float = 0.0
    dof: int | None = None
    left_out: str = ""
    #: Why the model makes the claim true or false by construction (then the verdict is "not
    #: testable", whatever the measurement says); empty for a claim the runs can decide.
    untestable: str = ""
    #: Why the law the value is a parameter of does not fit its own points (:func:`misfit`):
    #: then the claim disagrees, whatever its parameter's error bar, inflated by that misfit,
    #: says; empty when the law fits.
    rejected: str = ""

    @property
    def verdict(self) -> str:
        if self.untestable:
            return "not testable"
        if self.rejected:
            return "disagree"
        return judge(self.value, self.error, self.paper, self.relation, margin=self.margin, dof=self.dof)

    @property
    def stated(self) -> str:
        """The paper's side of the claim, as the table prints it."""
        if self.relation == "≈":
            return f"{self.paper:.3g} ± {self.margin:.3g} (equivalence)"
        return f"{self.relation} {self.paper:.3g}" if self.relation != "=" else f"{self.paper:.3g}"


def verdicts(claims: list[Claim], causes: dict[str, str] | None = None) -> pd.DataFrame:
    """The verdicts table: per claim our value ± error, the paper's, z, the verdict at 2σ, for a
    disagreement its measured cause (``causes`` by claim name, else a slot to fill), and the
    points it rests on and those left out."""
    causes = causes or {}
    rows = []
    for c in claims:
        verdict = c.verdict
        rows.append({"claim": c.name, "ours": fmt.estimate(c.value, c.error), "paper": c.stated,
                     "z": round(z_score(c.value, c.error, c.paper), 2), "verdict": verdict,
                     "cause": " ".join(filter(None, (c.rejected, causes.get(c.name, "" if c.rejected else CAUSE_TO_MEASURE))))
                              if verdict == "disagree" else c.untestable,
                     "rests on": c.note, "left out": c.left_out})
    return pd.DataFrame(rows)


def ranking_claims(comparisons, not_pooled: dict[str, str] | None = None) -> list[Claim]:
    """The paper's ranking of the models (Sect. 4: both nonlocal models beat the local law, and the
    cluster model's errors are similar in magnitude to the cooperative one's), per region and
    per law, as the mean over wall runs of the differences of their log errors. "Similar" is an
    equivalence within ±:data:`SIMILAR_LOG_ERROR_DEX` dex. ``comparisons`` are the runs pooled
    (one per Table 1 row: a row's quick and full versions are one row, not two samples);
    ``not_pooled`` names the runs left out and why, in every claim's left-out column."""
    not_pooled = not_pooled or {}
    claims = []
    if not comparisons:
        return claims
    laws = list(dict.fromkeys(law for _, c in comparisons for law in c.errors["law"]))
    for law in laws:
        for region in REGIONS:
            column = f"log_rms_{region}"
            per_run = {}
            for label, c in comparisons:
                e = c.errors[c.errors["law"] == law][column]
                per_run[label] = {m: float(e.get(m, np.nan)) for m in ("local", "cooperative", "cluster")}
            for name, a, b, relation in (("local − cooperative", "local", "cooperative", ">"),
                                         ("local − cluster", "local", "cluster", ">"),
                                         ("cluster − cooperative", "cluster", "cooperative", "≈")):
                diffs = {label: r[a] - r[b] for label, r in per_run.items()}
                used = [label for label, v in diffs.items() if np.isfinite(v)]
                mean = mean_over_runs([diffs[label] for label in used])
                missing = [label for label in diffs if label not in used]
                left = ([", ".join(missing) + ": no scored strip in this region"] if missing else []) \
                    + [f"{label}: {why}" for label, why in not_pooled.items()]
                claims.append(Claim(f"log error {name}, {region}, {law} law", mean.mean, mean.error, 0.0,
                                    relation, f"{len(used)} wall runs, one per row",
                                    margin=SIMILAR_LOG_ERROR_DEX if relation == "≈" else 0.0,
                                    left_out="; ".join(left),
                                    untestable=BY_CONSTRUCTION.get((name, region), "")))
    return claims


def read_causes(out: Path) -> dict[str, str]:
    """The measured causes of disagreements, by claim name, from ``out/causes.toml`` if present."""
    path = Path(out) / "causes.toml"
    if not path.is_file():
        return {}
    causes = read_toml(path, "causes file")
    bad = [k for k, v in causes.items() if not isinstance(v, str)]
    if bad:
        raise InputError(f"{path}: {bad[0]!r}: a cause must be a string")
    return causes


def summary(claims: list[Claim]) -> str:
    """One paragraph: how many claims agree, disagree and stay unresolved, and which."""
    by = {"agree": [], "disagree": [], "unresolved": [], "not testable": []}
    for c in claims:
        by[c.verdict].append(c.name)
    head = [c for c in claims if not c.name.startswith("log error")]
    named = "; ".join(f"{c.name}: {c.verdict} ({fmt.estimate(c.value, c.error)} against {c.stated}"
                      + (", its law rejected by its own χ²" if c.rejected else "") + ")" for c in head)
    n = len(by["not testable"])
    tested = len(claims) - n
    untested = (f" {n} more {'rows are' if n > 1 else 'row is'} not testable: the model decides "
                f"{'them' if n > 1 else 'it'} by construction (the cause column says how)." if n else "")
    return (f"Of the paper's {tested} claims checked here, {len(by['agree'])} agree, "
            f"{len(by['disagree'])} disagree and {len(by['unresolved'])} are unresolved at 2σ of our "
            f"error bars.{untested} {named}. The model ranking rows follow in the table; every row names the "
            "runs or points it rests on and those left out.")


def section_verdicts(claims: list[Claim], causes: dict[str, str]) -> list[str]:
    return ["", "## Verdicts", "", summary(claims), "",
            "Each claim against ours at 2σ of our error bar. '=': agree when within 2σ, if 2σ is narrower "
            "than the paper's value itself (a wider bar cannot tell it from zero). '>': ours must "
            "exceed the paper's value by 2σ. '≈' (an equivalence with the margin stated): agree when ours "
            "± 2σ lies within the margin, disagree when wholly outside it. 'unresolved': neither, no "
            "error bar, fewer than 3 runs for an error bar over runs, or a fit with no degrees of "
            "freedom. 'not testable': the model decides the row by construction. A claim whose law (a "
            f"power law, min(k d/√I, cap)) does not fit its own points (χ² with a chance below {MISFIT_P:g}) "
            "disagrees whatever its parameter, and the cause column says so. Ranking rows are means "
            "over the flowing wall runs, one per Table 1 row (its tallest run), of the difference of two "
            "models' log errors in one region (runs as independent samples, a t interval; lmpgran.stats). "
            "A disagreement's cause comes from `causes.toml` in this directory once measured. A "
            "left-out cell that repeats the row above's reads 'as above'.", "",
            table(_as_above(verdicts(claims, causes), "left out"))]


def _as_above(frame: pd.DataFrame, column: str) -> pd.DataFrame:
    """``frame`` with each non-empty cell of ``column`` that repeats the one above it shown as
    'as above' (the ranking rows share long lists of the runs left out)."""
    cells = frame[column].tolist()
    shown = [c if i == 0 or not c or c != cells[i - 1] else "as above" for i, c in enumerate(cells)]
    return frame.assign(**{column: shown})
