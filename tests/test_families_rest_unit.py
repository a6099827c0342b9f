"""The family registry, the run context and the Table 1 family's run and report parts, checked
against what their documentation says: the built-in families and their parts listed here by
hand, the one-line ParameterError of each malformed plugin family (its text written out), a
plugin family's tolerance rows reaching the one table, and Table 1's cross-check turned into
checks from a hand-made result. Every object is built inside its test."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from crossval.errors import ParameterError
from crossval.families import registry
from crossval.families.base import Family, RunContext

BUILTIN = ("models", "matrices", "scenarios", "known", "closed_loop", "derivatives",
           "planted_bugs", "table1")
GROUP = "'crossval.families'"


class _EntryPoint:
    """An entry point as importlib.metadata gives one (``dist`` only when given)."""

    def __init__(self, name, obj, value="pkg.mod:OBJ", dist=None):
        self.name, self.value, self._obj = name, value, obj
        if dist is not None:
            self.dist = SimpleNamespace(name=dist)

    def load(self):
        if isinstance(self._obj, Exception):
            raise self._obj
        return self._obj


def _families_with(monkeypatch, *entry_points):
    """registry.families() as it is with these entry points installed (the cache cleared
    before; the caller clears it after)."""
    seen = []

    def entry_points_of(group):
        seen.append(group)
        return list(entry_points)

    monkeypatch.setattr(registry.importlib.metadata, "entry_points", entry_points_of)
    registry.families.cache_clear()
    try:
        return registry.families(), seen
    finally:
        registry.families.cache_clear()


def _refused(monkeypatch, *entry_points) -> str:
    monkeypatch.setattr(registry.importlib.metadata, "entry_points",
                        lambda group: list(entry_points))
    registry.families.cache_clear()
    try:
        with pytest.raises(ParameterError) as exc:
            registry.families()
    finally:
        registry.families.cache_clear()
    return str(exc.value)


def test_the_builtin_families_and_their_parts():
    fams = registry.builtin()
    assert tuple(f.name for f in fams) == BUILTIN
    assert all(isinstance(f, Family) and f.source == "crossval" for f in fams)
    assert [f.title for f in fams][:2] == ["Model files and parity",
                                          "Mass matrix, bias and gravity"]


def test_without_plugins_the_families_are_the_builtins_and_each_part_has_its_own(monkeypatch):
    fams, seen = _families_with(monkeypatch)
    assert seen == ["crossval.families"]
    assert tuple(f.name for f in fams) == BUILTIN
    monkeypatch.setattr(registry, "families", lambda: fams)
    # read off each family's package (crossval/families/<name>/__init__.py): the models'
    # report part is still to be written (None)
    assert [f.name for f in registry.with_part("run")] == list(BUILTIN)
    assert [f.name for f in registry.with_part("sweep")] == [
        "scenarios", "known", "closed_loop", "derivatives"]
    assert [f.name for f in registry.with_part("oracle")] == [
        "matrices", "scenarios", "known", "closed_loop", "derivatives"]
    assert [f.name for f in registry.with_part("report")] == [
        "matrices", "scenarios", "known", "closed_loop", "derivatives", "planted_bugs", "table1"]
    assert [f.name for f in registry.with_part("findings")] == [
        "matrices", "scenarios", "known", "closed_loop", "derivatives", "table1"]
    assert registry.family("table1").title == "The paper's Table 1"
    assert registry.family("models") is fams[0]


def test_an_unknown_family_is_named_with_every_known_one(monkeypatch):
    fams, _ = _families_with(monkeypatch)
    monkeypatch.setattr(registry, "families", lambda: fams)
    with pytest.raises(ParameterError) as exc:
        registry.family("Known")
    assert str(exc.value) == ("unknown check family 'Known'; known: models, matrices, scenarios, "
                              "known, closed_loop, derivatives, planted_bugs, table1")


def test_plugin_families_follow_the_builtins_in_the_order_of_their_entry_point_names(monkeypatch):
    # the entry points' names, their values and the families' names sort three different ways
    fams, _ = _families_with(
        monkeypatch,
        _EntryPoint("b_second", Family("aaa", "A"), value="pkg_b:FAMILY"),
        _EntryPoint("a_first", lambda: Family("zzz", "Z"), value="pkg_z.mod:make",
                    dist="crossval-zzz"))
    assert tuple(f.name for f in fams) == (*BUILTIN, "zzz", "aaa")
    assert [f.source for f in fams[-2:]] == ["crossval-zzz", "pkg_b"]
    assert [f.title for f in fams[-2:]] == ["Z", "A"]


@pytest.mark.parametrize("name", ["x", "x9", "a_b_c", "z0_"])
def test_a_plugin_family_name_of_lowercase_digits_and_underscores_is_taken(monkeypatch, name):
    fams, _ = _families_with(monkeypatch, _EntryPoint("ep", Family(name, "T")))
    assert fams[-1].name == name and len(fams) == len(BUILTIN) + 1


@pytest.mark.parametrize("name", ["9x", "_x", "xY", "x-y", "x y", "", "x\n", "mass\u00e9"])
def test_a_malformed_plugin_family_name_is_refused_in_one_line(monkeypatch, name):
    message = _refused(monkeypatch, _EntryPoint("ep", Family(name, "T")))
    assert message == (f"entry point 'ep' of group {GROUP}: family name {name!r} must match "
                       "[a-z][a-z0-9_]*")


def test_a_plugin_family_taking_a_builtin_or_an_earlier_plugin_name_is_refused(monkeypatch):
    assert _refused(monkeypatch, _EntryPoint("ep", Family("known", "again"))) == (
        f"entry point 'ep' of group {GROUP}: a family named 'known' is already registered")
    assert _refused(monkeypatch, _EntryPoint("a", Family("extra", "1")),
                    _EntryPoint("b", Family("extra", "2"))) == (
        f"entry point 'b' of group {GROUP}: a family named 'extra' is already registered")


def test_a_plugin_family_that_fails_to_load_is_one_line_with_the_failure(monkeypatch):
    where = f"entry point 'ep' = 'pkg.mod:OBJ' of group {GROUP}"
    assert _refused(monkeypatch, _EntryPoint("ep", ImportError("no module named pkg"))) == (
        f"{where}: cannot load the family (ImportError: no module named pkg)")

    def broken():
        raise ValueError("bad robot")

    assert _refused(monkeypatch, _EntryPoint("ep", broken)) == (
        f"{where}: cannot load the family (ValueError: bad robot)")
    assert _refused(monkeypatch, _EntryPoint("ep", lambda: 3)) == (
        f"{where}: int is not a crossval.families.base.Family")
    assert _refused(monkeypatch, _EntryPoint("ep", None)) == (
        f"{where}: NoneType is not a crossval.families.base.Family")


def test_a_callable_family_is_taken_as_it_is_not_called():
    class CallableFamily(Family):
        def __call__(self):
            return "not a family"

    fam = registry._load(_EntryPoint("ep", CallableFamily("extra", "Extra"), value="m:F"))
    assert isinstance(fam, CallableFamily) and fam.name == "extra" and fam.source == "m"


def test_a_plugin_family_tolerance_rows_join_the_one_table(monkeypatch):
    from crossval.checks.tolerances import TOLERANCES, Tolerance

    row = Tolerance("famrest_unit_count", "*", 0, "a count: any nonzero value is a failure",
                    measured=0.0, measured_at="this test")
    key = ("famrest_unit_count", "*", "*")
    try:
        _families_with(monkeypatch, _EntryPoint("ep", Family("extra", "E", tolerances=(row,))))
        assert TOLERANCES[key] is row
    finally:
        TOLERANCES.pop(key, None)
    message = _refused(monkeypatch, _EntryPoint("ep", Family("extra", "E", tolerances=("x",))))
    assert message == ("check family 'extra': tolerance row 'x' must be a Tolerance with a "
                       "reason")


def test_the_run_context_models_are_the_reference_then_the_engines():
    ctx = RunContext(options=None, params=None, engines=("mujoco", "drake"), reference="lagr")
    assert ctx.models == ("lagr", "mujoco", "drake")
    assert RunContext(None, None, (), "lagr").models == ("lagr",)
    assert ctx.draw is False


def test_the_table1_cross_check_as_checks_from_a_hand_made_result():
    """Each engine's value is the largest of its three differences (the CoM over R, the inertia
    over 4 m R^2, e^2); a skipped engine's is inf, named with its reason."""
    from crossval.families.table1 import run as t1_run

    result = {"designs": {"four_pendulums": {"engines": {
        "mujoco": {"com_max_abs_over_R": 1e-15, "inertia_max_abs_over_4mR2": 3e-15,
                   "eccentricity_squared_max_abs": 2e-15, "n_configs": 28},
        "drake": {"skipped": "drake not installed"},
        "pinocchio": {"com_max_abs_over_R": 4e-14, "inertia_max_abs_over_4mR2": 1e-16,
                      "eccentricity_squared_max_abs": 5e-14, "n_configs": 7}}}}}
    checks = t1_run.table1_checks(result)
    got = [(c.area, c.quantity, c.engine, c.where, c.value) for c in checks]
    assert got == [
        ("table1", "table1_engine_crosscheck", "mujoco", "four pendulums, 28 angle sets", 3e-15),
        ("table1", "table1_engine_crosscheck", "drake", "skipped: drake not installed",
         float("inf")),
        ("table1", "table1_engine_crosscheck", "pinocchio", "four pendulums, 7 angle sets",
         5e-14)]
    assert not checks[1].passed


def test_the_table1_job_computes_the_table_of_its_robot_seed_and_engines(monkeypatch):
    """The job hands its three arguments to the study (which takes 20 s: replaced here by a
    recorder of its call)."""
    from crossval.families.table1 import run as t1_run
    from crossval.studies import table1

    calls = []

    def compute_table(*args, **kw):
        calls.append((args, kw))
        return {"computed": True}

    monkeypatch.setattr(table1, "compute_table", compute_table)
    assert t1_run.table1_job("the robot", 17, ("mujoco", "drake")) == {"computed": True}
    assert calls == [(("the robot",), {"seed": 17, "engines": ("mujoco", "drake")})]


def test_the_table1_section_shows_cells_settings_and_notes_of_the_table(monkeypatch):
    from crossval.families.table1 import report as t1_report

    text = ("header\n\ncells\n\nreasons\n\nreading one\nreading two\n\nengines agree")
    monkeypatch.setattr(t1_report, "table1_cells", lambda table: table["rows"])
    monkeypatch.setattr(t1_report, "table1_format", lambda table: table["text"])
    table = {"rows": [{"verdict": "reproduced"}], "text": text,
             "meta": {"seed": 5, "params": {"name": "prototype"}}}
    assert t1_report.PART.section({"table1": table}) == {
        "table1_rows": [{"verdict": "reproduced"}],
        "table1_settings": [("seed", "5"), ("robot preset", "prototype")],
        "table1_notes": ["reading one", "reading two", "engines agree"]}
    assert t1_report.PART.section({"table1": None}) == {
        "table1_rows": [], "table1_settings": [], "table1_notes": []}


def _heat_map(matrices, rc=None):
    """(figure, tight) that heatmap_figure hands to draw.to_svg, drawn under the matplotlib
    settings ``rc`` (the figure is kept for the test instead of being written out)."""
    import matplotlib

    from crossval.families.matrices import figures as matrices_figures

    kept = {}

    def keep(fig, alt, tight=True):
        kept["fig"], kept["tight"] = fig, tight
        return "<svg/>"

    original = matrices_figures.draw.to_svg
    matrices_figures.draw.to_svg = keep
    try:
        with matplotlib.rc_context(rc or {}):
            assert matrices_figures.heatmap_figure(matrices) == "<svg/>"
    finally:
        matrices_figures.draw.to_svg = original
    return kept["fig"], kept["tight"]


def test_the_heat_map_is_laid_out_at_its_margins_without_a_second_draw():
    """draw.fit puts the drawn boxes 0.55 in from the left, 0.5 in from the top (the titles) and
    0.9 in from the right (the colour bar's labels), 0.55 in (its default) from the bottom; the
    SVG is written as laid out (tight=False)."""
    import matplotlib
    import numpy as np

    E = np.full((9, 9), 1e-14).tolist()
    fig, tight = _heat_map({"a": E, "b": E, "c": E})
    assert tight is False
    w, h = fig.get_size_inches()
    boxes = [ax.get_position() for ax in fig.axes]
    assert abs(min(b.x0 for b in boxes) * w - 0.55) < 1e-9
    assert abs(w - max(b.x1 for b in boxes) * w - 0.9) < 1e-9
    assert abs(h - max(b.y1 for b in boxes) * h - 0.5) < 1e-9
    assert abs(min(b.y0 for b in boxes) * h - 0.55) < 1e-9
    panels = [ax for ax in fig.axes if ax.images]
    (colourbar,) = [ax for ax in fig.axes if not ax.images]
    # one colour bar for every panel: it is beside the last, and the panels keep one size
    sizes = {(round(ax.get_position().width * w, 9), round(ax.get_position().height * h, 9))
             for ax in panels}
    assert len(sizes) == 1
    assert colourbar.get_position().x0 > max(ax.get_position().x1 for ax in panels)
    # its length is 0.8 of the panels' row: figure height 2.5 in between matplotlib's default
    # subplot top and bottom
    row = 2.5 * (matplotlib.rcParams["figure.subplot.top"]
                 - matplotlib.rcParams["figure.subplot.bottom"])
    assert abs(colourbar.get_position().height * h - 0.8 * row) < 1e-9
    # its scale is the panels' log10 range, 1e-18 to 1e-12
    assert colourbar.get_ylim() == (-18.0, -12.0)
    matplotlib.pyplot.close(fig)


def test_the_heat_map_colours_are_its_own_whatever_the_matplotlib_settings():
    import matplotlib
    import numpy as np

    E = np.full((9, 9), 1e-14).tolist()
    fig, _ = _heat_map({"a": E, "b": E}, rc={"image.cmap": "gray"})
    panels = [ax for ax in fig.axes if ax.images]
    assert [ax.images[0].get_cmap().name for ax in panels] == ["viridis", "viridis"]
    matplotlib.pyplot.close(fig)


def test_the_pendulum_ratios_are_equal_within_one_part_in_a_billion_of_the_largest():
    import numpy as np

    from crossval.families.matrices.findings import _ratio_text

    equal = "At a typical pose each pendulum's diagonal entry of M is exactly {} times the engines'."
    # 1e-9 apart at 2: within 1e-9 x 2 = 2e-9; 5e-8 apart at 100: within 1e-7
    assert _ratio_text(np.array([2.0, 2.0 + 1e-9, 2.0, 2.0])) == equal.format("2.00")
    assert _ratio_text(np.array([100.0, 100.0 + 5e-8])) == equal.format("100.00")
    assert _ratio_text(np.array([100.0, 100.0 + 2e-7])) == (
        "At a typical pose the pendulum diagonal entries are 100.00x to 100.00x the engines'.")
