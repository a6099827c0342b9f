"""A real browser opens the report from disk: no console errors, every figure has a size, no
figure text under 9 pt at a 1400-px window, the animation advances when played; and the
screenshots of docs/screenshots/. Needs Debian's chromium (installed by .ci/run); in CI a missing
browser fails, elsewhere it skips with the reason."""

import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from crossval.families.scenarios import report as scenarios_report

#: One xdist worker runs this module's tests (they share an expensive fixture).
pytestmark = pytest.mark.xdist_group("report")

ROOT = Path(__file__).resolve().parent.parent
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--hide-scrollbars"]


def _chromium() -> str:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    if os.environ.get("CI"):
        pytest.fail("chromium is not installed; .ci/run installs the Debian package 'chromium'")
    pytest.skip("chromium not installed (apt-get install chromium): browser test not run")


def _run(browser, tmp_path, *args):
    cmd = [browser, *FLAGS, f"--user-data-dir={tmp_path / 'profile'}", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120)


def test_report_renders_in_chromium(quick_report, tmp_path):
    browser = _chromium()
    _, folder = quick_report
    url = (folder / "index.html").as_uri()
    out = _run(browser, tmp_path, "--window-size=1400,900", "--virtual-time-budget=5000",
               "--dump-dom", url + "#selftest")
    assert out.returncode == 0, out.stderr[-2000:]
    m = re.search(r'<pre id="selftest">(.*?)</pre>', out.stdout, flags=re.S)
    assert m, "the page's self-test did not run (JavaScript error before it?)"
    st = json.loads(m.group(1).replace("&quot;", '"').replace("&amp;", "&").replace("&lt;", "<").replace("&gt;", ">"))
    assert st["errors"] == [], st["errors"]
    assert set(st["sections"]) == {"summary", "robot", "matrices", "scenarios", "known-answers",
                                   "closed-loop", "derivatives", "table1", "findings", "mutations",
                                   "animation", "provenance"}
    kinds = {f["what"] for f in st["figures"]}
    assert {"robot", "heatmap", "path", "states", "energy", "error", "contact", "anim-top", "anim-side"} <= kinds
    assert all(f["w"] > 0 and f["h"] > 0 for f in st["figures"]), [f for f in st["figures"] if not f["w"] * f["h"]]
    svgs = [f for f in st["figures"] if "texts" in f]
    # the robot, the heat map, five figures per scenario, three per closed-loop scenario (the
    # quick run's line), and the recorded convergence study when the checkout has one
    convergence = scenarios_report.CONVERGENCE_RECORD.is_file()
    assert len(svgs) == 2 + 5 * 2 + 3 + convergence
    assert all(f["texts"] >= 5 for f in svgs), [(f["what"], f["texts"]) for f in svgs]  # text as text
    assert all(len(f["label"]) > 40 for f in svgs), [f["what"] for f in svgs if len(f["label"]) <= 40]
    assert sum(f["legends"] for f in svgs) >= 2 * 5  # every scenario figure has a legend
    assert [f["overlaps"] for f in svgs if f["overlaps"]] == []  # no legend over data
    # no text under 9 pt on screen at a 1400-px window (the font size times the rendered width
    # over the viewBox's, 0.75 pt a CSS px)
    assert [(f["what"], f["min_font_pt"]) for f in svgs if f["min_font_pt"] < 9 - 0.01] == []  # 0.01: pixel rounding
    assert st["frame_after"] > st["frame_before"], "the animation did not advance when played"
    # the animation offers every scenario and, in each, the reference and every engine
    assert st["anim_scenarios"] == ["paper_free", "double_half"]
    assert st["anim_models"] == ["lagrangian", "pinocchio", "mujoco", "pybullet", "drake"]
    assert st["anim_label_after_select"].endswith("(drake over the reference, double_half)")


#: The screenshots docs/screenshots/ keeps (README.md shows them): the first screen at a 1400 x
#: 900 window, and each part as a page of its own (a fragment URL cannot be screenshot
#: headless), 1400 px wide: (file, the part's first element, the element after it, height).
SHOTS = (('scenario.png', '<h3 id="scenario-paper_free"', '<h3 id="scenario-', 2900),
         ('closed-loop.png', '<section id="closed-loop"', "</section>", 2300),
         ('known.png', '<section id="known-answers"', "</section>", 1500),
         ('derivatives.png', '<section id="derivatives"', "</section>", 1700))


def _page_of(page: str, body: str) -> str:
    return page[:page.index("<body>") + len("<body>")] + body + "</body></html>"


def test_screenshots_show_the_figure_rules(quick_report, tmp_path):
    """Screenshots of the first screen, one scenario (paper_free: it lifts off, so its time axes
    are cut), the closed loop, the known answers, the derivatives and a sweep (a real three-case sweep, its
    section alone) into docs/screenshots/, each a real picture (PNG of more than 20 kB)."""
    browser = _chromium()
    _, folder = quick_report
    shots = ROOT / "docs" / "screenshots"
    shots.mkdir(parents=True, exist_ok=True)
    out = _run(browser, tmp_path, "--window-size=1400,900", "--virtual-time-budget=3000",
               f"--screenshot={shots / 'first-screen.png'}", (folder / "index.html").as_uri())
    assert out.returncode == 0 and (shots / "first-screen.png").stat().st_size > 20_000
    page = (folder / "index.html").read_text()
    for name, first, after, height in SHOTS:
        start = page.index(first)
        end = page.index(after, start + len(first))
        end += len(after) if after == "</section>" else 0
        one = tmp_path / name.replace(".png", ".html")
        one.write_text(_page_of(page, page[start:end]))
        out = _run(browser, tmp_path, f"--window-size=1400,{height}", "--virtual-time-budget=3000",
                   f"--screenshot={shots / name}", one.as_uri())
        assert out.returncode == 0 and (shots / name).stat().st_size > 20_000, name
    from crossval.report import builder
    from crossval.studies.run import load_sweep
    from crossval.studies.sweep import run_sweep

    run_sweep(3, t_end=0.3, scheduler="serial", progress=False, out_dir=tmp_path)
    sweep = builder._env().get_template("sections/sweep.html.j2").render(
        sweep=builder._sweep(load_sweep(tmp_path), quick_report[0]["engines"]))
    one = tmp_path / "sweep.html"
    one.write_text(_page_of(page, sweep))
    out = _run(browser, tmp_path, "--window-size=1400,1700", "--virtual-time-budget=3000",
               f"--screenshot={shots / 'sweep.png'}", one.as_uri())
    assert out.returncode == 0 and (shots / "sweep.png").stat().st_size > 20_000
