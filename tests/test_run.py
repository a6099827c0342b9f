"""`crossval run`: both files, valid JSON, every section, HTML numbers equal the JSON's, exit
status, and output safety (a failed or interrupted run keeps the previous report)."""

import dataclasses
import json
import time
from html.parser import HTMLParser
from importlib import resources

import jsonschema
import pytest

from crossval import cli
from crossval.checks import tolerances
from crossval.foundations.params import PAPER
from crossval.report import builder
from crossval.studies import run as run_module

#: One xdist worker runs this module's tests (they share an expensive fixture).
pytestmark = pytest.mark.xdist_group("report")

SECTIONS = {"summary", "robot", "matrices", "scenarios", "known-answers", "closed-loop", "table1",
            "findings",
            "mutations", "animation", "provenance"}


class _Tables(HTMLParser):
    """Collects section ids and the rows of tables by id."""

    def __init__(self):
        super().__init__()
        self.sections, self.tables, self._table, self._row, self._cell = set(), {}, None, None, None

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "section" and "data-section" in attrs:
            self.sections.add(attrs["id"])
        if tag == "table" and "id" in attrs:
            self._table = attrs["id"]
            self.tables[self._table] = []
        if tag == "tr" and self._table:
            self._row = []
        if tag in ("td", "th") and self._row is not None:
            self._cell = ""

    def handle_data(self, data):
        if self._cell is not None:
            self._cell += data

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            self._row.append(self._cell.strip())
            self._cell = None
        if tag == "tr" and self._row is not None and self._table:
            self.tables[self._table].append(self._row)
            self._row = None
        if tag == "table":
            self._table = None


def _parse(folder):
    p = _Tables()
    p.feed((folder / "index.html").read_text())
    return p


def test_run_writes_both_files_and_the_json_validates(quick_report):
    results, folder = quick_report
    assert (folder / "index.html").stat().st_size > 10_000
    data = json.loads((folder / "results.json").read_text())
    schema = json.loads((resources.files("crossval.report") / "schema.json").read_text())
    jsonschema.validate(data, schema)
    assert data["schema_version"] == "1.1" and data["options"]["seed"] == 20161
    assert set(data["versions"]) >= {"pinocchio", "mujoco", "pybullet", "drake", "numpy"}


def test_every_section_present(quick_report):
    _, folder = quick_report
    assert _parse(folder).sections == SECTIONS


def test_html_numbers_equal_the_json(quick_report):
    _, folder = quick_report
    data = json.loads((folder / "results.json").read_text())
    rows = _parse(folder).tables["checks"][1:]
    html = sorted((r[2], r[3], r[4], r[5]) for r in rows)
    expected = sorted((c["quantity"], c["engine"], c["where"],
                       builder._fmt(c["value"] if not isinstance(c["value"], str) else float(c["value"])))
                      for c in data["checks"])
    assert html == expected
    areas = {r[0]: (int(r[1]), int(r[2])) for r in _parse(folder).tables["summary-areas"][1:]}
    assert areas == {a: (v["passed"], v["failed"]) for a, v in data["summary"]["areas"].items()}
    mut = _parse(folder).tables["mutation-table"][1:]
    assert [m[0] for m in mut] == [m["name"] for m in data["mutations"]]


@pytest.mark.xdist_group("table1")  # with test_table1.py: table1_result is computed once
def test_other_sections_numbers_equal_the_json(quick_report, table1_result):
    results, _ = quick_report
    results = {**results, "table1": table1_result}
    p = _Tables()
    p.feed(builder.build_html(results))
    # M(q) section
    rows = sorted(tuple(r[:3]) for r in p.tables["matrix-checks"][1:])
    expected = sorted((c["engine"], c["quantity"], builder._fmt(c["value"]))
                      for c in results["checks"] if c["area"] == "matrices")
    assert rows == expected
    # Table 1 section: every cell, its computed text, the paper's and the verdict
    from crossval.studies.table1 import cells

    html_cells = [tuple(r[:5]) for r in p.tables["table1-cells"][1:]]
    assert html_cells == [(c["design"], c["cell"], c["paper"], c["computed"], c["verdict"])
                          for c in cells(table1_result)]
    assert sum(c[4] != "reproduced" for c in html_cells) >= 1  # the paper is not fully reproduced


def test_quick_run_passes_and_catches_every_mutation(quick_report):
    results, _ = quick_report
    assert results["summary"]["ok"], [c["message"] for c in results["checks"] if not c["passed"]]
    assert all(m["caught"] for m in results["mutations"])
    assert {f["id"] for f in results["findings"]} >= {"eq22_24_double_counting", "eq35_initial_state",
                                                      "contact_loss", "friction_required", "energy_error"}


def _cli_run(tmp_path, *extra):
    return cli.main(["run", "--quick", "--engines", "pinocchio", "--scenarios", "free_slow",
                     "--out", str(tmp_path), *extra])


def test_failed_check_gives_nonzero_exit(tmp_path, monkeypatch):
    key = ("mass_matrix", "*", "*")
    monkeypatch.setitem(tolerances.TOLERANCES, key,
                        dataclasses.replace(tolerances.TOLERANCES[key], bound=1e-30))
    assert _cli_run(tmp_path) == 1
    data = json.loads((tmp_path / "results.json").read_text())
    assert not data["summary"]["ok"]
    assert any(c["quantity"] == "mass_matrix" and c["severity"] == "fail" for c in data["checks"])


def _snapshot(folder):
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def test_interrupted_run_keeps_the_previous_report(quick_report, tmp_path, monkeypatch):
    _, folder = quick_report
    for name in ("index.html", "results.json"):
        (tmp_path / name).write_bytes((folder / name).read_bytes())
    before = _snapshot(tmp_path)

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(run_module, "run_scenario", interrupted)
    assert _cli_run(tmp_path) == 130  # one line, no traceback (tests/test_cli.py: a real Ctrl-C)
    assert _snapshot(tmp_path) == before


def test_failure_while_writing_keeps_the_previous_report(quick_report, tmp_path, monkeypatch):
    _, folder = quick_report
    for name in ("index.html", "results.json"):
        (tmp_path / name).write_bytes((folder / name).read_bytes())
    before = _snapshot(tmp_path)
    real = builder._write_temp
    calls = []

    def fail_second(path, text):  # the JSON's temporary is written, then the HTML's fails
        calls.append(path.name)
        if len(calls) == 2:
            raise OSError("disk full")
        return real(path, text)

    monkeypatch.setattr(builder, "_write_temp", fail_second)
    results = json.loads((folder / "results.json").read_text())
    with pytest.raises(OSError):
        builder.write_outputs(results, tmp_path)
    assert calls == ["results.json", "index.html"]
    assert _snapshot(tmp_path) == before  # both old files intact, no temporary left behind


def test_render_failure_writes_nothing(quick_report, tmp_path, monkeypatch):
    _, folder = quick_report
    (tmp_path / "index.html").write_text("previous")
    monkeypatch.setattr(builder, "build_html", lambda results, svgs=None: (_ for _ in ()).throw(RuntimeError("boom")))
    with pytest.raises(RuntimeError):
        builder.write_outputs(json.loads((folder / "results.json").read_text()), tmp_path)
    assert _snapshot(tmp_path) == {"index.html": b"previous"}


@pytest.mark.parametrize("args, message", [
    (["--engines", "gazebo"], "--engines: unknown engine 'gazebo'"),
    (["--scenarios", "moonwalk"], "unknown scenario"),
    (["--jobs", "0"], "--jobs: 0 must be an integer >= 1"),
    (["--preset", "moon"], "unknown preset 'moon'"),
    (["--closed-loop", "line", "moonwalk"], "--closed-loop: unknown closed-loop scenario 'moonwalk'"),
])
def test_bad_options_are_one_line(tmp_path, capsys, args, message):
    assert cli.main(["run", "--out", str(tmp_path), *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


def test_sweep_section_from_a_real_sweep(quick_report, tmp_path):
    """A sweep written into the output folder shows up in the report, figures unchanged."""
    from crossval.studies import run, sweep

    results, _ = quick_report
    out = sweep.run_sweep(2, seed=5, engines=("pinocchio",), scheduler="serial", t_end=0.2,
                          out_dir=tmp_path, progress=False)
    loaded = run.load_sweep(tmp_path)
    assert loaded is not None
    html = builder.build_html({**results, "sweep": loaded})
    p = _Tables()
    p.feed(html)
    assert "sweep" in p.sections
    dist = sweep.sweep_summary(out)["distributions"]
    expected = sorted((e, q, k, str(st["n"]), builder._fmt(st["max"]))
                      for e, qs in dist.items() for q, ks in qs.items() for k, st in ks.items())
    rows = sorted((r[0], r[1], r[2], r[3], r[6]) for r in p.tables["sweep-distributions"][1:])
    assert rows == expected


def test_bad_sweep_summary_is_one_line(tmp_path):
    from crossval.errors import DataFileError
    from crossval.studies import run

    (tmp_path / "sweep_summary.json").write_text("{not json")
    with pytest.raises(DataFileError, match="sweep_summary.json: not a crossval sweep summary"):
        run.load_sweep(tmp_path)


def _fake_table1_result(params, seed, engines):
    import os

    return {"pid": os.getpid(), "args": [params, seed, list(engines)]}


def _fake_scenario_job(scenario, engines, params, quick, figures=False):
    import time

    time.sleep(0.2)
    return {"scenario": scenario, "results": []}


def test_table1_runs_beside_the_scenarios_in_the_pool(monkeypatch):
    """With two jobs, Table 1 is one more pool job (in another process), its result returned
    with the scenarios' in their order; serially (one job, or --quick) it is not."""
    import os

    monkeypatch.setattr(run_module, "_table1_result", _fake_table1_result)
    monkeypatch.setattr(run_module, "_scenario_job", _fake_scenario_job)
    labels = []
    steps = run_module._Steps(lambda label, done, total: labels.append((label, done)), 10)
    options = run_module.RunOptions(scenarios=("double_half", "free_slow", "paper_free"), jobs=2,
                                    seed=7)
    checks = []
    scen, table, known = run_module._scenarios_phase(("pinocchio",), options, steps, checks,
                                                     table1_job=True)
    assert known == {}
    assert list(scen) == ["double_half", "free_slow", "paper_free"]
    assert table["args"] == [PAPER, 7, ["pinocchio"]] and table["pid"] != os.getpid()
    assert sorted(label for label, _ in labels) == [
        "scenario double_half", "scenario free_slow", "scenario paper_free",
        "table 1 (beside the scenarios)"]
    assert [d for _, d in labels] == [1, 2, 3, 4]
    _, none, _ = run_module._scenarios_phase(("pinocchio",), options, steps, checks)
    assert none is None


def test_known_job_names_a_robot_without_the_shape(monkeypatch):
    from crossval.errors import ParameterError
    from crossval.known import cases as known_cases

    def no_body(case, params):
        raise ParameterError(f"robot {params.name!r}: no pendulum angles give a Routh sphere")

    monkeypatch.setattr(known_cases, "body_of", no_body)
    out = run_module._known_job("routh", (), PAPER)
    assert out == {"case": "routh",
                   "not_run": "robot 'paper': no pendulum angles give a Routh sphere"}
    options = run_module.RunOptions(scenarios=("double_half",), jobs=1)
    monkeypatch.setattr(run_module, "_scenario_job", _fake_scenario_job)
    not_run, checks = {}, []
    steps = run_module._Steps(lambda *a: None, 10)
    _, _, known = run_module._scenarios_phase((), options, steps, checks, known=("routh",),
                                              known_not_run=not_run)
    assert known == {} and not_run == {"routh": out["not_run"]}
    assert not any(c.area == "known" for c in checks)


def test_quick_runs_the_papers_three_scenarios_unless_told():
    """--quick without --scenarios: the paper's three, the others named as not run (never a
    pass); with --scenarios: exactly those."""
    opts = run_module.RunOptions(quick=True)
    assert opts.scenario_names() == run_module.QUICK_SCENARIOS == (
        "paper_free", "paper_single", "paper_double")
    assert run_module.RunOptions().scenario_names() == tuple(run_module.SCENARIOS)
    assert run_module.RunOptions(quick=True, scenarios=("free_slow",)).scenario_names() == (
        "free_slow",)
    res = run_module.run_validation(run_module.RunOptions(
        quick=True, engines=("pinocchio",), jobs=1, mutations=False))
    assert list(res["scenarios"]) == list(run_module.QUICK_SCENARIOS)
    not_run = res["summary"]["scenarios_not_run"]
    assert set(not_run) == set(run_module.SCENARIOS) - set(run_module.QUICK_SCENARIOS)
    assert all("not run with --quick" in why for why in not_run.values())
    # and no closed loop (named as not run), unless --closed-loop names some
    assert res["closed_loop"]["scenarios"] == {}
    from crossval.closedloop.scenarios import SCENARIOS as CLOSED

    assert set(res["closed_loop"]["not_run"]) == set(CLOSED)
    assert all("not run with --quick" in why for why in res["closed_loop"]["not_run"].values())
    assert run_module.RunOptions().closed_loop_names() == tuple(CLOSED)
    assert run_module.RunOptions(quick=True, closed_loop=("stop",)).closed_loop_names() == (
        "stop",)
    assert run_module.RunOptions(closed_loop=()).closed_loop_names() == ()


class _RecordingPool:
    """A stand-in for ProcessPoolExecutor that runs each job at once, here, and records the
    order of submission."""

    submitted: list = []

    def __init__(self, *args, **kwargs):
        _RecordingPool.submitted = []

    def submit(self, fn, *args):
        import concurrent.futures as cf

        job, rest = (args[0], args[1:]) if fn is run_module._timed else (fn, args)
        _RecordingPool.submitted.append((job.__name__, rest[0]))
        fut = cf.Future()
        fut.set_result(fn(*args))
        return fut

    def shutdown(self, *args, **kwargs):
        pass


def test_the_pool_gets_the_longest_jobs_first(monkeypatch):
    """Table 1, then the scenarios by horizon (5-s ones before paper_free's 3 s), then the
    known-answer cases by their measured cost; the results keep the asked order."""
    monkeypatch.setattr(run_module.cf, "ProcessPoolExecutor", _RecordingPool)
    monkeypatch.setattr(run_module, "_table1_result", _fake_table1_result)
    monkeypatch.setattr(run_module, "_scenario_job", lambda s, e, p, q, f: {"scenario": s,
                                                                         "results": []})
    monkeypatch.setattr(run_module, "_known_job", lambda c, e, p: {"case": c, "models": {}})
    monkeypatch.setattr(run_module, "known_checks", lambda out: [])
    steps = run_module._Steps(lambda *a: None, 20)
    options = run_module.RunOptions(scenarios=("paper_free", "double_half"), jobs=2)
    scen, _, known = run_module._scenarios_phase(
        ("pinocchio",), options, steps, [], table1_job=True,
        known=("straight_line", "sliding", "rocking_2", "routh", "rocking_1"))
    names = [a if isinstance(a, str) else "table1" for _, a in _RecordingPool.submitted]
    assert names == ["table1", "double_half", "paper_free", "rocking_1", "rocking_2", "routh",
                     "straight_line", "sliding"]
    assert list(scen) == ["paper_free", "double_half"]
    assert list(known) == ["straight_line", "sliding", "rocking_2", "routh", "rocking_1"]
    # every job ran under its timer, and each kind's time is summed under its own key
    assert {fn for fn, _ in _RecordingPool.submitted} == {
        "_fake_table1_result", "<lambda>"}
    pre = "jobs, summed over the workers: "
    jobs = {k[len(pre):]: v for k, v in steps.timings.items() if k.startswith(pre)}
    assert sorted(jobs) == ["known answers", "scenarios", "table 1"]
    assert all(v >= 0.0 for v in jobs.values())


def test_figures_drawn_in_the_workers_are_the_reports_own(tmp_path):
    """crossval run draws each scenario's figures in its job (two workers here), each
    closed-loop scenario's in a job once its last model is done, and the robot and the heat map
    in the parent while the pool works, and hands them to the report: the page is the one the
    report draws from the results alone, and
    neither results.json nor the results dict holds a figure."""
    from crossval.report import builder, run_figures

    svgs: dict = {}
    res = run_module.run_validation(run_module.RunOptions(
        quick=True, engines=("pinocchio", "mujoco"), scenarios=("paper_free", "double_half"),
        jobs=2, mutations=False, closed_loop=("line",)), svgs=svgs, figures=run_figures)
    line = builder.closed_loop_key("line")  # drawn in a job once its last model was done
    assert len(svgs[line]) == len(builder.CLOSED_LOOP_FIGURES)
    assert all(s.startswith("<svg") for s in svgs[line])
    assert builder.build_html(res, {**svgs, line: ["<svg>planted</svg>"] * 3}).count(
        "<svg>planted</svg>") == 3  # the figures handed over are the ones shown
    assert sorted(svgs) == sorted([builder.ROBOT_SVG, builder.HEATMAP_SVG, "paper_free",
                                   "double_half", line])
    assert all(svgs[k].startswith("<svg") for k in (builder.ROBOT_SVG, builder.HEATMAP_SVG))
    assert all(len(svgs[k]) == len(builder.SCENARIO_FIGURES) and all(s.startswith("<svg")
                                                                     for s in svgs[k])
               for k in ("paper_free", "double_half"))
    assert "svgs" not in res["scenarios"]["paper_free"]
    assert builder.build_html(res, svgs) == builder.build_html(res)
    builder.write_outputs(res, tmp_path, svgs)
    assert "<svg" not in (tmp_path / "results.json").read_text()


def test_job_times_are_measured_where_they_run_and_summed_per_kind():
    out, secs = run_module._timed(lambda x: (time.sleep(0.02), x)[1], 5)
    assert out == 5 and 0.02 <= secs < 1.0
    steps = run_module._Steps(lambda *a: None, 3)
    steps.job("scenario", 1.5)
    steps.job("scenario", 2.0)
    steps.job("known", 0.5)
    assert steps.timings == {"jobs, summed over the workers: scenarios": 3.5,
                             "jobs, summed over the workers: known answers": 0.5}
    with pytest.raises(KeyError):
        steps.job("no such kind", 1.0)
