"""The compiled exact rolling reference: ``rolling.cpp`` (the RKMK-DOP853 segments of
:class:`crossval.engines.pinocchio_._Dop853Segments` in C++ on Pinocchio's C++ API), built on
first use and called through ctypes.

Build: ``g++`` (``$CROSSVAL_CXX`` if set) against the headers and ``libpinocchio_default`` the
``pin`` wheel installs (its ``cmeel.prefix``) and Eigen's headers (the ``cmeel-eigen`` wheel),
into ``$CROSSVAL_CACHE_DIR`` (default ``~/.cache/crossval/native``), folder ``rolling-<hash>``
with the hash of the source, the compile command, the Pinocchio version and ``<compiler>
--version``; an fcntl lock makes concurrent processes (xdist workers, a run's process pool)
build once, compiling to a temporary name and renaming; the process that compiles first prints
one line on stderr (:data:`COMPILING`). One compile: 48 s and 1.35 GB here.

``$CROSSVAL_NATIVE`` (the switch of :mod:`crossval.foundations.native`): ``0`` forces the
Python integrator; ``require`` makes an unavailable build an error
(:class:`~crossval.errors.EngineNotAvailable`, one line naming the compiler's first error line);
``auto`` (default): the compiled one when it builds, else Python, the reason recorded in the
run's ``settings["backend"]``.
"""

from __future__ import annotations

import ctypes
import os
import warnings
from pathlib import Path

import numpy as np

from crossval.engines.charts import CHART_MAX_ANGLE, CHART_MAX_SPAN
from crossval.errors import (
    CrossvalError,
    EngineNotAvailable,
    NativeUnavailable,
    SingularConfiguration,
)
from crossval.foundations import native as shared
from crossval.foundations.conventions import GIMBAL_LOCK_SIN
from crossval.foundations.native import mode  # noqa: F401 (the switch, read by the adapter)

SOURCE = Path(__file__).with_name("rolling.cpp")
LIBRARY_NAME = "rolling.so"  # the name shared.build gives it
#: Preprocessor definitions the pin wheel's own CMake config passes to its users; with
#: PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION the algorithms come from libpinocchio_default
#: (without it one compile takes 4.5 min and 2.7 GB).
DEFINES = ("-DPINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION", "-DBOOST_MPL_LIMIT_LIST_SIZE=30",
           "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30", "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS",
           "-DBOOST_FUSION_INVOKE_MAX_ARITY=12")
#: No -march/-ffast-math: the same IEEE operations as the Python integrator (no FMA contraction).
#: NDEBUG as in the wheel's release build (Pinocchio's asserts run checkData on every call).
FLAGS = ("-O2", "-DNDEBUG", "-shared", "-fPIC", "-std=c++17", "-Wno-deprecated-declarations")
#: rs_seg_advance's status codes.
(OK, DOP853_FAILED, CHART_SINGULAR, BAD_FIRST_STEP, PROJECTION_SINGULAR, CXX_ERROR,
 Y0_NOT_FINITE, GIMBAL_LOCK_MATRIX, GIMBAL_LOCK_RATES) = range(9)
#: rs_seg_run's columns per sample: paper q (9), qd (9), then these.
RECORD_COLUMNS = ("energy", "work", "resid", "normal", "height", "tangential_x", "tangential_y")
#: The KKT solve: 1 = crba + nonLinearEffects + Pinocchio's KKT solve (the work of the Python
#: path's forwardDynamics without the rest of computeAllTerms: half its cost; a agrees to
#: round-off); 0 = forwardDynamics(q, v, tau, J, gamma) itself (computeAllTerms).
KKT_CRBA, KKT_FORWARD_DYNAMICS = 1, 0
KKT_DEFAULT = KKT_CRBA
_ERR = 512
#: The line on stderr before the library is compiled (a cold cache: tens of seconds of silence
#: otherwise); nothing is printed when the cache has it.
COMPILING = "crossval: compiling the exact rolling reference (once per machine, about a minute)..."


def _pinocchio_prefix() -> Path:
    """The prefix holding include/pinocchio and lib/libpinocchio_default.so: the ancestor of the
    imported pinocchio package that has both (the pin wheel's cmeel.prefix)."""
    import pinocchio

    for parent in Path(pinocchio.__file__).resolve().parents:
        if (parent / "include" / "pinocchio").is_dir() and any(
                (parent / "lib").glob("libpinocchio_default.so*")):
            return parent
    raise EngineNotAvailable("native rolling reference: no include/pinocchio and "
                             "lib/libpinocchio_default.so above " + pinocchio.__file__)


def _eigen_dir(prefix: Path) -> Path:
    """Eigen's headers: the cmeel-eigen wheel's, else beside Pinocchio's, else the system's."""
    import importlib.metadata as md

    candidates = []
    try:
        candidates.append(Path(md.distribution("cmeel-eigen").locate_file(
            "cmeel.prefix/include/eigen3")))
    except md.PackageNotFoundError:
        pass
    candidates += [prefix / "include" / "eigen3", Path("/usr/include/eigen3")]
    for c in candidates:
        if (c / "Eigen" / "Core").is_file():
            return c
    raise EngineNotAvailable("native rolling reference: Eigen headers not found "
                             "(pip install cmeel-eigen)")


def _compiler() -> str:
    return os.environ.get("CROSSVAL_CXX", "g++")


def _command(cxx: str, prefix: Path, eigen: Path, pin_version: str) -> list[str]:
    """The compile command (``{src}``, ``{out}``: :func:`crossval.foundations.native.build`'s
    file names); the Pinocchio version is a definition, so that it is part of the cache key."""
    lib = prefix / "lib"
    return [cxx, *FLAGS, f"-I{prefix / 'include'}", f"-I{eigen}", *DEFINES,
            f"-DCROSSVAL_PINOCCHIO_VERSION={pin_version}", "{src}", "-o", "{out}", f"-L{lib}",
            "-lpinocchio_default", f"-Wl,-rpath,{lib}"]


def _build() -> tuple[Path, str]:
    """(path of the built library, compiler version line); builds it unless cached
    (:func:`crossval.foundations.native.build`: cache folder ``rolling-<hash>``, one build
    across processes)."""
    import pinocchio

    if not SOURCE.is_file():
        raise EngineNotAvailable(f"native rolling reference: {SOURCE} is missing (not installed "
                                 "as package data)")
    cxx = _compiler()
    try:
        version = shared.compiler_version(cxx)
        prefix = _pinocchio_prefix()
        cmd = _command(cxx, prefix, _eigen_dir(prefix), pinocchio.__version__)
        path = shared.build("rolling", SOURCE.read_text(), cmd, suffix=".cpp",
                            announce=COMPILING)
    except NativeUnavailable as exc:
        raise EngineNotAvailable(f"native rolling reference: {exc}") from None
    return path, version.strip().splitlines()[0]


_STATE: dict = {}  # "lib", "backend" or "error" (one build attempt per process)


def _declare(lib) -> None:
    """Argument types; arrays pass as addresses (``ndarray.ctypes.data``: the cheapest call)."""
    P, I, D, cp = ctypes.c_void_p, ctypes.c_int, ctypes.c_double, ctypes.c_char_p
    lib.rs_model_new.restype = P
    lib.rs_model_new.argtypes = [I, P, P, P, P, P, P, P, I, cp, I]
    lib.rs_model_free.argtypes = [P]
    lib.rs_crba.argtypes = [P, P, P, cp, I]
    lib.rs_forward_dynamics.argtypes = [P, P, P, P, P, I, P, I, P, P, cp, I]
    lib.rs_seg_new.restype = P
    lib.rs_seg_new.argtypes = [P, P, P, P, P]
    lib.rs_seg_free.argtypes = [P]
    lib.rs_seg_advance.argtypes = [P, P, P, P, D, D, P, P, P, P, cp, I]
    lib.rs_seg_run.argtypes = [P, P, P, P, P, I, P, P, P, P, P, P, cp, I]


def library():
    """The loaded ctypes library (built on first use), or EngineNotAvailable with the reason."""
    if "lib" not in _STATE and "error" not in _STATE:
        try:
            import pinocchio  # noqa: F401 - loads libpinocchio_default with its dependencies

            path, compiler = _build()
            lib = ctypes.CDLL(str(path))
            _declare(lib)
            _STATE["lib"] = lib
            _STATE["backend"] = (f"native (C++ {SOURCE.name}, {compiler}, build "
                                 f"{path.parent.name}; right-hand side by crba, nonLinearEffects "
                                 f"and Pinocchio's KKT solve, samples by forwardDynamics)")
        except EngineNotAvailable as exc:
            _STATE["error"] = str(exc)
        except (OSError, ImportError) as exc:
            _STATE["error"] = (f"native rolling reference: cannot load the library "
                               f"({type(exc).__name__}: {str(exc).splitlines()[0]})")
    if "error" in _STATE:
        raise EngineNotAvailable(_STATE["error"])
    return _STATE["lib"]


def backend() -> str:
    """settings["backend"] of a compiled run (builds the library if needed)."""
    library()
    return _STATE["backend"]


def reset() -> None:
    """Forget this process's build attempt (the next use builds or loads again)."""
    _STATE.clear()


def _arr(a, dtype=np.float64):
    return np.ascontiguousarray(a, dtype=dtype)


def _ptr(a):
    """The address of a contiguous array (kept alive by the caller)."""
    return a.ctypes.data


def model_arrays(model) -> dict:
    """The arrays rs_model_new builds a Pinocchio model from (a free-flyer root and revolute
    joints; EngineNotAvailable naming another joint type)."""
    codes = {"JointModelFreeFlyer": 0, "JointModelRX": 1, "JointModelRY": 2, "JointModelRZ": 3,
             "JointModelRevoluteUnaligned": 4}
    n = model.njoints
    out = {"parents": np.zeros(n, np.int32), "types": np.full(n, -1, np.int32),
           "axes": np.zeros((n, 3)), "placements": np.zeros((n, 12)),
           "inertias": np.zeros((n, 13))}
    for j in range(1, n):
        jm = model.joints[j]
        name = jm.shortname()
        if name not in codes:
            raise EngineNotAvailable(f"native rolling reference: joint {model.names[j]} is a "
                                     f"{name} (supported: {', '.join(codes)})")
        out["types"][j] = codes[name]
        if name == "JointModelRevoluteUnaligned":
            out["axes"][j] = jm.extract().axis
        out["parents"][j] = model.parents[j]
        M = model.jointPlacements[j]
        out["placements"][j] = np.concatenate([M.rotation.ravel(), M.translation])
        Y = model.inertias[j]
        out["inertias"][j] = np.concatenate([[Y.mass], Y.lever, Y.inertia.ravel()])
    g = model.gravity
    out["gravity"] = np.concatenate([g.linear, g.angular])
    out["armature"] = np.asarray(model.armature, dtype=float)
    return out


class NativeModel:
    """A copy of a pinocchio.Model (its dynamics) in the compiled library."""

    def __init__(self, model):
        lib = library()
        a = {k: _arr(v, np.int32 if k in ("parents", "types") else np.float64)
             for k, v in model_arrays(model).items()}
        err = ctypes.create_string_buffer(_ERR)
        self._lib, self._keep = lib, a
        self.nq, self.nv = model.nq, model.nv
        self._h = lib.rs_model_new(model.njoints, _ptr(a["parents"]),
                                   _ptr(a["types"]), _ptr(a["axes"]),
                                   _ptr(a["placements"]), _ptr(a["inertias"]),
                                   _ptr(a["gravity"]), _ptr(a["armature"]), model.nv, err, _ERR)
        if not self._h:
            raise EngineNotAvailable("native rolling reference: model not built: "
                                     + err.value.decode(errors="replace"))

    def __del__(self):
        if getattr(self, "_h", None):
            self._lib.rs_model_free(self._h)
            self._h = None

    def crba(self, q) -> np.ndarray:
        """M (nv, nv), full, by the library's pinocchio::crba."""
        q, M = _arr(q), np.zeros((self.nv, self.nv))
        err = ctypes.create_string_buffer(_ERR)
        if self._lib.rs_crba(self._h, _ptr(q), _ptr(M), err, _ERR):
            raise RuntimeError(err.value.decode(errors="replace"))
        return M

    def forward_dynamics(self, q, v, tau, J, gamma, kkt: int = KKT_FORWARD_DYNAMICS):
        """(a (nv,), lambda (rows,)): the library's KKT solve (``kkt``: KKT_FORWARD_DYNAMICS as
        pinocchio.forwardDynamics(model, data, q, v, tau, J, gamma, 0), or KKT_CRBA)."""
        q, v, tau, J, gamma = _arr(q), _arr(v), _arr(tau), _arr(J), _arr(gamma)
        a, lam = np.zeros(self.nv), np.zeros(J.shape[0])
        err = ctypes.create_string_buffer(_ERR)
        if self._lib.rs_forward_dynamics(self._h, _ptr(q), _ptr(v), _ptr(tau), _ptr(J),
                                         J.shape[0], _ptr(gamma), kkt, _ptr(a), _ptr(lam), err,
                                         _ERR):
            raise RuntimeError(err.value.decode(errors="replace"))
        return a, lam


def _tableau():
    """scipy's own DOP853 tableau and step-control constants (rk.py, dop853_coefficients.py)."""
    from scipy.integrate import DOP853
    from scipy.integrate._ivp import rk

    ns = DOP853.n_stages
    tab = np.concatenate([np.asarray(DOP853.A, float)[:ns, :ns].ravel(), DOP853.B, DOP853.C,
                          DOP853.E3, DOP853.E5])
    return ns, DOP853.error_estimator_order, tab, (rk.SAFETY, rk.MIN_FACTOR, rk.MAX_FACTOR)


def _checked_rtol(rtol: float) -> float:
    """scipy's validate_tol: rtol below 100 eps is raised to it, with scipy's warning."""
    eps = np.finfo(float).eps
    if rtol < 100 * eps:
        warnings.warn("At least one element of `rtol` is too small. "
                      f"Setting `rtol = np.maximum(rtol, {100 * eps})`.", stacklevel=3)
        rtol = max(rtol, 100 * eps)
    return rtol


class NativeSegments:
    """:class:`~crossval.engines.pinocchio_._Dop853Segments` compiled: the same constructor
    arguments (``tau_fn`` must be None: a constant torque ``tau_const`` (4,), read at each
    :meth:`advance`; ``proj`` is ignored, the projection being the compiled
    PinocchioEngine._project or, with ``locked``, _project_locked), ``advance(q, v, W, t,
    t_next)`` and the counters nfev, steps, charts and h_next."""

    def __init__(self, eng, tau_fn, tau_const, locked, rtol, atol, project, proj=None,
                 kkt: int | None = None):
        if tau_fn is not None:
            raise ValueError("NativeSegments: a constant torque only (tau_fn must be None)")
        self.eng, self.locked, self.project = eng, bool(locked), bool(project)
        self.tau_const = tau_const
        self.nfev = self.steps = self.charts = 0
        self.h_next = None
        self.backend = backend()
        self._model = NativeModel(eng.fmodel)
        lib = self._model._lib
        nv = eng.fmodel.nv
        atol_y = np.full(2 * nv + 1, float(atol))
        atol_y[:nv] = max(atol, rtol)  # as _Dop853Segments: with the rtol asked for
        rtol = _checked_rtol(float(rtol))
        ns, order, tab, (safety, min_f, max_f) = _tableau()
        p = eng.params
        cfg = _arr([rtol, -eng.CONTACT_OFFSET * p.R, p.R, p.b_motor, p.b_roll,
                    CHART_MAX_SPAN, CHART_MAX_ANGLE, safety, min_f, max_f,
                    GIMBAL_LOCK_SIN])
        kkt = KKT_DEFAULT if kkt is None else kkt
        icfg = _arr([int(self.locked), int(self.project), kkt, order, ns, *eng._pend_idx_v,
                     *eng._pend_idx_q], np.int32)
        self._keep = (cfg, icfg, _arr(tab), _arr(atol_y))
        self._lib = lib
        self._h = lib.rs_seg_new(self._model._h, _ptr(cfg), _ptr(icfg),
                                 _ptr(self._keep[2]), _ptr(self._keep[3]))
        nq = eng.fmodel.nq
        self._buf = b = {"q": np.zeros(nq), "v": np.zeros(nv), "W": np.zeros(1),
                         "tau": np.zeros(4), "counters": np.zeros(3, np.int64),
                         "h": np.zeros(1), "fail_t": np.zeros(1)}
        self._addr = (b["q"].ctypes.data, b["v"].ctypes.data, b["W"].ctypes.data)
        self._addr2 = tuple(b[k].ctypes.data for k in ("tau", "counters", "h", "fail_t"))
        self._err = ctypes.create_string_buffer(_ERR)

    def __del__(self):
        if getattr(self, "_h", None):
            self._lib.rs_seg_free(self._h)
            self._h = None

    def advance(self, q, v, W, t, t_next):
        """(q, v, W) at t_next from (q, v, W) at t (as _Dop853Segments.advance)."""
        b = self._buf
        b["q"][:] = q
        b["v"][:] = v
        b["tau"][:] = self.tau_const  # (4,): a constant torque's shape
        b["W"][0] = W
        c = b["counters"]
        c[0], c[1], c[2] = 0, self.steps, self.charts
        b["h"][0] = np.nan if self.h_next is None else self.h_next
        status = self._lib.rs_seg_advance(self._h, *self._addr, float(t), float(t_next),
                                          *self._addr2, self._err, _ERR)
        self.nfev += int(c[0])
        self.steps, self.charts = int(c[1]), int(c[2])
        self.h_next = None if np.isnan(b["h"][0]) else float(b["h"][0])
        if status != OK:
            _raise(status, float(b["fail_t"][0]), self._err.value.decode(errors="replace"))
        return b["q"].copy(), b["v"].copy(), float(b["W"][0])


    def run(self, q, v, W, ts, out: dict) -> None:
        """PinocchioEngine._simulate_dop853's loop in one call: each sample of ``out`` (its
        :meth:`~crossval.engines.pinocchio_.PinocchioEngine._outputs` arrays) recorded as
        ``_record`` records it (one more evaluation each), then advanced to the next time."""
        ts = _arr(ts)
        N = len(ts)
        b = self._buf
        b["q"][:], b["v"][:], b["W"][0] = q, v, W
        b["tau"][:] = self.tau_const
        c = b["counters"]
        c[0], c[1], c[2] = 0, self.steps, self.charts
        b["h"][0] = np.nan if self.h_next is None else self.h_next
        rec = np.zeros((N, 18 + len(RECORD_COLUMNS)))
        done = np.zeros(1, np.int32)
        status = self._lib.rs_seg_run(self._h, *self._addr, ts.ctypes.data, N, *self._addr2,
                                      rec.ctypes.data, done.ctypes.data, self._err, _ERR)
        self.nfev += int(c[0])
        self.steps, self.charts = int(c[1]), int(c[2])
        self.h_next = None if np.isnan(b["h"][0]) else float(b["h"][0])
        n = int(done[0])
        out["q"][:n], out["qd"][:n] = rec[:n, :9], rec[:n, 9:18]
        for j, name in enumerate(RECORD_COLUMNS[:5]):
            out[name][:n] = rec[:n, 18 + j]
        out["tangential"][:n] = rec[:n, 23:25]
        if status in (GIMBAL_LOCK_MATRIX, GIMBAL_LOCK_RATES):
            t, theta = float(b["fail_t"][0]), float(rec[n, 0])
            angle = f"{theta:.3e}" if status == GIMBAL_LOCK_MATRIX else f"{theta:.6g}"
            raise SingularConfiguration(
                f"pinocchio t = {t:.6g} s: theta = {angle} rad is at gimbal lock of the z-x-z "
                f"Euler angles (|sin theta| < {GIMBAL_LOCK_SIN:g})")
        if status != OK:
            _raise(status, float(b["fail_t"][0]), self._err.value.decode(errors="replace"))


def _raise(status: int, t: float, msg: str):
    """The exception the Python integrator raises in the same case."""
    if status == DOP853_FAILED:
        raise CrossvalError(f"pinocchio simulate: DOP853 failed at t = {t:.6g} s (failed)")
    if status == CHART_SINGULAR:
        raise CrossvalError(f"pinocchio simulate: the chart is singular at t = {t:.6g} s")
    if status == BAD_FIRST_STEP:
        raise ValueError("`first_step` must be positive.")
    if status == Y0_NOT_FINITE:
        raise ValueError("All components of the initial state `y0` must be finite.")
    if status == PROJECTION_SINGULAR:
        raise np.linalg.LinAlgError("Singular matrix")
    raise RuntimeError(f"native rolling reference failed at t = {t:.6g} s: {msg}")


__all__ = ["NativeModel", "NativeSegments", "backend", "library", "mode", "reset"]

