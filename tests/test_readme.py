"""The README opens with the two set-up commands, and CI runs the second one verbatim."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _setup_commands() -> list[str]:
    text = (ROOT / "README.md").read_text()
    return re.findall(r"```bash\n(.*?)\n```", text, flags=re.S)[:2]


def test_readme_opens_with_two_commands():
    main, tests = _setup_commands()
    assert "\n" not in main and "\n" not in tests
    assert "pip install" in main and "crossval" in main.split("&&")[-1]
    assert '".[test]"' in tests and "pytest" in tests.split("&&")[-1]


def test_ci_runs_the_readme_test_command():
    _, tests = _setup_commands()
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert tests in ci


def test_readme_images_exist_and_are_the_browser_tests_screenshots():
    """Every image the README shows is in the repository, a PNG of a real page (the browser test
    takes them: tests/test_browser.py writes reports/screenshots/<name>.png)."""
    text = (ROOT / "README.md").read_text()
    images = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text)
    assert {"docs/screenshots/first-screen.png", "docs/screenshots/scenario.png"} <= set(images)
    browser = (ROOT / "tests" / "test_browser.py").read_text()
    for path in images:
        data = (ROOT / path).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000, path
        assert f"'{Path(path).name}'" in browser, path  # the browser test writes this one
