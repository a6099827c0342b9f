"""The model files and parity family (:mod:`crossval.families.base`)."""

from crossval.families.base import Family
from crossval.families.models import report, run

FAMILY = Family('models', 'Model files and parity', run=run.PART, report=report.PART)
