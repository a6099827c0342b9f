"""Reading the results of ``crossval run`` (the ``results.json`` document) in the families'
findings and report parts."""

from __future__ import annotations


def checks_matching(results: dict, **match) -> list[dict]:
    """The check dicts of ``results["checks"]`` whose fields equal ``match`` (e.g.
    ``quantity="mass_matrix"``, ``engine=...``, ``area="known"``), in order."""
    return [c for c in results["checks"] if all(c.get(k) == v for k, v in match.items())]
