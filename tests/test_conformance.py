"""The conformance report of ``crossval check ... --html DIR`` (crossval/oracle/conformance.py),
from real oracle checks: the exact Lagrangian (passes), the degrees-reading fake of
tests/oracle_fakes.py (fails every check, diagnosed), a mass matrix with one entry off by a
constant (no recognised pattern: the error structure) and, through the command line, the
oracle's own exported CSV with a planted contact-path ramp checked at tier contact. Then a real
browser opens the page: no text overlaps in any figure, every figure has alt text, and a
screenshot goes to reports/screenshots/conformance.png."""

from __future__ import annotations

import html
import json
import re
from pathlib import Path

import numpy as np
import pytest

from crossval.cli import main
from crossval.errors import ParameterError
from crossval.foundations.params import PAPER
from crossval.grading import tiers as grading
from crossval.oracle import check, conformance
from crossval.oracle.adapters import LagrangianImplementation
from crossval.oracle.conformance import RecordingImplementation, tier_cells, write_conformance
from tests.oracle_fakes import DegreesModel

ROOT = Path(__file__).resolve().parent.parent
#: The ramp planted on the exported x column: x + RAMP * t (m); the contact-path error is then
#: RAMP * t, whose tier horizons on the 0.01-s grid follow by hand (see test_cli_...).
RAMP = 3e-4
OFFSET = 1e-3  #: what OffsetMassModel adds to M[a1, a1]


class OffsetMassModel(LagrangianImplementation):
    """M[5, 5] (a1, a1) off by a constant: no hypothesis explains it (the error structure)."""

    name = "offset_mass"

    def mass_matrix(self, q):
        M = super().mass_matrix(q).copy()
        M[5, 5] += OFFSET
        return M


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    """(reports, folder, html text, samples): three implementations checked (quick,
    double_half) through RecordingImplementation and written as one conformance report."""
    reports, samples = [], {}
    for model in (LagrangianImplementation, DegreesModel, OffsetMassModel):
        impl = RecordingImplementation(model())
        reports.append(check(impl, quick=True, scenarios=["double_half"], params=PAPER))
        samples[impl.name] = impl.samples
    folder = tmp_path_factory.mktemp("conformance")
    path = write_conformance(reports, folder, params=PAPER, tier=None, samples=samples)
    assert path == folder / "index.html"
    return reports, folder, path.read_text(encoding="utf-8"), samples


def _text(fragment: str) -> str:
    """Visible text of an HTML fragment (tags dropped, entities decoded, spaces collapsed)."""
    return " ".join(html.unescape(re.sub(r"<[^>]+>", " ", fragment)).split())


def _element(page_html: str, ident: str, tag: str) -> str:
    m = re.search(rf'<{tag}\b[^>]*\bid="{re.escape(ident)}"[^>]*>(.*?)</{tag}>', page_html,
                  flags=re.S)
    assert m, f"no <{tag} id={ident!r}> in the page"
    return m.group(1)


def _svgs(fragment: str) -> list[str]:
    return re.findall(r"<svg\b.*?</svg>", fragment, flags=re.S)


def test_recording_keeps_the_protocol():
    """The wrapper keeps simulate's samples and hides nothing it lacks (a missing optional
    method is still reported as skipped, not called)."""
    class Minimal:
        def mass_matrix(self, q):
            return LagrangianImplementation().mass_matrix(q)

        def bias(self, q, qd):
            return LagrangianImplementation().bias(q, qd)

        def gravity(self, q):
            return LagrangianImplementation().gravity(q)

    rec = RecordingImplementation(Minimal())
    assert rec.name == "Minimal" and not hasattr(rec, "simulate") and not hasattr(rec, "energy")
    r = check(rec, quick=True, scenarios=["double_half"])
    assert r["trajectory:double_half"].status == "skip" and r["energy"].status == "skip"
    assert r["mass_matrix"].status == "pass" and rec.samples == {}


def test_verdict_robot_and_settings(page):
    reports, _, text, _ = page
    verdict = _text(_element(text, "verdict", "p"))
    assert verdict.startswith("FAIL at tier exact (1e-07)")
    n_fail = sum(c.status == "fail" for r in reports for c in r.checks)
    n_pass = sum(c.status == "pass" for r in reports for c in r.checks)
    n_skip = sum(c.status == "skip" for r in reports for c in r.checks)
    assert f"{n_pass} passed, {n_fail} failed, {n_skip} skipped" in verdict
    names = _text(_element(text, "implementations", "p"))
    assert all(r.implementation in names for r in reports)
    from crossval import __version__

    assert f"crossval {__version__}, oracle data v2" in names
    robot = _element(text, "robot", "table")
    for k, v in PAPER.as_dict().items():  # every parameter with its value
        shown = conformance._fmt(v) if isinstance(v, float) else str(v)
        assert f'<tr><td>{k}</td><td class="num">{html.escape(shown)}</td>' in robot, k
    robot = _text(robot)
    assert "R 1 m shell radius" in robot and "m 0.25 kg" in robot
    settings = _text(_element(text, "settings", "table"))
    assert "DOP853, rtol 1e-12" in settings and "every 0.01 s" in settings
    for name, b in grading.tier_bounds().items():
        assert f"tier {name} {b:.0e}" in settings


def test_every_check_with_status_grade_and_horizons(page):
    reports, _, text, _ = page
    for i, r in enumerate(reports):
        table = _element(text, f"r{i}-checks", "h3")
        assert r.implementation in _text(table)
        for c in r.checks:
            row = _text(_element(text, f"r{i}-check-{c.name.replace(':', '-')}", "tr"))
            assert row.startswith(f"{c.status.upper()} {c.name} "), row
            if c.status != "skip":
                assert (">" if c.status == "fail" else "<=") + f" {c.tolerance:.0e}" in row
            p = c.details.get("profile")
            if p:
                assert f"GRADE {p['grade']}" in row and p["tier"] == "exact"
                assert " ".join(h["text"] for h in tier_cells(p)) in row
    lag, deg = reports[0]["trajectory:double_half"], reports[1]["trajectory:double_half"]
    row = _text(_element(text, "r0-check-trajectory-double_half", "tr"))
    assert lag.details["profile"]["grade"] == "exact" and "whole whole whole whole" in row
    row = _text(_element(text, "r1-check-trajectory-double_half", "tr"))
    assert deg.details["profile"]["grade"] == "none" and "never never never never" in row


def test_every_failure_shows_its_diagnosis(page):
    reports, _, text, _ = page
    failed = [(i, c) for i, r in enumerate(reports) for c in r.checks if c.status == "fail"]
    assert len(failed) == 6 + 1  # every check of the degrees fake, offset_mass's M
    for i, c in failed:
        block = _text(_element(text, f"r{i}-check-{c.name.replace(':', '-')}-diagnosis", "div"))
        assert reports[i].implementation in block
        diags = c.details.get("diagnoses") or []
        if reports[i].implementation == "fake_degrees":
            assert [d["name"] for d in diags] == ["degrees"]
        for d in diags:
            assert d["name"] in block and _text(d["text"]) in block
            assert f"{d['name']} {conformance._fmt(d['residual'])} " in block
    off = _text(_element(text, "r2-check-mass_matrix-diagnosis", "div"))
    det = reports[2]["mass_matrix"].details["error_structure"]
    assert "no recognised pattern" in off and det["entries_off"] == [[5, 5]]
    assert "entries_off [[5, 5]]" in off and f"constant offset {OFFSET:g}" in off
    assert 'id="r0-check-mass_matrix-diagnosis"' not in text  # a pass has no diagnosis


def test_figures_units_tier_lines_and_paths(page):
    reports, _, text, samples = page
    for i, r in enumerate(reports):
        sec = _element(text, f"r{i}-check-trajectory-double_half-figures", "h3")
        assert r.implementation in _text(sec)
        start = text.index(f'id="r{i}-check-trajectory-double_half-figures"')
        part = text[start:text.index('<table class="facts">', start)]
        err, path = _svgs(part)
        p = r["trajectory:double_half"].details["profile"]
        for label in ("t (s)", "error (R; rad)", "contact path |(x, y) - ref| / R (R)",
                      "orientation angle (rad)", "largest pendulum angle error (rad)",
                      f"checked horizon: {p['horizon_s']:.4g} s"):
            assert f">{html.escape(label, quote=False)}<" in err, label
        for name, b in grading.tier_bounds().items():
            assert f">tier {name}: {b:.0e}<" in err
        assert re.search(r'<svg role="img" aria-label="Error against the reference', err)
        for label in ("x (m)", "y (m)", "reference", "submission", "start"):
            assert f">{label}<" in path, label
        # the submission's path drawn is what its simulate returned, on the checked grid
        rec = samples[r.implementation]["trajectory:double_half"]
        model = {"lagrangian": LagrangianImplementation, "fake_degrees": DegreesModel,
                 "offset_mass": OffsetMassModel}[r.implementation]()
        assert rec["q"].shape == (p["n_samples"], 9) and rec["t"][-1] == p["horizon_s"]
        np.testing.assert_array_equal(rec["q"], model.simulate("double_half", rec["t"])[:, :9])
    # the degrees fake leaves every tier at t = 0: the first divergence is marked
    start = text.index('id="r1-check-trajectory-double_half-figures"')
    assert ">first above tier exact: 0 s<" in text[start:]


def test_json_matches_the_reports(page):
    reports, folder, _, _ = page
    doc = json.loads((folder / "conformance.json").read_text())
    assert doc["reports"] == json.loads(grading.reports_json(reports))["reports"]
    assert doc["passed"] is False and doc["format"] == "crossval-oracle-report"
    conf = doc["conformance"]
    assert conf["tier"] == "exact" and conf["robot"] == PAPER.as_dict()
    assert conf["tier_bounds"] == grading.tier_bounds() and conf["quick"] is True
    names = [[c["name"] for c in r["checks"]] for r in doc["reports"]]
    assert names == [[c.name for c in r.checks] for r in reports]


def test_tier_mismatch_and_empty_are_errors(page, tmp_path):
    reports = page[0]
    with pytest.raises(ParameterError, match="judged at tier 'exact'.*tier 'contact'"):
        write_conformance(reports, tmp_path, params=PAPER, tier="contact")
    with pytest.raises(ParameterError, match="no report"):
        write_conformance([], tmp_path, params=PAPER)
    assert list(tmp_path.iterdir()) == []


def test_cli_unwritable_folder_is_one_line_before_any_work(tmp_path, capsys):
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    # the trajectory file does not exist: the --html error comes first, before any reading
    rc = main(["check", "--trajectory", str(tmp_path / "missing.csv"), "--html", str(blocker)])
    out, err = capsys.readouterr()
    assert rc == 2 and out == ""
    assert err.strip().splitlines() == [
        f"crossval: --html: cannot write to {blocker} (it exists and is not a folder)"]


def _ramp_csv(src: Path, dst: Path) -> None:
    lines = src.read_text().splitlines()
    k = next(i for i, line in enumerate(lines) if line.startswith("t,"))
    ix = lines[k].split(",").index("x")
    out = lines[:k + 1]
    for line in lines[k + 1:]:
        v = line.split(",")
        v[ix] = repr(float(v[ix]) + RAMP * float(v[0]))
        out.append(",".join(v))
    dst.write_text("\n".join(out) + "\n")


def test_cli_writes_the_report_for_a_trajectory_file(tmp_path, capsys):
    assert main(["oracle", "export", str(tmp_path / "oracle"), "--quick", "--verify",
                 "none"]) == 0
    csv = tmp_path / "ramp.csv"
    _ramp_csv(tmp_path / "oracle" / "trajectories" / "double_half.csv", csv)
    capsys.readouterr()
    out_dir = tmp_path / "html"
    rc = main(["check", "--trajectory", str(csv), "--quick", "--tier", "contact",
               "--html", str(out_dir)])
    out = capsys.readouterr().out
    assert rc == 0 and out.strip().splitlines()[-1] == f"wrote {out_dir / 'index.html'}"
    text = (out_dir / "index.html").read_text()
    doc = json.loads((out_dir / "conformance.json").read_text())
    prof = doc["reports"][0]["checks"][0]["details"]["profile"]
    # the error is RAMP t on the 0.01-s grid: exact (1e-7) is left at the first sample after
    # t = 0; tight_contact (1e-5) holds while RAMP t <= 1e-5, i.e. to t = 0.03 s (3e-4 * 0.04 >
    # 1e-5); contact and qualitative hold over the whole 0.5 s (max 1.5e-4)
    assert prof["tiers"]["exact"]["held_until_s"] == 0.0
    assert prof["tiers"]["exact"]["left_at_s"] == pytest.approx(0.01, abs=1e-12)
    assert prof["tiers"]["tight_contact"]["held_until_s"] == pytest.approx(0.03, abs=1e-12)
    assert prof["grade"] == "contact" and prof["tier"] == "contact"
    row = _text(_element(text, "r0-check-trajectory-double_half", "tr"))
    assert row.startswith("PASS trajectory:double_half")
    assert "GRADE contact" in row and "until 0 s until 0.03 s whole whole" in row
    assert _text(_element(text, "verdict", "p")).startswith("PASS at tier contact (1e-03)")
    assert str(csv) in _text(_element(text, "implementations", "p"))
    start = text.index('id="r0-check-trajectory-double_half-figures"')
    assert len(_svgs(text[start:])) == 2  # the error figure and the file's contact path
    assert ">submission<" in text[start:] and "no contact-path figure" not in text
    # the same file at the default tier (exact) fails: exit status 1, the page says FAIL
    rc = main(["check", "--trajectory", str(csv), "--quick", "--html", str(out_dir), "--json"])
    cap = capsys.readouterr()
    assert rc == 1 and json.loads(cap.out)["passed"] is False
    assert cap.err.strip().splitlines()[-1] == f"wrote {out_dir / 'index.html'}"
    text = (out_dir / "index.html").read_text()
    assert _text(_element(text, "verdict", "p")).startswith("FAIL at tier exact (1e-07)")
    assert 'id="r0-check-trajectory-double_half-diagnosis"' in text


# -- in a real browser ---------------------------------------------------------------------------
@pytest.mark.xdist_group("report")
def test_conformance_page_in_chromium(page, tmp_path):
    from tests.test_browser import _chromium, _run

    browser = _chromium()
    _, folder, text, _ = page
    url = (folder / "index.html").as_uri()
    out = _run(browser, tmp_path, "--window-size=1200,1500", "--virtual-time-budget=3000",
               "--dump-dom", url + "#selftest")
    assert out.returncode == 0, out.stderr[-2000:]
    m = re.search(r'<pre id="selftest">(.*?)</pre>', out.stdout, flags=re.S)
    assert m, "the page's self-test did not run (JavaScript error before it?)"
    st = json.loads(html.unescape(m.group(1)))
    assert st["errors"] == [] and st["sections"] == ["verdict-section", "checks",
                                                     "trajectories", "failures"]
    figs = st["figures"]
    assert len(figs) == len(_svgs(text)) == 3 * 2  # per implementation: error and path figures
    assert all(f["w"] > 100 and f["h"] > 100 for f in figs), figs
    assert all(len(f["label"]) > 40 and f["title"] == f["label"] for f in figs)  # alt text
    assert all(f["texts"] >= 8 and f["legends"] >= 1 for f in figs)  # text as text, a legend
    assert [f["text_overlaps"] for f in figs if f["text_overlaps"]] == []
    assert [f["overlaps"] for f in figs if f["overlaps"]] == []  # no legend over an axes area
    shots = ROOT / "reports" / "screenshots"
    shots.mkdir(parents=True, exist_ok=True)
    shot = shots / "conformance.png"
    out = _run(browser, tmp_path, "--window-size=1200,1500", "--virtual-time-budget=3000",
               f"--screenshot={shot}", url)
    assert out.returncode == 0 and shot.stat().st_size > 20_000
