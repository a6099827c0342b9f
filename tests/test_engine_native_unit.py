"""Unit tests of crossval/engines/native (the compiled exact rolling reference, called through
ctypes), each part against an expectation of its own: the build's inputs (the pin wheel's
prefix, Eigen's headers, the compile line) against files laid out by hand; the model copy
against the numbers a model was built from and Pinocchio's Python results; scipy's DOP853
constants against scipy and the Runge-Kutta order conditions; the segments and the sample loop
against the Python integrator (_Dop853Segments, PinocchioEngine._run_segments) and the reference
Lagrangian's energy; the errors against the messages of the Python integrator, scipy and numpy.

The compiled calls run first in a forked child (:func:`_crash_free`): a wrong pointer handed to
the library (None, or a 64-bit address cut to an int) ends that child, and the test fails
instead of the whole test process. Every build here uses a fake compiler that copies the real
library (no compile: seconds).
"""

from __future__ import annotations

import contextlib
import ctypes
import dataclasses
import importlib.metadata
import os
import shutil
import sys
import warnings

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")

from crossval import lagrangian  # noqa: E402
from crossval.engines import native  # noqa: E402
from crossval.engines import pinocchio_ as pm  # noqa: E402
from crossval.errors import (  # noqa: E402
    CrossvalError,
    EngineNotAvailable,
    SingularConfiguration,
)
from crossval.foundations.params import PAPER, PROTOTYPE  # noqa: E402

pytestmark = pytest.mark.xdist_group("pinocchio_native")

#: The prototype robot (R = 0.165, not 1) with two different damping coefficients, so that the
#: segments' configuration (k = -CONTACT_OFFSET R, R, b_motor, b_roll) has distinct numbers.
DAMPED = dataclasses.replace(PROTOTYPE, b_roll=0.4, b_motor=0.07)
#: A paper state off the scenarios' symmetric ones: every coordinate and rate nonzero.
Q0 = np.array([0.1, 1.2, 0.3, -0.4, 0.2, 0.3, -0.2, 0.5, 0.1])
QD0 = np.array([0.0, 0.0, -1.1, 0.9, 0.4, 0.6, -0.3, 0.2, -0.5])
TAU = np.array([0.05, -0.03, 0.02, 0.04])


# -- helpers ------------------------------------------------------------------------------------
def _crash_free(fn):
    """fn() in a forked child, then fn() here, returning its value: a crash of the compiled code
    fails this test (naming the signal) instead of ending the test process. A Python exception
    in the child is left for the second call to raise here."""
    pid = os.fork()
    if pid == 0:  # pragma: no cover - the child
        try:
            fn()
            code = 0
        except BaseException:  # noqa: BLE001 - raised again by the call below
            code = 1
        os._exit(code)
    _, status = os.waitpid(pid, 0)
    assert not os.WIFSIGNALED(status), f"the compiled call crashed (signal {os.WTERMSIG(status)})"
    return fn()


#: The library this process had loaded before these tests (tests/conftest.py loads it; so does
#: mutmut's parent process), or None (an xdist worker loads it on first use).
_LOADED_BEFORE = native._STATE.get("lib")


def _fake_compiler(folder, body: str, version: str = "fakecxx 1.0\nsecond line",
                   name: str = "fakecxx"):
    """An executable answering --version with ``version`` and running ``body`` otherwise."""
    path = folder / name
    path.write_text("#!/bin/sh\n"
                    f'if [ "$1" = "--version" ]; then printf "{version}\\n"; exit 0; fi\n' + body)
    path.chmod(0o755)
    return path


def _copying_compiler(folder, real_library: str, name: str = "fakecxx"):
    """A fake compiler that writes its arguments to args.txt, counts its calls in count.txt and
    copies the real library to its -o file."""
    return _fake_compiler(folder, f'printf "%s\\n" "$@" > {folder}/args.txt\n'
                                  f'echo x >> {folder}/count.txt\n'
                                  'out=""\nprev=""\nfor a in "$@"; do\n'
                                  '  if [ "$prev" = "-o" ]; then out="$a"; fi\n'
                                  '  prev="$a"\ndone\n'
                                  f'cp "{real_library}" "$out"\n', name=name)


@pytest.fixture(scope="module")
def real_library() -> str:
    """The path of the library the real compiler built (tests/conftest.py builds it)."""
    if shutil.which(native._compiler()) is None:
        pytest.skip(f"no C++ compiler {native._compiler()!r}")
    return (_LOADED_BEFORE or native.library())._name


@contextlib.contextmanager
def _build_state(folder, cxx_on_path):
    """This process's build state forgotten, and restored after; an empty cache in ``folder``;
    ``g++`` on PATH the fake ``cxx_on_path`` (a real compile takes a minute and 1.4 GB: none
    happens here, whatever the compiler variable says)."""
    saved = dict(native._STATE)
    bin_dir = folder / "bin"
    bin_dir.mkdir()
    shutil.copy(cxx_on_path, bin_dir / "g++")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("CROSSVAL_CACHE_DIR", str(folder / "cache"))
        mp.setenv("PATH", f"{bin_dir}{os.pathsep}{os.environ.get('PATH', '')}")
        mp.delenv("CROSSVAL_CXX", raising=False)
        native.reset()
        try:
            yield mp
        finally:
            native.reset()
            native._STATE.update(saved)


@pytest.fixture
def lib(real_library, tmp_path):
    """The library loaded afresh (its ctypes declarations made in this process), a copy of the
    real one (``g++`` on PATH is a fake that copies it). Loaded for each test (a copy and a
    dlopen: milliseconds): mutmut credits a module-scoped fixture's work to the first test that
    requests it only, so the declarations' mutants would meet that one test."""
    folder = tmp_path / "native_lib"
    folder.mkdir()
    with _build_state(folder, _copying_compiler(folder, real_library)):
        yield native.library()


@pytest.fixture
def fresh_build(tmp_path):
    """(folder, monkeypatch): an empty cache, no build attempt in this process (restored
    after), ``g++`` on PATH a fake that fails; a test sets its own compiler with monkeypatch."""
    failing = _fake_compiler(tmp_path, 'echo "g++: error: not the real compiler" >&2\nexit 1\n',
                             name="failing")
    with _build_state(tmp_path, failing) as mp:
        yield tmp_path, mp


def _calls(tmp_path) -> int:
    count = tmp_path / "count.txt"
    return count.read_text().count("x") if count.exists() else 0


_ENGINES: dict = {}


def _engine(params):
    if params not in _ENGINES:
        _ENGINES[params] = pm.PinocchioEngine(params)
    return _ENGINES[params]


def _rotation(axis, angle):
    return pin.AngleAxis(angle, np.asarray(axis, float) / np.linalg.norm(axis)).toRotationMatrix()


#: The hand model: (joint model, parent, placement rotation (axis, angle), translation, mass,
#: lever, rotational inertia about the centre of mass).
UNALIGNED = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
HAND = [
    (pin.JointModelFreeFlyer(), 0, ([1, 2, 3], 0.7), [0.1, 0.2, 0.3], 2.5, [0.1, -0.2, 0.3],
     [[1.0, 0.1, 0.0], [0.1, 2.0, 0.2], [0.0, 0.2, 3.0]]),
    (pin.JointModelRX(), 1, ([0, 1, 1], -0.4), [0.0, 0.5, -0.1], 0.6, [0.0, 0.1, 0.0],
     [[0.02, 0.0, 0.0], [0.0, 0.03, 0.0], [0.0, 0.0, 0.04]]),
    (pin.JointModelRY(), 2, ([1, 0, 0], 0.9), [0.2, 0.0, 0.1], 0.4, [0.05, 0.0, -0.02],
     [[0.01, 0.0, 0.002], [0.0, 0.015, 0.0], [0.002, 0.0, 0.02]]),
    (pin.JointModelRZ(), 1, ([0, 0, 1], 1.1), [-0.3, 0.1, 0.0], 0.3, [0.0, 0.0, 0.2],
     [[0.005, 0.0, 0.0], [0.0, 0.006, 0.0], [0.0, 0.0, 0.007]]),
    (pin.JointModelRevoluteUnaligned(UNALIGNED), 4, ([1, 1, 0], 0.3), [0.0, -0.2, 0.4], 0.2,
     [0.1, 0.0, 0.0], [[0.003, 0.0, 0.0], [0.0, 0.004, 0.001], [0.0, 0.001, 0.005]]),
]
HAND_GRAVITY = ([0.4, -0.7, -9.6], [0.05, -0.02, 0.03])  # linear, angular


def _hand_model():
    model = pin.Model()
    for jm, parent, (axis, angle), p, mass, lever, inertia in HAND:
        j = model.addJoint(parent, jm, pin.SE3(_rotation(axis, angle), np.array(p, float)),
                           f"joint{parent}")
        model.inertias[j] = pin.Inertia(mass, np.array(lever, float), np.array(inertia, float))
    model.gravity = pin.Motion(np.array(HAND_GRAVITY[0]), np.array(HAND_GRAVITY[1]))
    model.armature = np.linspace(0.0, 0.09, model.nv)
    return model


def _hand_q(model, rng):
    q = np.zeros(model.nq)
    q[:3] = rng.normal(size=3)
    quat = rng.normal(size=4)
    q[3:7] = quat / np.linalg.norm(quat)
    q[7:] = rng.uniform(-2.0, 2.0, model.nq - 7)
    return q


# -- the build's inputs -------------------------------------------------------------------------
def test_the_compiler_is_crossval_cxx_else_gpp(monkeypatch):
    monkeypatch.delenv("CROSSVAL_CXX", raising=False)
    assert native._compiler() == "g++"
    monkeypatch.setenv("CROSSVAL_CXX", "/opt/bin/clang++-17")
    assert native._compiler() == "/opt/bin/clang++-17"


def test_the_compile_command_is_the_wheels_line():
    cmd = native._command("c++", native.Path("/opt/p"), native.Path("/opt/e"), "9.8.7")
    assert cmd == [
        "c++", "-O2", "-DNDEBUG", "-shared", "-fPIC", "-std=c++17",
        "-Wno-deprecated-declarations", "-I/opt/p/include", "-I/opt/e",
        "-DPINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION", "-DBOOST_MPL_LIMIT_LIST_SIZE=30",
        "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30", "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS",
        "-DBOOST_FUSION_INVOKE_MAX_ARITY=12", "-DCROSSVAL_PINOCCHIO_VERSION=9.8.7", "{src}",
        "-o", "{out}", "-L/opt/p/lib", "-lpinocchio_default", "-Wl,-rpath,/opt/p/lib"]


def _tree(root, include=True, lib_name="libpinocchio_default.so"):
    if include:
        (root / "include" / "pinocchio").mkdir(parents=True)
    if lib_name:
        (root / "lib").mkdir(parents=True, exist_ok=True)
        (root / "lib" / lib_name).write_text("")
    return root


def test_the_pinocchio_prefix_is_the_nearest_ancestor_with_headers_and_library(tmp_path,
                                                                              monkeypatch):
    real = native._pinocchio_prefix()
    assert real.name == "cmeel.prefix"  # where the pin wheel installs its C++ side
    assert (real / "include" / "pinocchio" / "algorithm" / "crba.hpp").is_file()
    assert list((real / "lib").glob("libpinocchio_default.so*"))
    outer = _tree(tmp_path / "outer")
    inner = _tree(outer / "x" / "inner", lib_name="libpinocchio_default.so.4.1.0")
    site = inner / "lib" / "python3.11" / "site-packages"
    (site / "pinocchio").mkdir(parents=True)
    monkeypatch.setattr(pin, "__file__", str(site / "pinocchio" / "__init__.py"))
    assert native._pinocchio_prefix() == inner
    (tmp_path / "link").symlink_to(site)  # reached through a link: its target's ancestors count
    monkeypatch.setattr(pin, "__file__", str(tmp_path / "link" / "pinocchio" / "__init__.py"))
    assert native._pinocchio_prefix() == inner
    monkeypatch.setattr(pin, "__file__", str(site / "pinocchio" / "__init__.py"))
    (inner / "lib" / "libpinocchio_default.so.4.1.0").unlink()  # headers only: not it
    assert native._pinocchio_prefix() == outer
    (outer / "include" / "pinocchio").rmdir()  # the library only: not it either
    with pytest.raises(EngineNotAvailable) as info:
        native._pinocchio_prefix()
    assert str(info.value) == ("native rolling reference: no include/pinocchio and "
                               f"lib/libpinocchio_default.so above {site / 'pinocchio'}"
                               "/__init__.py")


def test_eigen_comes_from_cmeel_eigen_else_beside_pinocchio(tmp_path, monkeypatch):
    beside = tmp_path / "p" / "include" / "eigen3"
    (beside / "Eigen").mkdir(parents=True)
    (beside / "Eigen" / "Core").write_text("")
    got = native._eigen_dir(tmp_path / "p")  # cmeel-eigen installed: its headers first
    assert got.parts[-3:] == ("cmeel.prefix", "include", "eigen3") and got != beside
    assert (got / "Eigen" / "Core").is_file()

    def not_installed(name):
        raise importlib.metadata.PackageNotFoundError(name)

    monkeypatch.setattr(importlib.metadata, "distribution", not_installed)
    assert native._eigen_dir(tmp_path / "p") == beside
    (beside / "Eigen" / "Core").unlink()
    (beside / "Eigen" / "Core").mkdir()  # a folder called Core is not the header
    if (native.Path("/usr/include/eigen3") / "Eigen" / "Core").is_file():
        assert native._eigen_dir(tmp_path / "p") == native.Path("/usr/include/eigen3")
        return
    with pytest.raises(EngineNotAvailable) as info:
        native._eigen_dir(tmp_path / "p")
    assert str(info.value) == ("native rolling reference: Eigen headers not found "
                               "(pip install cmeel-eigen)")


def test_a_missing_source_is_engine_not_available(fresh_build):
    tmp_path, monkeypatch = fresh_build
    monkeypatch.setattr(native, "SOURCE", tmp_path / "rolling.cpp")
    with pytest.raises(EngineNotAvailable) as info:
        native._build()
    assert str(info.value) == (f"native rolling reference: {tmp_path / 'rolling.cpp'} is missing "
                               "(not installed as package data)")


def test_build_compiles_the_source_with_the_command_once(real_library, fresh_build, capsys):
    tmp, monkeypatch = fresh_build
    cxx = _copying_compiler(tmp, real_library)
    monkeypatch.setenv("CROSSVAL_CXX", str(cxx))
    capsys.readouterr()
    path, version = native._build()
    assert version == "fakecxx 1.0"  # the first line of --version
    assert capsys.readouterr().err == native.COMPILING + "\n"
    assert path.name == "rolling.so" and path.parent.parent == tmp / "cache"
    assert path.parent.name.startswith("rolling-") and len(path.parent.name) == len("rolling-") + 16
    assert (path.parent / "rolling.cpp").read_text() == native.SOURCE.read_text()
    prefix = native._pinocchio_prefix()
    args = (tmp / "args.txt").read_text().splitlines()
    out = args[args.index("-o") + 1]
    assert out.endswith(".tmp") and native.Path(out).parent == path.parent
    expected = [a.format(src=str(path.parent / "rolling.cpp"), out=out)
                for a in native._command(str(cxx), prefix, native._eigen_dir(prefix),
                                         pin.__version__)[1:]]
    assert args == expected
    assert f"-DCROSSVAL_PINOCCHIO_VERSION={pin.__version__}" in args
    assert native._build() == (path, "fakecxx 1.0")  # cached: no second compile, no line
    assert _calls(tmp) == 1 and capsys.readouterr().err == ""


def test_a_failing_compiler_is_engine_not_available_in_one_line(fresh_build):
    tmp, monkeypatch = fresh_build
    cxx = _fake_compiler(tmp, 'echo "rolling.cpp: In function f:" >&2\n'
                              'echo "rolling.cpp:3:1: error: boom" >&2\nexit 1\n')
    monkeypatch.setenv("CROSSVAL_CXX", str(cxx))
    with pytest.raises(EngineNotAvailable) as info:
        native._build()
    assert str(info.value) == (f"native rolling reference: rolling: {cxx} failed: "
                               "rolling.cpp:3:1: error: boom")
    assert info.value.__cause__ is None and info.value.__suppress_context__
    monkeypatch.setenv("CROSSVAL_CXX", str(tmp / "no-such-compiler"))
    with pytest.raises(EngineNotAvailable) as info:
        native._build()
    assert str(info.value).startswith(
        f"native rolling reference: compiler {str(tmp / 'no-such-compiler')!r} cannot run (")


# -- loading ------------------------------------------------------------------------------------
def test_the_library_loads_once_and_names_its_build(real_library, fresh_build):
    tmp, monkeypatch = fresh_build
    monkeypatch.setenv("CROSSVAL_CXX", str(_copying_compiler(tmp, real_library)))
    first = native.library()
    assert isinstance(first, ctypes.CDLL) and native.library() is first
    folder = next((tmp / "cache").glob("rolling-*"))
    assert native.backend() == (
        f"native (C++ rolling.cpp, fakecxx 1.0, build {folder.name}; right-hand side by crba, "
        "nonLinearEffects and Pinocchio's KKT solve, samples by forwardDynamics)")
    assert first._name == str(folder / "rolling.so")
    native.reset()
    assert native.backend().startswith("native (C++ rolling.cpp, fakecxx 1.0")  # loads again
    assert native.library() is not first and _calls(tmp) == 1  # from the cache


def test_a_library_that_does_not_load_is_one_line_and_remembered(fresh_build):
    tmp, monkeypatch = fresh_build
    cxx = _fake_compiler(tmp, f'echo x >> {tmp}/count.txt\n'
                              'out=""\nprev=""\nfor a in "$@"; do\n'
                              '  if [ "$prev" = "-o" ]; then out="$a"; fi\n  prev="$a"\ndone\n'
                              'echo "not a library" > "$out"\n')
    monkeypatch.setenv("CROSSVAL_CXX", str(cxx))
    with pytest.raises(EngineNotAvailable) as info:
        native.library()
    msg = str(info.value)
    folder = next((tmp / "cache").glob("rolling-*"))
    assert msg.startswith("native rolling reference: cannot load the library (OSError: "
                          f"{folder / 'rolling.so'}: ")
    assert msg.endswith(")") and "\n" not in msg
    for call in (native.library, native.backend):  # the one attempt is remembered
        with pytest.raises(EngineNotAvailable) as again:
            call()
        assert str(again.value) == msg
    assert _calls(tmp) == 1


def test_no_pinocchio_is_one_line(fresh_build):
    _, monkeypatch = fresh_build
    monkeypatch.setitem(sys.modules, "pinocchio", None)
    with pytest.raises(EngineNotAvailable) as info:
        native.library()
    assert str(info.value) == ("native rolling reference: cannot load the library (ModuleNotFoundError: "
                               "import of pinocchio halted; None in sys.modules)")


def test_a_build_failure_is_remembered(fresh_build):
    tmp, monkeypatch = fresh_build
    cxx = _fake_compiler(tmp, f'echo x >> {tmp}/count.txt\n'
                              'echo "rolling.cpp:1:1: error: nope" >&2\nexit 1\n')
    monkeypatch.setenv("CROSSVAL_CXX", str(cxx))
    messages = []
    for _ in range(2):
        with pytest.raises(EngineNotAvailable) as info:
            native.library()
        messages.append(str(info.value))
    assert messages[0] == messages[1] == (f"native rolling reference: rolling: {cxx} failed: "
                                          "rolling.cpp:1:1: error: nope")
    assert _calls(tmp) == 1


# -- small parts --------------------------------------------------------------------------------
def test_arr_is_a_contiguous_copy_of_the_asked_type():
    a = np.arange(12, dtype=np.int64).reshape(3, 4)[:, ::2]
    got = native._arr(a)
    assert got.dtype == np.float64 and got.flags.c_contiguous
    assert got.tolist() == [[0.0, 2.0], [4.0, 6.0], [8.0, 10.0]]
    got = native._arr([1.0, 2.0, 3.0], np.int32)
    assert got.dtype == np.int32 and got.tolist() == [1, 2, 3]


def test_the_tableau_is_scipys_dop853():
    """12 stages, error estimator order 7, A (12 x 12) then B, C (12 each), E3, E5 (13 each);
    Runge-Kutta's row-sum condition (sum_j A_ij = C_i) and sum B = 1 hold; scipy's step-size
    control constants 0.9, 0.2, 10."""
    from scipy.integrate._ivp import dop853_coefficients as dc

    ns, order, tab, control = native._tableau()
    assert ns == 12 and order == 7 and tab.shape == (144 + 12 + 12 + 13 + 13,)
    A, B, C = tab[:144].reshape(12, 12), tab[144:156], tab[156:168]
    assert np.max(np.abs(A.sum(axis=1) - C)) < 1e-14
    assert abs(B.sum() - 1.0) < 1e-14 and C[0] == 0.0
    assert np.array_equal(A, np.asarray(dc.A, float)[:12, :12])
    assert np.array_equal(tab[168:181], dc.E3) and np.array_equal(tab[181:], dc.E5)
    assert control == (0.9, 0.2, 10)


def test_a_tiny_rtol_is_raised_to_100_eps_with_scipys_warning():
    from scipy.integrate._ivp.common import validate_tol

    eps = np.finfo(float).eps
    with warnings.catch_warnings(record=True) as scipy_says:
        warnings.simplefilter("always")
        validate_tol(1e-20, 1e-14, 1)
    with pytest.warns(UserWarning) as got:
        assert native._checked_rtol(1e-20) == 100 * eps
    assert [str(w.message) for w in got] == [str(w.message) for w in scipy_says]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert native._checked_rtol(100 * eps) == 100 * eps  # at the floor: unchanged
        assert native._checked_rtol(1e-12) == 1e-12


def test_each_status_raises_what_the_python_integrator_raises():
    from scipy.integrate import DOP853

    scipy_says = {}
    for kw, key in (({"first_step": -1.0}, "first"), ({}, "y0")):
        with pytest.raises(ValueError) as info:
            DOP853(lambda t, y: y, 0.0, np.array([np.nan if key == "y0" else 1.0]), 1.0, **kw)
        scipy_says[key] = str(info.value)
    with pytest.raises(np.linalg.LinAlgError) as info:
        np.linalg.solve(np.zeros((2, 2)), np.ones(2))
    numpy_says = str(info.value)
    cases = [
        (native.DOP853_FAILED, CrossvalError, "pinocchio simulate: DOP853 failed at t = 0.25 s "
                                              "(failed)"),
        (native.CHART_SINGULAR, CrossvalError, "pinocchio simulate: the chart is singular at "
                                               "t = 0.25 s"),
        (native.BAD_FIRST_STEP, ValueError, scipy_says["first"]),
        (native.Y0_NOT_FINITE, ValueError, scipy_says["y0"]),
        (native.PROJECTION_SINGULAR, np.linalg.LinAlgError, numpy_says),
        (native.CXX_ERROR, RuntimeError, "native rolling reference failed at t = 0.25 s: boom"),
    ]
    for status, exc, message in cases:
        with pytest.raises(exc) as info:
            native._raise(status, 0.25, "boom")
        assert type(info.value) is exc and str(info.value) == message, status


# -- the model copy -----------------------------------------------------------------------------
def test_model_arrays_are_the_numbers_the_model_was_built_from():
    model = _hand_model()
    a = native.model_arrays(model)
    assert a["types"].dtype == np.int32 and a["parents"].dtype == np.int32
    assert a["types"].tolist() == [-1, 0, 1, 2, 3, 4]
    assert a["parents"].tolist() == [0, 0, 1, 2, 1, 4]
    axes = np.zeros((6, 3))
    axes[5] = UNALIGNED
    assert np.array_equal(a["axes"], axes)
    assert not a["placements"][0].any() and not a["inertias"][0].any()
    for j, (_, _, (axis, angle), p, mass, lever, inertia) in enumerate(HAND, start=1):
        R = _rotation(axis, angle)
        assert np.max(np.abs(a["placements"][j] - np.concatenate([R.ravel(), p]))) < 1e-15
        assert np.array_equal(a["inertias"][j], np.concatenate([[mass], lever,
                                                                np.ravel(inertia)]))
    assert np.array_equal(a["gravity"], np.concatenate(HAND_GRAVITY))
    assert np.array_equal(a["armature"], np.linspace(0.0, 0.09, 10))
    assert a["armature"].dtype == np.float64


def test_model_arrays_name_an_unsupported_joint():
    other = pin.Model()
    other.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "root")
    other.addJoint(1, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    with pytest.raises(EngineNotAvailable) as info:
        native.model_arrays(other)
    assert str(info.value) == (
        "native rolling reference: joint ball is a JointModelSpherical (supported: "
        "JointModelFreeFlyer, JointModelRX, JointModelRY, JointModelRZ, "
        "JointModelRevoluteUnaligned)")


def test_the_compiled_model_is_pinocchios(lib):
    """crba (armature on the diagonal) and both KKT solves with angular gravity too, against
    Pinocchio's Python calls on the same model: to 1e-14 (measured 0 to a few 1e-16)."""
    model = _hand_model()
    data = model.createData()
    rng = np.random.default_rng(5)
    states = []
    for rows in (3, 7, 3):
        q = _hand_q(model, rng)
        v, tau = rng.normal(size=model.nv), rng.normal(size=model.nv)
        J, gamma = rng.normal(size=(rows, model.nv)), rng.normal(size=rows)
        states.append((q, v, tau, J, gamma))

    def compiled():
        nm = native.NativeModel(model)
        got = [(nm.crba(q), nm.forward_dynamics(q, v, tau, J, g),
                nm.forward_dynamics(q, v, tau, J, g, native.KKT_CRBA))
               for q, v, tau, J, g in states]
        return nm, got

    nm, got = _crash_free(compiled)
    assert (nm.nq, nm.nv) == (model.nq, model.nv) == (11, 10)
    for (q, v, tau, J, gamma), (M, (a0, l0), (a1, l1)) in zip(states, got):
        M_ref = pin.crba(model, data, q).copy()
        M_ref = np.triu(M_ref) + np.triu(M_ref, 1).T
        assert np.max(np.abs(M - M_ref)) < 1e-14 * np.max(np.abs(M_ref))
        a_ref = pin.forwardDynamics(model, data, q, v, tau, J, gamma, 0.0).copy()
        lam_ref = data.lambda_c.copy()
        for a, lam in ((a0, l0), (a1, l1)):
            assert a.shape == (10,) and lam.shape == (len(gamma),)
            assert np.max(np.abs(a - a_ref)) < 1e-12 * np.max(np.abs(a_ref))
            assert np.max(np.abs(lam - lam_ref)) < 1e-12 * np.max(np.abs(lam_ref))
    # the armature counts: without it the compiled M differs on the diagonal by it
    bare = _hand_model()
    bare.armature = np.zeros(bare.nv)
    q = states[0][0]
    M0 = _crash_free(lambda: native.NativeModel(bare).crba(q))
    assert np.max(np.abs(np.diag(got[0][0] - M0) - np.linspace(0.0, 0.09, 10))) < 1e-14


class _WrongNv:
    """A model whose nv disagrees with its joints (the compiled copy checks it)."""

    def __init__(self, model):
        self._model = model
        self.nv = model.nv - 1

    def __getattr__(self, name):
        return getattr(self._model, name)


def test_a_model_copy_that_disagrees_is_refused_naming_both_nv(lib):
    model = _hand_model()
    with pytest.raises(EngineNotAvailable) as info:
        _crash_free(lambda: native.NativeModel(_WrongNv(model)))
    assert str(info.value) == "native rolling reference: model not built: nv 10 != 9"


class _Mallinfo2(ctypes.Structure):
    _fields_ = [(n, ctypes.c_size_t) for n in ("arena", "ordblks", "smblks", "hblks", "hblkhd",
                                                "usmblks", "fsmblks", "uordblks", "fordblks",
                                                "keepcost")]


def _malloc_in_use() -> int:
    libc = ctypes.CDLL(None)
    libc.mallinfo2.restype = _Mallinfo2
    info = libc.mallinfo2()
    return info.uordblks + info.hblkhd


@pytest.mark.skipif(not hasattr(ctypes.CDLL(None), "mallinfo2"), reason="needs glibc >= 2.33")
def test_freeing_returns_the_compiled_objects_memory(lib):
    """A model copy (its pinocchio::Model and Data) holds about 130 kB of malloc'd memory:
    after __del__, 20 of them leave less than a quarter of what they held (measured: a third
    of one model's, Python's own bookkeeping). A segments object holds about 3 kB of its own
    (its model freed first): freeing 40 returns more than 1.5 kB each (measured 2.9 kB). A
    second __del__, or one of an object whose construction failed, does nothing."""
    eng = _engine(PAPER)

    def models():
        objs = [native.NativeModel(eng.fmodel) for _ in range(20)]
        held = _malloc_in_use()
        for o in objs:
            o.__del__()
            o.__del__()
        return held, objs

    def segments():
        segs = [native.NativeSegments(eng, None, np.zeros(4), False, 1e-10, 1e-12, True)
                for _ in range(40)]
        for s in segs:
            s._model.__del__()
        held = _malloc_in_use()
        for s in segs:
            s.__del__()
            s.__del__()
        return held, segs

    for make in (models, segments):
        _crash_free(make)  # no crash
        make()  # the first allocations (malloc's arenas, numpy's caches) made here
    start = _malloc_in_use()
    held, objs = models()
    after = _malloc_in_use()
    assert all(o._h is None for o in objs)
    assert held - start > 20 * 100_000
    assert after - start < (held - start) / 4, (start, held, after)
    held, segs = segments()
    after = _malloc_in_use()
    assert all(s._h is None for s in segs)
    assert held - after > 40 * 1500, (held, after)
    for cls in (native.NativeModel, native.NativeSegments):
        cls.__new__(cls).__del__()  # no handle: nothing to free


# -- the segments -------------------------------------------------------------------------------
def test_segments_take_a_constant_torque_only(lib):
    eng = _engine(PAPER)
    with pytest.raises(ValueError) as info:
        native.NativeSegments(eng, lambda t, q, v: np.zeros(4), np.zeros(4), False, 1e-10, 1e-12,
                              True)
    assert str(info.value) == "NativeSegments: a constant torque only (tau_fn must be None)"


def _pair(params, locked, project, rtol, atol, tau=TAU):
    eng = _engine(params)
    proj = eng._project_locked if locked else eng._project
    py = pm._Dop853Segments(eng, None, tau, locked, rtol, atol, project, proj)
    nat = _crash_free(lambda: native.NativeSegments(eng, None, tau, locked, rtol, atol,
                                                    project))
    assert nat.tau_const is tau  # the torque each advance reads (a closed loop changes it)
    # the tolerances handed to the library are the Python segments' (rtol, atol per component:
    # a NaN or a short vector there would not fail, DOP853 would shrink its step forever)
    cfg, _, _, atol_y = nat._keep
    assert cfg[0] == py.rtol and np.array_equal(atol_y[:py.atol_y.size], py.atol_y)
    q, v = eng.floating_state(Q0, QD0)
    return eng, py, nat, q, proj(q, v)


@pytest.mark.parametrize("params, locked, project, rtol, atol", [
    (DAMPED, False, True, 1e-10, 1e-12),
    (DAMPED, True, False, 1e-9, 1e-13),
    (PAPER, False, False, 1e-11, 1e-9),
])
def test_segments_advance_as_the_python_segments(lib, params, locked, project, rtol, atol):
    """Two advances (the second after the torque changed, as the closed-loop plant does):
    the same state to 1e-11 (measured ~1e-15), the same charts and steps, evaluations and the
    next step size as scipy's DOP853 in Python."""
    eng, py, nat, q, v = _pair(params, locked, project, rtol, atol)
    assert (nat.eng, nat.locked, nat.project) == (eng, locked, project)
    assert (nat.nfev, nat.steps, nat.charts, nat.h_next) == (0, 0, 0, None)
    assert nat.backend == native.backend()
    states = {"py": (q, v, 0.0), "nat": (q, v, 0.0)}
    for t0, t1, tau in ((0.0, 0.07, TAU), (0.07, 0.4, -2 * TAU)):
        for seg, key in ((py, "py"), (nat, "nat")):
            seg.tau_const = tau
            states[key] = _crash_free(lambda seg=seg, key=key, t0=t0, t1=t1:
                                      seg.advance(*states[key], t0, t1))
        (qa, va, Wa), (qb, vb, Wb) = states["py"], states["nat"]
        assert np.max(np.abs(qa - qb)) < 1e-11 and np.max(np.abs(va - vb)) < 1e-11
        assert abs(Wa - Wb) < 1e-11 and Wb != 0.0
        assert (nat.steps, nat.charts) == (py.steps, py.charts) and nat.charts >= 1
        assert nat.nfev == py.nfev and abs(nat.h_next - py.h_next) < 1e-2 * py.h_next
    if project:  # back on the constraint: height R, no contact velocity
        assert abs(qb[2] - params.R) < 1e-15
    # the counters are the object's: set to zero, they count the next advance alone
    for seg in (py, nat):
        seg.nfev = seg.steps = seg.charts = 0
    states["py"] = py.advance(*states["py"], 0.4, 0.45)
    states["nat"] = _crash_free(lambda: nat.advance(*states["nat"], 0.4, 0.45))
    assert (nat.nfev, nat.steps, nat.charts) == (py.nfev, py.steps, py.charts)
    assert 0 < nat.steps < 50


def test_segments_start_from_the_step_size_they_are_given(lib):
    """h_next None lets DOP853 choose the first step; a given h_next is the first step (scipy's
    first_step), so a tiny one costs more steps, as in Python."""
    counts = []
    for h in (None, 1e-6):
        eng, py, nat, q, v = _pair(PAPER, False, True, 1e-10, 1e-12)
        py.h_next = nat.h_next = h
        py.advance(q, v, 0.0, 0.0, 0.05)
        _crash_free(lambda nat=nat, q=q, v=v: nat.advance(q, v, 0.0, 0.0, 0.05))
        assert (nat.steps, nat.nfev) == (py.steps, py.nfev)
        counts.append(nat.steps)
    assert counts[1] > counts[0]


def test_a_failed_advance_names_the_time(lib):
    """A pendulum rate of 1e200: DOP853 fails as in Python, naming the time."""
    eng, py, nat, q, v = _pair(PAPER, False, True, 1e-12, 1e-14)
    v = v.copy()
    v[7] = 1e200
    nat.h_next = 1e-3
    with pytest.raises(CrossvalError) as info:
        _crash_free(lambda: nat.advance(q, v, 0.0, 0.3, 0.31))
    assert str(info.value) == "pinocchio simulate: DOP853 failed at t = 0.3 s (failed)"
    # a state that is not finite fails before any step: no step size to carry (None, as in
    # Python), nothing counted
    v[7] = np.nan
    for seg in (py, nat):
        seg.h_next = None
        seg.nfev = seg.steps = seg.charts = 0
        with pytest.raises(ValueError, match="must be finite"):
            _crash_free(lambda seg=seg: seg.advance(q, v, 0.0, 0.3, 0.31))
    assert (nat.h_next, nat.nfev, nat.steps, nat.charts) == (py.h_next, py.nfev, py.steps,
                                                              py.charts) == (None, 0, 0, 0)


def _python_run(eng, q, v, ts, tau, locked, rtol, atol, project):
    proj = eng._project_locked if locked else eng._project
    seg = pm._Dop853Segments(eng, None, tau, locked, rtol, atol, project, proj)
    f, _, _ = eng._rates(tau, locked)
    out = eng._outputs(len(ts))
    eng._run_segments(seg, f, q, v, ts, out)
    return seg, out


@pytest.mark.parametrize("params, locked", [(PAPER, False), (DAMPED, True)])
def test_the_sample_loop_records_what_python_records(lib, params, locked):
    """Every recorded column equals the Python loop's (PinocchioEngine._run_segments and
    _record) to round-off; the energy is the reference Lagrangian's 1/2 qd^T M qd + U at the
    recorded paper state (plus the potential's
    constant (M + 4 m) g R); undamped, the work of the motors is the energy gained."""
    eng = _engine(params)
    q, v = eng.floating_state(Q0, QD0)
    v = (eng._project_locked if locked else eng._project)(q, v)
    ts = np.linspace(0.0, 0.3, 7)
    tau = TAU * 4
    py, want = _python_run(eng, q, v, ts, tau, locked, 1e-11, 1e-13, True)

    def first_sample():  # no step: the recorded sample alone (the torque's forces in it)
        seg = native.NativeSegments(eng, None, tau, locked, 1e-11, 1e-13, True)
        out = eng._outputs(1)
        seg.run(q, v, 0.0, ts[:1], out)
        return out

    one = _crash_free(first_sample)
    for name in want:
        assert np.max(np.abs(one[name][0] - want[name][0])) < 1e-11, name

    def compiled():
        seg = native.NativeSegments(eng, None, tau, locked, 1e-11, 1e-13, True)
        assert seg.tau_const is tau
        out = eng._outputs(len(ts))
        seg.run(q, v, 0.0, ts, out)
        return seg, out

    nat, got = _crash_free(compiled)
    for name in want:
        scale = max(1.0, np.max(np.abs(want[name])))
        assert np.max(np.abs(got[name] - want[name])) < 1e-11 * scale, name
    assert np.all(got["work"][1:] != 0.0) and got["work"][0] == 0.0
    assert (nat.steps, nat.charts) == (py.steps, py.charts) and nat.nfev == py.nfev
    assert nat.h_next == pytest.approx(py.h_next, rel=1e-2)
    # Pinocchio's potential is m g z of every body, the Lagrangian's is taken at the centre's
    # height: they differ by the whole mass's (M + 4 m) g R
    offset = (params.M + 4 * params.m) * params.g * params.R
    for k in range(len(ts)):
        E = lagrangian.energy(got["q"][k], got["qd"][k], params) + offset
        assert abs(got["energy"][k] - E) < 1e-11 * max(1.0, abs(E)), k
    if not locked and not params.b_roll and not params.b_motor:
        gained = got["energy"] - got["energy"][0]
        assert np.max(np.abs(gained - got["work"])) < 1e-9
        assert np.max(np.abs(got["height"] - params.R)) < 1e-12
    # counters set to zero count the next run alone, as in Python
    nat.nfev = nat.steps = nat.charts = 0
    py.nfev = py.steps = py.charts = 0
    q1, v1 = eng.floating_state(got["q"][-1], got["qd"][-1])
    f, _, _ = eng._rates(tau, locked)
    eng._run_segments(py, f, q1, v1, ts[:2], eng._outputs(2))
    _crash_free(lambda: nat.run(q1, v1, 0.0, ts[:2], eng._outputs(2)))
    assert (nat.nfev, nat.steps, nat.charts) == (py.nfev, py.steps, py.charts)
    assert nat.charts >= 1 and nat.nfev >= 12 * nat.steps
    # and, not set to zero, they add up over runs
    eng._run_segments(py, f, q1, v1, ts[:2], eng._outputs(2))
    _crash_free(lambda: nat.run(q1, v1, 0.0, ts[:2], eng._outputs(2)))
    assert (nat.nfev, nat.steps, nat.charts) == (py.nfev, py.steps, py.charts)


def test_the_sample_loop_stops_at_gimbal_lock_with_the_python_message(lib, monkeypatch):
    """theta = 5e-7 rad at the first sample: the Python message (theta printed %.3e); a state
    whose quaternion is not finite: theta is nan (the rates' check), nothing recorded."""
    eng = _engine(PAPER)
    q0 = Q0.copy()
    q0[1] = 5e-7
    monkeypatch.setenv("CROSSVAL_NATIVE", "0")
    with pytest.raises(SingularConfiguration) as info:
        eng.simulate((q0, np.zeros(9)), 0.02, n_samples=3)
    python_says = str(info.value)
    q, v = eng.floating_state(q0, np.zeros(9))
    seg = native.NativeSegments(eng, None, np.zeros(4), False, 1e-10, 1e-12, True)
    out = eng._outputs(3)
    with pytest.raises(SingularConfiguration) as info:
        _crash_free(lambda: seg.run(q, v, 0.0, np.linspace(0, 0.02, 3), out))
    assert str(info.value) == python_says
    assert python_says == ("pinocchio t = 0 s: theta = 5.000e-07 rad is at gimbal lock of the "
                           "z-x-z Euler angles (|sin theta| < 1e-06)")
    q, v = eng.floating_state(Q0, np.zeros(9))
    q[3:7] = np.nan
    q[2] = 0.5
    out = eng._outputs(3)
    with pytest.raises(SingularConfiguration) as info:
        _crash_free(lambda: seg.run(q, v, 0.0, np.array([0.125, 0.2, 0.3]), out))
    assert str(info.value) == ("pinocchio t = 0.125 s: theta = nan rad is at gimbal lock of the "
                               "z-x-z Euler angles (|sin theta| < 1e-06)")
    assert not out["height"].any()


def test_a_failed_sample_loop_keeps_the_samples_before_the_failure(lib):
    """A pendulum rate that DOP853 cannot follow after the first sample: the first sample is
    recorded, then the Python loop's error naming the time."""
    eng = _engine(PAPER)
    q, v = eng.floating_state(Q0, QD0)
    v = eng._project(q, v)
    # first, on this state as it is: a given step size is the first step, as in Python (with
    # none, DOP853's own first step at a rate of 1e200 is not finite and it never ends)
    ts2 = np.array([0.0, 0.01])
    py = pm._Dop853Segments(eng, None, np.zeros(4), False, 1e-10, 1e-12, False, eng._project)
    f, _, _ = eng._rates(np.zeros(4), False)
    py.h_next = 1e-6
    eng._run_segments(py, f, q, v, ts2, eng._outputs(2))
    seg = native.NativeSegments(eng, None, np.zeros(4), False, 1e-10, 1e-12, False)
    seg.h_next = 1e-6
    _crash_free(lambda: seg.run(q, v, 0.0, ts2, eng._outputs(2)))
    assert (seg.steps, seg.nfev) == (py.steps, py.nfev)
    v[7] = 1e200
    seg = native.NativeSegments(eng, None, np.zeros(4), False, 1e-12, 1e-14, False)
    seg.h_next = 1e-3
    out = eng._outputs(3)
    with pytest.raises(CrossvalError) as info:
        _crash_free(lambda: seg.run(q, v, 0.0, np.array([0.0, 0.01, 0.02]), out))
    assert str(info.value) == "pinocchio simulate: DOP853 failed at t = 0 s (failed)"
    assert out["height"][0] == q[2] and not out["height"][1:].any()
    assert seg.steps > 0 and seg.h_next == 1e-3  # no chart finished: the step size given
    v[7] = np.nan  # not finite: the first sample recorded, no step taken, no step size
    seg = native.NativeSegments(eng, None, np.zeros(4), False, 1e-12, 1e-14, False)
    out = eng._outputs(3)
    with pytest.raises(ValueError, match="must be finite"):
        _crash_free(lambda: seg.run(q, v, 0.0, np.array([0.0, 0.01, 0.02]), out))
    assert seg.h_next is None and (seg.steps, seg.charts) == (0, 0) and seg.nfev == 1
    assert out["height"][0] == q[2] and not out["height"][1:].any()
