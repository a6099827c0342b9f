"""The known answers family (:mod:`crossval.families.base`)."""

from crossval.families.base import Family
from crossval.families.known import findings, oracle, report, run, sweep

FAMILY = Family('known', 'Known answers', run=run.PART, sweep=sweep.PART, oracle=oracle.PART, report=report.PART, findings=findings.PART)
