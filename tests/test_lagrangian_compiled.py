"""The compiled kkt of the hand-derived Lagrangian (crossval/lagrangian/compiled.py) and the
build-on-first-use machinery (crossval/foundations/native.py).

The compiled function must return the generated Python function's numbers bit for bit (the
same IEEE operations in the same order), so that no result of the suite depends on whether the
machine has a C compiler.
"""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from crossval import lagrangian as lg
from crossval.errors import NativeUnavailable, ParameterError
from crossval.foundations import native
from crossval.foundations.params import PAPER, PRESETS
from crossval.lagrangian import compiled

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None,
                                reason="no gcc: the Python kkt is used (tested everywhere else)")


@pytest.mark.parametrize("variant", lg.VARIANTS)
def test_compiled_kkt_is_the_generated_function_bit_for_bit(variant):
    gen = lg._gen(variant)
    kkt = compiled.compiled_kkt(gen)
    assert kkt is not None, compiled.backend(gen)
    rng = np.random.default_rng(7)
    for preset in sorted(PRESETS):
        P = lg._ptuple(PRESETS[preset])
        for scale in (1e-3, 1.0, 50.0):
            for _ in range(150):
                q, qd = scale * rng.normal(size=9), scale * rng.normal(size=9)
                K, b0 = gen.kkt(q.tolist(), qd.tolist(), P)
                Kc, bc = kkt(q, qd, P)
                assert np.array_equal(np.array(K).reshape(11, 11), Kc)
                assert np.array_equal(np.array(b0), bc)


def test_simulate_is_the_same_with_and_without_the_compiled_kkt(monkeypatch):
    fast = lg.simulate("paper_single", t_end=0.5, n_samples=11)
    assert fast.meta["kkt_backend"].startswith("compiled C")
    monkeypatch.setattr(compiled, "_CACHE", {})
    monkeypatch.setenv(native.SWITCH_ENV, "0")
    slow = lg.simulate("paper_single", t_end=0.5, n_samples=11)
    assert slow.meta["kkt_backend"] == "python (CROSSVAL_NATIVE=0)"
    assert np.array_equal(fast.q, slow.q) and np.array_equal(fast.qd, slow.qd)
    assert fast.meta["nfev"] == slow.meta["nfev"]


def test_the_translator_refuses_what_it_does_not_know(tmp_path):
    import importlib.util

    path = tmp_path / "fake_generated.py"
    path.write_text("from math import tan\n\n\n"
                    "def kkt(q, qd, P):\n"
                    "    a, = q\n"
                    "    t0 = tan(a)\n"
                    "    return [t0], [t0]\n")
    spec = importlib.util.spec_from_file_location("fake_generated", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    with pytest.raises(NativeUnavailable, match="cannot translate"):
        compiled._c_source(mod.kkt)


def test_unavailable_falls_back_unless_required(monkeypatch):
    def fail(gen):
        raise NativeUnavailable("lagrangian compiled: the build failed: x.c:1: error: boom")

    monkeypatch.setattr(compiled, "CompiledKKT", fail)
    gen = lg._gen("corrected")
    monkeypatch.setattr(compiled, "_CACHE", {})
    assert compiled.compiled_kkt(gen) is None
    assert compiled.backend(gen) == ("python (lagrangian compiled: the build failed: x.c:1: "
                                     "error: boom)")
    monkeypatch.setattr(compiled, "_CACHE", {})
    monkeypatch.setenv(native.SWITCH_ENV, "require")
    with pytest.raises(NativeUnavailable, match="error: boom"):
        compiled.compiled_kkt(gen)
    monkeypatch.setenv(native.SWITCH_ENV, "auto")
    monkeypatch.setattr(compiled, "_CACHE", {})
    tr = lg.simulate("paper_free", t_end=0.1, n_samples=3)  # still runs, in Python
    assert tr.meta["kkt_backend"].startswith("python (")


def test_a_bad_switch_value_is_one_line(monkeypatch):
    monkeypatch.setenv(native.SWITCH_ENV, "yes")
    with pytest.raises(ParameterError, match="CROSSVAL_NATIVE: 'yes' must be one of auto, 0, "
                                             "require"):
        native.mode()


def test_build_caches_and_rebuilds_a_changed_source(tmp_path, monkeypatch):
    monkeypatch.setenv(native.CACHE_ENV, str(tmp_path))
    src = "double twice(double x) { return 2.0 * x; }\n"
    cmd = ["gcc", "-O2", "-shared", "-fPIC", "{src}", "-o", "{out}"]
    lib = native.build("twice", src, cmd)
    stamp = lib.stat().st_mtime_ns
    assert native.build("twice", src, cmd) == lib and lib.stat().st_mtime_ns == stamp
    other = native.build("twice", src.replace("2.0", "3.0"), cmd)
    assert other != lib and other.parent.parent == tmp_path
    import ctypes

    fn = native.load("twice", src.replace("2.0", "3.0"), cmd).twice
    fn.restype, fn.argtypes = ctypes.c_double, [ctypes.c_double]
    assert fn(1.5) == 4.5


def test_a_failed_build_names_the_compilers_error(tmp_path, monkeypatch):
    monkeypatch.setenv(native.CACHE_ENV, str(tmp_path))
    cmd = ["gcc", "-shared", "-fPIC", "{src}", "-o", "{out}"]
    with pytest.raises(NativeUnavailable) as err:
        native.build("broken", "double f(void) { return undefined_name; }\n", cmd)
    msg = str(err.value)
    assert msg.startswith("broken: gcc failed: ") and "error" in msg and "\n" not in msg
    assert not list(tmp_path.glob("broken-*/*.so"))  # nothing half-built left to load
    with pytest.raises(NativeUnavailable, match="compiler 'no-such-cc' cannot run"):
        native.build("x", "int x;", ["no-such-cc", "{src}"])


def test_paper_params_tuple_is_what_the_compiled_call_takes():
    """P passes as the tuple the Python function takes (R, M, I_s, m, I_b, r_m, r_p, g)."""
    gen = lg._gen("corrected")
    assert gen.PARAM_NAMES == ("R", "M", "I_s", "m", "I_b", "r_m", "r_p", "g")
    assert len(lg._ptuple(PAPER)) == 8
