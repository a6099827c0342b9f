"""JSON schema of the exported ``oracle.json`` (written next to it as ``oracle.schema.json``)."""

from __future__ import annotations

_NUM = {"type": "number"}
_VEC9 = {"type": "array", "items": _NUM, "minItems": 9, "maxItems": 9}
_MAT = {"type": "array", "items": _VEC9, "minItems": 9, "maxItems": 9}
_A = {"type": "array", "items": _VEC9, "minItems": 2, "maxItems": 2}
_VEC4 = {"type": "array", "items": _NUM, "minItems": 4, "maxItems": 4}
_M94 = {"type": "array", "items": _VEC4, "minItems": 9, "maxItems": 9}
_DM = {"type": "array", "items": _MAT, "minItems": 9, "maxItems": 9}
#: A configuration's reference derivatives (crossval.families.derivatives.oracle): row = the
#: acceleration component, column = the coordinate differentiated; dM[k][j][l] = dM_kj/dq_l.
_DERIVATIVES = {"type": "object",
                "required": ["tau", "qdd", "dqdd_dq", "dqdd_dqd", "dqdd_dtau", "dM"],
                "properties": {"tau": _VEC4, "qdd": _VEC9, "dqdd_dq": _MAT, "dqdd_dqd": _MAT,
                               "dqdd_dtau": _M94, "dM": _DM}}
_TOL = {"type": "object", "required": ["name", "bound", "reason"],
        "properties": {"name": {"type": "string"}, "bound": _NUM, "reason": {"type": "string"}}}

SCHEMA = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "$id": "https://example.invalid/crossval/oracle.schema.json",
    "title": "crossval oracle reference data",
    "type": "object",
    "required": ["format", "data_version", "coordinates", "units", "params", "tolerances",
                 "configurations", "scenarios", "table1"],
    "properties": {
        "format": {"const": "crossval-oracle"},
        "data_version": {"const": 2},
        "generator": {"type": "object"},
        "coordinates": {"type": "array", "items": {"type": "string"}, "minItems": 9,
                        "maxItems": 9},
        "units": {"type": "object"},
        "conventions": {"type": "string"},
        "params": {"type": "object"},
        "tolerances": {"type": "object", "additionalProperties": _TOL},
        "configurations": {
            "type": "array", "minItems": 1,
            "items": {"type": "object",
                      "required": ["name", "note", "q", "qd", "M", "bias", "gravity", "V",
                                   "energy", "constraint_matrix"],
                      "properties": {"name": {"type": "string"}, "note": {"type": "string"},
                                     "q": _VEC9, "qd": _VEC9, "M": _MAT, "V": _VEC9,
                                     "bias": _VEC9, "gravity": _VEC9, "energy": _NUM,
                                     "constraint_matrix": _A, "derivatives": _DERIVATIVES}}},
        "derivatives_verification": {
            "type": "object", "required": ["engine"],
            "properties": {"engine": {"type": ["string", "null"]}, "tolerance": {"type": "string"},
                           "bound": _NUM, "max_error": _NUM,
                           "configurations": {"type": "integer"}, "note": {"type": "string"}}},
        "scenarios": {
            "type": "object",
            "additionalProperties": {
                "type": "object",
                "required": ["q0", "qd0", "tau", "t_end", "contact_safe", "sample_dt",
                             "n_samples", "n_check", "lift_off_time", "csv", "columns",
                             "tolerance", "verification"],
                "properties": {
                    "q0": _VEC9, "qd0": _VEC9,
                    "tau": {"type": "array", "items": _NUM, "minItems": 4, "maxItems": 4},
                    "t_end": _NUM, "contact_safe": {"type": "boolean"}, "sample_dt": _NUM,
                    "n_samples": {"type": "integer", "minimum": 1},
                    "n_check": {"type": "integer", "minimum": 1},
                    "lift_off_time": {"type": ["number", "null"]},
                    "csv": {"type": "string"},
                    "columns": {"type": "array", "items": {"type": "string"}},
                    "tolerance": {"type": "string"},
                    "verification": {
                        "type": "object", "required": ["mode"],
                        "properties": {"mode": {"enum": ["samples", "integration", "none"]},
                                       "max_acceleration_error": _NUM,
                                       "energy_work_balance": _NUM, "max_state_error": _NUM,
                                       "samples_verified": {"type": "integer"}}},
                    "rows": {"type": "array", "items": {"type": "array", "items": _NUM}}}}},
        "scenarios_not_exported": {"type": "object",
                                   "additionalProperties": {"type": "string"}},
        "table1": {"type": ["object", "null"],
                   "properties": {"n_samples": {"type": "integer"}, "seed": {"type": "integer"},
                                  "cells": {"type": "array"}, "values": {"type": "array"}}},
    },
}
