"""The paper's numbers from real runs: plans, measurements, verdicts and the Markdown report.

``plans`` (what runs), ``measure`` (what is measured on the runs), ``verdicts`` (the one
verdict rule and the claims table), ``shear`` and ``walls`` (the sections), ``machinery`` (decks,
cost, provenance, speed against error), ``markdown`` (tables), ``build`` (:func:`reproduce`)
and ``accuracy`` (the speed-against-error study).
"""
from __future__ import annotations

from .build import check_clean, reproduce
from .plans import FULL, MEDIUM, PAPER, PAPER_SIZE, PLANS, QUICK, Plan, case_of, describe_estimate, plan_estimate, \
    plan_studies, workflow
from .verdicts import CAUSE_TO_MEASURE, Claim, judge, ranking_claims, verdicts

__all__ = ["CAUSE_TO_MEASURE", "FULL", "MEDIUM", "PAPER", "PAPER_SIZE", "PLANS", "QUICK", "Claim", "Plan", "case_of",
           "check_clean", "describe_estimate", "judge", "plan_estimate", "plan_studies", "ranking_claims",
           "reproduce", "verdicts", "workflow"]
