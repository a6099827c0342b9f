"""The planted physics bugs family (:mod:`crossval.families.base`)."""

from crossval.families.base import Family
from crossval.families.planted_bugs import report, run

FAMILY = Family('planted_bugs', 'Planted physics bugs', run=run.PART, report=report.PART)
