"""The project's exception types.

Every error a user can provoke with bad input (a parameter, a model file, a data file, a
configuration) is a :class:`CrossvalError` whose message is one line naming the file, field or
time at fault. The command-line interface prints ``crossval: <message>`` and exits with status 2
for these; anything else is a bug in crossval and keeps its traceback.
"""

from __future__ import annotations


class CrossvalError(Exception):
    """Base class of every error crossval raises on purpose."""


class ParameterError(CrossvalError, ValueError):
    """An invalid robot parameter (names the field and the value)."""


class ModelError(CrossvalError):
    """A model file that is missing, malformed or physically invalid (names the file)."""


class EngineNotAvailable(CrossvalError, ImportError):
    """An engine's Python package cannot be imported (says what to ``pip install``)."""


class SingularConfiguration(CrossvalError, ArithmeticError):
    """The paper's z-x-z Euler coordinates are at or near gimbal lock (names time and theta)."""


class DataFileError(CrossvalError):
    """A data file (CSV, JSON) that cannot be used (names the file, and the row and column
    where there are ones)."""


class NativeUnavailable(CrossvalError):
    """Compiled code that cannot be built or loaded here (no compiler, missing headers, a failed
    build); says why in one line. Callers fall back to their Python code unless
    ``CROSSVAL_NATIVE=require`` (:mod:`crossval.foundations.native`)."""
