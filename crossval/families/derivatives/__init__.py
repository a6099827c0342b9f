"""The derivatives family (:mod:`crossval.families.base`): the derivatives of the constrained
rolling dynamics of every model that has them, against the exact ones and complex steps; the
rocking frequencies of each model's linearization against the known-answer closed forms; the
contact engines' transition Jacobians; an LQR designed on each model's linearization, run on
every model."""

from crossval.families.base import Family
from crossval.families.derivatives import findings, report, run, sweep
from crossval.families.derivatives.oracle import ORACLE

FAMILY = Family("derivatives", "Derivatives", run=run.PART, sweep=sweep.PART, oracle=ORACLE,
                report=report.PART, findings=findings.PART)
