"""Check families: each kind of check (matrices, scenarios, known answers, closed loop, Table 1,
...) in one package, in one shape (:mod:`crossval.families.base`), found through
:mod:`crossval.families.registry`. ``crossval run``, ``crossval sweep``, the oracle and the
report iterate over the registered families and name none of them."""
