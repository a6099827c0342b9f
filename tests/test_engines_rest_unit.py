"""Unit tests of the engine package's shared modules: crossval/engines/base.py (model facts,
capabilities, model files, the adapters' shared behaviour, the sample grid, the plant's steps),
crossval/engines/__init__.py (the registry and its capability queries),
crossval/engines/lagrangian_.py (the exact reference as a model and its closed-loop plant),
crossval/engines/derivatives_.py (Pinocchio's and Drake's derivatives) and
crossval/engines/adapter_mutants.py (the adapters with one planted bug each).

Expectations are independent of the code tested: hand computations from the robot's
parameters, the reference Lagrangian (:mod:`crossval.lagrangian`, its exact derivatives) at
1e-12 or at the tolerance table's bound for the engines' derivatives, the engines' own APIs,
and the project's error types with their one-line messages. Every engine is built inside the
test that uses it (0.01 to 0.8 s) so that its construction is seen by that test.
"""

from __future__ import annotations

import contextlib
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from crossval import lagrangian as L
from crossval import models
from crossval.engines.base import Capabilities
from crossval.errors import (
    EngineNotAvailable,
    ModelError,
    ParameterError,
    SingularConfiguration,
)
from crossval.foundations import conventions as C
from crossval.foundations.params import PAPER, PRESETS, bob_positions, motor_axes
from crossval.lagrangian import derivatives as XD

ROOT = Path(__file__).resolve().parent.parent
PROTOTYPE = PRESETS["prototype"]
#: A state away from gimbal lock with every rate nonzero.
Q = np.array([0.3, 1.1, -0.4, 0.2, -0.1, 0.5, -0.7, 1.3, 2.1])
QD = np.array([0.2, -0.3, 0.5, 0.1, -0.2, 0.7, -0.4, 0.3, 0.6])
TAU = np.array([0.1, -0.2, 0.3, -0.05])


def _one_line(info) -> str:
    text = str(info.value)
    assert "\n" not in text, text
    return text


def _rel(got, ref) -> float:
    got, ref = np.asarray(got, dtype=float), np.asarray(ref, dtype=float)
    scale = float(np.max(np.abs(ref))) if ref.size else 0.0
    err = float(np.max(np.abs(got - ref))) if ref.size else 0.0
    return err / scale if scale > 0 else err


# == base.py ====================================================================================
def test_expected_facts_are_the_parallel_axis_sums():
    from crossval.engines.base import expected_facts

    p = PAPER.replace(bob_inertia=0.003)
    alpha = np.array([0.3, -1.2, 2.0, 0.7])
    f = expected_facts(p, alpha)
    bobs = bob_positions(p, alpha)
    assert f.total_mass == pytest.approx(1.0 + 4 * 0.25, abs=1e-15)
    assert np.allclose(f.com, 0.25 * bobs.sum(axis=0) / 2.0, atol=1e-15, rtol=0)
    # I = I_s 1 + sum_i (I_b 1 - m [p_i]x [p_i]x), written out with the cross-product matrix
    inertia = 0.4 * np.eye(3)
    for b in bobs:
        S = np.array([[0, -b[2], b[1]], [b[2], 0, -b[0]], [-b[1], b[0], 0]])
        inertia += 0.003 * np.eye(3) - 0.25 * S @ S
    assert np.max(np.abs(f.inertia - inertia)) <= 1e-15
    assert np.array_equal(f.joint_axes, motor_axes())
    assert np.array_equal(f.bob_positions, bobs)


def test_expected_facts_match_pinocchios_loaded_model():
    from crossval.engines import get_engine
    from crossval.engines.base import expected_facts

    eng = get_engine("pinocchio", PROTOTYPE)
    alpha = np.array([0.1, 0.9, -2.2, 1.4])
    diff = eng.facts(alpha).max_abs_difference(expected_facts(PROTOTYPE, alpha))
    assert max(diff.values()) <= 1e-12, diff


def test_facts_difference_is_per_quantity():
    from crossval.engines.base import ModelFacts

    a = ModelFacts(total_mass=2.0, com=np.zeros(3), inertia=np.eye(3), joint_axes=np.ones((4, 3)),
                   bob_positions=np.zeros((4, 3)))
    com, inertia, axes, bobs = np.zeros(3), np.eye(3), np.ones((4, 3)), np.zeros((4, 3))
    com[1] = -0.25
    inertia[2, 0] = 0.5
    axes[3, 2] = 1.125
    bobs[0, 0] = -2.0
    b = ModelFacts(total_mass=2.75, com=com, inertia=inertia, joint_axes=axes, bob_positions=bobs)
    assert a.max_abs_difference(b) == {"total_mass": 0.75, "com": 0.25, "inertia": 0.5,
                                       "joint_axes": 0.125, "bob_positions": 2.0}
    b2 = ModelFacts(total_mass=1.5, com=com, inertia=inertia, joint_axes=axes, bob_positions=bobs)
    assert a.max_abs_difference(b2)["total_mass"] == 0.5


def test_capabilities_reject_inconsistent_declarations():
    from crossval.engines.base import Capabilities

    for kw in ({}, {"exact_rolling": True, "contact": True, "friction": 1.0}):
        with pytest.raises(ValueError) as info:
            Capabilities(**kw)
        assert _one_line(info) == "Capabilities: exactly one of exact_rolling and contact must be True"
    for friction in (None, 0.0, -1.0):
        with pytest.raises(ValueError) as info:
            Capabilities(contact=True, friction=friction)
        assert _one_line(info) == ("Capabilities: a contact engine must state its friction "
                                   "coefficient")
    with pytest.raises(ValueError) as info:
        Capabilities(contact=True, friction=0.5, reference=True)
    assert _one_line(info) == "Capabilities: the reference must be exact (exact_rolling)"
    assert Capabilities(contact=True, friction=0.5).friction == 0.5
    assert Capabilities(exact_rolling=True, reference=True).reference


def test_capabilities_recorded_kind_and_quantities():
    from crossval.engines.base import Capabilities

    c = Capabilities(contact=True, friction=0.7, energy=True, warning_counters=True,
                     model_file_mutations=True, gimbal_lock=True, color="#123456",
                     linestyle=":", notes=("a",))
    assert c.recorded() == {"mass_matrix": True, "bias": True, "exact_rolling": False,
                            "contact": True, "friction": 0.7, "energy": True,
                            "constraint_matrix": False, "warning_counters": True,
                            "locked_runs": False, "closed_loop": False, "color": "#123456",
                            "linestyle": ":"}
    assert (c.kind, c.lift_off_by) == ("contact", "height")
    assert c.trajectory_quantities == ("contact_path", "orientation", "slip", "penetration")
    e = Capabilities(exact_rolling=True)
    assert (e.kind, e.lift_off_by, e.trajectory_quantities) == ("exact", "normal_force",
                                                                ("trajectory_state",))


def test_committed_model_files_are_the_presets_files():
    from crossval.engines.base import ModelFiles

    for params, stem in ((PAPER, "four_pendulum_sphere"),
                         (PROTOTYPE, "four_pendulum_sphere_prototype")):
        files = ModelFiles.committed(params)
        assert files.floating_urdf == ROOT / "models" / "urdf" / f"{stem}.urdf"
        assert files.paper_urdf == ROOT / "models" / "urdf" / f"{stem}_paper_coords.urdf"
        assert files.mjcf == ROOT / "models" / "mjcf" / f"{stem}.xml"
        # damping is not in the files: a damped preset loads the committed files
        for damped in (params.replace(b_motor=0.1), params.replace(b_roll=0.2),
                       params.replace(b_motor=0.1, b_roll=0.2)):
            assert ModelFiles.for_params(damped) == files


def test_model_files_for_other_params_are_written_once(tmp_path, monkeypatch):
    import shutil

    from crossval.engines import base
    from crossval.engines.base import ModelFiles

    # this process's files written so far set aside: the files below are written by this test
    monkeypatch.setattr(base, "_WRITTEN", {})
    params = PAPER.replace(R=1.25, name="rest_unit_wide")
    files = ModelFiles.for_params(params)
    for f in (files, ModelFiles.for_params(params.replace(R=1.5))):
        assert f.mjcf.is_file()
    assert ModelFiles.for_params(params) is files  # once per process
    assert ModelFiles.for_params(params.replace(b_motor=0.2, b_roll=0.1)) is files
    folder = files.floating_urdf.parent
    assert folder.parent == Path(__import__("tempfile").gettempdir())
    assert folder.name.startswith("crossval-models-rest_unit_wide-")
    assert (files.floating_urdf.name, files.paper_urdf.name, files.mjcf.name) == (
        "floating.urdf", "paper_coords.urdf", "model.xml")
    assert files.floating_urdf.read_text() == models.urdf_text(params, "floating")
    assert files.paper_urdf.read_text() == models.urdf_text(params, "paper_coords")
    assert files.mjcf.read_text() == models.mjcf_text(params)
    assert ModelFiles.for_params(params.replace(R=1.5)).mjcf.parent != folder
    # written() creates its folder, parents included
    deep = tmp_path / "a" / "b"
    written = ModelFiles.written(params, str(deep))
    assert written == ModelFiles(deep / "floating.urdf", deep / "paper_coords.urdf",
                                 deep / "model.xml")
    assert written.floating_urdf.read_text() == models.urdf_text(params, "floating")
    assert written.paper_urdf.read_text() == models.urdf_text(params, "paper_coords")
    assert written.mjcf.read_text() == models.mjcf_text(params)
    ModelFiles.written(params, deep)  # an existing folder is fine
    for f in base._WRITTEN.values():
        shutil.rmtree(f.mjcf.parent)


def test_written_model_files_are_removed_at_exit():
    """In a child process (running the same code): the folders written are removed when it
    exits, quietly also when one was removed already."""
    from crossval.engines.base import ModelFiles

    assert ModelFiles.for_params(PAPER) == ModelFiles.committed(PAPER)
    code = ("import shutil; from crossval.engines.base import ModelFiles; "
            "from crossval.foundations.params import PAPER; "
            "kept = ModelFiles.for_params(PAPER.replace(R=1.3)).mjcf.parent; "
            "gone = ModelFiles.for_params(PAPER.replace(R=1.4)).mjcf.parent; "
            "shutil.rmtree(gone); print(kept); print(gone)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=ROOT, timeout=120)
    assert out.returncode == 0 and out.stderr == "", out.stderr
    kept, gone = (Path(line) for line in out.stdout.split())
    assert kept.name.startswith("crossval-models-paper-") and kept != gone
    assert not kept.exists() and not gone.exists()


def test_with_params_keeps_the_files_and_names_what_differs():
    from crossval.engines.lagrangian_ import LagrangianEngine

    eng = LagrangianEngine(PAPER)
    damped = PAPER.replace(b_motor=0.3, b_roll=0.1, name="damped")
    clone = eng.with_params(damped)
    assert clone is not eng and type(clone) is LagrangianEngine
    assert clone.params is damped and clone._shared
    assert eng.params is PAPER and not eng._shared
    with pytest.raises(ParameterError) as info:
        eng.with_params(PAPER.replace(R=2.0, m=0.5, b_motor=0.1))
    assert _one_line(info) == ("lagrangian.with_params: R, m differ from the loaded model files; "
                               "load the engine with new files instead")
    with pytest.raises(ParameterError, match=r"^lagrangian.with_params: g differ"):
        eng.with_params(PAPER.replace(g=1.0))


def test_adapter_and_plant_defaults():
    from crossval.engines.base import AdapterBase, PlantBase

    a = AdapterBase()
    assert a.settings() == {} and a.rest_warnings() == {} and a.rest_warnings(3.0) == {}
    assert a.close() is None
    p = PlantBase()
    assert p.settings() == {} and p.close() is None
    with pytest.raises(NotImplementedError):
        p.advance(np.zeros(4), 0.1)
    with pytest.raises(NotImplementedError):
        p.state()


def _bad_urdf(tmp_path, n_bad: int) -> Path:
    text = models.urdf_text(PAPER, "floating")
    assert text.count('<mass value="0.25" />') == 4
    text = text.replace('<mass value="0.25" />', '<mass value="-0.25" />', n_bad)
    path = tmp_path / f"bad{n_bad}.urdf"
    path.write_text(text)
    return path


def test_a_model_file_is_checked_before_an_engine_sees_it(tmp_path):
    from crossval.engines.base import validated_model_file

    good = ROOT / "models" / "urdf" / "four_pendulum_sphere.urdf"
    assert validated_model_file(str(good)) == good
    assert isinstance(validated_model_file(str(good)), Path)
    one = _bad_urdf(tmp_path, 1)
    with pytest.raises(ModelError) as info:
        validated_model_file(one)
    assert _one_line(info) == f"{one}: link 'bob_1': negative mass -0.25"
    three = _bad_urdf(tmp_path, 3)
    with pytest.raises(ModelError) as info:
        validated_model_file(three)
    assert _one_line(info) == f"{three}: link 'bob_1': negative mass -0.25 (and 2 more)"
    two = _bad_urdf(tmp_path, 2)
    with pytest.raises(ModelError, match=r"negative mass -0\.25 \(and 1 more\)$"):
        validated_model_file(two)


def test_engine_load_error_is_one_line_naming_file_and_engine():
    from crossval.engines.base import engine_load_error

    err = engine_load_error(Path("/x/m.xml"), "mujoco", RuntimeError("  bad tag\nline 2\n"))
    assert isinstance(err, ModelError)
    assert str(err) == "/x/m.xml: mujoco could not load the model: bad tag"
    err = engine_load_error(Path("/x/m.xml"), "drake", KeyError())
    assert str(err) == "/x/m.xml: drake could not load the model: KeyError"
    err = engine_load_error(Path("m.urdf"), "pinocchio", ValueError("   "))
    assert str(err) == "m.urdf: pinocchio could not load the model: ValueError"


def test_as_vector_is_the_projects_vector_check():
    from crossval.engines.base import as_vector

    assert np.array_equal(as_vector([1, 2], 2, "v"), np.array([1.0, 2.0]))
    with pytest.raises(ParameterError, match=r"^v: expected shape \(3,\)"):
        as_vector([1, 2], 3, "v")


def test_sample_grid_rejects_bad_counts_and_steps():
    from crossval.engines.base import sample_grid

    for n in (1, 0, True, 2.0, "5", None):
        with pytest.raises(ParameterError) as info:
            sample_grid(1.0, n, 0.01)
        assert _one_line(info) == f"n_samples: {n!r} must be an integer >= 2"
    for dt in (0.0, -1e-3, float("inf"), float("nan"), "0.1", None):
        with pytest.raises(ParameterError) as info:
            sample_grid(1.0, 11, dt)
        assert _one_line(info) == f"dt: {dt!r} must be a finite number > 0"
    t, steps, h = sample_grid(1.0, np.int64(2), 1)
    assert steps == 1 and h == 1.0 and list(t) == [0.0, 1.0]


def test_sample_grid_fits_a_whole_number_of_steps():
    from crossval.engines.base import sample_grid

    t, steps, h = sample_grid(1.0, 11, 0.03)  # spacing 0.1: 4 steps of 0.025
    assert np.allclose(t, np.arange(11) / 10, atol=1e-15, rtol=0) and t.size == 11
    assert steps == 4 and h == pytest.approx(0.025, abs=1e-16)
    assert sample_grid(1.0, 11, 0.05)[1:] == (2, 0.05)  # exactly 2 steps, not 3
    assert sample_grid(1.0, 11, 0.1)[1:] == (1, 0.1)
    assert sample_grid(1.0, 11, 0.5)[1:] == (1, 0.1)  # dt above the spacing: one step
    # a ratio a rounding above a whole number is that number
    spacing = 0.1
    assert sample_grid(1.0, 11, spacing / (3 * (1 + 1e-12)))[1] == 3
    assert sample_grid(1.0, 11, spacing / (3 * (1 + 1e-6)))[1] == 4


def test_tau_function_splits_callables_from_constants():
    from crossval.engines.base import tau_function

    def fn(t, q, qd):
        return np.zeros(4)

    assert tau_function(fn) == (fn, None)
    none, const = tau_function([1, 2, 3, 4])
    assert none is None and const.dtype == float and list(const) == [1.0, 2.0, 3.0, 4.0]


def test_plant_steps_of_a_duration():
    from crossval.engines.base import PlantBase

    class Stepped(PlantBase):
        name = "rest_unit"
        dt = 1e-3

    p = Stepped()
    assert p.steps_of(0.01) == 10 and p.steps_of(1e-3) == 1
    assert p.steps_of(0.01 * (1 + 5e-10)) == 10
    for bad in (0.0, -0.01, float("nan"), float("inf")):
        with pytest.raises(ParameterError) as info:
            p.steps_of(bad)
        assert _one_line(info) == f"rest_unit plant: duration {bad!r} must be > 0"
    for bad in (0.0101, 0.01 * (1 + 2e-9), 4e-4):
        with pytest.raises(ParameterError) as info:
            p.steps_of(bad)
        assert _one_line(info) == (f"rest_unit plant: duration {bad:.9g} s is not a whole number "
                                   f"of its steps dt = 0.001 s")
    adaptive = PlantBase()
    assert adaptive.steps_of(0.37) == 1


# == __init__.py ================================================================================
class _Exact:
    """A plugin adapter class: exact, with a closed-loop plant, no gimbal lock."""

    name = "rest_exact_loop"
    capabilities = Capabilities(exact_rolling=True, closed_loop=True)

    def __init__(self, params, files=None):
        self.params, self.files = params, files


class _ExactLocking(_Exact):
    name = "rest_exact_locking"
    capabilities = Capabilities(exact_rolling=True, closed_loop=True, gimbal_lock=True)


class _ExactOpen(_Exact):
    name = "rest_exact_open"
    capabilities = Capabilities(exact_rolling=True)


class _Reference(_Exact):
    name = "rest_reference"
    capabilities = Capabilities(exact_rolling=True, reference=True)


class _Misnamed(_Exact):
    name = "something_else"


def _unavailable(*args, **kwargs):
    raise EngineNotAvailable("rest_unavailable: its package is not installed")


HERE_MODULE = __name__


@contextlib.contextmanager
def _registered(entries: dict, models_first: dict | None = None):
    """The registry with ``entries`` (name -> "module:Class") added after the built-ins, and the
    built-in models replaced by ``models_first`` when given; everything restored after."""
    import crossval.engines as E

    saved_models = E.BUILTIN_MODELS
    E.registry.cache_clear()
    try:
        if models_first is not None:
            E.BUILTIN_MODELS = models_first
            E.registry.cache_clear()
        reg = E.registry()
        reg.update(entries)
        yield E
    finally:
        E.BUILTIN_MODELS = saved_models
        for name in entries:
            E._CLASSES.pop(name, None)
        E.registry.cache_clear()


def test_registry_lists_models_then_engines():
    import crossval.engines as E

    E.registry.cache_clear()
    try:
        reg = E.registry()
        assert list(reg) == ["lagrangian", "pinocchio", "mujoco", "pybullet", "drake"]
        assert reg["lagrangian"] == "crossval.engines.lagrangian_:LagrangianEngine"
        assert reg["drake"] == "crossval.engines.drake_:DrakeEngine"
        assert E.model_names() == ("lagrangian", "pinocchio", "mujoco", "pybullet", "drake")
        assert E.engine_names() == ("pinocchio", "mujoco", "pybullet", "drake")
        assert E.reference_engine() == "lagrangian"
    finally:
        E.registry.cache_clear()


def test_a_plugin_cannot_take_a_built_in_name(tmp_path, monkeypatch):
    """An installed distribution's entry points (a dist-info folder on sys.path): a plugin
    named like a built-in is skipped, the next one is registered."""
    import crossval.engines as E

    dist = tmp_path / "rest_unit_plugins-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: rest-unit-plugins\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text(
        "[crossval.engines]\npinocchio = nowhere:Fake\n"
        f"rest_exact_loop = {HERE_MODULE}:_Exact\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    E.registry.cache_clear()
    try:
        reg = E.registry()
        assert reg["pinocchio"] == "crossval.engines.pinocchio_:PinocchioEngine"
        assert reg["rest_exact_loop"] == f"{HERE_MODULE}:_Exact"
        assert list(reg)[-1] == "rest_exact_loop"
    finally:
        E.registry.cache_clear()


def test_the_reference_is_the_first_loading_model_declaring_it():
    with _registered({}, {"rest_broken": "no_such_module_xyz:X",
                          "rest_exact_loop": f"{HERE_MODULE}:_Exact",
                          "rest_reference": f"{HERE_MODULE}:_Reference",
                          "lagrangian": "crossval.engines.lagrangian_:LagrangianEngine"}) as E:
        assert E.reference_engine() == "rest_reference"
        assert "rest_reference" not in E.engine_names()
        assert E.engine_names()[:3] == ("rest_broken", "rest_exact_loop", "lagrangian")
    with _registered({}, {"rest_exact_loop": f"{HERE_MODULE}:_Exact"}) as E:
        with pytest.raises(EngineNotAvailable) as info:
            E.reference_engine()
        assert _one_line(info) == "no registered model declares capabilities.reference"


def test_engine_class_loads_once_and_names_what_fails():
    seen = []
    with _registered({"rest_exact_loop": f"{HERE_MODULE}:_Exact",
                      "rest_missing_module": "no_such_module_xyz:X",
                      "rest_missing_class": f"{HERE_MODULE}:NoSuchClass",
                      "rest_misnamed": f"{HERE_MODULE}:_Misnamed",
                      "rest_unavailable": "tests.rest_unit_unavailable_adapter:X"}) as E:
        E.on_load(lambda name, cls: seen.append(name))
        try:
            assert E.engine_class("rest_exact_loop") is _Exact
            assert E.engine_class("rest_exact_loop") is _Exact
            assert seen.count("rest_exact_loop") == 1
            with pytest.raises(EngineNotAvailable) as info:
                E.engine_class("rest_missing_module")
            assert _one_line(info) == ("rest_missing_module: cannot load no_such_module_xyz:X "
                                       "(No module named 'no_such_module_xyz')")
            with pytest.raises(EngineNotAvailable) as info:
                E.engine_class("rest_missing_class")
            assert _one_line(info).startswith(f"rest_missing_class: cannot load "
                                              f"{HERE_MODULE}:NoSuchClass (")
            with pytest.raises(EngineNotAvailable) as info:
                E.engine_class("rest_misnamed")
            assert _one_line(info) == (f"rest_misnamed: adapter {HERE_MODULE}:_Misnamed names "
                                       f"itself 'something_else'")
            assert "rest_misnamed" not in E._CLASSES and "rest_misnamed" not in seen
            with pytest.raises(ParameterError) as info:
                E.engine_class("nope")
            assert _one_line(info) == ("engine: unknown engine 'nope'; known: pinocchio, mujoco, "
                                       "pybullet, drake, rest_exact_loop, rest_missing_module, "
                                       "rest_missing_class, rest_misnamed, rest_unavailable")
            # an adapter module's own EngineNotAvailable goes through as it is
            sys.modules["tests.rest_unit_unavailable_adapter"] = _RaisingModule()
            try:
                with pytest.raises(EngineNotAvailable) as info:
                    E.engine_class("rest_unavailable")
                assert _one_line(info) == "rest_unavailable: its package is not installed"
            finally:
                sys.modules.pop("tests.rest_unit_unavailable_adapter", None)
        finally:
            E._ON_LOAD.pop()


class _RaisingModule:
    """A module whose attribute access raises EngineNotAvailable, as an adapter module does when
    its engine package is missing."""

    def __getattr__(self, item):
        _unavailable()


def test_on_load_sees_the_classes_loaded_before_and_after():
    with _registered({"rest_exact_loop": f"{HERE_MODULE}:_Exact",
                      "rest_exact_open": f"{HERE_MODULE}:_ExactOpen"}) as E:
        E.engine_class("rest_exact_loop")
        seen = []
        E.on_load(lambda name, cls: seen.append((name, cls)))
        try:
            assert ("rest_exact_loop", _Exact) in seen
            E.engine_class("rest_exact_open")
            assert seen[-1] == ("rest_exact_open", _ExactOpen)
        finally:
            E._ON_LOAD.pop()

        def refuse(name, cls):
            raise ValueError(f"refused {name}")

        E._CLASSES.pop("rest_exact_open")
        E._ON_LOAD.append(refuse)
        try:
            with pytest.raises(ValueError, match="^refused rest_exact_open$"):
                E.engine_class("rest_exact_open")
            assert "rest_exact_open" not in E._CLASSES
        finally:
            E._ON_LOAD.remove(refuse)


def test_capability_queries_and_instances():
    from crossval.engines.lagrangian_ import LagrangianEngine

    with _registered({"rest_exact_loop": f"{HERE_MODULE}:_Exact",
                      "rest_exact_locking": f"{HERE_MODULE}:_ExactLocking",
                      "rest_exact_open": f"{HERE_MODULE}:_ExactOpen",
                      "rest_missing_module": "no_such_module_xyz:X"}) as E:
        eng = E.get_engine("rest_exact_loop", PROTOTYPE, files="the files")
        assert type(eng) is _Exact and eng.params is PROTOTYPE and eng.files == "the files"
        assert E.get_engine("rest_exact_loop").params is PAPER
        assert E.get_engine("rest_exact_loop").files is None
        assert E.capabilities("rest_exact_open") is _ExactOpen.capabilities
        assert E.declares("rest_exact_loop", "closed_loop") is True
        assert E.declares("rest_exact_open", "closed_loop") is False
        assert E.declares("rest_missing_module", "exact_rolling") is False
        assert E.declares("nope", "exact_rolling") is False
        assert E.declares("mujoco", "friction") is True  # a value, as a bool
        assert E.engines_declaring("closed_loop", ["rest_exact_open", "rest_exact_locking",
                                                   "rest_missing_module", "rest_exact_loop"]) \
            == ("rest_exact_locking", "rest_exact_loop")
        assert E.engines_declaring("model_file_mutations") == ("pinocchio", "mujoco")
        avail = E.available_engines()
        assert list(avail) == list(E.engine_names())
        assert avail["rest_missing_module"].startswith("rest_missing_module: cannot load")
        assert avail["rest_exact_loop"] is None and avail["pinocchio"] is None
        assert E.available_engines(["rest_exact_open"]) == {"rest_exact_open": None}
        # the closed loop's exact comparator: exact, a plant, no gimbal lock; else the reference
        assert E.closed_loop_comparator() == "pinocchio"
        assert E.closed_loop_comparator(["lagrangian", "mujoco", "rest_exact_open",
                                         "rest_exact_locking", "rest_exact_loop"]) \
            == "rest_exact_loop"
        assert E.closed_loop_comparator(["rest_exact_loop", "pinocchio"]) == "pinocchio"
        assert E.closed_loop_comparator(["mujoco", "rest_exact_open", "rest_exact_locking"]) \
            == "lagrangian"
        assert E.closed_loop_comparator(["mujoco", "drake", "pybullet"]) == "lagrangian"
        assert E.closed_loop_comparator([]) == "lagrangian"
        model = LagrangianEngine(PROTOTYPE)
        assert E.as_model(model) is model
        loaded = E.as_model("lagrangian", PROTOTYPE)
        assert type(loaded) is LagrangianEngine and loaded.params is PROTOTYPE
        assert E.as_model("lagrangian").params is PAPER


# == lagrangian_.py ==============================================================================
def test_lagrangian_model_is_the_reference_lagrangian():
    from crossval.engines.lagrangian_ import LagrangianEngine

    p = PROTOTYPE.replace(b_motor=0.05)
    eng = LagrangianEngine(p, files="ignored")
    assert eng.params is p and LagrangianEngine().params is PAPER
    assert np.max(np.abs(eng.mass_matrix(Q) - L.mass_matrix(Q, p))) <= 1e-12
    assert np.max(np.abs(eng.bias(Q, QD) - L.coriolis(Q, QD, p) - L.gravity(Q, p))) <= 1e-12
    assert np.max(np.abs(eng.gravity(Q) - L.gravity(Q, p))) <= 1e-12
    assert abs(eng.energy(Q, QD) - L.energy(Q, QD, p)) <= 1e-12
    assert np.max(np.abs(eng.constraint_matrix(Q) - L.constraint_matrix(Q, p))) <= 1e-12
    assert np.max(np.abs(eng.gravity(Q) - L.gravity(Q, PAPER))) > 1e-3  # the params matter
    assert eng.settings() == {"integrator": "DOP853", "rtol": 1e-12, "atol": 1e-14}
    assert eng.versions() == {}


def test_lagrangian_facts_and_shell_pose():
    from crossval.engines.lagrangian_ import LagrangianEngine

    eng = LagrangianEngine(PROTOTYPE)
    alpha = [0.4, -0.3, 1.0, 2.5]
    f = eng.facts(alpha)
    assert f.total_mass == pytest.approx(PROTOTYPE.M + 4 * PROTOTYPE.m, abs=1e-14)
    assert np.array_equal(f.bob_positions, bob_positions(PROTOTYPE, np.array(alpha)))
    pytest.importorskip("pinocchio")
    from crossval.engines import get_engine

    diff = get_engine("pinocchio", PROTOTYPE).facts(np.array(alpha)).max_abs_difference(f)
    assert max(diff.values()) <= 1e-12, diff
    p, R = eng.shell_pose([0.3, 1.1, -0.4, 0.2, -0.1, 0, 0, 0, 0])
    assert np.array_equal(p, [0.2, -0.1, PROTOTYPE.R])
    cz, sz, cx, sx, c2, s2 = (math.cos(0.3), math.sin(0.3), math.cos(1.1), math.sin(1.1),
                              math.cos(-0.4), math.sin(-0.4))
    Rz1 = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    Rz2 = np.array([[c2, -s2, 0], [s2, c2, 0], [0, 0, 1]])
    assert np.max(np.abs(R - Rz1 @ Rx @ Rz2)) <= 1e-15


def test_lagrangian_simulate_is_the_reference_simulate():
    from crossval.engines.lagrangian_ import LagrangianEngine

    p = PROTOTYPE.replace(b_motor=0.1)
    q0 = np.array([0.0, 1.2, 0.0, 0.0, 0.0, 0.1, 0.2, 0.3, 0.4])
    qd0 = np.zeros(9)
    tr = LagrangianEngine(p).simulate((q0, qd0), 0.05, tau=TAU, n_samples=6, rtol=1e-10)
    ref = L.simulate((q0, qd0), 0.05, TAU, params=p, n_samples=6, rtol=1e-10)
    assert tr.t.size == 6 and np.max(np.abs(tr.q - ref.q)) <= 1e-12
    assert tr.settings["rtol"] == 1e-10
    assert LagrangianEngine(p).simulate((q0, qd0), 0.01).t.size == 501
    rk = LagrangianEngine(p).simulate((q0, qd0), 0.05, dt=0.01, n_samples=3, integrator="rk4")
    ref = L.simulate((q0, qd0), 0.05, None, params=p, dt=0.01, n_samples=3, integrator="rk4")
    assert not np.array_equal(rk.t, L.simulate((q0, qd0), 0.05, None, params=p, dt=0.005,
                                               integrator="rk4").t)
    assert np.array_equal(rk.t, ref.t) and np.max(np.abs(rk.qd - ref.qd)) <= 1e-12
    assert rk.settings == ref.settings


def test_lagrangian_plant_follows_the_reference_simulation():
    from crossval.engines.lagrangian_ import LagrangianEngine, LagrangianPlant

    p = PROTOTYPE.replace(b_motor=0.05, b_roll=0.02)
    eng = LagrangianEngine(p)
    q0 = np.array([0.2, 1.1, -0.3, 0.1, 0.2, 0.3, -0.5, 0.8, 1.4])
    qd0 = np.array([0.5, 0.2, -0.4, 0.3, -0.1, 0.6, 0.1, -0.2, 0.3])  # not rolling: projected
    with pytest.raises(ParameterError) as info:
        eng.closed_loop_plant(q0, qd0, dt=0.01, method="x")
    assert _one_line(info) == "lagrangian plant: no options (dt, method)"
    plant = eng.closed_loop_plant(q0, qd0)
    assert isinstance(plant, LagrangianPlant) and plant.params is p
    assert (plant.name, plant.dt, plant.nfev) == ("lagrangian", 0.0, 0)
    s0 = plant.state()
    assert s0.t == 0.0
    q_s, qd_s = s0.to_paper()
    assert np.max(np.abs(q_s - q0)) <= 1e-12
    assert np.max(np.abs(L.constraint_matrix(q0, p) @ qd_s)) <= 1e-12  # rolling after projection
    ref = L.simulate((q0, qd0), 0.2, TAU, params=p, n_samples=2)
    assert np.max(np.abs(ref.qd[0] - qd_s)) <= 1e-12  # the same projection as simulate's
    plant.advance(TAU, 0.2)
    n1 = plant.nfev
    assert n1 > 10
    s1 = plant.state()
    assert s1.t == pytest.approx(0.2, abs=1e-15)
    q1, qd1 = s1.to_paper()
    # the same integrator, tolerances and start as simulate's (measured equal to 2e-16)
    assert np.max(np.abs(q1 - ref.q[-1])) <= 1e-12 and np.max(np.abs(qd1 - ref.qd[-1])) <= 1e-12
    # the torque held for the next advance, from the state reached
    ref2 = L.simulate((q1, qd1), 0.01, -TAU, params=p, n_samples=2)
    plant.advance(list(-TAU), 0.01)
    q2, qd2 = plant.state().to_paper()
    assert plant.state().t == pytest.approx(0.21, abs=1e-15) and plant.nfev > n1
    assert np.max(np.abs(q2 - ref2.q[-1])) <= 1e-12 and np.max(np.abs(qd2 - ref2.qd[-1])) <= 1e-12
    with pytest.raises(ParameterError, match="^lagrangian plant: duration"):
        plant.advance(TAU, 0.0)
    with pytest.raises(ParameterError, match="^tau"):
        plant.advance(TAU[:3], 0.01)
    with pytest.raises(ParameterError, match="^q0"):
        eng.closed_loop_plant(q0[:8], qd0)
    with pytest.raises(ParameterError, match="^qd0"):
        eng.closed_loop_plant(q0, qd0[:8])
    settings = plant.settings()
    from crossval.lagrangian.compiled import backend

    assert settings == {"integrator": "DOP853 (scipy stepper, restarted at each advance)",
                        "rtol": 1e-12, "atol": 1e-14, "method": "kkt", "variant": "corrected",
                        "nfev": plant.nfev, "kkt_backend": backend(L._gen("corrected"))}
    # what the settings record is what runs: the KKT solve of the corrected variant
    assert plant._prob.method == "kkt" and plant._prob.gen is L._gen("corrected")


def test_lagrangian_plant_stops_at_gimbal_lock():
    from crossval.engines.lagrangian_ import LagrangianEngine

    eng = LagrangianEngine(PAPER)
    q0 = np.array([0.0, 0.02, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    # theta falling at 1 rad/s from 0.02, rolling (y rate = -R theta rate at phi = psi = 0)
    plant = eng.closed_loop_plant(q0, np.array([0, -1.0, 0, 0, 1.0, 0, 0, 0, 0]))
    plant.advance(np.zeros(4), 0.005)
    with pytest.raises(SingularConfiguration) as info:
        plant.advance(np.zeros(4), 0.05)
    assert _one_line(info) == ("lagrangian plant: gimbal lock of the z-x-z angles between "
                               "t = 0.005 and 0.055 s (|sin theta| < 0.001)")
    locked = eng.closed_loop_plant(np.array([0, 5e-4, 0, 0, 0, 0, 0, 0, 0.0]), np.zeros(9))
    with pytest.raises(SingularConfiguration) as info:
        locked.state()
    assert _one_line(info) == "lagrangian plant: gimbal lock at t = 0 s"
    near_pi = eng.closed_loop_plant(np.array([0, math.pi - 2e-3, 0, 0, 0, 0, 0, 0, 0.0]),
                                    np.zeros(9))
    assert near_pi.state().t == 0.0  # |sin theta| = 2e-3: not locked
    at_bound = np.array([0, math.asin(1e-3), 0, 0, 0, 0, 0, 0, 0.0])
    assert math.sin(at_bound[1]) == 1e-3
    assert eng.closed_loop_plant(at_bound, np.zeros(9)).state().t == 0.0  # not below: not locked


# == derivatives_.py =============================================================================
def _bound(engine: str) -> float:
    from crossval.checks.tolerances import TOLERANCES

    return TOLERANCES[("derivatives", engine, "*")].bound


def _engine(name: str, params):
    pytest.importorskip({"pinocchio": "pinocchio", "drake": "pydrake"}[name])
    from crossval.engines import get_engine

    return get_engine(name, params)


DAMPED = PROTOTYPE.replace(b_roll=0.3, b_motor=0.05)


@pytest.mark.parametrize("name", ["pinocchio", "drake"])
def test_engine_derivatives_match_the_exact_ones(name):
    from crossval.engines import derivatives_ as ED

    eng = _engine(name, DAMPED)
    tol = _bound(name)
    for locked, qd, tau in ((False, QD, TAU), (True, np.zeros(9), np.zeros(4)),
                            (True, QD, TAU)):
        got = ED.acceleration_derivatives(eng, Q, qd, tau, locked=locked)
        ref = XD.acceleration_derivatives(Q, qd, tau, DAMPED, locked=locked)
        for blk in ("qdd", "multipliers", "dqdd_dq", "dqdd_dqd", "dqdd_dtau", "dmult_dq",
                    "dmult_dqd", "dmult_dtau"):
            assert getattr(got, blk).shape == getattr(ref, blk).shape, blk
            assert _rel(getattr(got, blk), getattr(ref, blk)) <= tol, (locked, blk)
    got = ED.acceleration_derivatives(eng, Q, QD)  # tau defaults to zero, rolling
    ref = XD.acceleration_derivatives(Q, QD, np.zeros(4), DAMPED)
    assert got.multipliers.shape == (2,) and _rel(got.dqdd_dq, ref.dqdd_dq) <= tol
    terms, exact = ED.term_derivatives(eng, Q, QD), XD.terms(Q, QD, DAMPED)
    for blk in ("dM", "dh_dq", "dh_dqd"):
        assert terms[blk].shape == getattr(exact, blk).shape
        assert _rel(terms[blk], getattr(exact, blk)) <= tol, blk
    A_x, B_x = ED.linearization(eng, Q, QD, TAU)
    A_ref, B_ref = XD.state_matrices(XD.acceleration_derivatives(Q, QD, TAU, DAMPED))
    assert _rel(A_x, A_ref) <= tol and _rel(B_x, B_ref) <= tol
    A_l, _ = ED.linearization(eng, Q, np.zeros(9), locked=True)
    A_lref, _ = XD.state_matrices(XD.acceleration_derivatives(Q, np.zeros(9), np.zeros(4), DAMPED,
                                                              locked=True))
    assert _rel(A_l, A_lref) <= tol
    with pytest.raises(ParameterError, match=r"^tau: expected shape \(4,\)"):
        ED.acceleration_derivatives(eng, Q, QD, TAU[:3])
    with pytest.raises(ParameterError, match=r"^qd: expected shape \(9,\)"):
        ED.acceleration_derivatives(eng, Q, QD[:8])
    with pytest.raises(ParameterError, match=r"^q: expected shape \(9,\)"):
        ED.acceleration_derivatives(eng, Q[:8], QD)
    own = {"pinocchio": ED.pinocchio_acceleration_derivatives,
           "drake": ED.drake_acceleration_derivatives}[name]
    plain = own(eng, Q, QD)  # rolling, no torque, by default
    assert plain.multipliers.shape == (2,)
    assert _rel(plain.qdd, XD.acceleration_derivatives(Q, QD, np.zeros(4), DAMPED).qdd) <= tol
    with pytest.raises(ParameterError, match=r"^q: expected shape \(9,\)"):
        ED.term_derivatives(eng, Q[:8], QD)
    with pytest.raises(ParameterError, match=r"^qd: expected shape \(9,\)"):
        ED.term_derivatives(eng, Q, QD[:8])


def test_drake_terms_and_their_derivatives_in_paper_order():
    from crossval.engines import derivatives_ as ED

    eng = _engine("drake", PROTOTYPE)
    d = ED.drake_term_derivatives(eng, Q, QD)
    exact = XD.terms(Q, QD, PROTOTYPE)
    assert _rel(d["M"], exact.M) <= 1e-12 and _rel(d["h"], exact.h) <= 1e-12
    assert _rel(d["dM"], exact.dM) <= _bound("drake")
    # the AutoDiff plant is built once per adapter; a second adapter has its own
    first = ED._drake_ad(eng)
    assert ED._drake_ad(eng) is first
    other = _engine("drake", PROTOTYPE)
    assert ED._drake_ad(other)[0] is not first[0]


def test_pinocchio_free_derivatives_match_the_exact_ones():
    from crossval.engines import derivatives_ as ED

    eng = _engine("pinocchio", DAMPED)
    got = ED.pinocchio_free_derivatives(eng, Q, QD, TAU)
    ref = XD.free_acceleration_derivatives(Q, QD, TAU, DAMPED)
    tol = _bound("pinocchio")
    for blk in ("qdd", "dqdd_dq", "dqdd_dqd", "dqdd_dtau"):
        assert _rel(getattr(got, blk), getattr(ref, blk)) <= tol, blk
    assert got.multipliers.shape == (0,) and got.dmult_dq.shape == (0, 9)
    assert got.dmult_dqd.shape == (0, 9) and got.dmult_dtau.shape == (0, 4)
    zero = ED.pinocchio_free_derivatives(eng, Q, QD)
    ref0 = XD.free_acceleration_derivatives(Q, QD, np.zeros(4), DAMPED)
    assert _rel(zero.qdd, ref0.qdd) <= tol
    with pytest.raises(ParameterError, match="^tau"):
        ED.pinocchio_free_derivatives(eng, Q, QD, TAU[:2])


def test_an_engine_without_derivatives_is_named_in_one_line():
    from crossval.engines import derivatives_ as ED

    class Other:
        name = "other"

    for call in (ED.acceleration_derivatives, ED.term_derivatives, ED.linearization):
        with pytest.raises(ParameterError) as info:
            call(Other(), Q, QD)
        assert _one_line(info) == ("engine 'other': no derivatives here; engines with them: "
                                   "pinocchio, drake")
    with pytest.raises(ParameterError, match="^engine None: no derivatives here"):
        ED.acceleration_derivatives(object(), Q, QD)
    assert set(ED.DERIVATIVES) == {"pinocchio", "drake"}


# == adapter_mutants.py ==========================================================================
def test_the_planted_mujoco_bugs_write_what_they_say():
    pytest.importorskip("mujoco")
    from crossval.engines import adapter_mutants as AM
    from crossval.engines import get_engine

    assert AM.mutant_names() == ("quaternion_x_first", "world_body_velocity", "missing_coriolis",
                                 "flipped_rolling_sign")
    assert [AM.mutant_engine(n) for n in AM.mutant_names()] == ["mujoco", "mujoco", "mujoco",
                                                                "pinocchio"]
    f = C.paper_to_floating(Q, QD, PAPER.R)
    assert np.max(np.abs(f["W_omega"] - f["B_omega"])) > 0.1
    good = get_engine("mujoco", PAPER)
    good.set_state(Q, QD)
    quat = good.data.qpos[good._free_q + 3:good._free_q + 7].copy()

    bad = AM.mutant("quaternion_x_first", PAPER)
    bad.set_state(Q, QD)
    got = bad.data.qpos[bad._free_q + 3:bad._free_q + 7]
    assert np.array_equal(got, quat[[1, 2, 3, 0]])
    assert np.array_equal(bad.data.qpos[bad._free_q:bad._free_q + 3],
                          good.data.qpos[good._free_q:good._free_q + 3])

    bad = AM.mutant("world_body_velocity", PAPER)
    bad.set_state(Q, QD)
    assert np.max(np.abs(bad.data.qvel[bad._free_v + 3:bad._free_v + 6] - f["W_omega"])) <= 1e-15
    assert np.array_equal(bad.data.qvel[bad._free_v:bad._free_v + 3],
                          good.data.qvel[good._free_v:good._free_v + 3])

    bad = AM.mutant("missing_coriolis", PAPER)
    T, Td = C.paper_velocity_jacobian(Q), C.paper_velocity_jacobian_dot(Q, QD)
    dropped = T.T @ bad.floating_mass_matrix(Q) @ (Td @ QD)
    assert np.max(np.abs(dropped)) > 0.01
    ref = L.coriolis(Q, QD, PAPER) + L.gravity(Q, PAPER)
    assert np.max(np.abs(bad.bias(Q, QD) - (ref - dropped))) <= 1e-9
    assert np.max(np.abs(bad.bias(list(Q), list(QD)) - (ref - dropped))) <= 1e-9
    assert np.max(np.abs(good.bias(Q, QD) - ref)) <= 1e-9


def test_a_planted_mutant_loads_the_files_given(tmp_path):
    pytest.importorskip("mujoco")
    from crossval.engines import adapter_mutants as AM
    from crossval.engines.base import ModelFiles

    files = ModelFiles.written(PAPER, tmp_path)
    bad = AM.mutant("quaternion_x_first", PAPER, files=files)
    assert Path(bad.path) == files.mjcf and bad.params is PAPER
    assert Path(AM.mutant("world_body_velocity", PROTOTYPE).path) == \
        ModelFiles.committed(PROTOTYPE).mjcf


def test_the_planted_rolling_sign_moves_the_contact_to_the_top():
    pytest.importorskip("pinocchio")
    from crossval.engines import adapter_mutants as AM
    from crossval.engines import engine_class

    bad = AM.mutant("flipped_rolling_sign", PROTOTYPE)
    assert isinstance(bad, engine_class("pinocchio")) and bad.params is PROTOTYPE
    assert bad.CONTACT_OFFSET == 1.0 and engine_class("pinocchio").CONTACT_OFFSET == -1.0


def test_the_mutant_registry_decorator():
    from crossval.engines import adapter_mutants as AM

    def build(base):
        return base

    try:
        assert AM._register("rest_unit_mistake", "rest_engine")(build) is build
        assert AM._BUILDERS["rest_unit_mistake"] == ("rest_engine", build)
        assert AM.mutant_engine("rest_unit_mistake") == "rest_engine"
        assert AM.mutant_names()[-1] == "rest_unit_mistake"
    finally:
        AM._BUILDERS.pop("rest_unit_mistake", None)
