"""Outside multibody libraries through the oracle: ``crossval conformance``.

The registry (:mod:`crossval.conformance.libraries`) names each library, the distribution its
version comes from, its adapter and what the adapter can do; the adapters
(:mod:`crossval.conformance.adam_`, :mod:`crossval.conformance.idyntree_`,
:mod:`crossval.conformance.dart_`, ...) are written against their library's public API only and
import it inside their functions, so this package imports without any of them. Each adapter
maps the library's floating-base M, bias and gravity in its own velocity representation to
paper coordinates (:mod:`crossval.conformance.maps`, :mod:`crossval.conformance.base`);
:mod:`crossval.conformance.run` measures each library's representation and runs the oracle's
checks; :mod:`crossval.conformance.page` writes the matrix page and JSON. See
crossval/conformance/README.md.
"""
