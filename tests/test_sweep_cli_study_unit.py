"""``crossval sweep``'s command line (``crossval.studies.sweep.cli``) and the sweep's runner over
families (``crossval.studies.sweep.study``), pinned against fakes: no case runs here.

The parser against the documented defaults (README: seed 20161, 1-s horizons, two workers, a
300 s limit per case, ``reports/``) and each option's help; the seeds mode (``--case SEED``)
with fake sweep parts, what it hands each part and the summary; the count logic and the call to
``run_sweep``; ``run_family``'s validation, settings, execution and shrinking; ``merge``;
``shrink_failing``.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import types

import pytest

from crossval.errors import ParameterError
from crossval.families.base import SweepPart
from crossval.families.common.sweep_planted_failures import adapter_mutants
from crossval.families.registry import with_part
from crossval.studies.sweep import cli, study

# ---- the parser ----------------------------------------------------------------------------------


def _parser():
    top = argparse.ArgumentParser(prog="crossval")
    sub = top.add_subparsers(dest="command")
    return top, cli.add_cli(sub)


def _flat(text: str) -> str:
    return " ".join(text.split())


def test_defaults_are_the_documented_ones():
    top, _ = _parser()
    a = vars(top.parse_args(["sweep"]))
    parts = [f.sweep for f in with_part("sweep")]
    want = {"command": "sweep", "n": None, "out": "reports", "seed": 20161, "engines": None,
            "scheduler": None, "workers": 2, "t_end": 1.0, "timeout": 300.0, "mutation": None,
            "shrink": 1, "cases": None, "func": cli._cli}
    for part in parts:
        if part.key:
            want[part.key] = 0
            want[f"{part.key}_cases"] = None
    assert a == want
    assert all(a[p.key] == 0 for p in parts if p.key)


def test_every_option_is_typed():
    top, _ = _parser()
    parts = [f.sweep for f in with_part("sweep") if f.sweep.key]
    argv = ["sweep", "-n", "3", "--out", "d", "--seed", "7", "--engines", "a", "b",
            "--scheduler", "serial", "--workers", "3", "--t-end", "0.5", "--timeout", "2.5",
            "--mutation", adapter_mutants()[0], "--case", "5", "--case", "6", "--shrink", "0"]
    for k, part in enumerate(parts):
        argv += [f"--{part.option}", str(10 + k), f"--{part.option}-case", str(20 + k)]
    a = top.parse_args(argv)
    got = (a.n, a.out, a.seed, a.engines, a.scheduler, a.workers, a.t_end, a.timeout,
           a.mutation, a.cases, a.shrink)
    assert got == (3, "d", 7, ["a", "b"], "serial", 3, 0.5, 2.5, adapter_mutants()[0], [5, 6], 0)
    assert [type(v) for v in (a.n, a.seed, a.workers, a.t_end, a.timeout, a.shrink)] == \
        [int, int, int, float, float, int]
    for k, part in enumerate(parts):
        assert getattr(a, part.key) == 10 + k and getattr(a, f"{part.key}_cases") == [20 + k]
        assert type(getattr(a, part.key)) is int
    b = top.parse_args(["sweep", "--mutation", f"bob_mass:{'mujoco'}"])
    assert b.mutation == "bob_mass:mujoco"


def test_a_bad_mutation_is_a_usage_error_naming_it(capsys):
    top, _ = _parser()
    with pytest.raises(SystemExit) as e:
        top.parse_args(["sweep", "--mutation", "no_such_bug"])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert "argument --mutation: mutation: unknown mutation 'no_such_bug'; known: " in err
    assert cli._mutation(adapter_mutants()[0]) == adapter_mutants()[0]


def test_the_help_of_each_option():
    _, p = _parser()
    text = _flat(p.format_help())
    parts = [f.sweep for f in with_part("sweep")]
    mutants = ", ".join(adapter_mutants())
    lines = [
        "--out OUT output folder (default reports/, where `crossval run` finds the summary "
        "for its report)",
        "--seed SEED sweep seed (default 20161): case k's seed is SeedSequence(seed).spawn(n)[k]",
        "--engines NAME [NAME ...] registered engine names (default: every registered engine "
        "that loads; a named engine that does not load is an error row per case)",
        "--scheduler ADDRESS existing Dask scheduler (default: a LocalCluster); 'serial' = "
        "in-process",
        "--workers WORKERS LocalCluster worker processes (default 2)",
        "--t-end T_END horizon per case, s (default 1)",
        "--timeout TIMEOUT wall-clock limit per case, s (default 300)",
        "--mutation NAME plant a bug (to test the sweep): an adapter mutant of "
        f"crossval.engines.adapter_mutants ({mutants}) or bob_mass:ENGINE (ENGINE's model files "
        "written with bob mass 1.05 m)",
        "--shrink K shrink up to K failing cases per engine (default 1; 0 = none)",
    ]
    for part in parts:
        if part.option is None:
            lines += [f"-n N {_flat(part.help)}", f"--case SEED {_flat(part.case_help)}"]
        else:
            lines += [f"--{part.option} K {_flat(part.help)}",
                      f"--{part.option}-case SEED {_flat(part.case_help)}"]
    for line in lines:
        assert line in text, line
    assert all(p.help and p.case_help for p in parts)


def test_the_parsed_names_of_a_part():
    default, known = SweepPart(), _Part("closed-loop")
    assert (cli._count_dest(default), cli._cases_dest(default)) == ("n", "cases")
    assert (cli._count_dest(known), cli._cases_dest(known)) == ("closed_loop",
                                                                 "closed_loop_cases")


# ---- fakes ---------------------------------------------------------------------------------------

class _Case:
    def __init__(self, part, seed, t_end, index=0):
        self.part, self.seed, self.t_end, self.index = part, seed, t_end, index

    def as_dict(self):
        return {"part": self.part.option, "seed": self.seed, "t_end": self.t_end}


class _Part(SweepPart):
    """A sweep part whose case of seed s fails on engine "e1" when s is odd."""

    def __init__(self, option=None, shrinks=False, default_count=0, help="h", case_help="c"):
        self.option, self.shrinks, self.default_count = option, shrinks, default_count
        self.help, self.case_help = help, case_help
        self.calls = []

    def case(self, case_seed, t_end=None):
        return _Case(self, case_seed, t_end)

    def cases(self, n, seed, first_index=0, t_end=None):
        self.calls.append(("cases", n, seed, first_index, t_end))
        return [_Case(self, 100 + k, t_end, first_index + k) for k in range(n)]

    def run_case(self, case, engines=None, *, mutation=None, timeout=None):
        self.calls.append(("run_case", case.seed, case.t_end, engines, mutation, timeout))
        return [{"engine": e, "status": "fail" if e == "e1" and case.seed % 2 else "pass",
                 "seed": case.seed, "part": self.option, "worst_ratio": 1.0, "case": case.seed}
                for e in engines]

    def shrink(self, case, engine, *, mutation=None, timeout=None):
        self.calls.append(("shrink", case.seed, case.t_end, engine, mutation, timeout))
        return {"seed": case.seed, "engine": engine}

    def task(self):
        return _task

    def engines(self, engines):
        return tuple(engines) + ("extra",)

    def settings(self, n, t_end):
        return {"t_end": t_end, "part_n": n}


def _task(case, engines, mutation, timeout):
    return {"case": case.index, "rows": [], "case_wall_s": 0.0}


def _family(name, part):
    return types.SimpleNamespace(name=name, sweep=part)


@pytest.fixture
def fake_cli(monkeypatch, capsys):
    """cli's collaborators replaced by recorders: a default part (shrinks) and a "known" one."""
    default, known = _Part(None, shrinks=True, default_count=200), _Part("known")
    fams = (_family("scenarios", default), _family("known", known))
    rec = types.SimpleNamespace(default=default, known=known, fams=fams, summaries=[],
                                mutations=[], ok=True, sweeps=[])
    monkeypatch.setattr(cli, "with_part", lambda part: rec.fams)
    monkeypatch.setattr(cli, "resolve_engines",
                        lambda engines: ("all",) if engines is None else tuple(engines))
    monkeypatch.setattr(cli, "check_mutation", rec.mutations.append)
    monkeypatch.setattr(cli, "part_of", lambda row: {None: default, "known": known}[row["part"]])

    def summary(results):
        rec.summaries.append(results)
        return {"ok": rec.ok}

    monkeypatch.setattr(cli, "sweep_summary", summary)
    monkeypatch.setattr(cli, "format_summary", lambda s: "SUMMARY " + json.dumps(s))
    return rec


def _seeds_args(**kw):
    base = dict(engines=["e1", "e2"], mutation="m", t_end=0.5, timeout=9.0, shrink=5,
                cases=[3, 4, 5], known_cases=[7])
    base.update(kw)
    return argparse.Namespace(**base)


def test_run_seeds_runs_each_seed_of_each_part_and_shrinks_the_failing(fake_cli, capsys):
    rc = cli._run_seeds(_seeds_args())
    assert rc == 0 and fake_cli.mutations == ["m"]
    assert [c for c in fake_cli.default.calls if c[0] == "run_case"] == [
        ("run_case", s, 0.5, ("e1", "e2"), "m", 9.0) for s in (3, 4, 5)]
    assert fake_cli.known.calls == [("run_case", 7, 0.5, ("e1", "e2"), "m", 9.0)]
    (results,) = fake_cli.summaries
    assert results["settings"] == {"n": 4, "known": 1, "seed": None, "engines": ["e1", "e2"],
                                   "t_end": 0.5, "mutation": "m"}
    assert sorted((r["seed"], r["engine"]) for r in results["rows"]) == sorted(
        [(s, e) for s in (3, 4, 5) for e in ("e1", "e2")] + [(7, "e1"), (7, "e2")])
    assert [r["status"] for r in results["rows"]][:3] == ["fail"] * 3  # worst first
    # failing rows of a part that shrinks: seeds 3 and 5 on e1 (the known part does not shrink)
    shrunk = [c for c in fake_cli.default.calls if c[0] == "shrink"]
    assert sorted(shrunk) == [("shrink", 3, 0.5, "e1", "m", 9.0), ("shrink", 5, 0.5, "e1", "m", 9.0)]
    out = capsys.readouterr().out.splitlines()
    assert [json.loads(line) for line in out[:4]] == [
        {"part": None, "seed": s, "t_end": 0.5} for s in (3, 4, 5)] + [
        {"part": "known", "seed": 7, "t_end": 0.5}]
    assert out[4].startswith("SUMMARY ") and len(out) == 5
    summary = json.loads(out[4][len("SUMMARY "):])
    assert summary["ok"] is True
    assert sorted(s["seed"] for s in summary["shrunk"]) == [3, 5]
    assert all(s["engine"] == "e1" for s in summary["shrunk"])


def test_run_seeds_shrinks_at_most_k_and_none_with_0_and_exits_1_on_failure(fake_cli, capsys):
    fake_cli.ok = False
    assert cli._run_seeds(_seeds_args(shrink=1, known_cases=None)) == 1
    assert len([c for c in fake_cli.default.calls if c[0] == "shrink"]) == 1
    assert fake_cli.summaries[0]["settings"]["known"] == 0
    out = capsys.readouterr().out.splitlines()
    assert len(json.loads(out[-1][len("SUMMARY "):])["shrunk"]) == 1
    cli._run_seeds(_seeds_args(engines=None))
    assert fake_cli.summaries[-1]["settings"]["engines"] == ["all"]
    assert fake_cli.default.calls[-1] == ("run_case", 5, 0.5, ("all",), "m", 9.0)
    capsys.readouterr()
    assert cli._run_seeds(_seeds_args(shrink=0)) == 1
    assert "shrunk" not in json.loads(capsys.readouterr().out.splitlines()[-1][8:])


@pytest.fixture
def fake_sweep(fake_cli, monkeypatch, tmp_path):
    import crossval.foundations.outputs as outputs

    locks = []

    @contextlib.contextmanager
    def lock(path, option):
        locks.append((str(path), option))
        yield

    monkeypatch.setattr(outputs, "folder_lock", lock)

    def run_sweep(n, **kw):
        fake_cli.sweeps.append({"n": n, **kw})
        return {"summary": {"ok": fake_cli.ok}}

    monkeypatch.setattr(cli, "run_sweep", run_sweep)
    monkeypatch.setattr(cli, "write_outputs", lambda results, out: (f"{out}/a.csv", f"{out}/b.json"))
    fake_cli.locks = locks
    return fake_cli


def _sweep_args(tmp_path, **kw):
    base = dict(n=None, known=0, cases=None, known_cases=None, out=str(tmp_path / "o"), seed=5,
                engines=["e1"], scheduler="tcp://h:1", workers=3, t_end=0.5, timeout=9.0,
                mutation="m", shrink=2)
    base.update(kw)
    return argparse.Namespace(**base)


def test_cli_hands_the_options_to_run_sweep(fake_sweep, tmp_path, capsys):
    args = _sweep_args(tmp_path)
    assert cli._cli(args) == 0
    assert fake_sweep.sweeps == [{
        "n": 200, "counts": {"known": 0}, "seed": 5, "engines": ["e1"], "scheduler": "tcp://h:1",
        "n_workers": 3, "out_dir": None, "t_end": 0.5, "timeout": 9.0, "mutation": "m",
        "shrink_failures": 2}]
    assert fake_sweep.locks == [(args.out, "--out")] and (tmp_path / "o").is_dir()
    out = capsys.readouterr().out.splitlines()
    assert out == ['SUMMARY {"ok": true}', f"wrote {args.out}/a.csv and {args.out}/b.json"]
    fake_sweep.ok = False
    assert cli._cli(args) == 1


def test_cli_counts(fake_sweep, tmp_path, capsys):
    cli._cli(_sweep_args(tmp_path, known=4))  # a family's count alone: none of the default's
    cli._cli(_sweep_args(tmp_path, known=4, n=6))
    cli._cli(_sweep_args(tmp_path, n=0))
    assert [(s["n"], s["counts"]) for s in fake_sweep.sweeps] == [
        (0, {"known": 4}), (6, {"known": 4}), (0, {"known": 0})]
    with pytest.raises(ParameterError, match=r"^--known: -1 must be an integer >= 0$"):
        cli._cli(_sweep_args(tmp_path, known=-1))
    # no default family (no -n on the command line): n stays None
    fake_sweep.fams = (fake_sweep.fams[1],)
    args = _sweep_args(tmp_path, known=2)
    del args.n
    cli._cli(args)
    assert (fake_sweep.sweeps[-1]["n"], fake_sweep.sweeps[-1]["counts"]) == (None, {"known": 2})


def test_cli_with_seeds_runs_them_and_an_unwritable_out_is_named(fake_sweep, tmp_path, capsys):
    assert cli._cli(_sweep_args(tmp_path, known_cases=[7], shrink=0)) == 0
    assert fake_sweep.sweeps == [] and fake_sweep.known.calls[0][:2] == ("run_case", 7)
    capsys.readouterr()
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(ParameterError, match=r"^--out: cannot write to "):
        cli._cli(_sweep_args(tmp_path, out=str(blocker)))


# ---- study ---------------------------------------------------------------------------------------

@pytest.fixture
def fake_study(monkeypatch):
    rec = types.SimpleNamespace(runs=[], mutations=[], wall=2.0)
    monkeypatch.setattr(study, "check_mutation", rec.mutations.append)
    monkeypatch.setattr(study, "resolve_engines",
                        lambda engines: ("all",) if engines is None else tuple(engines))

    def run_cases(cases, **kw):
        rec.runs.append({"cases": [c.index for c in cases], **kw})
        outs = [{"case": c.index, "case_wall_s": 0.1 * (k + 1), "rows": [
            {"engine": "e1", "status": "fail" if c.seed % 2 else "pass", "case": c.index,
             "worst_ratio": 1.0}]} for k, c in enumerate(cases)]
        return outs, {"scheduler": "serial", "wall_s": rec.wall}

    monkeypatch.setattr(study, "run_cases", run_cases)
    return rec


def _family_run(part, n, **kw):
    base = dict(seed=5, engines=["e1"], scheduler="serial", n_workers=3, t_end=0.5,
                timeout=9.0, mutation="m", progress=False, first_index=10, shrink_failures=0)
    base.update(kw)
    return study.run_family(part, n, **base)


@pytest.mark.parametrize("n", [True, False, 0, -1, 1.5, "2", None])
def test_run_family_refuses_a_count_that_is_not_an_integer_ge_1(n, fake_study):
    with pytest.raises(ParameterError, match=rf"^known: {n!r} must be an integer >= 1$"):
        _family_run(_Part("known"), n)
    with pytest.raises(ParameterError, match=rf"^n: {n!r} must be an integer >= 1$"):
        _family_run(_Part(None), n)


def test_run_family_settings_execution_and_rows(fake_study):
    part = _Part("known")
    res = _family_run(part, 4)
    assert fake_study.mutations == ["m"]
    assert part.calls == [("cases", 4, 5, 10, 0.5)]
    (run,) = fake_study.runs
    task = run.pop("task")
    assert task is _task and run == {
        "cases": [10, 11, 12, 13], "engines": ("e1", "extra"), "scheduler": "serial",
        "n_workers": 3, "mutation": "m", "timeout": 9.0, "progress": False}
    assert res["settings"] == {"n": 4, "known": 4, "seed": 5, "engines": ["e1", "extra"],
                               "t_end": 0.5, "timeout_s": 9.0, "mutation": "m", "part_n": 4}
    assert list(res["settings"])[:7] == ["n", "known", "seed", "engines", "t_end", "timeout_s",
                                         "mutation"]
    assert res["execution"] == {"scheduler": "serial", "wall_s": 2.0, "cases_per_s": 2.0,
                                "case_wall_s": pytest.approx([0.1, 0.2, 0.3, 0.4])}
    assert [r["status"] for r in res["rows"]] == ["fail", "fail", "pass", "pass"]
    assert "shrunk" not in res
    default = _family_run(_Part(None), 1, engines=None, progress=True)
    assert default["settings"]["n"] == 1 and None not in default["settings"]
    assert "known" not in default["settings"] and default["settings"]["engines"] == ["all",
                                                                                      "extra"]
    assert fake_study.runs[-1]["progress"] is True


@pytest.mark.parametrize("wall, rate", [(0.5, 2.0), (0.0, math.nan), (1.0, 1.0), (4.0, 0.25)])
def test_run_family_cases_per_second(wall, rate, fake_study):
    fake_study.wall = wall
    got = _family_run(_Part("known"), 1)["execution"]["cases_per_s"]
    assert (math.isnan(got) and math.isnan(rate)) or got == rate


def test_run_family_shrinks_only_when_asked_and_the_part_shrinks(fake_study):
    assert "shrunk" not in _family_run(_Part("known", shrinks=False), 4, shrink_failures=2)
    assert "shrunk" not in _family_run(_Part("known", shrinks=True), 4, shrink_failures=0)
    part = _Part("known", shrinks=True)
    res = _family_run(part, 4, shrink_failures=1)
    # seeds 101 and 103 fail (cases 11 and 13); one per engine: case 11's
    assert res["shrunk"] == [{"seed": 101, "engine": "e1"}]
    assert [c for c in part.calls if c[0] == "shrink"] == [("shrink", 101, 0.5, "e1", "m", 9.0)]
    res = _family_run(_Part("known", shrinks=True), 4, shrink_failures=2)
    assert [s["seed"] for s in res["shrunk"]] == [101, 103]


def test_shrink_failing_per_engine_in_engine_order():
    part = _Part("known", shrinks=True)
    cases = [_Case(part, 50 + k, 0.5, index=k) for k in range(4)]
    rows = [{"engine": "a", "status": "fail", "case": 2}, {"engine": "b", "status": "fail", "case": 1},
            {"engine": "a", "status": "pass", "case": 0}, {"engine": "a", "status": "fail", "case": 3},
            {"engine": "b", "status": "error", "case": 0}, {"engine": "c", "status": "fail", "case": 0}]
    got = study.shrink_failing(part, rows, cases, ("b", "a"), 1, mutation="m", timeout=3.0)
    assert got == [{"seed": 51, "engine": "b"}, {"seed": 52, "engine": "a"}]
    assert part.calls == [("shrink", 51, 0.5, "b", "m", 3.0), ("shrink", 52, 0.5, "a", "m", 3.0)]
    got = study.shrink_failing(part, rows, cases, ("a",), 5)
    assert got == [{"seed": 52, "engine": "a"}, {"seed": 53, "engine": "a"}]
    assert part.calls[-1] == ("shrink", 53, 0.5, "a", None, 300.0)  # the default timeout


def _results(n, wall, case_walls, rows):
    return {"settings": {"n": n, "seed": 5}, "execution": {"scheduler": "s", "wall_s": wall,
                                                        "case_wall_s": case_walls},
            "rows": rows}


def test_merge_adds_counts_walls_and_rows():
    more = _results(2, 1.5, [0.5, 1.0], [{"engine": "b", "status": "fail", "worst_ratio": 2.0,
                                           "case": 3}])
    assert study.merge(None, more, "known") is more
    base = _results(3, 0.5, [0.1, 0.2, 0.2], [{"engine": "a", "status": "pass",
                                                "worst_ratio": 0.5, "case": 0}])
    m = study.merge(base, more, "known")
    assert m["settings"] == {"n": 5, "seed": 5, "known": 2}
    assert m["execution"] == {"scheduler": "s", "wall_s": 2.0, "known_wall_s": 1.5,
                              "cases_per_s": 2.5, "case_wall_s": [0.1, 0.2, 0.2, 0.5, 1.0]}
    assert [r["engine"] for r in m["rows"]] == ["b", "a"]
    zero = study.merge(_results(1, 0.0, [], []), _results(1, 0.0, [], []), "k")
    assert math.isnan(zero["execution"]["cases_per_s"]) and zero["execution"]["wall_s"] == 0.0
    half = study.merge(_results(1, 0.25, [], []), _results(1, 0.5, [], []), "k")
    assert half["execution"]["cases_per_s"] == pytest.approx(2 / 0.75, rel=1e-15)


# ---- plan and run_sweep ---------------------------------------------------------------------------

@pytest.fixture
def fake_registry(monkeypatch):
    """study's registry: a default part, "known" and "closed_loop" (sweep parts), "table" (none)."""
    parts = {"scenarios": _Part(None, shrinks=True), "known": _Part("known"),
             "closed_loop": _Part("closed-loop")}
    fams = {name: _family(name, part) for name, part in parts.items()}
    fams["table"] = _family("table", None)
    rec = types.SimpleNamespace(fams=fams, order=["scenarios", "known", "closed_loop"])
    monkeypatch.setattr(study, "with_part",
                        lambda part: tuple(rec.fams[n] for n in rec.order))
    monkeypatch.setattr(study, "family", lambda name: rec.fams[name])
    return rec


def test_plan_in_registry_order_positive_counts_only(fake_registry):
    f = fake_registry.fams
    assert study.plan(3, {"closed_loop": 2, "known": 0}) == [(f["scenarios"], 3),
                                                              (f["closed_loop"], 2)]
    assert study.plan(None, {"known": 1}) == [(f["known"], 1)]
    assert study.plan(2) == [(f["scenarios"], 2)]


@pytest.mark.parametrize("n, counts, message", [
    (None, None, "n: None must be an integer >= 1"),
    (0, None, "n: 0 must be an integer >= 1"),
    (None, {"known": 0}, "known: 0 must be an integer >= 1"),
    (None, {"closed_loop": 0, "known": 0}, "closed_loop: 0 must be an integer >= 1"),
    (True, None, "n: True must be an integer >= 1"),
    (1.5, None, "n: 1.5 must be an integer >= 1"),
    (-1, None, "n: -1 must be an integer >= 1"),
    (2, {"known": -1}, "known: -1 must be an integer >= 1"),
    (2, {"known": 2.0}, "known: 2.0 must be an integer >= 1"),
    (None, {"table": 2}, "table: the check family has no sweep part"),
])
def test_plan_refuses(n, counts, message, fake_registry):
    with pytest.raises(ParameterError) as e:
        study.plan(n, counts)
    assert str(e.value) == message


def test_plan_without_a_default_family(fake_registry):
    fake_registry.order = ["known"]
    assert study.plan(None, {"known": 2}) == [(fake_registry.fams["known"], 2)]
    with pytest.raises(ParameterError) as e:
        study.plan(5)
    assert str(e.value) == "n: 5: no registered family takes the sweep's -n"


@pytest.fixture
def fake_families(fake_registry, monkeypatch):
    rec = types.SimpleNamespace(calls=[], shrunk={}, written=[], summaries=[])

    def run_family(part, n, **kw):
        rec.calls.append((part.option, n, kw))
        out = _results(n, float(n), [0.5] * n, [{"engine": "e", "status": "pass", "case": k,
                                                  "worst_ratio": 0.1}
                                                 for k in range(kw["first_index"],
                                                                kw["first_index"] + n)])
        if part.option in rec.shrunk:
            out["shrunk"] = rec.shrunk[part.option]
        return out

    def summary(results):
        rec.summaries.append(sorted(results))  # its keys when summarized
        return {"ok": True}

    monkeypatch.setattr(study, "run_family", run_family)
    monkeypatch.setattr(study, "sweep_summary", summary)
    monkeypatch.setattr(study, "write_outputs", lambda res, out: rec.written.append((res, out)))
    return rec


def test_run_sweep_defaults_handed_to_each_family(fake_families):
    res = study.run_sweep(2)
    ((option, n, kw),) = fake_families.calls
    assert (option, n) == (None, 2)
    assert kw == {"seed": 20161, "engines": None, "scheduler": None, "n_workers": 2,
                  "t_end": 1.0, "timeout": 300.0, "mutation": None, "progress": True,
                  "first_index": 0, "shrink_failures": 0}
    assert res["summary"] == {"ok": True} and fake_families.written == []
    assert set(res) == {"settings", "execution", "rows", "summary"}


def test_run_sweep_numbers_the_cases_across_families_and_merges(fake_families, tmp_path):
    fake_families.shrunk = {None: [{"s": 1}], "closed-loop": [{"s": 2}, {"s": 3}]}
    res = study.run_sweep(2, counts={"known": 3, "closed_loop": 4}, seed=7, engines=["e"],
                          scheduler="serial", n_workers=5, t_end=0.5, timeout=9.0,
                          mutation="m", progress=False, shrink_failures=2, out_dir=tmp_path)
    assert [(o, n, kw["first_index"]) for o, n, kw in fake_families.calls] == [
        (None, 2, 0), ("known", 3, 2), ("closed-loop", 4, 5)]
    for _, _, kw in fake_families.calls:
        assert {k: kw[k] for k in kw if k != "first_index"} == {
            "seed": 7, "engines": ["e"], "scheduler": "serial", "n_workers": 5, "t_end": 0.5,
            "timeout": 9.0, "mutation": "m", "progress": False, "shrink_failures": 2}
    assert res["settings"] == {"n": 9, "seed": 5, "known": 3, "closed_loop": 4}
    assert res["execution"]["wall_s"] == 9.0 and res["execution"]["known_wall_s"] == 3.0
    assert sorted(r["case"] for r in res["rows"]) == list(range(9))
    assert res["summary"] == {"ok": True, "shrunk": [{"s": 1}, {"s": 2}, {"s": 3}]}
    ((written, out),) = fake_families.written
    assert written is res and out == tmp_path
    (summarized,) = fake_families.summaries
    assert summarized == ["execution", "rows", "settings"]


@pytest.mark.parametrize("n_workers", [0, -1, 1.5, None, "2"])
def test_run_sweep_refuses_bad_workers_for_a_local_cluster(n_workers, fake_families):
    with pytest.raises(ParameterError) as e:
        study.run_sweep(2, n_workers=n_workers)
    assert str(e.value) == f"n_workers: {n_workers!r} must be an integer >= 1"
    study.run_sweep(2, n_workers=n_workers, scheduler="serial")  # not used there: no check
    study.run_sweep(2, n_workers=n_workers, scheduler="tcp://h:1")
    study.run_sweep(2, n_workers=1)
    assert len(fake_families.calls) == 3
