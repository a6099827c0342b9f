"""``crossval conformance``: the command on registered libraries.

The default tests put fake libraries in place of the registry (tests/conformance_fakes.py):
crossval's own Pinocchio free-flyer model read as an outside library, with the missing-Tdot
mistake planted (its bias mapped as T^T h); a distribution that is not installed; an adapter
that raises inside. The expectations come from the planted mistake and Pinocchio's
documentation (its free-flyer velocity is [B_v, B_omega] in the body frame, LOCAL), not from
the command. The ``conformance``-marked test runs the command on the real installed libraries
and checks each one's measured representation against the library's documented one.
"""

from __future__ import annotations

import json

import pytest

from crossval.cli import main
from crossval.conformance import libraries, page
from crossval.conformance import run as conformance_run
from tests.conformance_fakes import CLOSED_LOOP, FAKE, MISSING, RAISES

MATRIX_CHECKS = ["mass_matrix", "bias", "gravity", "energy", "constraint"]


def _run(monkeypatch, tmp_path, libs, *extra):
    monkeypatch.setattr(libraries, "LIBRARIES", tuple(libs))
    status = main(["conformance", "--out", str(tmp_path), "--quick", *extra])
    doc = json.loads((tmp_path / "conformance.json").read_text())
    return status, {e["library"]: e for e in doc["libraries"]}, doc


def test_the_planted_missing_tdot_is_graded_and_named_and_a_missing_library_is_named(
        monkeypatch, tmp_path, capsys):
    """The planted library: measured "body" (Pinocchio's LOCAL free-flyer velocity), M, G,
    energy and constraint within their bounds, the bias failing by far more than its bound with
    the oracle's "velocity_map_derivative" for the body representation; the missing one named
    with its pinned install command; exit status 0 (a failing check is a finding)."""
    status, libs, doc = _run(monkeypatch, tmp_path, [FAKE, MISSING])
    out = capsys.readouterr().out
    assert status == 0
    fake = libs["pinocchio-without-tdot"]
    assert fake["status"] == "ran"
    import importlib.metadata as md
    assert fake["version"] == md.version("pin")
    (rep,) = fake["representations"]
    assert rep["measured"] == "body" and rep["documented"] == "body"
    assert rep["errors"]["body"] < 1e-13
    assert min(v for k, v in rep["errors"].items() if k != "body") > 0.1
    checks = {c["name"]: c for c in rep["checks"]}
    assert list(checks) == MATRIX_CHECKS
    for name in ("mass_matrix", "gravity", "energy", "constraint"):
        assert checks[name]["status"] == "pass", checks[name]
    bias = checks["bias"]
    assert bias["status"] == "fail" and bias["value"] > 1e3 * bias["bound"]
    assert bias["diagnoses"][0] == "velocity_map_derivative", bias
    assert "time derivative is missing" in bias["diagnosis"]
    assert "[B_v, B_omega]" in bias["diagnosis"]
    finding = " ".join(fake["finding"])
    assert "measured as documented" in finding
    assert "Differs: bias" in finding and "time derivative is missing" in finding
    assert "mass_matrix, gravity, energy, constraint" in finding

    missing = libs["no-such-library"]
    assert missing["status"] == "not installed" and missing["version"] is None
    assert missing["install"] == 'pip install "crossval-no-such-distribution==1.2.3"'
    assert missing["representations"] == []
    assert 'NOT INSTALLED: no-such-library (pip install "crossval-no-such-distribution==1.2.3")' \
        in out
    page = (tmp_path / "index.html").read_text()
    assert "crossval-no-such-distribution==1.2.3" in page
    assert 'id="l0-body-bias"' in page and 'href="#l0-body-bias"' in page
    assert doc["quick"] is True and doc["tier"] == "exact"
    assert {"created", "commit", "versions", "machine"} <= set(doc)


def test_a_library_that_raises_inside_is_one_line_and_status_1(monkeypatch, tmp_path, capsys):
    """The raising library: one stderr line naming it and its error, status 1; the others
    still run and the page is written."""
    status, libs, _ = _run(monkeypatch, tmp_path, [RAISES, FAKE])
    err = capsys.readouterr().err
    assert status == 1
    lines = [ln for ln in err.splitlines() if ln.startswith("crossval conformance:")]
    assert lines == ["crossval conformance: raises-inside: RuntimeError: planted failure "
                     "inside the library"]
    assert libs["raises-inside"]["status"] == "error"
    assert libs["pinocchio-without-tdot"]["status"] == "ran"
    assert (tmp_path / "index.html").exists()


def test_only_the_libraries_named_run_and_an_unknown_name_is_status_2(monkeypatch, tmp_path,
                                                                         capsys):
    status, libs, _ = _run(monkeypatch, tmp_path, [FAKE, MISSING], "--libraries",
                           "crossval-no-such-distribution")
    assert status == 0 and list(libs) == ["no-such-library"]
    monkeypatch.setattr(libraries, "LIBRARIES", (FAKE,))
    assert main(["conformance", "--out", str(tmp_path / "x"), "--libraries", "nope"]) == 2
    assert "--libraries: unknown library 'nope'; registered: pinocchio-without-tdot" in \
        capsys.readouterr().err


def test_a_closed_loop_library_gets_the_closed_loop_checks(monkeypatch, tmp_path):
    """A library with "closed_loop" runs each closed-loop scenario on its plant (here the
    exact comparator's own: every channel within the exact tier) and reports them by scenario."""
    monkeypatch.setattr(conformance_run, "CLOSED_LOOP_SCENARIOS", ("line",))
    status, libs, _ = _run(monkeypatch, tmp_path, [CLOSED_LOOP])
    assert status == 0
    checks = {c["name"]: c for c in libs["pinocchio-closed-loop"]["representations"][0]["checks"]}
    loop = [n for n in checks if n.startswith("closed_loop:")]
    assert sorted(loop) == sorted(f"closed_loop:line:{ch}" for ch in (
        "completed", "path", "encoder", "encoder_rate", "gyro", "accel", "tracker"))
    assert all(checks[n]["status"] == "pass" for n in loop)
    assert checks["closed_loop:line:completed"]["where"] == "t = 0.2 s"


#: Each library's representations as its own documentation names them, and what they are
#: (adam's and iDynTree's Representations, DART's FreeJoint): {library: {label: maps name}}.
DOCUMENTED = {
    "adam-robotics": {"MIXED_REPRESENTATION": "mixed", "BODY_FIXED_REPRESENTATION": "body",
                      "INERTIAL_FIXED_REPRESENTATION": "inertial"},
    "iDynTree": {"MIXED_REPRESENTATION": "mixed", "BODY_FIXED_REPRESENTATION": "body",
                 "INERTIAL_FIXED_REPRESENTATION": "inertial"},
    "DART": {"FreeJoint [W_omega, W_v]": "mixed"},
    "jaxsim": {"VelRepr.Mixed": "mixed", "VelRepr.Body": "body", "VelRepr.Inertial": "inertial"},
    "MuJoCo Warp": {"free joint [W_v, B_omega]": "free_joint"},
}
#: The matrix checks a library fails for a documented reason (crossval/conformance/README.md):
#: jaxsim's potential energy has the wrong sign; MuJoCo Warp computes in float32 (about 3e-7
#: against the oracle's 1e-10).
KNOWN_FAILING = {"jaxsim": {"energy"}, "MuJoCo Warp": set(MATRIX_CHECKS)}


@pytest.mark.conformance
@pytest.mark.every_installed_library
def test_the_real_libraries_measured_conventions_are_the_documented_ones(tmp_path, capsys):
    """Every registered library within the CI install budget installed and run (one that is
    not fails here), a heavier one run when installed, else its recorded last measurement
    (with its version and date) used: each representation measured as documented, every
    matrix check within its bound; exit status 0."""
    status = main(["conformance", "--out", str(tmp_path), "--quick"])
    assert status == 0, capsys.readouterr().err
    doc = json.loads((tmp_path / "conformance.json").read_text())
    for e in doc["libraries"]:
        if e["status"] == "ran":
            shown = e
        else:
            assert e["status"] == "not installed" and e["ci"] is False, (e["library"], e)
            shown = e["last_measured"]
            assert shown["version"] == e["version_measured"] and shown["created"], shown
        for r in shown["representations"]:
            assert r["measured"] == r["documented"], (e["library"], r["label"], r["errors"])
            failing = KNOWN_FAILING.get(e["library"], set())
            for c in r["checks"]:
                if c["name"] in MATRIX_CHECKS:
                    want = "fail" if c["name"] in failing else "pass"
                    assert c["status"] == want, (e["library"], r["label"], c)
        if e["library"] in DOCUMENTED:
            got = {r["label"]: r["measured"] for r in shown["representations"]}
            assert got == DOCUMENTED[e["library"]], e["library"]


def test_the_readme_shows_the_recorded_figures():
    """crossval/conformance/README.md's matrix and install table are those of measured.json
    and installs.json (``python -m crossval.conformance.page`` writes them)."""
    text = page.README.read_text()
    assert page.fill_readme(text) == text, "run python -m crossval.conformance.page"
    blocks = page.readme_blocks()
    for name in ("install-table", "measured-matrix"):
        assert blocks[name] in text, name
    # the project's README shows the recorded matrix (with its date and versions)
    text = page.PROJECT_README.read_text()
    assert page.fill_readme(text) == text, "run python -m crossval.conformance.page"
    assert page.readme_blocks()["measured-summary"] in text
    # one row per library: the five recorded, each with its own measured representations
    rows = [ln for ln in page.readme_blocks()["measured-summary"].splitlines()
            if ln.startswith("| ") and not ln.startswith("| library")]
    from crossval.conformance.run import RECORDED

    ran = [e for e in json.loads(RECORDED.read_text())["libraries"] if e["status"] == "ran"]
    assert [r.split(" | ")[0][2:] for r in rows] == [e["library"] for e in ran], rows
    for r, e in zip(rows, ran):
        assert r.split(" | ")[2] == ", ".join(x["measured"] for x in e["representations"])


def test_the_ci_budget_needs_both_the_time_and_the_size():
    from crossval.conformance.installs import in_ci_budget

    budget = {"seconds": 60.0, "size_mb": 100.0}
    assert in_ci_budget({"seconds": 60.0, "beyond_crossval_mb": 100.0}, budget) is True
    assert in_ci_budget({"seconds": 60.1, "beyond_crossval_mb": 1.0}, budget) is False
    assert in_ci_budget({"seconds": 1.0, "beyond_crossval_mb": 100.1}, budget) is False
    # the recorded installs against the stated budget: adam (casadi) within it, jaxsim (jax)
    # and MuJoCo Warp (warp-lang) beyond, as the extras and .ci/run split them
    from crossval.conformance.installs import load

    libs = load()["libraries"]
    assert {k: in_ci_budget(v) for k, v in libs.items()} == {
        "idyntree": True, "dartpy": True, "adam-robotics": True, "jaxsim": False,
        "mujoco-warp": False}
    assert in_ci_budget(None, budget) is None


def test_what_crossval_already_requires_is_followed_through_its_requirements():
    """numpy and scipy directly, markupsafe through jinja2; no outside library; names compared
    as pip does (PEP 503)."""
    from crossval.conformance.installs import crossval_requirements, normalise

    have = crossval_requirements()
    assert {"numpy", "scipy", "jinja2", "markupsafe"} <= have
    assert not {"adam-robotics", "idyntree", "dartpy", "casadi"} & have
    assert normalise("urdfdom_py") == normalise("Urdfdom.Py") == "urdfdom-py"


def test_a_library_not_installed_shows_its_recorded_last_measurement(monkeypatch, tmp_path):
    """A registered library not installed here whose result measured.json records: its entry
    carries that result (version, date), and the page shows its rows as the last measured."""
    recorded = json.loads(conformance_run.RECORDED.read_text())
    last = next(e for e in recorded["libraries"] if e["status"] == "ran")
    absent = libraries.Library(last["library"], "crossval-no-such-distribution",
                               last["version"], "tests.conformance_fakes",
                               (libraries.Offer("PinocchioAsLibrary", "body", "LOCAL", True),))
    status, libs, _ = _run(monkeypatch, tmp_path, [absent])
    assert status == 0
    e = libs[last["library"]]
    assert e["status"] == "not installed"
    assert e["last_measured"]["version"] == last["version"]
    assert e["last_measured"]["created"] == recorded["created"]
    assert e["last_measured"]["representations"] == last["representations"]
    page_text = (tmp_path / "index.html").read_text()
    assert f"last measured {recorded['created'][:10]}" in page_text
    assert page_text.count('<tr class="recorded">') == len(last["representations"])
