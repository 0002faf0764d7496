"""Runs to a precision: how precise a run's steady mu is, and how much longer it must run.

A plane shear with ``target_error`` runs until the relative standard error of its steady mu
(lmpgran.stats: correlated samples, ``n_eff`` independent ones) is at most the target, or
until its ``max_strain``. The engine asks :func:`next_strain` each time the run reaches its
current length; this module reads thermo tables only and never runs LAMMPS.

The steady window starts at the scene's ``transient_strain``, or, when the scene leaves it
unset (None), where the run's results put it (:func:`lmpgran.rundir.thermo.steady_start`: the
latest transient of μ, φ, Pxx and Pyy, never before strain 0.5), so that the precision met is
that of the μ the run reports. A detected window that leaves less than half of the run is not
steady, and its precision is never met.

The error of a mean falls as 1/sqrt(length): the next length is the steady window needed at
that rate, times a margin, but at most twice the current strain (an error bar from a short
window is itself uncertain, so the run grows in steps rather than by one long guess) and at
least a tenth more (so that each extension is worth restarting the loop for).
"""
from __future__ import annotations

import dataclasses
import math

import pandas as pd

from ..rundir.thermo import steady_start
from ..stats import MIN_INDEPENDENT, Estimate, estimate

#: The steady window asked for is this much longer than the 1/sqrt(length) law says.
MARGIN = 1.2
#: Each extension multiplies the strain by at least MIN_GROWTH and at most MAX_GROWTH.
MIN_GROWTH, MAX_GROWTH = 1.1, 2.0


@dataclasses.dataclass(frozen=True)
class Precision:
    """The steady mu of a run so far, where its steady window starts, whether that start was
    detected (rather than the scene's ``transient_strain``) and left a steady run, and the
    verdict."""

    mu: Estimate
    transient_strain: float
    detected: bool
    target_error: float
    steady: bool = True

    @property
    def met(self) -> bool:
        """Steady, within the target, on enough independent samples for the error bar to be
        trusted."""
        return self.steady and self.mu.relative_error <= self.target_error and self.mu.n_eff >= MIN_INDEPENDENT


def precision_of(scene, thermo: pd.DataFrame) -> Precision:
    """μ over the run's steady window so far, with the window :func:`steady_start` gives
    (or the scene's ``transient_strain``)."""
    mu, strain = thermo["mu"].to_numpy(float), thermo["strain"].to_numpy(float)
    if scene.transient_strain is not None:
        transient, detected, steady = float(scene.transient_strain), False, True
    else:
        window = steady_start(thermo) if len(mu) else {"strain": 0.0, "steady": False}
        transient, detected, steady = float(window["strain"]), True, bool(window["steady"])
    return Precision(estimate(mu[strain >= transient], warn=False), transient, detected,
                     scene.target_error, steady)


def next_strain(scene, thermo: pd.DataFrame) -> float | None:
    """The strain a run to a precision should extend to, or None once it is done (the target
    met, or ``max_strain`` reached)."""
    if scene.target_error is None:
        return None
    found = precision_of(scene, thermo)
    if found.met or scene.strain >= scene.max_strain:
        return None
    steady = max(scene.strain - found.transient_strain, scene.thermo_strain)
    ratio = found.mu.relative_error / scene.target_error if math.isfinite(found.mu.relative_error) else math.inf
    needed = steady * max(ratio**2, MIN_INDEPENDENT / max(found.mu.n_eff, 1.0)) * MARGIN
    # Not steady yet: at least half of the run must follow the transient (steady_start's rule).
    floor = 2 * found.transient_strain if not found.steady else 0.0
    strain = min(max(found.transient_strain + needed, floor, MIN_GROWTH * scene.strain), MAX_GROWTH * scene.strain)
    return min(strain, scene.max_strain)


def report(scene, thermo: pd.DataFrame) -> dict:
    """The run.json entry of a run to a precision: the target, the error reached, whether it
    was met, and the strain it took (or the cap it stopped at)."""
    found = precision_of(scene, thermo)
    return {
        "target_error": scene.target_error,
        "relative_error": found.mu.relative_error,
        "mu": found.mu.to_dict(),
        "transient_strain": found.transient_strain,
        "transient_detected": found.detected,
        "steady": found.steady,
        "met": found.met,
        "strain": scene.strain,
        "max_strain": scene.max_strain,
        "stopped_by": "target" if found.met else "max_strain",
    }


def summary_line(entry: dict) -> str:
    """One plain line on a run to a precision, for the run's summary."""
    reached = f"{100 * entry['relative_error']:.3g}%"
    if entry["met"]:
        return (f"precision: target {100 * entry['target_error']:.3g}% met at strain {entry['strain']:.4g} "
                f"(relative error of mu {reached})")
    return (f"precision: target {100 * entry['target_error']:.3g}% NOT met ({unmet_reason(entry)}): stopped at "
            f"max_strain {entry['max_strain']:.4g}; raise max_strain to go on")


def unmet_reason(entry: dict) -> str:
    """Why a run to a precision fell short: not steady, the error, too few independent samples."""
    reasons = [] if entry.get("steady", True) else ["not steady: less than half of the run after the transient"]
    if not entry["relative_error"] <= entry["target_error"]:
        reasons.append(f"relative error of mu {100 * entry['relative_error']:.3g}% > {100 * entry['target_error']:.3g}%")
    n_eff = (entry.get("mu") or {}).get("n_eff", math.nan)
    if not n_eff >= MIN_INDEPENDENT:
        reasons.append(f"n_eff {n_eff:.3g} < {MIN_INDEPENDENT}")
    return " and ".join(reasons) or "unknown"


def lengthened(recorded, asked, record: dict | None):
    """The scene a run directory must run to give what ``asked`` asks of it, or None if the
    run it holds (``recorded``, its run.json ``record`` if finished) already gives it.

    Both have one identity (lmpgran.identity); the run is as long as the longer of the two,
    and an asked precision target replaces the recorded one unless the run already met it.
    """
    field = recorded.length_field
    length = max(getattr(recorded, field), getattr(asked, field))
    target = getattr(asked, "target_error", None)
    if target is None:
        if getattr(asked, field) <= getattr(recorded, field):
            return None
        return dataclasses.replace(recorded, **{field: length})
    reached = (record or {}).get("precision")
    if reached and reached["met"] and reached["relative_error"] <= target and \
            getattr(asked, field) <= getattr(recorded, field):
        return None
    if record is not None and reached and not reached["met"] and asked.max_strain <= recorded.strain \
            and target >= reached["target_error"]:
        return None  # asked no more than what already stopped at its cap
    new = dataclasses.replace(asked, **{field: length}, max_strain=max(asked.max_strain, length))
    return None if record is None and new == recorded else new
