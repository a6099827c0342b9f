"""Every code block of the oracle guide's "Validate your own implementation" section
(docs/oracle.md), executed.

The ```python blocks run as scripts and the ```bash blocks line by line (bash, the venv's
``bin`` first on PATH, so ``python``, ``pytest`` and ``crossval`` are the installed ones), all in
a fresh temporary folder holding a link to ``examples/``, each with exit status 0. Every bash
command in the section is cheap enough to run (the quick export, the plugin on the Lagrangian,
the Drake example over 0.5 s), so none is only parsed with ``--help``. Unlabelled blocks are
formats and sample output, not commands. Measured on a 2-core Xeon @ 2.00 GHz (shared): about
40-60 s for the module.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SECTION = "## Validate your own implementation"


#: The page holding that section.
ORACLE_GUIDE = ROOT / "docs" / "oracle.md"
#: The page holding the "Your own robot" commands.
USER_GUIDE = ROOT / "docs" / "user-guide.md"


def section_text() -> str:
    text = ORACLE_GUIDE.read_text(encoding="utf-8")
    start = text.index(SECTION + "\n")
    nxt = re.search(r"^## ", text[start + len(SECTION):], flags=re.M)
    return text[start:start + len(SECTION) + (nxt.start() if nxt else len(text))]


def blocks(lang: str) -> list[str]:
    return re.findall(rf"^```{lang}\n(.*?)^```", section_text(), flags=re.S | re.M)


def _env() -> dict:
    env = dict(os.environ)
    env["PATH"] = str(Path(sys.executable).parent) + os.pathsep + env.get("PATH", "")
    env.pop("PYTEST_ADDOPTS", None)
    return env


@pytest.fixture
def workdir(tmp_path):
    (tmp_path / "examples").symlink_to(ROOT / "examples", target_is_directory=True)
    return tmp_path


def test_section_has_one_subsection_per_way_in_and_its_blocks():
    text = section_text()
    heads = re.findall(r"^### (.+)$", text, flags=re.M)
    for want in ("A Python object", "The pytest plugin", "Files, from any language",
                 "The error measures and bounds", "Contact simulators"):
        assert any(h.startswith(want) for h in heads), (want, heads)
    assert len(blocks("python")) == 2 and len(blocks("bash")) == 3
    for must in ("DIR/trajectories/<scenario>.csv", "scenarios.<name>.q0", "# q0=[...]",
                 "M qdd + V + G = A^T lambda + F", "R - N(0) / k_eff", "units: rad, R, s"):
        assert must in text, must


def test_readme_does_not_leave_the_setup_blocks():
    """The two set-up commands stay the README's first two bash blocks (tests/test_readme.py)."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    first = re.findall(r"```bash\n(.*?)\n```", text, flags=re.S)[:2]
    assert all(b not in section_text() for b in first)


@pytest.mark.parametrize("k", range(2), ids=["python-object", "drake-example"])
def test_python_block_runs(workdir, k):
    code = blocks("python")[k]
    script = workdir / f"readme_block_{k}.py"
    script.write_text(code, encoding="utf-8")
    r = subprocess.run([sys.executable, str(script)], cwd=workdir, env=_env(),
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    assert "passed, 0 failed" in r.stdout


@pytest.mark.parametrize("k", range(3), ids=["pytest-plugin", "files", "drake-files"])
def test_bash_block_runs(workdir, k):
    outputs = []
    for line in blocks("bash")[k].strip().splitlines():
        r = subprocess.run(["bash", "-c", line], cwd=workdir, env=_env(), capture_output=True,
                           text=True, timeout=600)
        assert r.returncode == 0, f"$ {line}\n" + r.stdout[-2000:] + r.stderr[-2000:]
        outputs.append(r.stdout)
    if k == 1:  # the export lands where the section says
        assert (workdir / "oracle-data" / "oracle.json").is_file()
        assert (workdir / "oracle-data" / "trajectories" / "double_half.csv").is_file()
    if k == 2:
        assert (workdir / "drake-out" / "double_half.csv").is_file()
        assert (workdir / "drake-out" / "matrices.json").is_file()
        # the section's sample output is what the example really prints (the timing aside)
        sample = re.findall(r"^```\n(wrote drake-out.*?)^```", section_text(), flags=re.S | re.M)
        assert sample, "no sample output of the Drake example in the section"
        printed = outputs[0] + outputs[2]
        for want in sample[0].splitlines():
            if want.strip() == "...":
                continue
            pattern = re.escape(want).replace(r"in\ 3\.4\ s", r"in\ [0-9.]+\ s")
            assert re.search(pattern, printed), (want, printed)


def test_own_robot_block_runs(tmp_path):
    """The user guide's "Your own robot" commands (models build, export, check with the third
    robot's parameter file), run as written in a fresh folder holding the file at the same
    relative path."""
    text = USER_GUIDE.read_text(encoding="utf-8")
    start = text.index("### Your own robot: a parameter file\n")
    block = re.findall(r"^```bash\n(.*?)^```", text[start:], flags=re.S | re.M)[0]
    (tmp_path / "tests").mkdir()
    (tmp_path / "tests" / "data").symlink_to(ROOT / "tests" / "data", target_is_directory=True)
    lines = [ln for ln in block.splitlines() if ln.strip()]
    assert [ln.split()[:3] for ln in lines] == [["crossval", "models", "build"],
                                                ["crossval", "oracle", "export"],
                                                ["crossval", "check", "--matrices"]]
    for line in lines:
        r = subprocess.run(["bash", "-c", line], cwd=tmp_path, env=_env(), capture_output=True,
                           text=True, timeout=300)
        assert r.returncode == 0, (line, r.stdout[-2000:], r.stderr[-2000:])
    assert "against robot 'third_robot': 5 passed, 0 failed" in r.stdout
    assert (tmp_path / "my-models" / "mjcf" / "four_pendulum_sphere_third_robot.xml").is_file()
