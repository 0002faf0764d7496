"""Continuum models of dense granular flow: the local mu(I) law and two nonlocal models.

    law = LocalRheology(mu0=0.26, b=1.1)       # or fit_local(I, mu) on plane-shear runs
    r = cluster(y, mu, P, law=law)             # also local(...), cooperative(...)
    r.I, r.shear_rate, r.length, r.info
    table = compare(profile)                   # errors of each model against a measured profile

Figures (Figs. 6-8 of the paper) are in :mod:`lmpgran.continuum.figures`.
"""
from .compare import Comparison, compare
from .models import MODELS, ConvergenceError, ModelResult, cluster, cooperative, local
from .rheology import LocalFit, LocalRheology, fit_local

__all__ = ["Comparison", "ConvergenceError", "LocalFit", "LocalRheology", "MODELS",
           "ModelResult", "cluster", "compare", "cooperative", "fit_local", "local"]
