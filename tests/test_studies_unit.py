"""``crossval run``'s own code (crossval/studies/run.py, findings.py) one piece at a time: the
options' validation, the recorded versions, which engines run, the model files' hashes, the
progress and job-time bookkeeping, the job runner (serially and through a stand-in pool), the
whole run assembled from two stand-in families, the earlier sweep's summary and the findings.

Every expectation is written out or computed here from outside the code under test: hashlib on
the model files read by the test, importlib.metadata, platform, a hand-written sweep summary,
stand-in families whose outputs are known.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import datetime as dt
import hashlib
import importlib.metadata
import json
import os
import platform
import time
from pathlib import Path

import pytest

from crossval import __version__, models
from crossval.checks.results import CheckResult
from crossval.checks.tolerances import TOLERANCES
from crossval.engines.base import ModelFiles
from crossval.errors import DataFileError, ParameterError
from crossval.families import registry
from crossval.families.base import Collected, Family, FindingsPart, Job, Plan, RunContext, RunPart
from crossval.foundations import provenance
from crossval.foundations.params import PAPER, PRESETS
from crossval.studies import findings as findings_module
from crossval.studies import run as run_module
from crossval.studies.run import RunOptions

MODELS = Path(__file__).resolve().parents[1] / "models"
ENGINES = ("pinocchio", "mujoco", "pybullet", "drake")


# -- options ----------------------------------------------------------------------------------
def _raises(options: RunOptions) -> str:
    with pytest.raises(ParameterError) as exc:
        options.validate()
    return str(exc.value)


def test_the_scenarios_asked_for():
    from crossval.closedloop.scenarios import SCENARIOS as CLOSED
    from crossval.foundations.scenarios import SCENARIOS

    assert RunOptions().scenario_names() == tuple(SCENARIOS) and len(SCENARIOS) > 3
    assert RunOptions(quick=True).scenario_names() == ("paper_free", "paper_single",
                                                       "paper_double")
    assert RunOptions(quick=True, scenarios=["free_slow"]).scenario_names() == ("free_slow",)
    assert RunOptions(scenarios=()).scenario_names() == ()
    assert RunOptions().closed_loop_names() == tuple(CLOSED) and CLOSED
    assert RunOptions(quick=True).closed_loop_names() == ()
    assert RunOptions(quick=True, closed_loop=["stop"]).closed_loop_names() == ("stop",)
    assert RunOptions(closed_loop=()).closed_loop_names() == ()


def test_valid_options_pass():
    for options in (RunOptions(), RunOptions(engines=("pinocchio",)), RunOptions(jobs=1),
                    RunOptions(jobs=3, quick=True, scenarios=("paper_free",)),
                    RunOptions(closed_loop=("stop",)), RunOptions(closed_loop=())):
        assert options.validate() is None


def test_each_bad_option_is_named():
    assert _raises(RunOptions(engines=("pinocchio", "bullet"))) == (
        "--engines: unknown engine 'bullet'; known: pinocchio, mujoco, pybullet, drake")
    assert _raises(RunOptions(engines=())) == "--engines: at least one engine is needed"
    assert _raises(RunOptions(scenarios=())) == "--scenarios: at least one scenario is needed"
    assert _raises(RunOptions(scenarios=("paper_free", "nowhere"))).startswith(
        "scenario: unknown scenario 'nowhere'; known scenarios: ")
    for jobs in (0, -1, 1.0, "2", None):
        assert _raises(RunOptions(jobs=jobs)) == f"--jobs: {jobs!r} must be an integer >= 1"
    from crossval.closedloop.scenarios import SCENARIOS as CLOSED

    assert _raises(RunOptions(closed_loop=("stop", "spin"))) == (
        f"--closed-loop: unknown closed-loop scenario 'spin'; known: {', '.join(CLOSED)}")
    assert "nosuch" in _raises(RunOptions(preset="nosuch"))


def test_the_robot_is_the_parameter_files_else_the_presets(tmp_path):
    assert RunOptions().robot() == PRESETS["paper"] == PAPER
    assert RunOptions(preset="prototype").robot() == PRESETS["prototype"]
    path = tmp_path / "robot.toml"
    path.write_text('name = "mine"\nR = 0.5\nM = 2.0\nm = 0.25\nr_m = 0.1\nr_p = 0.2\n')
    robot = RunOptions(preset="prototype", params_file=str(path)).robot()
    assert (robot.name, robot.R, robot.M, robot.m, robot.r_m, robot.r_p) == (
        "mine", 0.5, 2.0, 0.25, 0.1, 0.2)


# -- provenance -------------------------------------------------------------------------------
def test_versions_are_crossvals_its_commit_pythons_and_the_core_packages(monkeypatch):
    monkeypatch.setattr(provenance, "git_commit", lambda: "0123abc")
    monkeypatch.setattr(run_module, "CORE_PACKAGES", ("numpy", "crossval-no-such-package",
                                                      "scipy"))
    got = run_module.versions()
    assert list(got) == ["crossval", "crossval_commit", "python", "numpy",
                         "crossval-no-such-package", "scipy"]
    assert got == {"crossval": __version__, "crossval_commit": "0123abc",
                   "python": platform.python_version(),
                   "numpy": importlib.metadata.version("numpy"),
                   "crossval-no-such-package": "absent",
                   "scipy": importlib.metadata.version("scipy")}


def test_every_loading_engine_runs_unless_some_are_named(monkeypatch):
    monkeypatch.setattr(run_module, "available_engines",
                        lambda names=None: {"a": None, "b": "b: no package", "c": None}
                        if names is None else {"bad": names})
    assert run_module.resolve_engines(RunOptions()) == (("a", "c"), {"b": "b: no package"})
    loaded, asked = [], []

    def available(names=None):
        asked.append(list(names))
        return {"b": None, "d": "d: no package"}

    monkeypatch.setattr(run_module, "available_engines", available)
    monkeypatch.setattr(run_module, "engine_class", loaded.append)
    monkeypatch.setattr(run_module, "engine_names", lambda: ("a", "b", "c", "d"))
    assert run_module.resolve_engines(RunOptions(engines=("c", "a"))) == (
        ("c", "a"), {"d": "d: no package"})
    assert loaded == ["c", "a"] and asked == [["b", "d"]]


def test_named_engines_are_loaded_and_the_others_looked_at():
    from crossval.engines import available_engines

    status = available_engines()
    missing = {n: why for n, why in status.items() if why is not None}
    assert run_module.resolve_engines(RunOptions(engines=("pinocchio",))) == (
        ("pinocchio",), {n: w for n, w in missing.items() if n != "pinocchio"})
    with pytest.raises(ParameterError, match="unknown engine 'bullet'"):
        run_module.resolve_engines(RunOptions(engines=("bullet",)))


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_model_hashes_of_a_presets_committed_files():
    expected = {f"models/urdf/{stem}.urdf": _sha(MODELS / "urdf" / f"{stem}.urdf")
                for stem in ("four_pendulum_sphere", "four_pendulum_sphere_paper_coords")}
    expected["models/mjcf/four_pendulum_sphere.xml"] = _sha(
        MODELS / "mjcf" / "four_pendulum_sphere.xml")
    got = run_module.model_hashes(PAPER)
    assert got == expected and list(got) == list(expected)
    proto = run_module.model_hashes(PRESETS["prototype"])
    assert proto["models/mjcf/four_pendulum_sphere_prototype.xml"] == _sha(
        MODELS / "mjcf" / "four_pendulum_sphere_prototype.xml")


def test_model_hashes_of_generated_files_name_the_robot():
    robot = PAPER.replace(name="other", m=PAPER.m * 1.5)
    texts = {"floating.urdf": models.urdf_text(robot, "floating"),
             "paper_coords.urdf": models.urdf_text(robot, "paper_coords"),
             "model.xml": models.mjcf_text(robot)}
    assert run_module.model_hashes(robot) == {
        f"generated for 'other': {name}": hashlib.sha256(text.encode()).hexdigest()
        for name, text in texts.items()}


def test_model_hashes_leave_out_a_file_that_is_not_there(monkeypatch, tmp_path):
    (tmp_path / "a.urdf").write_text("a")
    (tmp_path / "m.xml").write_text("m")
    files = ModelFiles(floating_urdf=tmp_path / "a.urdf", paper_urdf=tmp_path / "none.urdf",
                       mjcf=tmp_path / "m.xml")
    monkeypatch.setattr(ModelFiles, "for_params", classmethod(lambda cls, params: files))
    assert run_module.model_hashes(PAPER) == {
        "generated for 'paper': a.urdf": hashlib.sha256(b"a").hexdigest(),
        "generated for 'paper': m.xml": hashlib.sha256(b"m").hexdigest()}


# -- progress and job times -------------------------------------------------------------------
def test_steps_announce_labelled_jobs_and_sum_seconds_where_they_ran():
    calls = []
    steps = run_module._Steps(lambda *a: calls.append(a), 3)
    labelled, quiet = Job(("a",), print, label="job a"), Job(("b",), print)
    steps.start(labelled)
    steps.start(quiet)
    assert calls == [("job a", 0, 3)]
    steps.done("f", labelled, 0.5, False)
    steps.done("f", quiet, 0.25, False)
    steps.done("f", labelled, 2.0, True)
    steps.done("g", quiet, 1.0, True)
    assert calls == [("job a", 0, 3), ("job a", 1, 3), ("job a", 2, 3)]
    assert steps.count == 2
    assert steps.timings == {"jobs, summed over the workers: f": 0.75, "f": 2.0, "g": 1.0}


def test_timed_returns_the_output_and_the_wall_time():
    out, seconds = run_module._timed(lambda a, b: (a, b), 2, "x")
    assert out == (2, "x") and 0.0 <= seconds < 1.0
    out, seconds = run_module._timed(time.sleep, 0.05)
    assert out is None and 0.05 <= seconds < 5.0


def test_prefork_imports_prepare_the_figures_only_when_drawing(monkeypatch):
    from crossval.families.common import figures

    prepared = []
    monkeypatch.setattr(figures, "prepare", lambda: prepared.append(1))
    run_module._prefork_imports(False)
    assert prepared == []
    run_module._prefork_imports(True)
    assert prepared == [1]


# -- the job runner ---------------------------------------------------------------------------
def _tag(tag):
    return tag


def _fails(tag):
    raise RuntimeError(f"job {tag} failed")


class _Part(RunPart):
    """Jobs given; each job ``key`` may be followed by the jobs ``follow[key]``."""

    def __init__(self, jobs, follow=None, options=None):
        self.jobs, self.follow, self.options = jobs, follow or {}, options or {}
        self.seen, self.plans, self.asked = [], [], []

    def plan(self, ctx):
        self.seen.append(ctx)
        self.plans.append(Plan(list(self.jobs), options=dict(self.options)))
        return self.plans[-1]

    def followups(self, ctx, plan, key, outputs):
        assert ctx is self.seen[-1] and plan is self.plans[-1]
        self.asked.append((key, dict(outputs)))
        return list(self.follow.get(key, ()))

    def collect(self, ctx, plan, outputs, earlier):
        return Collected(data={"outputs": outputs})


def _jobs(parts, n_workers, ran=None):
    ctx = RunContext(RunOptions(), PAPER, (), "reference", draw=True)
    plans = {name: p.plan(ctx) for name, p in parts.items()}
    steps = run_module._Steps(lambda label, done, total: ran is not None and ran.append(
        (label, done)), 9)
    jobs = run_module._Jobs(ctx, plans, parts, steps)
    jobs.run(n_workers)
    return jobs, steps


def test_serial_jobs_run_here_first_then_longest_first_then_their_followups():
    parts = {"a": _Part([Job(("s",), _tag, ("a-s",), label="s", cost_s=1.0),
                         Job(("h",), _tag, ("a-h",), label="h", in_parent=True),
                         Job(("l",), _tag, ("a-l",), label="l", cost_s=3.0)],
                        follow={("s",): [Job(("f",), _tag, ("a-f",), label="f")]}),
             "b": _Part([Job(("m",), _tag, ("b-m",), label="m", cost_s=2.0),
                         Job(("m2",), _tag, ("b-m2",), label="m2", cost_s=2.0)])}
    for n_workers in (1, 0):
        ran = []
        jobs, steps = _jobs(parts, n_workers, ran)
        assert ran[::2] == [("h", 0), ("l", 1), ("m", 2), ("m2", 3), ("s", 4), ("f", 5)]
        assert ran[1::2] == [("h", 1), ("l", 2), ("m", 3), ("m2", 4), ("s", 5), ("f", 6)]
        assert jobs.outputs == {"a": {("h",): "a-h", ("l",): "a-l", ("s",): "a-s",
                                      ("f",): "a-f"},
                                "b": {("m",): "b-m", ("m2",): "b-m2"}}
        assert set(steps.timings) == {"a", "jobs, summed over the workers: a",
                                      "jobs, summed over the workers: b"}
        # each family is asked for followups once a job is filed, with its outputs so far
        assert parts["a"].asked[-4:] == [
            (("h",), {("h",): "a-h"}), (("l",), {("h",): "a-h", ("l",): "a-l"}),
            (("s",), {("h",): "a-h", ("l",): "a-l", ("s",): "a-s"}),
            (("f",), {("h",): "a-h", ("l",): "a-l", ("s",): "a-s", ("f",): "a-f"})]


class _Pool:
    """A stand-in for ProcessPoolExecutor: records how it was made and what it was given, runs
    each job at once in this process."""

    made: list = []

    def __init__(self, **kwargs):
        self.kwargs, self.submitted, self.closed = kwargs, [], []
        _Pool.made.append(self)

    def submit(self, fn, *args):
        self.submitted.append(args[1:])
        fut = cf.Future()
        try:
            fut.set_result(fn(*args))
        except Exception as exc:  # noqa: BLE001 - handed to the runner as a worker's failure
            fut.set_exception(exc)
        return fut

    def shutdown(self, *args, **kwargs):
        self.closed.append("shutdown")


@pytest.fixture
def pool(monkeypatch):
    _Pool.made = []
    imported, stopped = [], []
    monkeypatch.setattr(run_module.cf, "ProcessPoolExecutor", _Pool)
    monkeypatch.setattr(run_module, "_prefork_imports", imported.append)
    monkeypatch.setattr(run_module, "terminate", stopped.append)
    return imported, stopped


def test_two_workers_and_two_pool_jobs_use_the_pool(pool):
    imported, stopped = pool
    parts = {"a": _Part([Job(("x",), _tag, ("a-x",), cost_s=1.0),
                         Job(("h",), _tag, ("a-h",), in_parent=True)],
                        follow={("x",): [Job(("f",), _tag, ("a-f",))]}),
             "b": _Part([Job(("y",), _tag, ("b-y",), cost_s=5.0)])}
    jobs, steps = _jobs(parts, 2)
    (made,) = _Pool.made
    assert made.kwargs == {"max_workers": 2, "initializer": run_module.worker_initializer}
    assert made.submitted == [("b-y",), ("a-x",), ("a-f",)] and made.closed == ["shutdown"]
    assert imported == [True] and stopped == []
    assert jobs.outputs == {"a": {("h",): "a-h", ("x",): "a-x", ("f",): "a-f"},
                            "b": {("y",): "b-y"}}
    assert set(steps.timings) == {"a", "jobs, summed over the workers: a",
                                  "jobs, summed over the workers: b"}
    _Pool.made = []
    _jobs({"a": _Part([Job(("x",), _tag, ("x",)), Job(("h",), _tag, ("h",), in_parent=True)])},
          5)
    _jobs(parts, 1)
    assert _Pool.made == []  # one pool job, or one worker: no pool
    _jobs({"a": _Part([Job(("x",), _tag, ("x",)), Job(("y",), _tag, ("y",))])}, 3)
    assert [p.kwargs["max_workers"] for p in _Pool.made] == [3]


class _Threads(_Pool):
    """A stand-in pool whose jobs run side by side in two threads of this process."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.threads = cf.ThreadPoolExecutor(max_workers=2)

    def submit(self, fn, *args):
        self.submitted.append(args[1:])
        return self.threads.submit(fn, *args)

    def shutdown(self, *args, **kwargs):
        super().shutdown()
        self.threads.shutdown()


def _slept(tag, seconds):
    time.sleep(seconds)
    return tag


def test_a_followup_is_submitted_as_soon_as_its_job_is_done(pool, monkeypatch):
    """The runner takes each job as it finishes: the followup of a quick job runs while a slow
    one is still running, and is filed before it."""
    monkeypatch.setattr(run_module.cf, "ProcessPoolExecutor", _Threads)
    parts = {"a": _Part([Job(("slow",), _slept, ("slow", 0.6), cost_s=5.0),
                         Job(("fast",), _slept, ("fast", 0.0), cost_s=1.0)],
                        follow={("fast",): [Job(("after",), _slept, ("after", 0.0))]})}
    jobs, _ = _jobs(parts, 2)
    assert jobs.outputs == {"a": {("fast",): "fast", ("after",): "after", ("slow",): "slow"}}
    assert list(jobs.outputs["a"]) == [("fast",), ("after",), ("slow",)]
    assert _Pool.made[0].submitted == [("slow", 0.6), ("fast", 0.0), ("after", 0.0)]


def test_a_failed_pool_job_stops_the_workers_and_is_raised(pool):
    _, stopped = pool
    parts = {"a": _Part([Job(("x",), _fails, ("x",)), Job(("y",), _tag, ("y",))])}
    with pytest.raises(RuntimeError, match="job x failed"):
        _jobs(parts, 2)
    assert stopped == _Pool.made and _Pool.made[0].closed == []


# -- the whole run from stand-in families -----------------------------------------------------
def _check(area, value, bound=1.0):
    return CheckResult(area=area, quantity="q", engine="pinocchio", where="w", value=value,
                       bound=bound)


class _First(_Part):
    settings = True  #: whether its collect reports engine settings

    def collect(self, ctx, plan, outputs, earlier):
        assert ctx is self.seen[-1] and plan is self.plans[-1]
        self.collected = (list(outputs), earlier)
        settings = {"engine_settings": {"pinocchio": {"dt": 1e-3}}} if self.settings else {}
        return Collected(checks=[_check("one", 0.5), _check("one", 3.0)],
                         data={"first": {"outputs": list(outputs.values())}},
                         summary={"first_not_run": {"x": "why"}}, svgs={"fig": ["<svg/>"]},
                         provenance={"versions": {"engine_pkg": "9.9"}, **settings})


class _Second(_Part):
    settings = True

    def collect(self, ctx, plan, outputs, earlier):
        assert ctx is self.seen[-1] and plan is self.plans[-1]
        self.collected = (list(outputs), [c.value for c in earlier])
        settings = {"engine_settings": {"mujoco": {"dt": 2e-3}}} if self.settings else {}
        return Collected(checks=[_check("two", 0.95)], data={"second": len(outputs)},
                         provenance={**settings, "other": {"not": "recorded"}})


class _Findings(FindingsPart):
    def __init__(self, tag):
        self.tag = tag

    def collect(self, results):
        return [{"id": f"{self.tag}-{len(results['checks'])}"}, {"id": f"{self.tag}-b"}]


def _families(monkeypatch):
    first = _First([Job(("k1",), _tag, ("o1",), label="one", cost_s=1.0),
                    Job(("k2",), _tag, ("o2",), label="two", cost_s=5.0)],
                   follow={("k1",): [Job(("k3",), _tag, ("o3",), label="three")]},
                   options={"scenarios": ["narrowed"]})
    second = _Second([Job(("s",), _tag, ("s",), in_parent=True)], options={"extra": 1})
    fams = (Family("first", "First", run=first, findings=_Findings("F")),
            Family("second", "Second", run=second), Family("third", "Third",
                                                           findings=_Findings("T")))
    asked = []

    def with_part(part):
        asked.append(part)
        return tuple(f for f in fams if getattr(f, part) is not None)

    monkeypatch.setattr(run_module, "with_part", with_part)
    monkeypatch.setattr(registry, "with_part", with_part)
    monkeypatch.setattr(provenance, "git_commit", lambda: "abc")
    return first, second, asked


def test_run_validation_assembles_every_familys_part(monkeypatch):
    first, second, asked = _families(monkeypatch)
    options = RunOptions(engines=("pinocchio",), quick=True, jobs=1)
    progress, svgs = [], {}
    before = dt.datetime.now(dt.UTC).replace(microsecond=0)
    out = run_module.run_validation(options, lambda *a: progress.append(a), svgs)
    after = dt.datetime.now(dt.UTC)
    assert asked == ["run", "findings"]
    (ctx,) = first.seen
    assert ctx == RunContext(options, PAPER, ("pinocchio",), "lagrangian", draw=True)
    assert progress == [("two", 0, 2), ("two", 1, 2), ("one", 1, 2), ("one", 2, 2),
                        ("three", 2, 2), ("three", 3, 2)]
    assert first.collected == ([("k1",), ("k2",), ("k3",)], [])
    assert second.collected == ([("s",)], [0.5, 3.0])
    assert svgs == {"fig": ["<svg/>"]}
    assert out["schema_version"] == "1.1"
    assert out["created"].endswith("+00:00") and len(out["created"]) == 25
    assert before <= dt.datetime.fromisoformat(out["created"]) <= after
    assert out["options"] == {**dataclasses.asdict(options), "engines": ["pinocchio"],
                              "scenarios": ["narrowed"], "extra": 1}
    assert out["versions"] == {**run_module.versions(), "engine_pkg": "9.9"}
    assert out["versions"]["crossval_commit"] == "abc"
    assert out["engines"]["pinocchio"]["ran"] is True
    assert out["engines"]["mujoco"] == {"ran": False, "reason": "not selected"}
    assert out["machine"] == {"platform": platform.platform(), "cpu_count": os.cpu_count()}
    assert out["params"] == PAPER.as_dict()
    assert out["model_hashes"]["models/mjcf/four_pendulum_sphere.xml"] == _sha(
        MODELS / "mjcf" / "four_pendulum_sphere.xml")
    assert out["engine_settings"] == {"pinocchio": {"dt": 1e-3}, "mujoco": {"dt": 2e-3}}
    assert out["tolerances"] == [dataclasses.asdict(t) for t in TOLERANCES.values()]
    assert [c["value"] for c in out["checks"]] == [0.5, 3.0, 0.95]
    assert out["summary"] == {
        "areas": {"one": {"passed": 1, "failed": 1, "near": 0},
                  "two": {"passed": 1, "failed": 0, "near": 1}},
        "total": {"passed": 2, "failed": 1, "near": 1}, "ok": False,
        "engines_run": ["pinocchio"], "engines_missing": {}, "first_not_run": {"x": "why"}}
    assert out["first"] == {"outputs": ["o1", "o2", "o3"]} and out["second"] == 1
    assert set(out["timings_s"]) == {"jobs, summed over the workers: first", "second", "total"}
    assert 0.0 <= out["timings_s"]["second"] <= out["timings_s"]["total"] < 60.0
    assert out["findings"] == [{"id": "F-3"}, {"id": "F-b"}, {"id": "T-3"}, {"id": "T-b"}]
    assert list(out)[-2:] == ["timings_s", "findings"]


def test_run_validation_checks_the_options_first_and_draws_only_when_asked(monkeypatch):
    first, second, _ = _families(monkeypatch)
    with pytest.raises(ParameterError, match="--jobs"):
        run_module.run_validation(RunOptions(engines=("pinocchio",), jobs=0))
    assert first.seen == []
    first.settings = second.settings = False
    out = run_module.run_validation(RunOptions(engines=("pinocchio",), preset="prototype"))
    (ctx,) = first.seen
    assert ctx.draw is False and ctx.params == PRESETS["prototype"]
    assert out["params"] == PRESETS["prototype"].as_dict()
    assert out["engine_settings"] == {}  # no family read any


# -- the sweep's summary and the findings -----------------------------------------------------
def test_load_sweep_reads_the_summary_beside_the_report(tmp_path):
    assert run_module.load_sweep(tmp_path) is None
    path = tmp_path / "sweep_summary.json"
    summary = {"distributions": {"a": [1]}, "worst": [], "counts": {"pass": 2}}
    path.write_text(json.dumps(summary))
    assert run_module.load_sweep(str(tmp_path)) == {"source": str(path), "summary": summary}
    for text, why in (('{"worst": []}', "'distributions'"),
                      ('{"distributions": {}}', "'worst'"),
                      ("[1]", "list indices must be integers or slices, not str"),
                      ("{", "Expecting property name enclosed in double quotes: line 1 "
                            "column 2 (char 1)")):
        path.write_text(text)
        with pytest.raises(DataFileError) as exc:
            run_module.load_sweep(tmp_path)
        assert str(exc.value) == f"{path}: not a crossval sweep summary ({why})"


def test_findings_are_every_familys_in_family_order(monkeypatch):
    asked = []
    fams = (Family("a", "A", findings=_Findings("A")), Family("b", "B"),
            Family("c", "C", findings=_Findings("C")))
    monkeypatch.setattr(registry, "with_part", lambda part: asked.append(part) or tuple(
        f for f in fams if getattr(f, part) is not None))
    results = {"checks": [1, 2]}
    expected = [{"id": "A-2"}, {"id": "A-b"}, {"id": "C-2"}, {"id": "C-b"}]
    assert findings_module.collect(results) == expected
    assert run_module.findings(results) == expected
    assert asked == ["findings", "findings"]
