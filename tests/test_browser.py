"""A real browser opens the report from disk: no console errors, every figure has a size, the
animation advances when played. Needs Debian's chromium (installed by .ci/run); in CI a missing
browser fails, elsewhere it skips with the reason."""

import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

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
    out = _run(browser, tmp_path, "--virtual-time-budget=5000", "--dump-dom", url + "#selftest")
    assert out.returncode == 0, out.stderr[-2000:]
    m = re.search(r'<pre id="selftest">(.*?)</pre>', out.stdout, flags=re.S)
    assert m, "the page's self-test did not run (JavaScript error before it?)"
    st = json.loads(m.group(1).replace("&quot;", '"').replace("&amp;", "&").replace("&lt;", "<").replace("&gt;", ">"))
    assert st["errors"] == [], st["errors"]
    assert set(st["sections"]) == {"summary", "robot", "matrices", "scenarios", "known-answers",
                                   "closed-loop", "table1", "findings", "mutations", "animation", "provenance"}
    kinds = {f["what"] for f in st["figures"]}
    assert {"robot", "heatmap", "path", "states", "energy", "error", "contact", "anim-top", "anim-side"} <= kinds
    assert all(f["w"] > 0 and f["h"] > 0 for f in st["figures"]), [f for f in st["figures"] if not f["w"] * f["h"]]
    svgs = [f for f in st["figures"] if "texts" in f]
    # the robot, the heat map, five figures per scenario, three per closed-loop scenario (the
    # quick run's line)
    assert len(svgs) == 2 + 5 * 2 + 3
    assert all(f["texts"] >= 5 for f in svgs), [(f["what"], f["texts"]) for f in svgs]  # text as text
    assert all(len(f["label"]) > 40 for f in svgs), [f["what"] for f in svgs if len(f["label"]) <= 40]
    assert sum(f["legends"] for f in svgs) >= 2 * 5  # every scenario figure has a legend
    assert [f["overlaps"] for f in svgs if f["overlaps"]] == []  # no legend over data
    assert st["frame_after"] > st["frame_before"], "the animation did not advance when played"
    # the animation offers every scenario and, in each, the reference and every engine
    assert st["anim_scenarios"] == ["paper_free", "double_half"]
    assert st["anim_models"] == ["lagrangian", "pinocchio", "mujoco", "pybullet", "drake"]
    assert st["anim_label_after_select"].endswith("(drake over the reference, double_half)")
    # screenshots as test artifacts under reports/screenshots/ (the README shows copies of them
    # from docs/screenshots/): the first screen, and one scenario as a page of its own (a
    # fragment URL cannot be screenshot headless)
    shots = ROOT / "reports" / "screenshots"
    shots.mkdir(parents=True, exist_ok=True)
    out = _run(browser, tmp_path, "--window-size=1200,1500", "--virtual-time-budget=3000",
               f"--screenshot={shots / 'first-screen.png'}", url)
    assert out.returncode == 0 and (shots / "first-screen.png").stat().st_size > 20_000
    page = (folder / "index.html").read_text()
    head = page[:page.index("<body>") + len("<body>")]
    start = page.index('<h3 id="scenario-paper_free"')  # lifts off: the window is shaded
    end = page.index('<h3 id="scenario-', start + 1)
    one = tmp_path / "scenario.html"
    one.write_text(head + page[start:end] + "</body></html>")
    out = _run(browser, tmp_path, "--window-size=1200,1500", "--virtual-time-budget=3000",
               f"--screenshot={shots / 'scenario.png'}", one.as_uri())
    assert out.returncode == 0 and (shots / "scenario.png").stat().st_size > 20_000
