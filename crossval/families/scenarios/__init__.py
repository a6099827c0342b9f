"""The scenario trajectories family (:mod:`crossval.families.base`)."""

from crossval.families.base import Family
from crossval.families.scenarios import findings, oracle, report, run, sweep

FAMILY = Family('scenarios', 'Scenario trajectories', run=run.PART, sweep=sweep.PART, oracle=oracle.PART, report=report.PART, findings=findings.PART)
