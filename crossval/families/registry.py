"""The registered check families: crossval's own, in the order their checks and sections
appear, then those of installed packages (entry-point group ``crossval.families``: an entry
names a :class:`crossval.families.base.Family` or a function returning one), sorted by name.

>>> [f.name for f in families()][:3]
['models', 'matrices', 'scenarios']
"""

from __future__ import annotations

import dataclasses
import functools
import importlib.metadata
import re

from crossval.checks.tolerances import register_family_rows
from crossval.errors import ParameterError
from crossval.families.base import Family

#: The entry-point group through which installed packages register families.
ENTRY_POINT_GROUP = "crossval.families"
_NAME = re.compile(r"[a-z][a-z0-9_]*")


def builtin() -> tuple[Family, ...]:
    """crossval's own families, in the order of their checks in ``results.json``."""
    from crossval.families import (
        closed_loop,
        derivatives,
        known,
        matrices,
        models,
        planted_bugs,
        scenarios,
        table1,
    )

    return (models.FAMILY, matrices.FAMILY, scenarios.FAMILY, known.FAMILY, closed_loop.FAMILY,
            derivatives.FAMILY, planted_bugs.FAMILY, table1.FAMILY)


def _load(ep) -> Family:
    where = f"entry point {ep.name!r} = {ep.value!r} of group {ENTRY_POINT_GROUP!r}"
    try:
        obj = ep.load()
        fam = obj() if callable(obj) and not isinstance(obj, Family) else obj
    except Exception as exc:  # noqa: BLE001 - a plugin's own failure, reported in one line
        raise ParameterError(f"{where}: cannot load the family ({type(exc).__name__}: {exc})") from None
    if not isinstance(fam, Family):
        raise ParameterError(f"{where}: {type(fam).__name__} is not a crossval.families.base.Family")
    dist = getattr(ep, "dist", None)
    source = dist.name if dist is not None else ep.value.split(":")[0]
    return dataclasses.replace(fam, source=source)


@functools.lru_cache(maxsize=1)
def families() -> tuple[Family, ...]:
    """Every registered family: the built-ins, then the installed ones by name. A plugin
    family whose name is taken or malformed is a ParameterError naming its entry point."""
    out = list(builtin())
    plugins = sorted(importlib.metadata.entry_points(group=ENTRY_POINT_GROUP), key=lambda e: e.name)
    for ep in plugins:
        fam = _load(ep)
        if not _NAME.fullmatch(fam.name):
            raise ParameterError(f"entry point {ep.name!r} of group {ENTRY_POINT_GROUP!r}: family "
                                 f"name {fam.name!r} must match [a-z][a-z0-9_]*")
        if fam.name in {f.name for f in out}:
            raise ParameterError(f"entry point {ep.name!r} of group {ENTRY_POINT_GROUP!r}: a family "
                                 f"named {fam.name!r} is already registered")
        register_family_rows(fam.tolerances, fam.name)
        out.append(fam)
    return tuple(out)


def family(name: str) -> Family:
    """The registered family ``name``; ParameterError naming the known ones otherwise."""
    for fam in families():
        if fam.name == name:
            return fam
    raise ParameterError(f"unknown check family {name!r}; known: "
                         + ", ".join(f.name for f in families()))


def with_part(part: str) -> tuple[Family, ...]:
    """The families that have ``part`` ("run", "sweep", "oracle", "report" or "findings")."""
    return tuple(f for f in families() if getattr(f, part) is not None)
