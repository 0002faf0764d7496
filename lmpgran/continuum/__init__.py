"""Continuum models of dense granular flow: the local mu(I) law and two nonlocal models.

    law = LocalRheology(mu0=0.26, b=1.1)       # or fit_local(I, mu) on plane-shear runs
    r = cluster(y, mu, P, law=law)             # also local(...), cooperative(...)
    r.I, r.shear_rate, r.length, r.info
    table = compare(profile, laws={"paper": law, "fitted": fit.law})   # log errors per region
    fit = fit_nonlocal(profiles, model="cooperative")   # A (or k of the cluster length) fitted
    cal = calibrate(plane_shear_runs, {"psg-30-a": p1, "pf-40-a": p2}, walls=walls)  # law, A, k once
    # or k measured in plane shear, not fitted: calibrate(..., given={"k": (1.14, 0.06)})
    predict(cal, {"psg-60-a": p3, "pf-80-a": p4}, walls=walls).table()  # held-out log errors

Figures (Figs. 6-8 of the paper) are in :mod:`lmpgran.continuum.figures`.
"""
from .calibrate import Calibration, NonlocalFit, Prediction, calibrate, fit_nonlocal, predict, score_nonlocal
from .compare import Comparison, compare, measure_noise_floor
from .models import MODELS, ConvergenceError, ModelResult, cluster, cooperative, local
from .rheology import (FORMS, JopRheology, LocalFit, LocalRheology, PowerRheology, fit_local,
                       fit_rheology, select_rheology)

__all__ = ["Calibration", "Comparison", "ConvergenceError", "FORMS", "JopRheology", "LocalFit",
           "LocalRheology", "MODELS", "ModelResult", "NonlocalFit", "PowerRheology", "Prediction",
           "calibrate", "cluster", "compare", "cooperative", "fit_local", "fit_nonlocal",
           "fit_rheology", "local", "measure_noise_floor", "predict", "score_nonlocal", "select_rheology"]
