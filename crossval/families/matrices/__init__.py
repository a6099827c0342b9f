"""The mass matrix, bias and gravity family (:mod:`crossval.families.base`)."""

from crossval.families.base import Family
from crossval.families.matrices import findings, oracle, report, run

FAMILY = Family('matrices', 'Mass matrix, bias and gravity', run=run.PART, oracle=oracle.PART, report=report.PART, findings=findings.PART)
