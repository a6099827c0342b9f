"""Every measured number in README.md and docs/*.md comes from docs/measurements.json, which
``python benchmarks/measure_docs.py --measure`` writes; nothing here runs an engine.

The docs write a measured number only as ``<!-- m:KEY -->TEXT<!-- /m -->`` and a generated block
as ``<!-- block:NAME -->`` newline ... newline ``<!-- /block:NAME -->``. These tests fail when a
span's or block's text differs from the JSON, when a KEY or NAME is unknown, when
docs/measurements.md or a block is stale against the JSON, and when a page states a timing
outside a span or block.
"""

from __future__ import annotations

import importlib.util
import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
JSON_PATH = ROOT / "docs" / "measurements.json"
PAGE_PATH = ROOT / "docs" / "measurements.md"

#: The KEYS the docs may use (the contract between the docs and the measurements).
KEYS = ("install_s", "venv_size_gb", "compile_s", "first_run_s", "run_s", "run_cpu_s",
        "run_three_engines_s", "quick_s", "export_s", "table_s", "checks_total", "checks_passed",
        "pytest_s", "pytest_passed", "pytest_skipped", "sweep_cases_per_s",
        "reference_steps_per_s")
BLOCKS = ("checks_table", "tolerances")
ENGINE_PACKAGES = ("pin", "mujoco", "pybullet", "drake")

SPAN = re.compile(r"<!-- m:([^ ]+) -->(.*?)<!-- /m -->")
BLOCK = re.compile(r"<!-- block:([^ ]+) -->\n(.*?)\n<!-- /block:\1 -->", re.DOTALL)
NUM = r"\d+(?:\.\d+)?(?:e-?\d+)?"
#: A timing: a number with a unit of time (the unit after a space or none), or a rate.
TIMING = re.compile(rf"(?<![\w.\-]){NUM} ?(?:ms|s|min|minutes?|seconds?|hours?)\b"
                    r"|\b(?:cases|steps)/s\b")
#: What a number with a unit of time may be outside a span, each a setting or a time on the
#: simulation's clock rather than a measured duration (a hyphenated setting, "a 5-s horizon",
#: and a step "dt 1e-3" never match TIMING in the first place):
ALLOWED = (
    # an instant on the simulation's clock: "lifts off at t = 0.43 s", "at 2.92 s", "after 3 s"
    re.compile(rf"\b(?:t ?=|at|after|until)(?: t ?=)? {NUM}(?:, {NUM})* ?s\b"),
    # a setting named by the word after it: "0.5 s simulated", "300 s wall-clock limit"
    re.compile(rf"\b{NUM} ?s (?:simulated|horizons?|windows?|timeout|(?:wall-clock )?limit)\b"),
    # a target or bound, not a measurement: "<= 90 s", "within about 2 s"
    re.compile(rf"(?:<=|within(?: about)?) {NUM} ?s\b"),
)


def _measure_docs():
    spec = importlib.util.spec_from_file_location("measure_docs",
                                                  ROOT / "benchmarks" / "measure_docs.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def md():
    return _measure_docs()


@pytest.fixture(scope="module")
def data():
    assert JSON_PATH.is_file(), (f"{JSON_PATH.relative_to(ROOT)} is missing: run python "
                                 "benchmarks/measure_docs.py --measure")
    return json.loads(JSON_PATH.read_text())


def _pages() -> list[Path]:
    return [ROOT / "README.md"] + sorted(p for p in (ROOT / "docs").glob("*.md") if p != PAGE_PATH)


def _timings_outside(text: str) -> list[str]:
    """The timings of ``text`` outside its spans and blocks and the :data:`ALLOWED` forms."""
    text = BLOCK.sub("", SPAN.sub("", text))
    for allowed in ALLOWED:
        text = allowed.sub("", text)
    lines = text.splitlines()
    found = []
    for m in TIMING.finditer(text):
        line = text.count("\n", 0, m.start())
        found.append(f"{m.group(0)!r} in: {lines[line].strip()[:120]}")
    return found


def test_the_json_has_every_key_and_the_machine(data):
    assert set(KEYS) <= set(data["values"]), sorted(set(KEYS) - set(data["values"]))
    for key, v in data["values"].items():
        assert isinstance(v["value"], (int, float)) and v["value"] >= 0, key
        assert v["unit"] in ("s", "GB", "", "cases/s", "steps/s"), (key, v["unit"])
        assert v["text"].strip() and v["how"].strip(), key
    m = data["machine"]
    for field in ("cpu", "cores", "python", "date", "commit", "load_before", "load_after"):
        assert m.get(field) not in (None, ""), field
    assert all(m["versions"].get(p) for p in ENGINE_PACKAGES), m["versions"]
    assert set(BLOCKS) <= set(data["blocks"])


def test_the_counts_and_rates_agree_with_their_own_figures(data):
    """checks_passed <= checks_total, the pytest counts are whole numbers, the rates positive."""
    v = {k: x["value"] for k, x in data["values"].items()}
    assert 0 < v["checks_passed"] <= v["checks_total"] == len(data["inputs"]["checks"])
    assert all(float(v[k]).is_integer() for k in ("checks_total", "pytest_passed",
                                                  "pytest_skipped"))
    assert v["sweep_cases_per_s"] > 0 and v["reference_steps_per_s"] > 1000


def test_every_span_and_block_in_the_docs_is_the_jsons(data):
    wrong = []
    for page in _pages():
        text, rel = page.read_text(), page.relative_to(ROOT)
        spans, blocks = SPAN.findall(text), BLOCK.findall(text)
        if text.count("<!-- m:") != len(spans) or text.count("<!-- block:") != len(blocks):
            wrong.append(f"{rel}: a span or block without its closing mark")
        for key, shown in spans:
            if key not in data["values"]:
                wrong.append(f"{rel}: unknown KEY {key}")
            elif shown != data["values"][key]["text"]:
                wrong.append(f"{rel}: {key} shows {shown!r}, the JSON {data['values'][key]['text']!r}")
        for name, shown in blocks:
            if name not in data["blocks"]:
                wrong.append(f"{rel}: unknown block {name}")
            elif shown != data["blocks"][name]:
                wrong.append(f"{rel}: block {name} differs from the JSON's")
    assert not wrong, "\n".join(wrong + ["(python benchmarks/measure_docs.py --update-docs)"])


def test_the_page_and_the_blocks_are_fresh_against_the_json(md, data):
    assert md.render_blocks(data) == data["blocks"], "blocks stale: measure_docs.py --render"
    assert PAGE_PATH.read_text() == md.render_page(data), "docs/measurements.md stale: --render"


def test_no_page_states_a_timing_outside_a_span_or_block():
    found = [f"{page.relative_to(ROOT)}: {hit}" for page in _pages()
             for hit in _timings_outside(page.read_text())]
    assert not found, "\n".join(found)


def test_the_timing_guard_sees_each_form_and_allows_the_settings():
    timings = ["the run took 64 s", "pytest: 3 min 51 s", "rolling 23.5 ms late",
               "(0.26 cases/s)", "a yardstick of 24.5k steps/s", "about 2 min", "in 1.5s"]
    assert [len(_timings_outside(t)) for t in timings] == [1, 2, 1, 1, 1, 1, 1]
    settings = ["a 5-s horizon", "dt 1e-3", "lifts off at t = 0.43 s", "at 2.92 s, 0.01-s samples",
                "at t = 0, 0.01, 0.02 s", "0.5 s simulated", "target <= 90 s",
                "the run took <!-- m:run_s -->64 s<!-- /m -->", "0.25 R/s along x",
                "<!-- block:checks_table -->\n| 12 s |\n<!-- /block:checks_table -->"]
    assert [t for t in settings if _timings_outside(t)] == []


def test_seconds_are_written_as_the_docs_write_them(md):
    assert [md.seconds_text(s) for s in (4.66, 9.94, 64.4, 119.4, 231.2, 483.0)] == [
        "4.7 s", "9.9 s", "64 s", "119 s", "3 min 51 s", "8 min 3 s"]


def _check(quantity, engine, value, bound, area="contact", above=False):
    return {"area": area, "quantity": quantity, "engine": engine, "where": "w", "value": value,
            "bound": bound, "expect_above": above}


def test_the_checks_table_shows_each_models_check_nearest_its_bound(md):
    inputs = {"run": "a run", "engines": ["lagrangian", "mujoco", "pybullet"], "checks": [
        _check("slip", "mujoco", 1e-7, 1e-6), _check("slip", "mujoco", 5e-6, 1e-5),
        _check("slip", "pybullet", 2e-3, 1e-3),
        _check("paper_literal_disagreement", "mujoco", 0.25, 1e-3, "matrices", above=True),
        _check("paper_literal_disagreement", "mujoco", 0.5, 1e-3, "matrices", above=True),
        _check("lint_problems", "*", 0.0, 0.0, "models")]}
    lines = md.render_checks_table(inputs).splitlines()
    assert lines[0] == "| check | area | mujoco | pybullet | every model |"
    assert lines[2] == "| `slip` | contact | 5.00e-06 / 1.00e-05 | **FAIL** 0.002 / 0.001 |  |"
    assert lines[3] == "| `paper_literal_disagreement` | matrices | 0.25 / > 0.001 |  |  |"
    assert lines[4] == "| `lint_problems` | models |  |  | 0 / 0 |"
    assert "6 checks, 5 passed" in lines[-1]


def test_the_tolerance_table_shows_the_bound_against_its_measurement_and_the_run(md):
    rows = [{"quantity": "slip", "case": "*", "engine": "mujoco", "bound": 1e-6,
             "direction": "below", "measured": 4e-7, "reason": "soft | contact"},
            {"quantity": "paper_literal_disagreement", "case": "*", "engine": "*", "bound": 1e-3,
             "direction": "above", "measured": 0.27, "reason": "erratum"}]
    inputs = {"run": "a run", "engines": ["mujoco"], "tolerances": rows, "checks": [
        _check("slip", "mujoco", 2.5e-7, 1e-6), _check("slip", "mujoco", 9e-9, 1e-5),
        _check("paper_literal_disagreement", "mujoco", 0.5, 1e-3, above=True)]}
    lines = md.render_tolerances(inputs).splitlines()
    assert lines[2] == ("| `slip` | * | mujoco | 1.00e-06 | 4.00e-07 | 2.5 | 2.50e-07 | 4 | "
                        "soft \\| contact |")
    assert lines[3] == ("| `paper_literal_disagreement` | * | * | > 0.001 | 0.27 | 270 | 0.5 | "
                        "500 | erratum |")


def test_update_docs_rewrites_every_span_and_block_and_names_the_unknown(md, tmp_path):
    (tmp_path / "docs").mkdir()
    (tmp_path / "README.md").write_text(
        "run <!-- m:run_s -->99 s<!-- /m --> and <!-- m:nope -->1 s<!-- /m -->\n"
        "<!-- block:checks_table -->\nold\nrows\n<!-- /block:checks_table -->\nend\n")
    (tmp_path / "docs" / "a.md").write_text("<!-- m:run_s -->64 s<!-- /m -->\n")
    data = {"values": {"run_s": {"text": "64 s"}}, "blocks": {"checks_table": "| new |"}}
    report = md.update_docs(data, root=tmp_path)
    assert (tmp_path / "README.md").read_text() == (
        "run <!-- m:run_s -->64 s<!-- /m --> and <!-- m:nope -->1 s<!-- /m -->\n"
        "<!-- block:checks_table -->\n| new |\n<!-- /block:checks_table -->\nend\n")
    assert "unknown span nope in README.md" in report
    assert "docs/a.md: 1 spans, 0 blocks, already current" in report
