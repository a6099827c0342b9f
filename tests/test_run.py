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
from crossval.families.base import Collected, Job, Plan, RunContext, RunPart
from crossval.families.closed_loop import report as closed_report
from crossval.families.common.format import fmt
from crossval.families.matrices.report import HEATMAP_SVG
from crossval.families.scenarios import report as scenarios_report
from crossval.foundations.params import PAPER
from crossval.report import builder
from crossval.report import files as report_files
from crossval.studies import run as run_module

#: One xdist worker runs this module's tests (they share an expensive fixture).
pytestmark = pytest.mark.xdist_group("report")

SECTIONS = {"summary", "robot", "matrices", "scenarios", "known-answers", "closed-loop",
            "derivatives", "table1",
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
                       fmt(c["value"] if not isinstance(c["value"], str) else float(c["value"])))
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
    expected = sorted((c["engine"], c["quantity"], fmt(c["value"]))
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

    from crossval.families.scenarios import run as scenarios_run

    monkeypatch.setattr(scenarios_run, "run_scenario", interrupted)
    assert _cli_run(tmp_path) == 130  # one line, no traceback (tests/test_cli.py: a real Ctrl-C)
    assert _snapshot(tmp_path) == before


def test_failure_while_writing_keeps_the_previous_report(quick_report, tmp_path, monkeypatch):
    _, folder = quick_report
    for name in ("index.html", "results.json"):
        (tmp_path / name).write_bytes((folder / name).read_bytes())
    before = _snapshot(tmp_path)
    real = report_files._write_temp
    calls = []

    def fail_second(path, text):  # the JSON's temporary is written, then the HTML's fails
        calls.append(path.name)
        if len(calls) == 2:
            raise OSError("disk full")
        return real(path, text)

    monkeypatch.setattr(report_files, "_write_temp", fail_second)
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
    expected = sorted((e, q, k, str(st["n"]), fmt(st["max"]))
                      for e, qs in dist.items() for q, ks in qs.items() for k, st in ks.items())
    # engine, quantity, case, n, then median, p90, max over the bound, then median, p90, max
    rows = sorted((r[0], r[1], r[2], r[3], r[9]) for r in p.tables["sweep-distributions"][1:])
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


def _pid_job(tag, sleep=0.0):
    import os

    time.sleep(sleep)
    return {"tag": tag, "pid": os.getpid()}


class _Part(RunPart):
    """A run part whose jobs are given, collected as {key: output}."""

    def __init__(self, jobs, follow=None):
        self.jobs, self.follow = jobs, follow

    def plan(self, ctx):
        return Plan(list(self.jobs))

    def followups(self, ctx, plan, key, outputs):
        return self.follow(key, outputs) if self.follow else []

    def collect(self, ctx, plan, outputs, earlier):
        return Collected(data={"outputs": outputs})


def _run_jobs(parts: dict, n_workers: int, labels=None):
    ctx = RunContext(run_module.RunOptions(), PAPER, (), "reference")
    plans = {name: p.plan(ctx) for name, p in parts.items()}
    labels = [] if labels is None else labels
    steps = run_module._Steps(lambda label, done, total: labels.append((label, done)),
                              sum(bool(j.label) for p in plans.values() for j in p.jobs))
    jobs = run_module._Jobs(ctx, plans, parts, steps)
    jobs.run(n_workers)
    return jobs, steps


def test_pool_jobs_run_in_workers_parent_jobs_here_and_each_output_is_filed():
    """With two workers the pool jobs run in other processes, the in_parent ones in this one
    (while the pool works); every output is filed under its family and key; each labelled job
    advances the progress once; job seconds are summed per family, the parent's apart."""
    import os

    parts = {"a": _Part([Job(("x",), _pid_job, ("a-x", 0.2), label="a x", cost_s=1.0),
                         Job(("here",), _pid_job, ("a-here",), label="a here", in_parent=True)]),
             "b": _Part([Job(("y",), _pid_job, ("b-y", 0.2), label="", cost_s=5.0)])}
    labels = []
    jobs, steps = _run_jobs(parts, 2, labels)
    assert jobs.outputs["a"][("here",)]["pid"] == os.getpid()
    assert jobs.outputs["a"][("x",)]["pid"] != os.getpid() != jobs.outputs["b"][("y",)]["pid"]
    assert {k: v["tag"] for k, v in jobs.outputs["a"].items()} == {("x",): "a-x", ("here",): "a-here"}
    # a job run here is announced when it starts (the count so far) and counted when it is done
    assert labels == [("a here", 0), ("a here", 1), ("a x", 2)] or labels == [
        ("a here", 0), ("a x", 1), ("a here", 2)]
    pre = run_module.JOBS_PREFIX
    assert set(steps.timings) == {"a", f"{pre}a", f"{pre}b"}
    assert steps.timings[f"{pre}a"] >= 0.2 and steps.timings[f"{pre}b"] >= 0.2
    # one worker: every job here, in turn
    jobs, _ = _run_jobs(parts, 1)
    assert {o["pid"] for f in jobs.outputs.values() for o in f.values()} == {os.getpid()}


def test_followups_run_once_their_job_is_done():
    """A family's followups are submitted when the job they wait for is filed, pooled or not."""
    def follow(key, outputs):
        return [Job(("after", key[0]), _pid_job, (f"after {key[0]}",))] if key[0] != "after" else []

    for n in (1, 2):
        jobs, _ = _run_jobs({"a": _Part([Job(("p",), _pid_job, ("p",)),
                                         Job(("q",), _pid_job, ("q",))], follow)}, n)
        assert {k: v["tag"] for k, v in jobs.outputs["a"].items()} == {
            ("p",): "p", ("q",): "q", ("after", "p"): "after p", ("after", "q"): "after q"}


def test_table1_runs_beside_the_scenarios_in_the_pool(monkeypatch):
    """With two jobs, Table 1 is one more pool job (in another process), its result in the
    results; with --quick it is not run (None)."""
    import os

    from crossval.families.table1 import run as table1_run

    monkeypatch.setattr(table1_run, "table1_job", _fake_table1_result)
    monkeypatch.setattr(table1_run, "table1_checks", lambda table: [])
    ctx = RunContext(run_module.RunOptions(jobs=2, seed=7), PAPER, ("pinocchio",), "reference")
    plan = table1_run.PART.plan(ctx)
    parts = {"table1": table1_run.PART}
    steps = run_module._Steps(lambda *a: None, 1)
    jobs = run_module._Jobs(ctx, {"table1": plan}, parts, steps)
    jobs.run(2)
    got = table1_run.PART.collect(ctx, plan, jobs.outputs["table1"], [])
    assert got.data["table1"]["args"] == [PAPER, 7, ["pinocchio"]]
    # a single pool job runs here, serially
    assert got.data["table1"]["pid"] == os.getpid()
    quick = RunContext(run_module.RunOptions(quick=True), PAPER, ("pinocchio",), "reference")
    assert table1_run.PART.plan(quick).jobs == []
    assert table1_run.PART.collect(quick, Plan(), {}, []).data == {"table1": None}


def test_known_job_names_a_robot_without_the_shape(monkeypatch):
    from crossval.errors import ParameterError
    from crossval.families.known import run as known_run
    from crossval.known import cases as known_cases

    def no_body(case, params):
        raise ParameterError(f"robot {params.name!r}: no pendulum angles give a Routh sphere")

    monkeypatch.setattr(known_cases, "body_of", no_body)
    out = known_run.known_job("routh", (), PAPER)
    assert out == {"case": "routh",
                   "not_run": "robot 'paper': no pendulum angles give a Routh sphere"}
    ctx = RunContext(run_module.RunOptions(quick=True), PAPER, (), "reference")
    plan = known_run.PART.plan(ctx)
    got = known_run.PART.collect(ctx, plan, {("known", "routh"): out}, [])
    assert got.data["known_answers"]["cases"] == {} and got.checks == []
    assert got.data["known_answers"]["not_run"]["routh"] == out["not_run"]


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


def test_the_pool_gets_the_longest_jobs_first(monkeypatch):
    """Pool jobs are submitted longest first (their cost_s; plan order among equals), whatever
    their family; the outputs keep each family's own order."""
    submitted = []

    class Recording:
        def __init__(self, *args, **kwargs):
            pass

        def submit(self, fn, *args):
            import concurrent.futures as cf

            submitted.append(args[1])
            fut = cf.Future()
            fut.set_result(fn(*args))
            return fut

        def shutdown(self, *args, **kwargs):
            pass

    monkeypatch.setattr(run_module.cf, "ProcessPoolExecutor", Recording)
    parts = {"a": _Part([Job(("s",), _pid_job, ("short",), cost_s=1.0),
                         Job(("l",), _pid_job, ("long",), cost_s=9.0)]),
             "b": _Part([Job(("m",), _pid_job, ("middle",), cost_s=5.0),
                         Job(("m2",), _pid_job, ("middle too",), cost_s=5.0)])}
    jobs, _ = _run_jobs(parts, 2)
    assert submitted == ["long", "middle", "middle too", "short"]
    assert list(jobs.outputs["a"]) in ([("l",), ("s",)], [("s",), ("l",)])
    # the built-in families' costs: Table 1 first, then the known-answer and closed-loop jobs
    # (each several seconds), then the scenarios by horizon, the short known cases last
    from crossval.families.closed_loop.run import JOB_COST_S as CLOSED
    from crossval.families.known.run import JOB_COST_S as KNOWN
    from crossval.families.table1.run import JOB_COST_S as TABLE1

    assert TABLE1 > max(KNOWN.values()) and CLOSED > 5.0 > KNOWN["sliding"]


def test_figures_drawn_in_the_workers_are_the_reports_own(tmp_path):
    """crossval run draws each scenario's figures in its job (two workers here), each
    closed-loop scenario's in a job once its last model is done, and the heat map in the parent
    while the pool works, and hands them to the report: the page is the one the
    report draws from the results alone, and
    neither results.json nor the results dict holds a figure."""
    svgs: dict = {}
    res = run_module.run_validation(run_module.RunOptions(
        quick=True, engines=("pinocchio", "mujoco"), scenarios=("paper_free", "double_half"),
        jobs=2, mutations=False, closed_loop=("line",)), svgs=svgs)
    line = closed_report.closed_loop_key("line")  # drawn in a job once its last model was done
    assert len(svgs[line]) == len(closed_report.CLOSED_LOOP_FIGURES)
    assert all(s.startswith("<svg") for s in svgs[line])
    assert builder.build_html(res, {**svgs, line: ["<svg>planted</svg>"] * 3}).count(
        "<svg>planted</svg>") == 3  # the figures handed over are the ones shown
    assert sorted(svgs) == sorted([HEATMAP_SVG, "paper_free",
                                   "double_half", line])
    assert svgs[HEATMAP_SVG].startswith("<svg")  # the robot: drawn by the report itself
    assert all(len(svgs[k]) == len(scenarios_report.SCENARIO_FIGURES) and all(s.startswith("<svg")
                                                                     for s in svgs[k])
               for k in ("paper_free", "double_half"))
    assert "svgs" not in res["scenarios"]["paper_free"]
    assert builder.build_html(res, svgs) == builder.build_html(res)
    builder.write_outputs(res, tmp_path, svgs)
    assert "<svg" not in (tmp_path / "results.json").read_text()


