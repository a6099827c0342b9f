"""The closed loop family (:mod:`crossval.families.base`)."""

from crossval.families.base import Family
from crossval.families.closed_loop import findings, oracle, report, run, sweep

FAMILY = Family('closed_loop', 'Closed loop', run=run.PART, sweep=sweep.PART, oracle=oracle.PART, report=report.PART, findings=findings.PART)
