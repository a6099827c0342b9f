"""Adapters of outside multibody libraries to crossval's oracle (crossval.oracle.check), each
written against its library's public API only: adam-robotics (:mod:`conformance.adam_`),
iDynTree (:mod:`conformance.idyntree_`) and DART (:mod:`conformance.dart_`). Each class
implements mass_matrix(q), bias(q, qd), gravity(q) and energy(q, qd) in paper coordinates;
crossval never imports this package (install the libraries with ``pip install -e
".[conformance]"``; see conformance/README.md for the measured figures).
"""
