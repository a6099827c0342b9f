"""The the paper's table 1 family (:mod:`crossval.families.base`)."""

from crossval.families.base import Family
from crossval.families.table1 import findings, report, run

FAMILY = Family('table1', "The paper's Table 1", run=run.PART, report=report.PART, findings=findings.PART)
