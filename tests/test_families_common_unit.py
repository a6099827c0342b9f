"""The families' shared helpers (crossval/families/common: figures, loaded, measures, results,
sweep_engines, sweep_planted_failures) against hand computations, independent formulas and the
real engines on tiny cases.

Each figure is built in the test and its drawn data read back from the matplotlib objects (or
from the SVG's figure data), compared with the values worked out here; every object a test
needs is built in its body (mutmut credits a fixture's work to the first test only).
"""

from __future__ import annotations

import json
import math
import re
from collections import OrderedDict

import numpy as np
import pytest
from matplotlib.colors import to_hex, to_rgb

from crossval.errors import ParameterError
from crossval.families.common import figures as draw
from crossval.families.common import loaded, measures, results
from crossval.families.common import sweep_engines as se
from crossval.families.common import sweep_planted_failures as spf
from crossval.foundations.params import PAPER

#: The registered engines compared with the reference, in registration order (crossval.engines'
#: BUILTIN table).
ENGINES = ("pinocchio", "mujoco", "pybullet", "drake")
#: The adapter mutants (crossval/engines/adapter_mutants.py's registrations) and their engines.
ADAPTER_MUTANTS = {"quaternion_x_first": "mujoco", "world_body_velocity": "mujoco",
                   "missing_coriolis": "mujoco", "flipped_rolling_sign": "pinocchio"}
#: What figures.py's constants are documented to be.
GREY, WORK_GREY, SHADE = "#777777", "#999999", "#808080"
PENDULUMS = ("#8c564b", "#e377c2", "#bcbd22", "#17becf")
SPARES = (("#9467bd", "--"), ("#393b79", "-."), ("#e7ba52", ":"), ("#e7298a", "-"))


def _rows(*rows) -> np.ndarray:
    """(2, 9) rows given by their first entries, the rest zero."""
    out = np.zeros((len(rows), 9))
    for k, r in enumerate(rows):
        out[k, :len(r)] = r
    return out


# --- measures.rowspace_distance ------------------------------------------------------------


def test_rowspace_distance_is_zero_for_one_row_space_in_two_bases():
    A = _rows((1, 2, 0, 3), (0, 1, 1, 0))
    B = np.array([[2.0, -1.0], [1.0, 3.0]]) @ A  # an invertible recombination of A's rows
    assert measures.rowspace_distance(A, A) < 1e-12
    assert measures.rowspace_distance(A, B) < 1e-12
    assert measures.rowspace_distance(1e-12 * A, 1e-12 * B) < 1e-12  # scale-free


def test_rowspace_distance_is_the_larger_of_the_two_directions():
    # span(e1, e2) against span(e1 + e3, e2 + e3): B's rows leave A's plane by e3, relative
    # residual 1/sqrt(2) each; A's rows leave B's plane (normal (1, 1, -1)/sqrt(3)) by 1/sqrt(3)
    A = _rows((1, 0, 0), (0, 1, 0))
    B = _rows((1, 0, 1), (0, 1, 1))
    assert measures.rowspace_distance(A, B) == pytest.approx(1 / math.sqrt(2), rel=1e-12)
    assert measures.rowspace_distance(B, A) == pytest.approx(1 / math.sqrt(2), rel=1e-12)
    # a row of length 2 twice: the residual is relative to the row's length
    C = _rows((1, 0, 0), (0, 2, 0))
    D = _rows((1, 0, 0), (0, 0, 3))
    assert measures.rowspace_distance(C, D) == pytest.approx(1.0, rel=1e-12)
    # one row tilted by 30 degrees out of the plane: sin(30 deg) = 1/2
    E = _rows((1, 0, 0), (0, math.cos(math.pi / 6), math.sin(math.pi / 6)))
    assert measures.rowspace_distance(A, E) == pytest.approx(0.5, rel=1e-12)


def test_rowspace_distance_is_infinite_below_rank_two_or_with_a_zero_row():
    A = _rows((1, 0, 0), (0, 1, 0))
    assert measures.rowspace_distance(_rows((1, 2, 0), (2, 4, 0)), A) == math.inf
    assert measures.rowspace_distance(np.zeros((2, 9)), A) == math.inf
    # rank 1 at a relative tolerance 1e-9: the second row's part off the first is 1e-10
    assert measures.rowspace_distance(_rows((1, 0, 0), (1, 1e-10, 0)), A) == math.inf
    assert measures.rowspace_distance(_rows((1, 0, 0), (1, 1e-7, 0)), A) < math.inf
    assert measures.rowspace_distance(A, _rows((1, 0, 0), (0, 0, 0))) == math.inf
    assert measures.rowspace_distance(A, _rows((0, 0, 0), (1, 0, 0))) == math.inf


# --- results.checks_matching ---------------------------------------------------------------


def test_checks_matching_keeps_the_checks_whose_fields_all_equal_in_order():
    checks = [{"quantity": "mass_matrix", "engine": "a", "area": "known"},
              {"quantity": "bias", "engine": "a"},
              {"quantity": "mass_matrix", "engine": "b"},
              {"quantity": "mass_matrix", "engine": "a", "area": "scenario"}]
    doc = {"checks": checks}
    assert results.checks_matching(doc, quantity="mass_matrix") == [checks[0], checks[2],
                                                                    checks[3]]
    assert results.checks_matching(doc, quantity="mass_matrix", engine="a") == [checks[0],
                                                                                checks[3]]
    assert results.checks_matching(doc, area="known") == [checks[0]]
    assert results.checks_matching(doc, area=None) == [checks[1], checks[2]]  # absent = None
    assert results.checks_matching(doc) == checks
    assert results.checks_matching(doc, engine="c") == []


# --- loaded --------------------------------------------------------------------------------


def test_worker_engine_loads_each_model_once_per_parameters(monkeypatch):
    monkeypatch.setattr(loaded, "_LOADED", {})
    a = loaded.worker_engine("lagrangian", PAPER)
    assert a.name == "lagrangian" and a.params == PAPER
    assert loaded.worker_engine("lagrangian", PAPER) is a
    other = PAPER.replace(R=1.5, name="other")
    b = loaded.worker_engine("lagrangian", other)
    assert b is not a and b.params == other
    assert loaded.worker_engine("lagrangian", other) is b
    assert loaded.worker_engine("lagrangian", PAPER) is a


def test_engine_table_lists_the_reference_then_every_engine_with_why_not():
    table = loaded.engine_table(("pinocchio", "drake"), {"mujoco": "mujoco: not installed"})
    assert list(table) == ["lagrangian", *ENGINES]
    ref = table["lagrangian"]
    assert (ref["ran"], ref["reason"], ref["kind"]) == (True, "", "reference")
    assert set(ref) == {"ran", "reason", "kind", "color", "linestyle", "lift_off_by", "notes"}
    assert isinstance(ref["notes"], list) and isinstance(ref["color"], str)
    pin = table["pinocchio"]
    assert (pin["ran"], pin["reason"], pin["kind"]) == (True, "", "exact")
    assert (pin["color"], pin["linestyle"]) == ("#1f77b4", "--")
    assert pin["exact_rolling"] is True and pin["contact"] is False
    assert isinstance(pin["notes"], list) and pin["lift_off_by"] == "normal_force"
    drake = table["drake"]
    assert (drake["ran"], drake["kind"], drake["color"], drake["linestyle"]) == (
        True, "contact", "#ff7f0e", "-")
    assert drake["lift_off_by"] == "height"
    assert table["mujoco"] == {"ran": False, "reason": "mujoco: not installed"}
    assert table["pybullet"] == {"ran": False, "reason": "not selected"}


# --- sweep_planted_failures ------------------------------------------------------------------


def test_the_adapter_mutants_and_what_each_mutation_is_described_as():
    assert set(spf.adapter_mutants()) == set(ADAPTER_MUTANTS)
    described = spf.describe_mutations()
    assert list(described) == [*spf.adapter_mutants(), "bob_mass:ENGINE"]
    assert described["flipped_rolling_sign"] == (
        "no-slip constraint written at +R e_z instead of -R e_z (sign of R flipped) "
        "(in the pinocchio adapter)")
    assert described["missing_coriolis"] == (
        "MuJoCo bias in paper coordinates without the T^T M Tdot qd Coriolis term "
        "(in the mujoco adapter)")
    assert described["bob_mass:ENGINE"] == "ENGINE's model files written with bob mass 1.05 m"


def test_an_adapter_mutant_outside_the_catalogue_is_described_by_its_name(monkeypatch):
    from crossval.checks.mistake_catalogue import MISTAKES
    from crossval.engines import adapter_mutants

    assert "unlisted_mutant" not in MISTAKES
    monkeypatch.setitem(adapter_mutants._BUILDERS, "unlisted_mutant", ("drake", lambda base: base))
    described = spf.describe_mutations()
    assert described["unlisted_mutant"] == "unlisted_mutant (in the drake adapter)"
    assert spf.is_adapter_mutant("unlisted_mutant") and spf.mutated_engine("unlisted_mutant") == \
        "drake"


def test_check_mutation_accepts_the_known_ones_and_names_what_is_wrong():
    for ok in (None, "missing_coriolis", "flipped_rolling_sign", "bob_mass:mujoco",
               "bob_mass:drake"):
        assert spf.check_mutation(ok) is None
    known = ", ".join(ENGINES)
    with pytest.raises(ParameterError) as e:
        spf.check_mutation("bob_mass:nope")
    assert str(e.value) == f"mutation: 'bob_mass:nope' names no registered engine; known: {known}"
    with pytest.raises(ParameterError) as e:
        spf.check_mutation("bob_mass:lagrangian")  # the reference is no engine to plant in
    assert str(e.value).startswith("mutation: 'bob_mass:lagrangian' names no registered")
    everything = ", ".join([*spf.adapter_mutants(), "bob_mass:ENGINE"])
    for bad, shown in (("nope", "'nope'"), ("bob_mass", "'bob_mass'"), (3, "3"),
                       ("xbob_mass:mujoco", "'xbob_mass:mujoco'")):
        with pytest.raises(ParameterError) as e:
            spf.check_mutation(bad)
        assert str(e.value) == f"mutation: unknown mutation {shown}; known: {everything}"


def test_mutated_engine_file_params_and_is_adapter_mutant():
    assert spf.mutated_engine(None) is None
    assert spf.mutated_engine("bob_mass:drake") == "drake"
    for name, engine in ADAPTER_MUTANTS.items():
        assert spf.mutated_engine(name) == engine
        assert spf.is_adapter_mutant(name) is True
        assert spf.file_params(PAPER, name) == PAPER
    assert spf.is_adapter_mutant(None) is False
    assert spf.is_adapter_mutant("bob_mass:mujoco") is False
    assert spf.is_adapter_mutant("nope") is False
    assert spf.file_params(PAPER, None) == PAPER
    heavy = spf.file_params(PAPER, "bob_mass:mujoco")
    assert heavy.m == pytest.approx(0.25 * 1.05, rel=1e-12)
    assert heavy.replace(m=PAPER.m) == PAPER  # nothing else changed


# --- sweep_engines ---------------------------------------------------------------------------


def _loadable() -> tuple[str, ...]:
    """The engines whose adapter class imports, found by importing each here."""
    from crossval.engines import engine_class
    from crossval.errors import EngineNotAvailable

    out = []
    for name in ENGINES:
        try:
            engine_class(name)
        except EngineNotAvailable:
            continue
        out.append(name)
    return tuple(out)


def test_resolve_engines_by_default_and_by_name():
    assert se.default_engines() == _loadable()
    assert se.resolve_engines() == _loadable()
    assert se.resolve_engines(None) == _loadable()
    assert se.resolve_engines(["mujoco", "pinocchio", "mujoco"]) == ("mujoco", "pinocchio")
    assert se.resolve_engines(("drake",)) == ("drake",)
    known = ", ".join(ENGINES)
    with pytest.raises(ParameterError) as e:
        se.resolve_engines(["mujoco", "nope"])
    assert str(e.value) == f"engines: unknown engine(s) ['nope']; known: {known}"
    with pytest.raises(ParameterError) as e:
        se.resolve_engines([])
    assert str(e.value) == f"engines: unknown engine(s) []; known: {known}"


def test_resolve_engines_when_no_registered_engine_loads(monkeypatch):
    import crossval.engines as registry

    # a registry of the reference and two plugins whose modules are not installed
    table = {"lagrangian": registry.BUILTIN_MODELS["lagrangian"],
             "ghost": "crossval_no_such_module:Ghost", "shade": "crossval_no_such_module:Shade"}
    monkeypatch.setattr(registry, "registry", lambda: table)
    assert se.default_engines() == ()
    with pytest.raises(ParameterError) as e:
        se.resolve_engines()
    msg = str(e.value)
    assert msg.startswith("engines: no registered engine loads (ghost: ghost: cannot load "
                          "crossval_no_such_module:Ghost (")
    assert "; shade: shade: cannot load crossval_no_such_module:Shade (" in msg
    assert msg.endswith(")")


def test_model_params_drop_the_damping_only():
    assert se.model_params(PAPER) is PAPER
    for damped in (PAPER.replace(b_motor=0.1), PAPER.replace(b_roll=0.2),
                   PAPER.replace(b_motor=0.1, b_roll=0.2)):
        plain = se.model_params(damped)
        assert (plain.b_motor, plain.b_roll) == (0.0, 0.0)
        assert plain == PAPER


def test_model_files_are_the_committed_ones_for_a_preset_else_written_once():
    from pathlib import Path

    files = se.model_files(PAPER)
    models = Path(__file__).resolve().parent.parent / "models"
    assert files.mjcf.resolve().parent.parent == models or models in files.mjcf.resolve().parents
    other = PAPER.replace(R=1.3, name="files_once")
    written = se.model_files(other)
    assert models not in written.mjcf.resolve().parents and written.mjcf.exists()
    assert 'size="1.3' in written.mjcf.read_text() or "1.3" in written.mjcf.read_text()
    assert se.model_files(other) is written


def test_the_cache_loads_once_and_copies_for_the_damping(monkeypatch):
    monkeypatch.setattr(se, "_ENGINE_CACHE", OrderedDict())
    base = se.get_cached_engine("lagrangian", PAPER)
    assert base.name == "lagrangian" and base.params == PAPER
    assert se.get_cached_engine("lagrangian", PAPER) is base
    d1, d2 = PAPER.replace(b_motor=0.1), PAPER.replace(b_motor=0.2)
    c1 = se.get_cached_engine("lagrangian", d1)
    assert c1 is not base and c1.params == d1 and base.params == PAPER
    assert se.get_cached_engine("lagrangian", d1) is c1  # no new copy for the same damping
    c1.lazily_set = "carried"  # what an adapter sets on itself goes on to the next copy
    c2 = se.get_cached_engine("lagrangian", d2)
    assert c2.params == d2 and c2.lazily_set == "carried"
    assert list(se._ENGINE_CACHE) == [("lagrangian", PAPER, None)]
    entry = se._ENGINE_CACHE[("lagrangian", PAPER, None)]
    assert entry.engine is base and entry.copies == [c1, c2]
    assert se.get_cached_engine("lagrangian", PAPER) is not base  # a copy back to no damping
    assert len(entry.copies) == 3 and entry.copies[-1].params == PAPER


def test_the_cache_plants_a_mutation_only_in_its_engine(monkeypatch):
    monkeypatch.setattr(se, "_ENGINE_CACHE", OrderedDict())
    q = np.linspace(0.1, 0.5, 9)
    qd = np.full(9, 0.5)
    plain = se.get_cached_engine("mujoco", PAPER)
    assert se.get_cached_engine("lagrangian", PAPER, "missing_coriolis") is \
        se.get_cached_engine("lagrangian", PAPER)  # not lagrangian's mutation
    coriolis = se.get_cached_engine("mujoco", PAPER, "missing_coriolis")
    assert coriolis is not plain and coriolis.params == PAPER
    assert np.abs(coriolis.bias(q, qd) - plain.bias(q, qd)).max() > 1e-3
    assert se.get_cached_engine("mujoco", PAPER, "bob_mass:drake") is plain
    heavy = se.get_cached_engine("mujoco", PAPER, "bob_mass:mujoco")
    assert heavy.params.m == PAPER.m  # the adapter is told m
    # translation block of M: M + 4 m; the mutated files hold bobs of 1.05 m
    assert plain.mass_matrix(q)[3, 3] == pytest.approx(1.0 + 4 * 0.25, rel=1e-9)
    assert heavy.mass_matrix(q)[3, 3] == pytest.approx(1.0 + 4 * 0.25 * 1.05, rel=1e-9)
    assert set(se._ENGINE_CACHE) == {("mujoco", PAPER, None), ("lagrangian", PAPER, None),
                                     ("mujoco", PAPER, "missing_coriolis"),
                                     ("mujoco", PAPER, "bob_mass:mujoco")}


def test_the_cache_keeps_the_latest_used_and_closes_what_it_drops(monkeypatch):
    monkeypatch.setattr(se, "_ENGINE_CACHE", OrderedDict())
    monkeypatch.setattr(se, "_ENGINE_CACHE_SIZE", 2)
    p1, p2, p3 = (PAPER.replace(R=r, name=f"lru{k}") for k, r in enumerate((1.1, 1.2, 1.3)))
    e1 = se.get_cached_engine("lagrangian", p1)
    se.get_cached_engine("lagrangian", p2.replace(b_roll=0.1))
    dropped = se._ENGINE_CACHE[("lagrangian", p2, None)]
    assert len(dropped.copies) == 1
    assert se.get_cached_engine("lagrangian", p1) is e1  # p1 used last: p2 is the oldest
    se.get_cached_engine("lagrangian", p3)
    assert list(se._ENGINE_CACHE) == [("lagrangian", p1, None), ("lagrangian", p3, None)]
    assert dropped.copies == []  # closed
    assert se.get_cached_engine("lagrangian", p1) is e1
    assert list(se._ENGINE_CACHE) == [("lagrangian", p3, None), ("lagrangian", p1, None)]


def test_a_dropped_engine_is_closed(monkeypatch):
    import pybullet

    monkeypatch.setattr(se, "_ENGINE_CACHE", OrderedDict())
    monkeypatch.setattr(se, "_ENGINE_CACHE_SIZE", 1)
    first = se.get_cached_engine("pybullet", PAPER)
    cid = first.cid
    assert pybullet.isConnected(cid)
    second = se.get_cached_engine("pybullet", PAPER.replace(R=1.2, name="pb_lru"))
    assert not pybullet.isConnected(cid) and first.cid is None  # disconnected when dropped
    cid = second.cid
    se.drop_cached()
    assert not pybullet.isConnected(cid) and list(se._ENGINE_CACHE) == []


def test_drop_cached_forgets_one_models_engines_or_all(monkeypatch):
    monkeypatch.setattr(se, "_ENGINE_CACHE", OrderedDict())
    other = PAPER.replace(R=1.4, name="drop")
    se.get_cached_engine("lagrangian", PAPER.replace(b_motor=0.3))
    se.get_cached_engine("mujoco", PAPER)
    se.get_cached_engine("lagrangian", other)
    gone = se._ENGINE_CACHE[("lagrangian", PAPER, None)]
    se.drop_cached(PAPER.replace(b_roll=0.5))  # the damping does not matter
    assert list(se._ENGINE_CACHE) == [("lagrangian", other, None)]
    assert gone.copies == []
    se.get_cached_engine("mujoco", PAPER)
    se.drop_cached()
    assert list(se._ENGINE_CACHE) == []


def test_closing_a_cached_engine_is_best_effort():
    class Failing:
        def close(self):
            raise RuntimeError("already closed")

    entry = se._Loaded(Failing(), copies=[1, 2])
    se._close(entry)
    assert entry.copies == []


# --- figures: colours and styles -------------------------------------------------------------


def _dist(a: str, b: str) -> float:
    return math.dist([255 * v for v in to_rgb(a)], [255 * v for v in to_rgb(b)])


def test_distance_and_distinct_are_rgb_euclidean_at_least_60():
    assert draw.distance("#000000", "#ffffff") == pytest.approx(255 * math.sqrt(3), rel=1e-12)
    assert draw.distance("#ff0000", "#00ff00") == pytest.approx(255 * math.sqrt(2), rel=1e-12)
    assert draw.distance("#102030", "#102030") == 0.0
    assert draw.distance("#000000", "#030400") == pytest.approx(5.0, rel=1e-12)
    assert draw.distinct("#000000", ["#3c0000"])  # exactly 60
    assert not draw.distinct("#000000", ["#3b0000"])  # 59
    assert not draw.distinct("#000000", ["#ffffff", "#3b0000"])
    assert draw.distinct("#000000", ["#ffffff", "#3c0000"])
    assert draw.distinct("#000000", [])


def _expected_style(engines: dict, name: str) -> tuple[str, str]:
    """style()'s documented rule, worked out here: declared pair unless near a reserved or an
    earlier model's colour, then the first spare near none taken."""
    taken = [GREY, WORK_GREY, SHADE, *PENDULUMS]
    order = list(engines) + ([] if name in engines else [name])
    for n in order:
        e = engines.get(n, {})
        c, ls = e.get("color"), e.get("linestyle", "-")
        if c and all(_dist(c, t) >= 60 for t in taken):
            pick = (c, ls)
        else:
            pick = next((s for s in SPARES if all(_dist(s[0], t) >= 60 for t in taken)),
                        SPARES[0])
        if n == name:
            return pick
        taken.append(pick[0])
    raise AssertionError


def test_style_keeps_a_declared_pair_unless_its_colour_is_taken():
    engines = {"blue": {"color": "#1f77b4", "linestyle": ":"},
               "grey": {"color": "#7a7a7a", "linestyle": "-"},  # near the neutral grey
               "blue2": {"color": "#2077b0", "linestyle": "--"},  # near blue
               "nostyle": {"color": "#d62728"},
               "nocolour": {"linestyle": "-."}}
    assert draw.style(engines, "blue") == ("#1f77b4", ":")
    assert draw.style(engines, "nostyle") == ("#d62728", "-")
    assert draw.style(engines, "grey") == SPARES[0]
    assert draw.style(engines, "blue2") == SPARES[1]
    assert draw.style(engines, "nocolour") == SPARES[2]
    assert draw.style(engines, "unknown") == SPARES[3]  # after every model of the table
    for name in [*engines, "unknown"]:
        assert draw.style(engines, name) == _expected_style(engines, name)
    # every spare taken: the default style
    full = {f"s{k}": {"color": c, "linestyle": ls} for k, (c, ls) in enumerate(SPARES)}
    full["late"] = {"color": SPARES[1][0]}
    assert draw.style(full, "late") == SPARES[0]
    assert draw.style({}, "alone") == SPARES[0]
    # a model the table lacks comes after its models: the first spare is taken by one
    assert draw.style({"purple": {"color": SPARES[0][0]}}, "late") == SPARES[1]
    assert draw.style({"purple": {"color": SPARES[0][0]}}, "purple") == (SPARES[0][0], "-")
    # a spare near a model's declared colour is passed over
    near = {"purple": {"color": "#9468bd", "linestyle": "-"}, "grey": {"color": GREY}}
    assert draw.style(near, "grey") == SPARES[1]


def test_four_models_without_a_declared_colour_get_four_styles_of_their_own():
    names = ("a", "b", "c", "d")
    styles = [draw.style({n: {} for n in names}, n) for n in names]
    colours = [c for c, _ in styles]
    assert len(set(styles)) == 4, styles
    reserved = [GREY, WORK_GREY, SHADE, *PENDULUMS]
    for k, c in enumerate(colours):
        assert all(_dist(c, r) >= 60 for r in reserved), c
        assert all(_dist(c, o) >= 60 for o in colours[:k]), (c, colours[:k])
    assert [draw.style({n: {} for n in names}, n) for n in names] == list(draw.SPARE_STYLES)


def test_plot_model_draws_in_the_models_style_and_marks_its_line():
    fig, ax = draw.subplots("unit-plot-model", 1, figsize=(3, 2))
    engines = {"a": {"color": "#d62728", "linestyle": ":"}}
    ln = draw.plot_model(ax, [0, 1, 2], [3, 4, 5], engines, "a")
    assert (to_hex(ln.get_color()), ln.get_linestyle(), ln.get_linewidth()) == ("#d62728", ":",
                                                                                1.2)
    assert ln.get_label() == "a" and ln._cv_model == "a"
    assert list(ln.get_xdata()) == [0, 1, 2] and list(ln.get_ydata()) == [3, 4, 5]
    assert ax.lines[-1] is ln
    named = draw.plot_model(ax, [0, 1], [0, 1], engines, "a", label="a (faded)", lw=2.5, ls="-",
                            alpha=0.3)
    assert named.get_label() == "a (faded)" and named.get_linewidth() == 2.5
    assert named.get_linestyle() == "-" and named.get_alpha() == 0.3
    quiet = draw.plot_model(ax, [0, 1], [0, 1], engines, "a", label=False)
    assert quiet.get_label().startswith("_") and quiet._cv_model == "a"
    assert draw.plot_model(ax, [0, 1], [0, 1], engines, "a", label="").get_label().startswith("_")
    draw.to_svg(fig, "plot")


def test_of_kind_keeps_the_series_of_those_kinds():
    engines = {"r": {"kind": "reference"}, "e": {"kind": "exact"}, "c": {"kind": "contact"}}
    series = {"r": 1, "e": 2, "c": 3, "x": 4}
    assert draw.of_kind(series, engines, "exact", "contact") == {"e": 2, "c": 3}
    assert draw.of_kind(series, engines, "reference") == {"r": 1}
    assert draw.of_kind(series, engines) == {}


def test_pyplot_sets_the_agg_backend_and_the_figure_style():
    import matplotlib

    matplotlib.rcdefaults()
    plt = draw.pyplot()
    rc = plt.rcParams
    assert matplotlib.get_backend().lower() == "agg"
    want = {"svg.hashsalt": "crossval", "font.size": 9.0, "axes.grid": True, "grid.alpha": 0.3,
            "svg.fonttype": "none", "legend.fontsize": 9.0, "legend.frameon": False,
            "axes.titlesize": 9.0, "axes.labelsize": 9.0, "xtick.labelsize": 9.0,
            "ytick.labelsize": 9.0, "font.family": ["DejaVu Sans"]}
    for key, value in want.items():
        assert rc[key] == value, key
    matplotlib.rcdefaults()
    draw.prepare()
    assert rc["svg.hashsalt"] == "crossval" and rc["font.size"] == 9.0


# --- figures: tick labels and log axes -------------------------------------------------------


@pytest.mark.parametrize("label, plain", [
    ("$\\mathdefault{10^{-5}}$", "10\u207b\u2075"),
    ("$\\mathdefault{10^{0}}$", "10\u2070"),
    ("$\\mathdefault{10^{12}}$", "10\u00b9\u00b2"),
    ("$\\mathdefault{2\\times10^{-5}}$", "2\u00d710\u207b\u2075"),
    ("$\\mathdefault{-10^{3}}$", "\u221210\u00b3"),
    ("$\\mathdefault{-2.5\\times10^{4}}$", "\u22122.5\u00d710\u2074"),
    ("$\\mathdefault{0.5}$", "0.5"),
    ("$\\mathdefault{-0.5}$", "\u22120.5"),
    ("$\\mathdefault{1e-05}$", "1e\u221205"),
    ("$\\mathdefault{x^{2}}$", "$\\mathdefault{x^{2}}$"),
    ("$\\mathdefault{10^{-5}}$ s", "$\\mathdefault{10^{-5}}$ s"),
    ("10^{-5}", "10^{-5}"),
    ("", ""),
    ("0.25", "0.25"),
])
def test_plain_tick_label(label, plain):
    assert draw.plain_tick_label(label) == plain


def test_log_axes_label_their_ticks_as_matplotlib_in_plain_text():
    from matplotlib.ticker import LogFormatterSciNotation

    fig, a0 = draw.subplots("unit-log", 1, figsize=(3, 2))
    other, a1 = draw.subplots("unit-log-x", 1, figsize=(3, 2))
    axes = (a0, a1)
    draw.log_y(axes[0])
    draw.log_x(axes[1])
    assert (axes[0].get_yscale(), axes[0].get_xscale()) == ("log", "linear")
    assert (axes[1].get_xscale(), axes[1].get_yscale()) == ("log", "linear")
    for axis in (axes[0].yaxis, axes[1].xaxis):
        major, minor = axis.get_major_formatter(), axis.get_minor_formatter()
        for fmt in (major, minor):
            assert isinstance(fmt, LogFormatterSciNotation) and fmt._base == 10.0
            assert fmt.labelOnlyBase is False
        assert major(1e-5) == "10\u207b\u2075" and major(1000.0) == "10\u00b3"
        assert minor(2e-5) == "2\u00d710\u207b\u2075"
    axes[0].set_ylim(1e-6, 1e-2)
    fig.canvas.draw()
    assert [t.get_text() for t in axes[0].get_yticklabels()
            if 1e-6 <= t.get_position()[1] <= 1e-2] == [
        "10\u207b\u2076", "10\u207b\u2075", "10\u207b\u2074", "10\u207b\u00b3", "10\u207b\u00b2"]
    draw.to_svg(fig, "log")
    draw.to_svg(other, "log")


# --- figures: layout -------------------------------------------------------------------------


def test_fit_puts_fixed_margins_around_the_axes():
    fig, ax = draw.subplots("unit-fit", 1, figsize=(4.0, 3.0))
    # the default subplot box: 0.125-0.9 of the width, 0.11-0.88 of the height
    w_ax, h_ax = 0.775 * 4.0, 0.77 * 3.0
    draw.fit(fig)
    w, h = fig.get_size_inches()
    assert w == pytest.approx(0.85 + w_ax + 0.1, rel=1e-12)
    assert h == pytest.approx(0.55 + h_ax + 0.14, rel=1e-12)
    box = ax.get_position()
    assert box.x0 * w == pytest.approx(0.85, rel=1e-12)
    assert box.y0 * h == pytest.approx(0.55, rel=1e-12)
    assert box.width * w == pytest.approx(w_ax, rel=1e-12)
    assert box.height * h == pytest.approx(h_ax, rel=1e-12)
    draw.fit(fig, left=0.5, bottom=0.25, top=0.3, right=0.2)
    w, h = fig.get_size_inches()
    assert (w, h) == (pytest.approx(0.5 + w_ax + 0.2, rel=1e-12),
                      pytest.approx(0.25 + h_ax + 0.3, rel=1e-12))
    box = ax.get_position()
    assert (box.x0 * w, box.y0 * h) == (pytest.approx(0.5, rel=1e-12),
                                        pytest.approx(0.25, rel=1e-12))
    draw.to_svg(fig, "fit", tight=False)


def test_fit_makes_room_for_a_legend_beside_and_below_the_axes():
    fig, ax = draw.subplots("unit-fit-legend", 1, figsize=(4.0, 1.2))
    for k in range(12):  # a legend taller than the axes
        ax.plot([0, 1], [k, k], label=f"line {k}")
    draw.legend(ax)
    draw.fit(fig)
    w, h = fig.get_size_inches()
    e = ax.get_legend().get_window_extent(fig.canvas.get_renderer())
    assert e.x1 / fig.dpi + 0.1 == pytest.approx(w, abs=1e-6)  # the legend, then PAD
    assert e.y0 / fig.dpi == pytest.approx(0.1, abs=1e-6)  # PAD under the legend
    assert h > 0.55 + 0.77 * 1.2 + 0.14 + 0.05
    box = ax.get_position()
    assert box.x0 * w == pytest.approx(0.85, rel=1e-9)
    assert box.height * h == pytest.approx(0.77 * 1.2, rel=1e-9)
    draw.to_svg(fig, "legend", tight=False)

    fig, ax = draw.subplots("unit-fit-legend-top", 1, figsize=(4.0, 2.0))
    ax.plot([0, 1], [0, 1], label="one")
    draw.legend(ax)
    draw.fit(fig, top=0.0)  # the legend's top (the axes') then PAD above it
    w, h = fig.get_size_inches()
    e = ax.get_legend().get_window_extent(fig.canvas.get_renderer())
    assert e.y1 / fig.dpi + 0.1 == pytest.approx(h, abs=1e-6)
    assert h == pytest.approx(0.55 + 0.77 * 2.0 + 0.1, rel=1e-9)
    draw.to_svg(fig, "legend", tight=False)


def test_fit_keeps_two_axes_in_place_and_an_equal_aspect_box_as_drawn():
    fig, (top, bottom) = draw.subplots("unit-fit-two", 2, figsize=(4.0, 4.0))
    b_top, b_bot = top.get_position(), bottom.get_position()
    draw.fit(fig)
    w, h = fig.get_size_inches()
    gap = (b_top.y0 - b_bot.y1) * 4.0
    assert h == pytest.approx(0.55 + (b_top.y1 - b_bot.y0) * 4.0 + 0.14, rel=1e-12)
    nt, nb = top.get_position(), bottom.get_position()
    assert (nt.y0 - nb.y1) * h == pytest.approx(gap, rel=1e-12)
    assert nb.y0 * h == pytest.approx(0.55, rel=1e-12)
    draw.to_svg(fig, "two", tight=False)

    fig, ax = draw.subplots("unit-fit-equal", 1, figsize=(4.0, 3.0))
    ax.plot([0, 1], [0, 0.25])
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 0.25)
    ax.set_aspect("equal", adjustable="box")
    draw.fit(fig)
    w, h = fig.get_size_inches()
    box = ax.get_position()
    # the drawn box: as wide as the subplot (3.1 in), a quarter as tall
    assert box.width * w == pytest.approx(0.775 * 4.0, rel=1e-9)
    assert box.height * h == pytest.approx(0.775 * 4.0 / 4, rel=1e-9)
    assert h == pytest.approx(0.55 + 0.775 + 0.14, rel=1e-9)
    draw.to_svg(fig, "equal", tight=False)


def test_legend_is_beside_the_axes_and_none_without_handles():
    fig, ax = draw.subplots("unit-legend", 1, figsize=(3, 2))
    draw.legend(ax)
    assert ax.get_legend() is None
    ax.plot([0, 1], [0, 1], label="a")
    ax.plot([0, 1], [1, 0], label="_hidden")
    draw.legend(ax, title="models")
    leg = ax.get_legend()
    assert [t.get_text() for t in leg.get_texts()] == ["a"]
    assert leg._loc == 2 and leg.get_title().get_text() == "models"  # 2: "upper left"
    anchor = leg.get_bbox_to_anchor().transformed(ax.transAxes.inverted())
    assert (anchor.x0, anchor.y0) == (pytest.approx(1.01), pytest.approx(1.0))
    assert leg.borderaxespad == 0.0 and leg.handlelength == 2.6
    from matplotlib.lines import Line2D

    draw.legend(ax, [Line2D([], [], label="given")])
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["given"]
    draw.to_svg(fig, "legend")


def test_few_x_ticks_and_array():
    fig, ax = draw.subplots("unit-ticks", 1, figsize=(3, 2))
    ax.set_xlim(0, 1)
    draw.few_x_ticks(ax)
    assert list(ax.get_xticks()) == pytest.approx([0, 0.25, 0.5, 0.75, 1.0])
    draw.few_x_ticks(ax, nbins=2)
    assert list(ax.get_xticks()) == pytest.approx([0, 0.5, 1.0])
    ax.set_xlim(0, 0.7)
    assert list(ax.get_xticks()) == pytest.approx([0, 0.5, 1.0])  # steps 1, 2, 2.5, 5, 10
    draw.to_svg(fig, "ticks")
    assert draw.array([1, 2]).dtype == float
    a = draw.array([1, None, 2.5, 0])
    assert a.dtype == float and a[0] == 1.0 and math.isnan(a[1]) and list(a[2:]) == [2.5, 0.0]


# --- figures: what a figure reports and its SVG ----------------------------------------------


def _metadata(svg: str) -> dict:
    import html

    m = re.search(r'<metadata class="cv-figure-data">(.*?)</metadata>', svg, flags=re.S)
    return json.loads(html.unescape(m.group(1)))


def test_figure_data_reports_every_axes_line_and_span():
    fig, (a0, a1) = draw.subplots("unit-data", 2, figsize=(4.0, 3.0))
    engines = {"m": {"color": "#d62728", "linestyle": ":"}}
    draw.plot_model(a0, [0, 1, 2], [1, 2, 3], engines, "m")
    mark = a0.plot([1.0], [2.0], "x", color="#00ff00")[0]
    mark._cv_of = "m"
    dashed = a1.plot([0, 1], [0, 1], color="k", ls="--", label="plain")[0]
    dashed._cv_dash = "(0, (4, 2))"
    a1.plot([0, 1], [1, 0], color="k", ls="-.")
    draw.shade(a1, 0.2, 0.4)
    a1.axvspan(0.5, 0.6, color="#ff0000")  # not a shaded span of draw.shade
    a0.set_xlabel("t (s)")
    a0.set_ylabel("v (m/s)")
    a1.set_title("title")
    a1.set_yscale("log")
    a1.set_ylim(0.1, 10)
    draw.facts(fig, cut=True)
    data = draw.figure_data(fig)
    assert data["width_pt"] == pytest.approx(4.0 * 72, rel=1e-12)
    assert data["facts"] == {"cut": True}
    ax0, ax1 = data["axes"]
    assert (ax0["id"], ax1["id"]) == ("cv-axes-0", "cv-axes-1")
    assert (ax0["xlabel"], ax0["ylabel"], ax0["title"]) == ("t (s)", "v (m/s)", "")
    assert (ax1["title"], ax1["yscale"], ax1["xscale"]) == ("title", "log", "linear")
    assert ax1["ylim"] == pytest.approx([0.1, 10])
    assert ax0["xlim"] == pytest.approx(list(a0.get_xlim()))
    assert ax0["lines"] == [
        {"gid": None, "label": "m", "model": "m", "of": None, "color": "#d62728", "dash": ":",
         "marker": "None", "n": 3},
        {"gid": None, "label": "_child1", "model": None, "of": "m", "color": "#00ff00",
         "dash": "None", "marker": "x", "n": 1}]
    l0, l1 = ax1["lines"]
    assert (l0["label"], l0["dash"], l0["color"], l0["n"]) == ("plain", "(0, (4, 2))",
                                                               "#000000", 2)
    assert l1["dash"] == "-." and l1["model"] is None and l1["of"] is None
    assert ax1["spans"] == [{"color": SHADE}]
    assert ax0["spans"] == []
    assert draw._hex("red") == "#ff0000" and draw._hex((0, 0, 1, 0.5)) == "#0000ff"
    assert draw._hex("not a colour") is None and draw._hex(object()) is None
    assert draw._dash(dashed) == "(0, (4, 2))" and draw._dash(a1.lines[1]) == "-."
    dashed._cv_dash = (0, (1, 1))
    assert draw._dash(dashed) == "(0, (1, 1))"
    draw.pyplot().close(fig)


def test_facts_start_empty_and_add_up():
    fig, _ = draw.subplots("unit-facts", 1, figsize=(2, 2))
    assert draw.figure_data(fig)["facts"] == {}
    from matplotlib.figure import Figure

    bare = Figure()
    assert draw.figure_data(bare)["facts"] == {} and draw.figure_data(bare)["axes"] == []
    draw.facts(bare, a=1)
    draw.facts(bare, b=2)
    draw.facts(bare, a=3)
    assert bare._cv_facts == {"a": 3, "b": 2}
    draw.to_svg(fig, "facts")


def test_to_svg_names_the_parts_and_carries_the_alt_text_and_data():
    fig, ax = draw.subplots("unit-svg", 1, figsize=(4.0, 2.0))
    engines = {"m": {"color": "#d62728", "linestyle": "-"}}
    draw.plot_model(ax, [0, 1], [0, 1], engines, "m")
    draw.plot_model(ax, [0, 1], [1, 0], engines, "n")
    draw.legend(ax)
    draw.fit(fig)
    width_pt = fig.get_size_inches()[0] * 72
    alt = 'Speed "v" <of> each & every model.'
    svg = draw.to_svg(fig, alt, tight=False)
    esc = "Speed &quot;v&quot; &lt;of&gt; each &amp; every model."
    assert svg.startswith(f'<svg role="img" aria-label="{esc}"')
    first = svg.index(">")
    assert svg[first + 1:].startswith(f'<title>{esc}</title><metadata class="cv-figure-data">')
    assert svg.count("<title>") == 1 and svg.count('class="cv-figure-data"') == 1
    assert "<!--" not in svg and "<?xml" not in svg and "dc:date" not in svg
    for gid in ("cv-axes-0", "cv-legend-0", "cv-line-0-0", "cv-line-0-1"):
        assert f'id="{gid}"' in svg
    m = re.search(r'<svg[^>]*\bwidth="([0-9.]+)pt"', svg)
    assert float(m.group(1)) == pytest.approx(width_pt, abs=0.01)
    data = _metadata(svg)
    assert [ln["gid"] for ln in data["axes"][0]["lines"]] == ["cv-line-0-0", "cv-line-0-1"]
    assert [ln["model"] for ln in data["axes"][0]["lines"]] == ["m", "n"]
    raw = re.search(r'<metadata class="cv-figure-data">(.*?)</metadata>', svg).group(1)
    assert '"width_pt":' in raw and ", " not in raw.split('"axes"')[0]
    # the figure was kept (emptied) for the next one of its kind
    again, ax2 = draw.subplots("unit-svg", 1, figsize=(4.0, 2.0))
    assert again is fig and ax2 is ax and len(ax.lines) == 0 and ax.get_legend() is None
    # the same figure again gives the same SVG (fixed hash salt, no date)
    draw.plot_model(ax2, [0, 1], [0, 1], engines, "m")
    draw.plot_model(ax2, [0, 1], [1, 0], engines, "n")
    draw.legend(ax2)
    draw.fit(again)
    assert draw.to_svg(again, alt, tight=False) == svg


def test_to_svg_tight_crops_and_a_figure_not_made_for_reuse_is_closed():
    plt = draw.pyplot()
    fig = plt.figure(figsize=(6.0, 4.0))
    ax = fig.add_axes((0.4, 0.4, 0.2, 0.2))  # small axes in a large figure
    ax.plot([0, 1], [0, 1])
    num = fig.number
    svg = draw.to_svg(fig, "cropped")
    assert not plt.fignum_exists(num)
    m = re.search(r'<svg[^>]*\bwidth="([0-9.]+)pt"', svg)
    assert float(m.group(1)) < 0.6 * 6.0 * 72
    fig = plt.figure(figsize=(6.0, 4.0))
    fig.add_axes((0.4, 0.4, 0.2, 0.2))
    later = plt.figure()  # the current figure now: not the one closed
    svg = draw.to_svg(fig, "uncropped", tight=False)
    assert not plt.fignum_exists(fig.number) and plt.fignum_exists(later.number)
    plt.close(later)
    m = re.search(r'<svg[^>]*\bwidth="([0-9.]+)pt"', svg)
    assert float(m.group(1)) == pytest.approx(6.0 * 72, abs=0.01)


def test_to_svg_removes_the_comments_of_text_drawn_as_paths():
    import matplotlib

    fig, ax = draw.subplots("unit-svg-paths", 1, figsize=(3.0, 2.0))
    ax.plot([0, 1], [0, 1])
    ax.set_title("a title")
    with matplotlib.rc_context({"svg.fonttype": "path"}):  # each text's glyphs: a comment
        svg = draw.to_svg(fig, "paths")
    assert "<!--" not in svg and "-->" not in svg and svg.startswith("<svg ")
    import xml.etree.ElementTree as ET

    # nothing left where the comments were: no text between the elements
    root = ET.fromstring(svg)
    assert all(not (el.tail or "").strip() for el in root.iter())
    assert all(not (el.text or "").strip() for el in root.iter()
               if el.tag.rpartition("}")[2] in ("svg", "g", "defs"))


def test_shade_is_a_grey_span_marked_as_shaded():
    fig, ax = draw.subplots("unit-shade", 1, figsize=(3, 2))
    span = draw.shade(ax, 0.25, 0.75, label="not compared")
    assert (span.get_x(), span.get_width()) == (pytest.approx(0.25), pytest.approx(0.5))
    assert to_hex(span.get_facecolor()) == SHADE and span.get_alpha() == 0.15
    assert span.get_linewidth() == 0 and span.get_label() == "not compared"
    assert span._cv_span is True
    assert draw.shade(ax, 0, 1).get_label() is None
    draw.to_svg(fig, "shade")


# --- figures: y limits of what is shown, spikes, the time axis -------------------------------


def test_autoscale_visible_takes_the_data_within_the_x_limits():
    fig, ax = draw.subplots("unit-autoscale", 1, figsize=(3, 2))
    ax.plot([0, 1, 2, 3, 4], [5.0, 1.0, 2.0, np.nan, -100.0])
    ax.plot([1.5, 1.5], [-50.0, 50.0])  # a vertical mark: not data
    ax.plot([1.0], [40.0])  # one point: not data
    ax.set_xlim(0.5, 2.5)
    draw.autoscale_visible(ax)
    # y at x in [0.5, 2.5]: 1 and 2; 5 % of the range either side
    assert ax.get_ylim() == (pytest.approx(0.95, rel=1e-12), pytest.approx(2.05, rel=1e-12))
    ax.set_xlim(-0.5, 4.0)
    ax.set_autoscaley_on(True)
    draw.autoscale_visible(ax)
    assert ax.get_ylim() == (pytest.approx(-100 - 5.25, rel=1e-12),
                             pytest.approx(5 + 5.25, rel=1e-12))
    ax.set_ylim(-1, 1)  # set: kept
    draw.autoscale_visible(ax)
    assert ax.get_ylim() == (-1.0, 1.0)
    draw.to_svg(fig, "autoscale")


def test_autoscale_visible_of_one_value_and_on_a_log_axis():
    fig, ax = draw.subplots("unit-autoscale-one", 1, figsize=(3, 2))
    ax.plot([0, 1, 2], [3.0, 3.0, 3.0])
    ax.set_xlim(0, 2)
    draw.autoscale_visible(ax)
    assert ax.get_ylim() == (pytest.approx(3 - 0.15, rel=1e-12), pytest.approx(3.15, rel=1e-12))
    draw.to_svg(fig, "one")
    fig, ax = draw.subplots("unit-autoscale-one", 1, figsize=(3, 2))
    ax.plot([0, 1, 2], [0.2, 0.2, 0.2])
    ax.set_xlim(0, 2)
    draw.autoscale_visible(ax)
    assert ax.get_ylim() == (pytest.approx(0.2 - 0.05, rel=1e-12),
                             pytest.approx(0.2 + 0.05, rel=1e-12))  # at least 5 % of 1
    draw.to_svg(fig, "one")
    fig, ax = draw.subplots("unit-autoscale-one", 1, figsize=(3, 2))
    ax.plot([0, 1, 2], [-3.0, -3.0, -3.0])
    ax.set_xlim(0, 2)
    draw.autoscale_visible(ax)
    assert ax.get_ylim() == (pytest.approx(-3.15, rel=1e-12), pytest.approx(-2.85, rel=1e-12))
    draw.to_svg(fig, "one")
    fig, ax = draw.subplots("unit-autoscale-log", 1, figsize=(3, 2))
    ax.plot([0, 1, 2, 3], [1e-6, 1e-2, 0.0, -1.0])
    ax.set_yscale("log")
    ax.set_xlim(0, 3)
    draw.autoscale_visible(ax)
    # decades -6 to -2, padded by 0.2 decade (5 % of 4): 10^-6.2 to 10^-1.8
    assert ax.get_ylim() == (pytest.approx(10 ** -6.2, rel=1e-12),
                             pytest.approx(10 ** -1.8, rel=1e-12))
    draw.to_svg(fig, "log")
    fig, ax = draw.subplots("unit-autoscale-log", 1, figsize=(3, 2))
    ax.plot([0, 1], [1e-3, 1e-3])
    ax.set_yscale("log")
    ax.set_xlim(0, 1)
    draw.autoscale_visible(ax)
    assert ax.get_ylim() == (pytest.approx(10 ** -3.5, rel=1e-12),
                             pytest.approx(10 ** -2.5, rel=1e-12))  # half a decade
    draw.to_svg(fig, "log")
    fig, ax = draw.subplots("unit-autoscale-none", 1, figsize=(3, 2))
    ax.plot([5, 6], [1.0, 2.0])
    ax.set_yscale("log")
    ax.set_xlim(0, 1)
    before = ax.get_ylim()
    draw.autoscale_visible(ax)  # nothing within the x limits: left as it is
    assert ax.get_ylim() == before
    draw.to_svg(fig, "none")


def test_visible_leaves_out_marks_and_mismatched_lines():
    from matplotlib.lines import Line2D

    assert list(draw._visible(Line2D([0, 1, 2], [1, 2, 3]), 0.5, 2.0, False)) == [2, 3]
    assert list(draw._visible(Line2D([0, 1], [1, 2]), 0, 1, False)) == [1, 2]
    assert draw._visible(Line2D([1, 1], [1, 2]), 0, 2, False).size == 0
    assert draw._visible(Line2D([1], [1]), 0, 2, False).size == 0
    odd = Line2D([0, 1, 2], [1, 2, 3])
    odd.set_ydata([1, 2])
    assert draw._visible(odd, 0, 2, False).size == 0
    assert list(draw._visible(Line2D([0, 1, 2], [-1, 0, 3]), 0, 2, True)) == [3]
    assert list(draw._visible(Line2D([0, 1, 2], [-1, 0, 3]), 0, 2, False)) == [-1, 0, 3]
    # None (a gap) is not a value; nor is the y of an x that is None
    assert list(draw._visible(Line2D([0, 1, 2], [1, None, 3]), 0, 2, False)) == [1, 3]
    assert list(draw._visible(Line2D([0, None, 2], [1, 2, 3]), 0, 2, False)) == [1, 3]


def test_mark_spikes_marks_each_models_extreme_beyond_the_limits():
    fig, ax = draw.subplots("unit-spikes", 1, figsize=(4, 2))
    engines = {"a": {"color": "#d62728"}, "b": {"color": "#1f77b4"}}
    t = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]
    draw.plot_model(ax, t, [0.0, 3.0, 5.0, 0.0, -2.0, 9.0], engines, "a")
    draw.plot_model(ax, t, [0.0, 0.5, -0.5, 0.0, -4.0, 0.0], engines, "b")
    ax.plot(t, [50.0] * 6)  # nobody's line: not marked
    ax.set_xlim(0.0, 4.5)
    ax.set_ylim(1.0, -1.0)  # inverted: limits sorted
    marks = draw.mark_spikes(ax)
    assert marks == [{"model": "a", "side": "above", "t": 2.0, "value": 5.0},
                     {"model": "a", "side": "below", "t": 4.0, "value": -2.0},
                     {"model": "b", "side": "below", "t": 4.0, "value": -4.0}]
    tris = [ln for ln in ax.lines if getattr(ln, "_cv_of", None)]
    assert [(ln._cv_of, ln.get_marker(), float(ln.get_xdata()[0]), float(ln.get_ydata()[0]),
             to_hex(ln.get_color())) for ln in tris] == [
        ("a", "^", 2.0, 1.0, "#d62728"), ("a", "v", 4.0, -1.0, "#d62728"),
        ("b", "v", 4.0, -1.0, "#1f77b4")]
    assert all(ln.get_linestyle() == "None" and ln.get_markersize() == 8
               and ln.get_clip_on() is False and ln.get_zorder() == 5 for ln in tris)
    texts = ax.texts
    assert [x.get_text() for x in texts] == ["a 5", "a -2", "b -4"]
    # t = 2 is at 0.44 of the axis (label to the right), t = 4 at 0.89 (to the left)
    assert [x.get_ha() for x in texts] == ["left", "right", "right"]
    assert [tuple(x.xyann) for x in texts] == [(4, -11), (-4, 22), (-4, 33)]
    assert [tuple(x.xy) for x in texts] == [(2.0, 1.0), (4.0, -1.0), (4.0, -1.0)]
    assert all(x.get_color() == "#333333" and x.get_fontsize() == 9.0
               and x.get_va() == "center" and x.anncoords == "offset points" for x in texts)
    draw.to_svg(fig, "spikes")


def test_mark_spikes_writes_three_digits_and_marks_nothing_within_the_limits():
    fig, ax = draw.subplots("unit-spikes-0", 1, figsize=(4, 2))
    draw.plot_model(ax, [0.0, 0.6, 0.7, None, 1.0], [0.0, 7.123456, None, 50.0, 0.0], {}, "a")
    ax.set_xlim(0.0, 1.0)
    ax.set_ylim(-1.0, 1.0)
    assert draw.mark_spikes(ax) == [{"model": "a", "side": "above", "t": 0.6,
                                     "value": 7.123456}]
    (text,) = ax.texts
    assert text.get_text() == "a 7.12" and text.get_ha() == "left"  # at 0.6: not beyond 0.6
    assert tuple(text.xyann) == (4, -11)
    draw.to_svg(fig, "zero")
    fig, ax = draw.subplots("unit-spikes-0", 1, figsize=(4, 2))
    draw.plot_model(ax, [0.0, 1.0], [0.5, -0.5], {}, "a")
    ax.set_ylim(-1.0, 1.0)
    assert draw.mark_spikes(ax) == [] and len(ax.texts) == 0
    draw.to_svg(fig, "none")


def test_mark_spikes_on_an_axis_from_two_and_at_its_edges():
    fig, ax = draw.subplots("unit-spikes-2", 1, figsize=(4, 2))
    t = [2.0, 3.0, 4.0, 5.0, 6.0, 7.0]
    draw.plot_model(ax, t, [5.0, 0.0, 0.0, -1.0, 0.0, 0.0], {}, "a")  # 5 at x0, -1 at lo
    draw.plot_model(ax, t, [0.0, 0.0, 0.0, 0.0, 2.0, 9.0], {}, "b")  # 9 after x1
    ax.set_xlim(2.0, 6.5)
    ax.set_ylim(-1.0, 1.0)
    assert draw.mark_spikes(ax) == [{"model": "a", "side": "above", "t": 2.0, "value": 5.0},
                                    {"model": "b", "side": "above", "t": 6.0, "value": 2.0}]
    # t = 2 at 0 of the axis, t = 6 at 4 / 4.5 = 0.89; the second mark above, 11 pt lower
    assert [(x.get_ha(), tuple(x.xyann)) for x in ax.texts] == [("left", (4, -11)),
                                                                ("right", (-4, -22))]
    draw.to_svg(fig, "spikes")


def test_cut_time_axis_and_time_figure_svg():
    fig, axes = draw.subplots("unit-time", 2, figsize=(4.0, 3.0))
    engines = {"a": {"color": "#d62728"}}
    t = np.linspace(0.0, 4.0, 9)
    draw.plot_model(axes[0], t, t ** 2, engines, "a")  # 16 at t = 4
    draw.plot_model(axes[1], t, -t, engines, "a")
    draw.cut_time_axis(axes, 2.0, 4.0)
    assert axes[0].get_xlim() == (0.0, 2.0)
    assert axes[0].get_ylim() == (pytest.approx(-0.2), pytest.approx(4.2))
    draw.cut_time_axis(axes, None, 4.0)
    assert axes[1].get_xlim() == (0.0, 4.0)
    draw.cut_time_axis(axes, 9.0, 4.0)
    assert axes[1].get_xlim() == (0.0, 4.0)
    draw.pyplot().close(fig)

    fig, axes = draw.subplots("unit-time2", 2, figsize=(4.0, 3.0))
    draw.plot_model(axes[0], t, t ** 2, engines, "a")
    draw.plot_model(axes[1], t, -t, engines, "a")
    axes[1].set_ylim(-1.0, 0.0)
    svg = draw.time_figure_svg(fig, "time", t_show=2.5, t_end=4.0)
    data = _metadata(svg)
    assert [a["xlabel"] for a in data["axes"]] == ["", "t (s), drawn to 2.5 s of 0-4 s"]
    assert data["axes"][0]["xlim"] == [0.0, 2.5]
    assert data["facts"]["time_axis"] == {"shown_to": 2.5, "t_end": 4.0, "cut": True}
    # the bottom axes' limits were set: its data below -1 within t <= 2.5 is marked
    assert data["facts"]["spikes"] == [{"model": "a", "side": "below", "t": 2.5,
                                        "value": -2.5}]
    # laid out by fit with the default top margin: no titles; not cropped
    w_pt = float(re.search(r'<svg[^>]*\bwidth="([0-9.]+)pt"', svg).group(1))
    assert w_pt == pytest.approx(fig.get_size_inches()[0] * 72, abs=0.01)
    h = fig.get_size_inches()[1]
    assert axes[0].get_position().y1 * h == pytest.approx(h - 0.14, rel=1e-9)


def test_time_figure_svg_uncut_with_titles_and_in_a_grid():
    fig, ax = draw.subplots("unit-time3", 1, figsize=(4.0, 2.0))
    draw.plot_model(ax, [0, 1, 2], [0, 1, 2], {}, "a")
    ax.set_title("speed")
    svg = draw.time_figure_svg(fig, "whole", t_show=None, t_end=2.0)
    data = _metadata(svg)
    assert data["axes"][0]["xlabel"] == "t (s)" and data["axes"][0]["xlim"] == [0.0, 2.0]
    assert data["facts"]["time_axis"] == {"shown_to": 2.0, "t_end": 2.0, "cut": False}
    h = fig.get_size_inches()[1]
    assert ax.get_position().y1 * h == pytest.approx(h - 0.3, rel=1e-9)  # room for the title
    fig, ax = draw.subplots("unit-time3", 1, figsize=(4.0, 2.0))
    draw.plot_model(ax, [0, 1, 2], [0, 1, 2], {}, "a")
    data = _metadata(draw.time_figure_svg(fig, "to the end", t_show=2.0, t_end=2.0))
    assert data["axes"][0]["xlabel"] == "t (s)" and data["facts"]["time_axis"]["cut"] is False
    fig, ax = draw.subplots("unit-time4", 1, figsize=(4.0, 2.0))
    draw.plot_model(ax, [0, 1, 2], [0, 1, 2], {}, "a")
    ax.set_xlim(0, 1.5)
    svg = draw.time_figure_svg(fig, "no horizon", t_show=1.0)  # no t_end: the axes as they are
    data = _metadata(svg)
    assert data["axes"][0]["xlim"] == [0.0, 1.5] and data["axes"][0]["xlabel"] == "t (s)"
    assert data["facts"]["time_axis"] == {"shown_to": 1.5, "t_end": None, "cut": False}
    fig, axes = draw.subplots("unit-time5", 2, figsize=(5.0, 3.0), ncols=2)
    assert axes.shape == (2, 2)
    for a in axes.flat:
        draw.plot_model(a, [0, 1, 2], [0, 1, 2], {}, "a")
    svg = draw.time_figure_svg(fig, "grid", t_show=1.0, t_end=2.0)
    data = _metadata(svg)
    assert [a["xlabel"] for a in data["axes"]] == ["", "", "t (s)", "t (s)"]
    assert data["facts"]["time_axis"]["cut"] is True


def test_time_figure_svg_labels_every_axes_not_in_a_grid():
    plt = draw.pyplot()
    fig = plt.figure(figsize=(4.0, 3.0))
    top, bottom = fig.add_axes((0.2, 0.55, 0.6, 0.35)), fig.add_axes((0.2, 0.1, 0.6, 0.35))
    for ax in (top, bottom):
        draw.plot_model(ax, [0, 1, 2, 3], [0, 1, 2, 3], {}, "a")
    svg = draw.time_figure_svg(fig, "placed", t_show=1.0, t_end=3.0)
    data = _metadata(svg)
    assert [a["xlabel"] for a in data["axes"]] == ["t (s), drawn to 1 s of 0-3 s"] * 2
    assert [a["xlim"] for a in data["axes"]] == [[0.0, 1.0], [0.0, 1.0]]


def test_subplots_reuses_an_emptied_figure_of_its_kind():
    fig, axes = draw.subplots("unit-reuse", 2, figsize=(4.0, 3.0), height_ratios=[2, 1])
    assert axes.shape == (2,) and tuple(fig.get_size_inches()) == (4.0, 3.0)
    assert axes[0].get_position().height == pytest.approx(2 * axes[1].get_position().height)
    assert axes[1].get_shared_x_axes().joined(axes[0], axes[1])
    assert draw.figure_data(fig)["facts"] == {}
    a = axes[0]
    a.plot([0, 1], [5, 6], label="x")
    draw.shade(a, 0.1, 0.2)
    a.scatter([0], [0])
    a.text(0, 0, "note")
    a.legend()
    a.set_yscale("log")
    a.set_xlim(3, 4)
    a.set_aspect("equal", adjustable="datalim")
    a.set_xlabel("x")
    a.set_ylabel("y")
    a.set_title("t")
    draw.facts(fig, kept=True)
    draw.fit(fig, left=1.5, top=0.7)  # moves the axes: a reused figure puts them back
    draw.to_svg(fig, "first", tight=False)
    again, axes2 = draw.subplots("unit-reuse", 2, figsize=(3.0, 2.0), height_ratios=[2, 1])
    assert again is fig and tuple(again.get_size_inches()) == (3.0, 2.0)
    b = axes2[0]
    assert b is a
    assert [len(x) for x in (b.lines, b.patches, b.collections, b.texts)] == [0, 0, 0, 0]
    assert b.get_legend() is None
    assert (b.get_xscale(), b.get_yscale(), b.get_aspect()) == ("linear", "linear", "auto")
    assert b.get_adjustable() == "box"
    assert b.get_xlim() == (0.0, 1.0) and b.get_ylim() == (0.0, 1.0)
    assert b.get_autoscalex_on() and b.get_autoscaley_on()
    assert (b.get_xlabel(), b.get_ylabel(), b.get_title()) == ("", "", "")
    assert draw.figure_data(again)["facts"] == {}
    draw.shade(b, 10, 11)  # a span first: it updates the x data limits only
    (ln,) = b.plot([10, 20], [30, 40])
    assert to_hex(ln.get_color()) == "#1f77b4"  # the colour cycle starts again
    b.autoscale_view()
    assert b.get_xlim()[0] > 9 and b.get_ylim()[0] > 29  # the old data's limits are gone
    # the positions are those of a new figure of that size
    new = draw.pyplot().figure(figsize=(3.0, 2.0))
    ref = new.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [2, 1]})
    assert np.allclose(b.get_position().bounds, ref[0].get_position().bounds, atol=1e-12)
    draw.pyplot().close(new)
    draw.pyplot().close(again)
    draw._SHELLS.pop("unit-reuse", None)
    other, ax = draw.subplots("unit-reuse-grid", 1, figsize=(2.0, 2.0), ncols=3)
    assert ax.shape == (1, 3)
    one, single = draw.subplots("unit-reuse-one", 1, figsize=(2.0, 2.0))
    assert single is one.axes[0] and len(one.axes) == 1
    draw.pyplot().close(other)
    draw.pyplot().close(one)


def test_a_figure_that_failed_half_made_is_not_reused():
    fig, _ = draw.subplots("unit-failed", 1, figsize=(2.0, 2.0))
    again, _ = draw.subplots("unit-failed", 1, figsize=(2.0, 2.0))  # the first never finished
    assert again is not fig
    draw.to_svg(again, "done")
    assert draw.subplots("unit-failed", 1, figsize=(2.0, 2.0))[0] is again


# --- figures: the scenario's time axis end and the path figure -------------------------------


def test_shown_until_ends_the_axis_after_the_last_instant_of_interest():
    assert draw.shown_until(None, {}) is None
    assert draw.shown_until({}, {}) is None
    window = {"t_end": 10.0, "horizon": {"a": 4.0, "b": None, "c": 10.0}}
    assert draw.shown_until(window, {}) == pytest.approx(4.0 / 0.8, rel=1e-12)
    assert draw.shown_until({"t_end": 10.0, "horizon": {"a": 10.0, "b": None}}, {}) is None
    assert draw.shown_until({"t_end": 10.0}, {}) is None
    series = {"a": {"lift_off_time": 6.0}, "b": {"lift_off_time": None}, "c": {},
              "d": {"lift_off_time": 11.0}}
    assert draw.shown_until(window, series) == pytest.approx(6.0 / 0.8, rel=1e-12)
    assert draw.shown_until({"t_end": 10.0, "horizon": {"a": 9.0}}, {}) == 10.0  # at most t_end
    assert draw.shown_until({"t_end": 10.0, "horizon": {"a": 2.0}},
                            {"a": {"lift_off_time": 10.0}}) == 10.0


def _path_series():
    """Two paths from (1, 2): a's along (1, 0.5), b's along (1, -0.25), x one metre a second."""
    t = np.linspace(0.0, 4.0, 9)
    qa = np.zeros((9, 9))
    qa[:, 3], qa[:, 4] = 1.0 + t, 2.0 + 0.5 * t
    qb = np.zeros((9, 9))
    qb[:, 3], qb[:, 4] = 1.0 + t, 2.0 - 0.25 * t
    return t, qa, qb, {"a": {"t": list(t), "q": qa.tolist(), "lift_off_time": 2.2},
                       "b": {"t": list(t), "q": qb.tolist(), "lift_off_time": None}}


def _spy(monkeypatch) -> dict:
    seen: dict = {}
    real = draw.to_svg

    def spy(fig, alt, tight=True):
        (ax,) = fig.axes
        leg = ax.get_legend()
        seen.update(alt=alt, tight=tight, size=tuple(fig.get_size_inches()),
                    xlim=ax.get_xlim(), ylim=ax.get_ylim(), aspect=ax.get_aspect(),
                    adjustable=ax.get_adjustable(), xlabel=ax.get_xlabel(),
                    autoscale=(ax.get_autoscalex_on(), ax.get_autoscaley_on()),
                    ylabel=ax.get_ylabel(), facts=dict(fig._cv_facts),
                    lines=[{"x": np.asarray(ln.get_xdata(), float).tolist(),
                            "y": np.asarray(ln.get_ydata(), float).tolist(),
                            "color": to_hex(ln.get_color()), "alpha": ln.get_alpha(),
                            "marker": ln.get_marker(), "label": ln.get_label(),
                            "model": getattr(ln, "_cv_model", None),
                            "of": getattr(ln, "_cv_of", None)} for ln in ax.lines],
                    legend=[(t.get_text(), to_hex(h.get_color()), h.get_alpha())
                            for t, h in zip(leg.get_texts(), leg.legend_handles)],
                    legend_ls=[h.get_linestyle() for h in leg.legend_handles],
                    nticks=len(ax.xaxis.get_major_locator().tick_values(0, 1)),
                    marks=[(ln.get_marker(), ln.get_markersize(), ln.get_markeredgewidth())
                           for ln in ax.lines if ln.get_marker() != "None"],
                    handle_lw=[h.get_linewidth() for h in leg.legend_handles],
                    legend_right=leg.get_window_extent(fig.canvas.get_renderer()).x1 / fig.dpi)
        return real(fig, alt, tight=tight)

    monkeypatch.setattr(draw, "to_svg", spy)
    return seen


def test_path_figure_draws_each_path_and_marks_start_and_lift_off(monkeypatch):
    t, qa, qb, series = _path_series()
    engines = {"a": {"color": "#d62728", "linestyle": "-"},
               "b": {"color": "#1f77b4", "linestyle": "--"}}
    monkeypatch.delitem(draw._SHELLS, "path", raising=False)
    seen = _spy(monkeypatch)
    svg = draw.path_figure(series, engines)
    assert svg.startswith("<svg")
    lines = seen["lines"]
    assert [(ln["model"], ln["of"]) for ln in lines] == [("a", None), (None, "a"), ("b", None),
                                                         (None, None), (None, None)]
    assert lines[0]["x"] == pytest.approx(qa[:, 3]) and lines[0]["y"] == pytest.approx(qa[:, 4])
    assert lines[2]["x"] == pytest.approx(qb[:, 3]) and lines[2]["y"] == pytest.approx(qb[:, 4])
    assert (lines[0]["color"], lines[0]["alpha"]) == ("#d62728", 1.0)
    # lift-off at 2.2 s: the first sample at or after it is t = 2.5 (index 5): (3.5, 3.25)
    assert (lines[1]["x"], lines[1]["y"], lines[1]["marker"]) == ([3.5], [3.25], "x")
    assert lines[1]["color"] == "#d62728"
    assert (lines[3]["x"], lines[3]["y"], lines[3]["marker"], lines[3]["color"]) == (
        [1.0], [2.0], "o", GREY)  # the start
    assert lines[4]["x"] == [] and lines[4]["marker"] == "x"
    assert seen["legend"] == [("a", "#d62728", None), ("b", "#1f77b4", None),
                              ("start", GREY, None), ("lift-off (model's colour)", GREY, None)]
    assert seen["legend_ls"] == ["-", "--", "None", "None"]  # the marks: no line
    assert seen["handle_lw"][:2] == [1.2, 1.2]
    assert seen["facts"] == {"shown_until": None, "faded_after": None}
    assert (seen["xlabel"], seen["ylabel"], seen["tight"]) == ("x (m)", "y (m)", False)
    assert (seen["aspect"], seen["adjustable"]) == (1.0, "datalim")
    assert seen["autoscale"] == (True, True)  # the whole path: matplotlib's limits
    assert seen["nticks"] <= 5
    assert seen["alt"] == ("Path of the contact point in the plane, x against y in metres, one "
                           "line per model; start and lift-off marked.")
    assert seen["marks"] == [("x", 6.0, 1.4), ("o", 4.0, pytest.approx(1.0)),
                             ("x", 6.0, pytest.approx(1.0))]
    assert seen["legend_right"] + 0.1 == pytest.approx(seen["size"][0], abs=1e-6)  # fit()
    assert "path" in draw._SHELLS  # kept for the next path figure
    kept = draw._SHELLS["path"]
    draw.path_figure(series, engines)
    assert draw._SHELLS["path"] is kept


def test_path_figure_cut_at_the_compared_window_fades_after_its_first_end(monkeypatch):
    t, qa, qb, series = _path_series()
    series["a"]["lift_off_time"] = 5.0  # after the last sample: not marked
    engines = {"a": {"color": "#d62728"}, "b": {"color": "#1f77b4"}}
    window = {"t_end": 4.0, "horizon": {"a": 1.5, "b": 1.6}}
    seen = _spy(monkeypatch)
    draw.path_figure(series, engines, window)
    t_show = 1.6 / 0.8  # the latest end before t_end, 1 / (1 - 0.2) of it
    assert seen["facts"] == {"shown_until": pytest.approx(t_show), "faded_after": 1.5}
    lines = seen["lines"]
    assert [(ln["model"], ln["alpha"], len(ln["x"])) for ln in lines[:4]] == [
        ("a", 0.3, 9), ("a", None, 4), ("b", 0.3, 9), ("b", None, 4)]  # t <= 1.5: 4 samples
    assert lines[1]["x"] == pytest.approx(qa[:4, 3]) and lines[3]["y"] == pytest.approx(qb[:4, 4])
    assert lines[1]["label"].startswith("_")
    assert [ln["marker"] for ln in lines[4:]] == ["o", "x"]
    assert seen["legend"][-1] == ("after 1.5 s (faded)", GREY, 0.3)
    assert seen["handle_lw"][-1] == 1.2
    # the axes hold what is shown (t <= 2: x 1-3, y 1.5-3) padded by 8 % of it
    assert seen["xlim"] == (pytest.approx(1.0 - 0.16), pytest.approx(3.0 + 0.16))
    assert seen["ylim"] == (pytest.approx(1.5 - 0.12), pytest.approx(3.0 + 0.12))
    assert seen["adjustable"] == "box" and seen["autoscale"] == (False, False)
    assert seen["alt"] == ("Path of the contact point in the plane, x against y in metres, one "
                           "line per model to t = 2 s (beyond, the path leaves the axes); "
                           "start and lift-off marked.")


def test_path_figure_without_an_earlier_end_fades_nothing(monkeypatch):
    t, qa, qb, series = _path_series()
    series["b"]["lift_off_time"] = 3.0  # every model lifts off
    seen = _spy(monkeypatch)
    draw.path_figure(series, {}, {"t_end": 4.0, "horizon": {"a": 4.0, "b": None}})
    assert seen["facts"] == {"shown_until": None, "faded_after": None}
    assert [ln["alpha"] for ln in seen["lines"] if ln["model"]] == [1.0, 1.0]
    assert [x[0] for x in seen["legend"]] == ["a", "b", "start", "lift-off (model's colour)"]
    # no model: only the fade is named, and the limits are matplotlib's
    draw.path_figure({}, {}, {"t_end": 4.0, "horizon": {"a": 1.0}})
    assert seen["facts"] == {"shown_until": 1.25, "faded_after": 1.0}
    assert [x[0] for x in seen["legend"]] == ["after 1 s (faded)"]
    assert seen["autoscale"] == (True, True)


def test_path_figure_of_a_straight_path_pads_by_5_percent_of_its_length(monkeypatch):
    t = np.linspace(0.0, 4.0, 9)
    q = np.zeros((9, 9))
    q[:, 3], q[:, 4] = 1.0, 0.125 * t  # 0.5 m along y, x constant
    seen = _spy(monkeypatch)
    draw.path_figure({"a": {"t": list(t), "q": q.tolist()}}, {},
                     {"t_end": 4.0, "horizon": {"a": 3.2}})
    # the x span counts as 5 % of the y span: 0.025 m, padded by 8 % of it
    assert seen["xlim"] == (pytest.approx(1.0 - 0.002, rel=1e-9),
                            pytest.approx(1.0 + 0.002, rel=1e-9))
    assert seen["ylim"] == (pytest.approx(-0.04), pytest.approx(0.54))


def test_path_figure_height_follows_the_shown_paths_aspect(monkeypatch):
    sizes = []
    real = draw.subplots

    def record(kind, nrows, figsize, **kw):
        sizes.append(figsize)
        return real(kind, nrows, figsize, **kw)

    monkeypatch.setattr(draw, "subplots", record)
    t = np.linspace(0.0, 1.0, 3)
    for ratio in (0.5, 0.1, 3.0, 0.0):
        q = np.zeros((3, 9))
        q[:, 3], q[:, 4] = 2 * t, 2 * ratio * t
        q[:, 5] = 100 * t  # not a coordinate of the path
        draw.path_figure({"a": {"t": list(t), "q": q.tolist()}}, {})
    # y span / x span, clipped to 0.35-1.3; a straight line along x: a span of 5 % of 2 m
    assert [s for s in sizes] == [(4.4, pytest.approx(0.6 + 3.8 * 0.5)),
                                  (4.4, pytest.approx(0.6 + 3.8 * 0.35)),
                                  (4.4, pytest.approx(0.6 + 3.8 * 1.3)),
                                  (4.4, pytest.approx(0.6 + 3.8 * 0.35))]
    draw.path_figure({}, {})  # no model: an empty figure, square spans
    assert sizes[-1] == (4.4, pytest.approx(0.6 + 3.8 * 1.0))


# --- figures: drawing many --------------------------------------------------------------------


def _local(x):
    return x


def test_importable_is_true_only_for_module_level_functions():
    assert draw._importable(math.hypot)
    assert draw._importable(draw.shown_until)
    assert not draw._importable(lambda x: x)

    def inner(x):
        return x

    assert not draw._importable(inner)
    import functools

    assert not draw._importable(functools.partial(math.hypot, 1.0))
    assert not draw._importable(len.__call__)  # no __module__ at all


def test_render_gives_every_jobs_result_in_order_here_or_in_workers():
    jobs = [(math.hypot, (3.0, 4.0)), (math.hypot, (5.0, 12.0)), (math.hypot, (8.0, 15.0))]
    assert draw.render(jobs) == [5.0, 13.0, 17.0]
    assert draw.render(jobs, workers=1) == [5.0, 13.0, 17.0]
    assert draw.render([(lambda a: 2 * a, (4,)), (math.hypot, (3.0, 4.0))]) == [8, 5.0]
    assert draw.render([]) == []
    import os

    here = os.getpid()
    pids = draw.render([(os.getpid, ()), (os.getpid, ())])
    assert here not in pids  # drawn in worker processes
    assert draw.render([(os.getpid, ()), (os.getpid, ())], workers=1) == [here, here]
    assert draw.render([(os.getpid, ())]) == [here]  # one job: here
    import signal

    # the workers ignore Ctrl-C (the parent handles it) and run one BLAS thread each
    assert draw.render([(signal.getsignal, (signal.SIGINT,))] * 2) == [signal.SIG_IGN] * 2
    from threadpoolctl import threadpool_info

    for info in draw.render([(threadpool_info, ())] * 2):
        assert all(d["num_threads"] == 1 for d in info if d["user_api"] == "blas")
        assert any(d["user_api"] == "blas" for d in info)  # numpy's, at least
    with pytest.raises(ValueError, match="math domain error"):
        draw.render([(math.sqrt, (4.0,)), (math.sqrt, (-1.0,))])
