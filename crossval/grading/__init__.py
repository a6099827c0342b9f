"""Grading a submission against the exact reference: the oracle's bounds, its tiers, a check's
verdict, the reference data it compares with, and the diagnoses of a failing check.

What every check family's oracle part (:mod:`crossval.families`) and the oracle's front
(:mod:`crossval.oracle`) share; it imports nothing above the table-1 layer.

* :mod:`crossval.grading.bounds`: the oracle's bound per quantity (rows of the one tolerance
  table, :mod:`crossval.checks.tolerances`);
* :mod:`crossval.grading.tiers`: the tiers (exact, tight_contact, contact, qualitative) and the
  graded verdict of a trajectory;
* :mod:`crossval.grading.verdict`: :class:`~crossval.grading.verdict.OracleCheck`, one check's
  result;
* :mod:`crossval.grading.reference`: the reference values (configurations, trajectories);
* :mod:`crossval.grading.diagnose`, :mod:`crossval.grading.diagnose_search`: the likely causes
  of a failing check;
* :mod:`crossval.grading.schema`: the schema of the exported reference data.
"""
