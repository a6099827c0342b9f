"""crossval/oracle/pytest_plugin.py in this process: its hooks called directly, its items built
under the running pytest Session node, the oracle's checks replaced by recorders (no check runs).

The expectations are the plugin's documented contract (its module docstring, docs/oracle.md's
"The pytest plugin"): the three options ``--crossval-impl=MODULE:OBJECT``, ``--crossval-quick``
and ``--crossval-tier`` with the four tiers (default exact); one item per named check,
``crossval-oracle::<check>``, added to whatever else is collected; a failure reported as the
check's one-line message, a skip with its note; nothing at all without ``--crossval-impl``; a bad
``--crossval-impl`` a usage error ``crossval: <message>``.
"""

from __future__ import annotations

import sys

import pytest

from crossval.errors import ParameterError
from crossval.grading.verdict import OracleCheck
from crossval.oracle import checks, cli
from crossval.oracle import pytest_plugin as plugin


# -- pytest_addoption ---------------------------------------------------------------------------
class _Group:
    def __init__(self):
        self.options = {}

    def addoption(self, name, **kwargs):
        self.options[name] = kwargs


class _Parser:
    def __init__(self):
        self.groups = {}

    def getgroup(self, name, description=""):
        self.groups[name] = (description, _Group())
        return self.groups[name][1]


def test_the_options_are_the_documented_ones():
    parser = _Parser()
    plugin.pytest_addoption(parser)
    assert list(parser.groups) == ["crossval"]
    description, group = parser.groups["crossval"]
    assert description == "crossval oracle conformance tests"
    assert group.options == {
        "--crossval-impl": {"action": "store", "default": None, "metavar": "MODULE:OBJECT",
                            "help": "check this implementation against the crossval oracle"},
        "--crossval-quick": {"action": "store_true", "default": False,
                             "help": "oracle checks on 10 configurations and 0.5-s horizons"},
        "--crossval-tier": {"action": "store", "default": None,
                            "choices": ("exact", "tight_contact", "contact", "qualitative"),
                            "help": "pass/fail tier of the oracle's trajectory checks "
                                    "(default: exact)"},
    }


def test_the_options_parse_as_documented():
    """Through argparse (which pytest's option parser builds on): the values as typed, the
    defaults, and a tier that is not one of the four refused."""
    import argparse

    class Group:
        def __init__(self):
            self.argparser = argparse.ArgumentParser(exit_on_error=False)

        def addoption(self, *names, **kwargs):
            self.argparser.add_argument(*names, **kwargs)

    group = Group()
    plugin.pytest_addoption(type("P", (), {"getgroup": lambda self, *a: group})())
    parse = group.argparser.parse_args
    ns = parse(["--crossval-impl=m:o", "--crossval-quick", "--crossval-tier=contact"])
    assert (ns.crossval_impl, ns.crossval_quick, ns.crossval_tier) == ("m:o", True, "contact")
    ns = parse([])
    assert (ns.crossval_impl, ns.crossval_quick, ns.crossval_tier) == (None, False, None)
    with pytest.raises(argparse.ArgumentError, match="invalid choice: 'loose'"):
        parse(["--crossval-tier=loose"])
    assert "--crossval-impl MODULE:OBJECT" in group.argparser.format_help()


# -- a configuration without pytest ---------------------------------------------------------------
_NOTSET = object()


class _Config:
    """What the plugin reads of a pytest Config: ``getoption`` as pytest documents it (the
    option's value; ``default`` when no option of that name exists, ValueError without one),
    and the attributes the plugin sets."""

    def __init__(self, **options):
        self.options = options

    def getoption(self, name, default=_NOTSET):
        if name in self.options:
            return self.options[name]
        if default is _NOTSET:
            raise ValueError(f"no option named {name!r}")
        return default


class _Model:
    name = "recorded_model"

    def mass_matrix(self, q):
        return q

    def bias(self, q, qd):
        return q

    def gravity(self, q):
        return q


@pytest.fixture
def loads(monkeypatch):
    """load_implementation replaced by a recorder returning a fresh _Model per call."""
    calls = []

    def load(spec):
        calls.append(spec)
        return _Model()

    monkeypatch.setattr(cli, "load_implementation", load)
    return calls


def test_the_implementation_is_loaded_once_per_pytest_run(loads):
    config = _Config(crossval_impl="pkg.mod:Model")
    first = plugin._implementation(config)
    assert isinstance(first, _Model) and loads == ["pkg.mod:Model"]
    assert plugin._implementation(config) is first and loads == ["pkg.mod:Model"]


def test_configure_loads_the_implementation_at_start(loads):
    config = _Config(crossval_impl="pkg.mod:Model")
    plugin.pytest_configure(config)
    assert loads == ["pkg.mod:Model"] and isinstance(config._crossval_oracle_impl, _Model)


def test_configure_without_the_option_does_nothing(loads):
    """Its option unset, or not registered at all (the plugin registered after the command
    line was parsed)."""
    for config in (_Config(crossval_impl=None), _Config()):
        plugin.pytest_configure(config)
        assert loads == [] and not hasattr(config, "_crossval_oracle_impl")


def test_a_bad_implementation_is_a_usage_error_naming_it(monkeypatch):
    def load(spec):
        raise ParameterError(f"{spec}: cannot import nope (ModuleNotFoundError: no)")

    monkeypatch.setattr(cli, "load_implementation", load)
    with pytest.raises(pytest.UsageError) as e:
        plugin.pytest_configure(_Config(crossval_impl="nope:X"))
    assert str(e.value) == "crossval: nope:X: cannot import nope (ModuleNotFoundError: no)"
    assert e.value.__suppress_context__  # one line, no chained traceback


def test_the_real_loader_reaches_the_usage_error():
    """The plugin hands the option to crossval.oracle.cli.load_implementation as typed."""
    with pytest.raises(pytest.UsageError, match=r"^crossval: no_such_module_x:X: cannot import "
                                                r"no_such_module_x \(ModuleNotFoundError: "):
        plugin.pytest_configure(_Config(crossval_impl="no_such_module_x:X"))


# -- collection -----------------------------------------------------------------------------------
@pytest.fixture
def names(monkeypatch):
    monkeypatch.setattr(checks, "check_names", lambda *a, **k: ["mass_matrix", "trajectory:x"])


def test_with_the_option_one_item_per_check_is_added_to_what_was_collected(request, names):
    items = ["already collected"]
    plugin.pytest_collection_modifyitems(request.session, _Config(crossval_impl="m:o"), items)
    assert items[0] == "already collected"
    added = items[1:]
    assert [i.nodeid for i in added] == ["crossval-oracle::mass_matrix",
                                         "crossval-oracle::trajectory:x"]
    assert [(i.name, i.check_name) for i in added] == [("mass_matrix", "mass_matrix"),
                                                       ("trajectory:x", "trajectory:x")]
    assert all(isinstance(i, plugin.OracleItem) for i in added)
    assert added[0].reportinfo() == ("crossval-oracle", None, "crossval oracle: mass_matrix")


def test_without_the_option_nothing_is_added(request, names):
    for config in (_Config(crossval_impl=None), _Config()):
        items = []
        plugin.pytest_collection_modifyitems(request.session, config, items)
        assert items == []


# -- running an item ------------------------------------------------------------------------------
@pytest.fixture
def item(request, monkeypatch, names):
    """The item of ``trajectory:x`` under the running pytest Session node, with a _Model
    loaded and the options --crossval-quick and --crossval-tier=contact."""
    config = request.config
    monkeypatch.setattr(config, "_crossval_oracle_impl", _Model(), raising=False)
    monkeypatch.setattr(config.option, "crossval_quick", True, raising=False)
    monkeypatch.setattr(config.option, "crossval_tier", "contact", raising=False)
    items = []
    plugin.pytest_collection_modifyitems(request.session, _Config(crossval_impl="m:o"), items)
    return items[1]


def _run_check_answering(monkeypatch, result):
    calls = []

    def run_check(impl, name, quick=False, *, tier=None):
        calls.append((impl, name, quick, tier))
        return result

    monkeypatch.setattr(checks, "run_check", run_check)
    return calls


def test_an_item_runs_its_check_with_the_options(item, monkeypatch):
    passed = OracleCheck("trajectory:x", "pass", 1e-9, 1e-7, quantity="q", where="t = 0 s")
    calls = _run_check_answering(monkeypatch, passed)
    item.runtest()
    assert len(calls) == 1
    impl, name, quick, tier = calls[0]
    assert isinstance(impl, _Model) and name == "trajectory:x"
    assert quick is True and tier == "contact"
    assert item.user_properties == [("oracle", passed.message)]


def test_a_failing_check_fails_the_item_with_its_one_line_message(item, monkeypatch):
    failed = OracleCheck("trajectory:x", "fail", 0.5, 1e-7, quantity="q", where="t = 1 s",
                         diagnosis="degrees vs radians")
    _run_check_answering(monkeypatch, failed)
    with pytest.raises(plugin.OracleFailure) as e:
        item.runtest()
    assert str(e.value) == failed.message
    assert item.repr_failure(e) == failed.message


def test_a_skipped_check_skips_the_item_with_its_note(item, monkeypatch):
    skipped = OracleCheck("trajectory:x", "skip", note="no simulate method")
    _run_check_answering(monkeypatch, skipped)
    with pytest.raises(pytest.skip.Exception) as e:
        item.runtest()
    assert e.value.msg == "no simulate method"
    assert item.user_properties == [("oracle", "SKIP trajectory:x: no simulate method")]


def test_another_error_is_reported_as_pytest_reports_it_in_the_style_asked(item):
    try:
        raise ValueError("boom in the implementation")
    except ValueError:
        excinfo = pytest.ExceptionInfo.from_exc_info(sys.exc_info())
    line = str(item.repr_failure(excinfo, style="line"))
    long = str(item.repr_failure(excinfo, style="long"))
    assert "ValueError: boom in the implementation" in line
    assert "ValueError: boom in the implementation" in long
    assert len(line.splitlines()) == 1 < len(long.splitlines())
    assert str(item.repr_failure(excinfo)) == long  # the default style: long
