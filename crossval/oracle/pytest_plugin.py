"""pytest plugin: conformance tests against the oracle (entry point ``pytest11: crossval``).

    pytest --crossval-impl=package.module:object [--crossval-quick] [--crossval-tier=NAME]
    pytest -p crossval.oracle.pytest_plugin --crossval-impl=...   (without the entry point)

``object`` is an :class:`crossval.oracle.Implementation` instance, or a class / factory called
with no arguments. One test item per named check (``crossval-oracle::mass_matrix``, ...,
``crossval-oracle::trajectory:paper_free``) is added to whatever else is collected, so it works
from any directory, an empty one included. A failure prints the check's one-line message (worst
quantity, where, error and tolerance, likely cause); a missing optional method is a skip.
Trajectory checks pass or fail at ``--crossval-tier`` (exact, tight_contact, contact,
qualitative; default exact: :mod:`crossval.grading.tiers`); every message carries the grade
and each tier's horizon. Without ``--crossval-impl`` the plugin does nothing.
"""

from __future__ import annotations

import pytest


def pytest_addoption(parser):
    group = parser.getgroup("crossval", "crossval oracle conformance tests")
    group.addoption("--crossval-impl", action="store", default=None,
                    metavar="MODULE:OBJECT",
                    help="check this implementation against the crossval oracle")
    group.addoption("--crossval-quick", action="store_true", default=False,
                    help="oracle checks on 10 configurations and 0.5-s horizons")
    group.addoption("--crossval-tier", action="store", default=None,
                    choices=("exact", "tight_contact", "contact", "qualitative"),
                    help="pass/fail tier of the oracle's trajectory checks (default: exact)")


class OracleFailure(Exception):
    pass


class OracleItem(pytest.Item):
    def __init__(self, *, check_name: str, **kwargs):
        super().__init__(**kwargs)
        self.check_name = check_name

    def runtest(self):
        from crossval.oracle.checks import run_check

        impl = _implementation(self.config)
        result = run_check(impl, self.check_name, quick=self.config.getoption("crossval_quick"),
                           tier=self.config.getoption("crossval_tier"))
        self.user_properties.append(("oracle", result.message))
        if result.status == "skip":
            pytest.skip(result.note)
        if result.status == "fail":
            raise OracleFailure(result.message)

    def repr_failure(self, excinfo, style=None):
        if isinstance(excinfo.value, OracleFailure):
            return str(excinfo.value)
        return super().repr_failure(excinfo, style=style)

    def reportinfo(self):
        return "crossval-oracle", None, f"crossval oracle: {self.check_name}"


class OracleCollector(pytest.Collector):
    def collect(self):
        from crossval.oracle.checks import check_names

        return [OracleItem.from_parent(self, name=n, check_name=n) for n in check_names()]


def _implementation(config):
    impl = getattr(config, "_crossval_oracle_impl", None)
    if impl is None:
        from crossval.oracle.cli import load_implementation

        impl = load_implementation(config.getoption("crossval_impl"))
        config._crossval_oracle_impl = impl
    return impl


def pytest_configure(config):
    spec = config.getoption("crossval_impl", default=None)
    if spec:
        from crossval.errors import CrossvalError

        try:
            _implementation(config)
        except CrossvalError as exc:
            raise pytest.UsageError(f"crossval: {exc}") from None


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(session, config, items):
    if not config.getoption("crossval_impl", default=None):
        return
    collector = OracleCollector.from_parent(session, name="crossval-oracle",
                                            nodeid="crossval-oracle")
    items.extend(collector.collect())
