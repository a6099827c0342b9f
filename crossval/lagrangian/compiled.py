"""The generated ``kkt`` function of the hand-derived Lagrangian, compiled to C (the ODE's hot
path: about 0.2 ms per call in Python, a few microseconds compiled).

The generated module (``_generated/lagrangian_<variant>.py``, sympy's common subexpressions
printed as straight-line Python) is translated statement by statement from its syntax tree:
the argument unpacking, ``name = expression`` with + - * / ** and unary minus, the calls
``sin``, ``cos`` and ``sqrt``, the module's constants (printed with ``repr``, which round
trips exactly), and the returned (K, b0) lists. Anything else is refused (NativeUnavailable),
so the Python function is used. Every number is a double in C as in Python (integer literals
are written as doubles: Python's 1/3 is true division), ``**`` is C's ``pow`` (which CPython's
float power calls), ``sin``/``cos``/``sqrt`` are the same libm functions, and the build uses
``-O2 -ffp-contract=off`` (no fused multiply-add, no reassociation), so the compiled function
returns the Python function's values bit for bit (tests/test_lagrangian_compiled.py).
"""

from __future__ import annotations

import ast
import ctypes
import inspect

import numpy as np

from crossval.errors import NativeUnavailable
from crossval.foundations import native

COMMAND = ["gcc", "-O2", "-ffp-contract=off", "-fno-fast-math", "-shared", "-fPIC", "-std=c99",
           "{src}", "-o", "{out}", "-lm"]
_FUNCS = {"sin": "sin", "cos": "cos", "sqrt": "sqrt"}
_OPS = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/"}


class _Translator:
    """C expressions of the restricted Python of a generated function."""

    def __init__(self, constants: dict[str, float]):
        self.constants = constants
        self.names: set[str] = set()
        self.lists: dict[str, ast.AST] = {}

    def expr(self, node) -> str:
        if isinstance(node, ast.BinOp) and type(node.op) in _OPS:
            return f"({self.expr(node.left)} {_OPS[type(node.op)]} {self.expr(node.right)})"
        if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Pow):
            return f"pow({self.expr(node.left)}, {self.expr(node.right)})"
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
            return f"(-{self.expr(node.operand)})"
        if isinstance(node, ast.Constant) and type(node.value) in (int, float):
            return repr(float(node.value))
        if isinstance(node, ast.Name) and node.id in self.names:
            return node.id
        if isinstance(node, ast.Name) and node.id in self.constants:
            return repr(self.constants[node.id])
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) \
                and node.func.id in _FUNCS and len(node.args) == 1 and not node.keywords:
            return f"{_FUNCS[node.func.id]}({self.expr(node.args[0])})"
        raise NativeUnavailable(f"lagrangian compiled: cannot translate {ast.dump(node)[:80]}")


def _c_source(fn) -> tuple[str, int]:
    """(C source, count of outputs) of ``fn(q, qd, P) -> (K, b0)`` as
    ``void <name>(q, qd, P, out)`` with out = K then b0 (see the module docstring)."""
    tree = ast.parse(inspect.getsource(fn)).body[0]
    constants = {k: v for k, v in fn.__globals__.items() if isinstance(v, float) and k.isupper()}
    tr = _Translator(constants)
    args = [a.arg for a in tree.args.args]
    if args != ["q", "qd", "P"]:
        raise NativeUnavailable(f"lagrangian compiled: {fn.__name__} takes {args}")
    body = [s for s in tree.body if not (isinstance(s, ast.Expr) and isinstance(s.value, ast.Constant))]
    lines = [f"void {fn.__name__}(const double *q, const double *qd, const double *P, double *out) {{"]
    for stmt in body[:-1]:
        lines += _statement(stmt, tr)
    ret = body[-1]
    if not (isinstance(ret, ast.Return) and isinstance(ret.value, ast.Tuple)):
        raise NativeUnavailable(f"lagrangian compiled: {fn.__name__} does not end in a return")
    k = 0
    for part in ret.value.elts:
        if isinstance(part, ast.Name) and part.id in tr.lists:
            part = tr.lists[part.id]
        if not isinstance(part, (ast.List, ast.Tuple)):
            raise NativeUnavailable(f"lagrangian compiled: {fn.__name__} returns a non-list")
        for item in part.elts:
            lines.append(f"  out[{k}] = {tr.expr(item)};")
            k += 1
    lines.append("}")
    return "#include <math.h>\n" + "\n".join(lines) + "\n", k


def _statement(stmt, tr: _Translator) -> list[str]:
    if not (isinstance(stmt, ast.Assign) and len(stmt.targets) == 1):
        raise NativeUnavailable(f"lagrangian compiled: cannot translate {ast.dump(stmt)[:80]}")
    target = stmt.targets[0]
    if isinstance(target, ast.Tuple) and isinstance(stmt.value, ast.Name) \
            and stmt.value.id in ("q", "qd", "P"):  # phi, theta, ... = q
        out = []
        for i, t in enumerate(target.elts):
            tr.names.add(t.id)
            out.append(f"  const double {t.id} = {stmt.value.id}[{i}];")
        return out
    if isinstance(target, ast.Name) and isinstance(stmt.value, (ast.List, ast.Tuple)):
        tr.lists[target.id] = stmt.value  # a returned list: written out at the return
        return []
    if isinstance(target, ast.Name):
        value = tr.expr(stmt.value)
        tr.names.add(target.id)
        return [f"  const double {target.id} = {value};"]
    raise NativeUnavailable(f"lagrangian compiled: cannot translate {ast.dump(stmt)[:80]}")


class CompiledKKT:
    """``kkt(q, qd, P)`` of a generated module, compiled: call(q, qd, P) -> (K (11, 11),
    b0 (11,)) as numpy arrays (fresh per call; q, qd float arrays of 9, P a tuple). The
    arguments pass through buffers kept for the object's life, whose addresses are taken once
    (``ndarray.ctypes`` costs microseconds per use)."""

    def __init__(self, gen):
        source, n = _c_source(gen.kkt)
        if n != 132:
            raise NativeUnavailable(f"lagrangian compiled: kkt returns {n} numbers, not 121 + 11")
        lib = native.load(f"lagrangian_{gen.VARIANT}_kkt", source, COMMAND)
        self._fn = lib.kkt
        self._fn.restype = None
        self._fn.argtypes = [ctypes.c_void_p] * 4
        self._in, self._P, self._out = np.zeros(18), np.zeros(8), np.zeros(132)
        base = self._in.ctypes.data
        self._ptrs = (base, base + 9 * self._in.itemsize, self._P.ctypes.data,
                      self._out.ctypes.data)
        self.P = None

    def __call__(self, q: np.ndarray, qd: np.ndarray, P) -> tuple[np.ndarray, np.ndarray]:
        if P is not self.P:
            self._P[:] = P
            self.P = P
        self._in[:9], self._in[9:] = q, qd
        self._fn(*self._ptrs)
        out = self._out.copy()
        return out[:121].reshape(11, 11), out[121:]


_CACHE: dict[str, CompiledKKT | str] = {}


def cached(cache: dict, key, make):
    """``make()`` built once per ``key`` into ``cache``, or None where it cannot be built
    (:class:`~crossval.errors.NativeUnavailable`) or with CROSSVAL_NATIVE=0; the reason,
    "python (<why>)", is kept in ``cache[key]`` for the backend's description.
    CROSSVAL_NATIVE=require raises instead."""
    if key not in cache:
        m = native.mode()
        if m == "0":
            cache[key] = f"python ({native.SWITCH_ENV}=0)"
        else:
            try:
                cache[key] = make()
            except NativeUnavailable as exc:
                if m == "require":
                    raise
                cache[key] = f"python ({exc})"
    got = cache[key]
    return None if isinstance(got, str) else got


def compiled_kkt(gen) -> CompiledKKT | None:
    """The compiled kkt of a generated module, or None (the Python function is used) where it
    cannot be built, or with CROSSVAL_NATIVE=0; CROSSVAL_NATIVE=require raises instead. The
    reason is kept in :func:`backend`."""
    return cached(_CACHE, gen.VARIANT, lambda: CompiledKKT(gen))


def backend(gen) -> str:
    """How kkt is evaluated: "compiled (gcc ...)" or "python (<why>)"."""
    got = compiled_kkt(gen)
    return f"compiled C ({' '.join(COMMAND[:3])})" if got is not None else _CACHE[gen.VARIANT]

