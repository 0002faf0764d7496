"""Runs to a precision: how precise a run's steady result is, and how much longer it must run.

A scene with ``target_error`` runs until the relative standard error of its measured quantity
is at most the target, or until the cap of its length field (``max_strain``, ``max_time``:
``scene.max_length``). What is measured is the one thing that depends on the kind, looked up
by the scene's ``length_field`` (:data:`MEASURES`); the stopping rule, the next length, the
run.json entry and its summary line are one code path for every kind. The engine asks
:func:`next_length` each time the run reaches its current length; this module reads the run's
files only (thermo, strips) and never runs LAMMPS.

Plane shear (``strain``): the steady mu (lmpgran.stats: correlated samples, ``n_eff``
independent ones). The steady window starts at the scene's ``transient_strain``, or, when the
scene leaves it unset (None), where the run's results put it
(:func:`lmpgran.rundir.thermo.steady_start`: the latest transient of μ, φ, Pxx and Pyy, never
before strain 0.5), so that the precision met is that of the μ the run reports. A detected
window that leaves less than half of the run is not steady, and its precision is never met.

Wall flows (``time``): the steady strip profile of I. The window is the one the run reports
(:func:`lmpgran.analysis.profiles.steady_window`), the profile that of its strips file over it
(:func:`lmpgran.analysis.profiles.strip_profiles`, the one run.json's profiles come from), and
the relative error is the largest I_err / I over the flowing core: the strips clear of the
walls' roughness whose I is at least :data:`CORE_FRACTION` of the largest. Creeping strips
near a PSG's bottom wall or a PF's centre have relative errors that no affordable run brings
to a few percent, and the core must not grow as the run lengthens (a strip creeping at 1e-4
of the peak rate would join it only once its noise fell), so they are left out. The target is
met when the window is steady (detected: a third of the run, no drift), the error is within
the target, the profile rests on MIN_INDEPENDENT profile blocks, and every core strip sheared
``record_strain`` in the window (the paper's recording rule). The deck's ``fix ave/chunk``
writes and flushes every block as it ends (as ``fix ave/time`` does the thermo rows that plane
shear reads), so the strips file holds every block up to the step the chunk ended on.

The error of a mean falls as 1/sqrt(length): the next length is the steady window needed at
that rate (or for enough independent samples, or for the core to shear ``record_strain``),
times a margin, but at most twice the current length (an error bar from a short window is
itself uncertain, so the run grows in steps rather than by one long guess) and at least a
tenth more (so that each extension is worth restarting the loop for). A run that is not steady
yet asks for at least twice its transient.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd

from ..analysis.profiles import MIN_STEADY_FRACTION, STEADY_FLOOR_PER_H2, steady_profiles, steady_window, window_rows
from ..rundir.thermo import steady_start
from ..stats import MIN_INDEPENDENT, Estimate, estimate

#: The steady window asked for is this much longer than the 1/sqrt(length) law says.
MARGIN = 1.2
#: Each extension multiplies the length by at least MIN_GROWTH and at most MAX_GROWTH.
MIN_GROWTH, MAX_GROWTH = 1.1, 2.0
#: A wall flow's flowing core: the strips clear of the roughness whose I is at least this
#: fraction of the largest I among them.
CORE_FRACTION = 0.1
#: What a wall flow's precision is on, in its summary and run.json entry.
WALL_QUANTITY = "I of the flowing core"


@dataclass(frozen=True)
class Precision:
    """The measured quantity of a run so far (``estimate``: the steady mu, or the least precise
    core strip's I), where its steady window starts (``start``, in the scene's length field),
    whether that start was detected (rather than the scene's ``transient_strain``) and left a
    steady run, the independent samples it rests on (``independent``: n_eff of mu, or profile
    blocks), how many times longer the steady window must be for the kind's own rule
    (``behind``: record_strain over the slowest core strip's strain; 0 without one), what the
    kind adds to run.json (``details``), and the verdict."""

    estimate: Estimate
    start: float
    detected: bool
    target_error: float
    steady: bool = True
    independent: float = math.nan
    behind: float = 0.0
    details: dict = dataclasses.field(default_factory=dict)

    @property
    def relative_error(self) -> float:
        return self.estimate.relative_error

    @property
    def met(self) -> bool:
        """Steady, within the target, on enough independent samples for the error bar to be
        trusted, and the kind's own rule met."""
        return self.steady and self.relative_error <= self.target_error \
            and self.independent >= MIN_INDEPENDENT and self.behind <= 1.0

    # Plane shear's names for its estimate and window.
    mu = property(lambda self: self.estimate)
    transient_strain = property(lambda self: self.start)


def _shear_precision(scene, thermo: pd.DataFrame, workdir) -> Precision:
    """μ over the run's steady window so far, with the window :func:`steady_start` gives
    (or the scene's ``transient_strain``)."""
    mu, strain = thermo["mu"].to_numpy(float), thermo["strain"].to_numpy(float)
    if scene.transient_strain is not None:
        transient, detected, steady = float(scene.transient_strain), False, True
    else:
        window = steady_start(thermo) if len(mu) else {"strain": 0.0, "steady": False}
        transient, detected, steady = float(window["strain"]), True, bool(window["steady"])
    found = estimate(mu[strain >= transient], warn=False)
    return Precision(found, transient, detected, scene.target_error, steady, independent=found.n_eff)


def flowing_core(profiles: pd.DataFrame) -> pd.DataFrame:
    """The strips of a wall flow's profile that its precision is measured on: flowing, clear
    of the roughness, with I at least CORE_FRACTION of the largest such I."""
    clear = profiles[profiles["flow"] & ~profiles["in_roughness"]]
    return clear[clear["I"] >= CORE_FRACTION * clear["I"].max()]


def _wall_precision(scene, thermo: pd.DataFrame, workdir) -> Precision:
    """The steady strip profile's I over the flowing core, from the run's thermo and strips
    files (``workdir``), over the window the run reports."""
    window = steady_window(scene, thermo)
    gap = estimate(window_rows(thermo, window)["gap"].to_numpy(), warn=False).mean
    profiles = None if workdir is None else steady_profiles(scene, workdir, window, gap)
    core = flowing_core(profiles) if profiles is not None else pd.DataFrame(columns=["y", "I", "I_err", "strain"])
    if core.empty:
        worst, y, slowest = Estimate(math.nan, math.nan), math.nan, 0.0
    else:
        relative = (core["I_err"] / core["I"]).to_numpy(float)
        at = int(np.argmax(np.where(np.isfinite(relative), relative, math.inf)))
        worst, y = Estimate(float(core["I"].iloc[at]), float(core["I_err"].iloc[at])), float(core["y"].iloc[at])
        slowest = float(core["strain"].min())
    blocks = 0 if profiles is None else int(profiles.attrs["blocks"])
    # Not steady yet: the window can open no earlier than the floor.
    start = window.from_time if window.detected else max(window.from_time, window.floor_time)
    details = {
        "quantity": WALL_QUANTITY,
        "blocks": blocks,
        "core_strips": int(len(core)),
        "core_y": [float(core["y"].min()), float(core["y"].max())] if len(core) else None,
        "least_precise_y": None if math.isnan(y) else y,
        "slowest_core_strain": slowest,
        "record_strain": scene.record_strain,
    }
    behind = scene.record_strain / slowest if slowest > 0 else math.inf
    return Precision(worst, start, True, scene.target_error, window.detected, independent=blocks,
                     behind=behind, details=details)


def _no_shortfall(entry: dict) -> list[str]:
    return []


def _record_shortfall(entry: dict) -> list[str]:
    slowest, target = entry.get("slowest_core_strain", math.nan), entry.get("record_strain", math.nan)
    return [] if slowest >= target else [f"slowest core strip sheared {slowest:.3g} < record_strain {target:g}"]


@dataclass(frozen=True)
class Measure:
    """What a run to a precision measures, for the scenes of one length field: how the summary
    names the quantity, its estimate's key in run.json's precision entry, what its independent
    samples are called and how many an entry has, why a window is not steady, the kind's own
    unmet criteria read from an entry, and the measurement itself."""

    quantity: str
    key: str
    samples: str
    unsteady: str
    measure: Callable[..., Precision]
    count: Callable[[dict], float]
    shortfalls: Callable[[dict], list[str]] = _no_shortfall


#: The measure of a run to a precision, by its scene's ``length_field``.
MEASURES = {
    "strain": Measure("mu", "mu", "n_eff", "less than half of the run after the transient", _shear_precision,
                      lambda entry: (entry.get("mu") or {}).get("n_eff", math.nan)),
    "time": Measure(WALL_QUANTITY, "I", "profile blocks",
                    f"no steady window of at least {MIN_STEADY_FRACTION:.2g} of the run after the floor "
                    f"{STEADY_FLOOR_PER_H2:g} H^2, without drift", _wall_precision,
                    lambda entry: entry.get("blocks", math.nan), _record_shortfall),
}


def _field_of(entry: dict) -> str:
    """The length field of a run.json precision entry (each holds its length under that name)."""
    return next((name for name in MEASURES if name in entry), "strain")


def precision_of(scene, thermo: pd.DataFrame, workdir: str | Path | None = None) -> Precision:
    """The precision of a run so far, from its thermo table and, for the wall flows, the strips
    file in its run directory ``workdir``."""
    return MEASURES[scene.length_field].measure(scene, thermo, workdir)


def next_length(scene, thermo: pd.DataFrame, workdir: str | Path | None = None) -> float | None:
    """The length (in the scene's ``length_field``) a run to a precision should extend to, or
    None once it is done (the target met, or its cap ``max_length`` reached)."""
    if scene.target_error is None:
        return None
    length, cap = getattr(scene, scene.length_field), scene.max_length
    found = precision_of(scene, thermo, workdir)
    if found.met or length >= cap:
        return None
    steady = max(length - found.start, scene.interval("thermo"))
    ratio = found.relative_error / scene.target_error if math.isfinite(found.relative_error) else math.inf
    needed = steady * max(ratio**2, MIN_INDEPENDENT / max(found.independent, 1.0), found.behind) * MARGIN
    # Not steady yet: at least half of the run must follow the transient (steady_start's rule).
    floor = 2 * found.start if not found.steady else 0.0
    new = min(max(found.start + needed, floor, MIN_GROWTH * length), MAX_GROWTH * length)
    return min(new, cap)


#: Plane shear's name for :func:`next_length`.
next_strain = next_length


def report(scene, thermo: pd.DataFrame, workdir: str | Path | None = None) -> dict:
    """The run.json entry of a run to a precision: the target, the error reached, whether it
    was met, and the length it took (or the cap it stopped at), under the scene's names
    (``strain`` and ``max_strain``, ``time`` and ``max_time``)."""
    found = precision_of(scene, thermo, workdir)
    length, cap = scene.length_field, scene.max_length_field
    return {
        "target_error": scene.target_error,
        "relative_error": found.relative_error,
        MEASURES[length].key: found.estimate.to_dict(),
        f"transient_{length}": found.start,
        "transient_detected": found.detected,
        "steady": found.steady,
        **found.details,
        "met": found.met,
        length: getattr(scene, length),
        cap: scene.max_length,
        "stopped_by": "target" if found.met else cap,
    }


def describe_length(scene) -> str:
    """How long a scene runs, for the line that says what will run: ``strain 5``, or ``to mu
    within 1% (strain 2 first, at most 40)``."""
    field = scene.length_field
    if scene.target_error is None:
        return f"{field} {getattr(scene, field):g}"
    return (f"to {MEASURES[field].quantity} within {100 * scene.target_error:g}% ({field} "
            f"{getattr(scene, field):g} first, at most {scene.max_length:g})")


def summary_line(entry: dict) -> str:
    """One plain line on a run to a precision, for the run's summary."""
    length = _field_of(entry)
    quantity = MEASURES[length].quantity
    reached = f"{100 * entry['relative_error']:.3g}%"
    if entry["met"]:
        return (f"precision: target {100 * entry['target_error']:.3g}% met at {length} {entry[length]:.4g} "
                f"(relative error of {quantity} {reached})")
    cap = f"max_{length}"
    return (f"precision: target {100 * entry['target_error']:.3g}% NOT met ({unmet_reason(entry)}): stopped at "
            f"{cap} {entry[cap]:.4g}; raise {cap} to go on")


def unmet_reason(entry: dict) -> str:
    """Why a run to a precision fell short: not steady, the error, too few independent samples,
    the kind's own rule."""
    measure = MEASURES[_field_of(entry)]
    reasons = [] if entry.get("steady", True) else [f"not steady: {measure.unsteady}"]
    if not entry["relative_error"] <= entry["target_error"]:
        reasons.append(f"relative error of {measure.quantity} {100 * entry['relative_error']:.3g}% > "
                       f"{100 * entry['target_error']:.3g}%")
    samples = measure.count(entry)
    if not samples >= MIN_INDEPENDENT:
        reasons.append(f"{measure.samples} {samples:.3g} < {MIN_INDEPENDENT}")
    reasons += measure.shortfalls(entry)
    return " and ".join(reasons) or "unknown"


def lengthened(recorded, asked, record: dict | None):
    """The scene a run directory must run to give what ``asked`` asks of it, or None if the
    run it holds (``recorded``, its run.json ``record`` if finished) already gives it.

    Both have one identity (lmpgran.identity); the run is as long as the longer of the two,
    and an asked precision target replaces the recorded one unless the run already met it.
    """
    field, cap = recorded.length_field, recorded.max_length_field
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
    if record is not None and reached and not reached["met"] and asked.max_length <= getattr(recorded, field) \
            and target >= reached["target_error"]:
        return None  # asked no more than what already stopped at its cap
    new = dataclasses.replace(asked, **{field: length, cap: max(asked.max_length, length)})
    return None if record is None and new == recorded else new
