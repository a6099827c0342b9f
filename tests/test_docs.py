"""The README is a front page and docs/ holds the rest, each page navigable.

* README.md is at most :data:`README_MAX_WORDS` words (the words of its Markdown outside code
  blocks, HTML comments excluded) and has a table of contents that lists its sections;
* every page in docs/ has a contents list, and every contents link resolves to a heading of its
  page;
* every relative link in README.md and docs/*.md resolves to an existing file, and to a heading
  of that file where the link names an anchor;
* no page tells history: no issue numbers, "session", dates, or "yardstick".

Anchors follow GitHub's rule for heading ids (lower case; characters other than letters,
digits, spaces, "-" and "_" removed; spaces turned into "-"; a repeated id gets "-1", "-2", ...),
written out here and checked on examples of it.
"""

from __future__ import annotations

import re
from pathlib import Path
from urllib.parse import unquote

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
#: The README's budget: a page a newcomer reads in about five minutes.
README_MAX_WORDS = 2600
#: The generated page of measured figures (benchmarks/measure_docs.py writes it): its machine
#: line carries the date the figures were measured, the one date the docs hold.
MEASUREMENTS = ROOT / "docs" / "measurements.md"


def _pages() -> list[Path]:
    return [README, *sorted((ROOT / "docs").glob("*.md"))]


def _doc_pages() -> list[Path]:
    return sorted(p for p in (ROOT / "docs").glob("*.md") if p != MEASUREMENTS)


def _prose(text: str) -> str:
    """The Markdown outside fenced code blocks, HTML comments removed."""
    text = re.sub(r"<!--.*?-->", " ", text, flags=re.S)
    return re.sub(r"^(```|~~~)[^\n]*\n.*?^\1[ \t]*$", " ", text, flags=re.S | re.M)


def words(text: str) -> int:
    """Words of a Markdown text as a reader meets them: the whitespace-separated tokens outside
    code blocks and comments that hold a letter or a digit (table rules and lone "|" are
    not words)."""
    return sum(1 for token in _prose(text).split() if re.search(r"\w", token))


def slug(heading: str) -> str:
    """GitHub's id of a heading's text (before de-duplication)."""
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", heading)  # a link in a heading: its text
    text = text.strip().lower()
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def anchors(text: str) -> list[str]:
    """The ids of every heading of a Markdown text, in order, de-duplicated as GitHub does."""
    seen: dict[str, int] = {}
    out = []
    for heading in re.findall(r"^#{1,6} +(.+?) *#*$", _prose(text), flags=re.M):
        base = slug(heading)
        n = seen.get(base, 0)
        seen[base] = n + 1
        out.append(base if n == 0 else f"{base}-{n}")
    return out


def links(text: str) -> list[str]:
    """The targets of every Markdown link and image outside code blocks, comments and inline
    code spans."""
    prose = re.sub(r"`[^`\n]*`", "", _prose(text))
    return re.findall(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)", prose)


def contents(text: str) -> list[str]:
    """The anchors listed under the page's "Contents" heading (up to the next heading)."""
    m = re.search(r"^## Contents\n(.*?)(?=^#)", _prose(text) + "\n#", flags=re.S | re.M)
    assert m, "no \"## Contents\" section"
    return re.findall(r"^\s*[-*] \[[^\]]+\]\(#([^)]+)\)", m.group(1), flags=re.M)


def test_the_anchor_rule_on_githubs_examples():
    assert slug("What is checked") == "what-is-checked"
    assert slug("Compiled code (built on first use)") == "compiled-code-built-on-first-use"
    assert slug("Your own robot: a parameter file") == "your-own-robot-a-parameter-file"
    assert slug("Contact simulators, and a worked example with Drake") == \
        "contact-simulators-and-a-worked-example-with-drake"
    assert slug("`crossval run`: the main job") == "crossval-run-the-main-job"
    assert slug("Eq. 22-24 and Table 1") == "eq-22-24-and-table-1"
    assert anchors("# A\n## B\n```\n## not a heading\n```\n## B\n") == ["a", "b", "b-1"]


def test_the_word_count_leaves_out_code_and_comments():
    text = "One two, three.\n\n```bash\nfour five\n```\n<!-- six seven -->\n| a | b |\n|---|---|\n"
    assert words(text) == 5  # One two, three. a b


def test_readme_is_a_front_page():
    n = words(README.read_text())
    assert n <= README_MAX_WORDS, f"README.md: {n} words, above {README_MAX_WORDS}"


def test_readme_contents_list_every_section_and_resolve():
    text = README.read_text()
    listed = contents(text)
    sections = [slug(h) for h in re.findall(r"^## +(.+)$", _prose(text), flags=re.M)]
    assert listed == [s for s in sections if s != "contents"], "README.md: Contents"
    assert set(listed) <= set(anchors(text))


@pytest.mark.parametrize("page", _doc_pages(), ids=lambda p: p.name)
def test_every_docs_page_has_a_contents_list_that_resolves(page):
    text = page.read_text()
    listed = contents(text)
    assert listed, f"{page.name}: an empty contents list"
    missing = [a for a in listed if a not in anchors(text)]
    assert not missing, f"{page.name}: contents links without a heading: {missing}"
    sections = [slug(h) for h in re.findall(r"^## +(.+)$", _prose(text), flags=re.M)]
    assert set(sections) - {"contents"} <= set(listed), f"{page.name}: a section not listed"


@pytest.mark.parametrize("page", _pages(), ids=lambda p: p.name)
def test_every_relative_link_resolves(page):
    bad = []
    for target in links(page.read_text()):
        if re.match(r"[a-z][a-z0-9+.-]*:", target):  # https:, mailto:, ...
            continue
        path, _, anchor = target.partition("#")
        file = (page.parent / unquote(path)).resolve() if path else page
        if not file.is_file():
            bad.append(f"{target}: no such file")
        elif anchor and file.suffix == ".md" and unquote(anchor) not in anchors(file.read_text()):
            bad.append(f"{target}: no such heading")
    assert not bad, f"{page.relative_to(ROOT)}: " + "; ".join(bad)


#: What the pages must not say: the history of the work rather than what the code is.
HISTORY = re.compile(r"\bissues? #?\d+|\bsessions?\b|\byardstick|\b(?:19|20)\d\d-\d\d-\d\d\b",
                     flags=re.I)


def test_history_guard_sees_each_form():
    planted = ["when issue 15 was filed", "issue #3", "in this session", "the yardstick",
               "measured 2026-12-17"]
    assert all(HISTORY.search(p) for p in planted)
    assert not HISTORY.search("DeJong et al. (2016), Eq. 22-24, seed 20161, the issue of units")


@pytest.mark.parametrize("page", _pages(), ids=lambda p: p.name)
def test_no_page_tells_history(page):
    text = page.read_text()
    if page == MEASUREMENTS:  # its machine line dates the measurement
        text = re.sub(r"\b(?:19|20)\d\d-\d\d-\d\d\b", "", text)
    # the recorded conformance matrix (crossval/conformance/page.py writes it) dates its run
    text = re.sub(r"(<!-- measured-(?:matrix|summary) -->\n)Measured (?:19|20)\d\d-\d\d-\d\d", r"\1", text)
    found = [f"{page.name}:{n}: {line.strip()}" for n, line in
             enumerate(text.splitlines(), 1) if HISTORY.search(line)]
    assert not found, "\n".join(found)


@pytest.mark.parametrize("page", _pages(), ids=lambda p: p.name)
def test_no_measured_figure_starts_a_line(page):
    """A line that starts with an HTML comment starts a raw-HTML block in CommonMark (GitHub's
    renderer): the figure's span there would show the rest of its paragraph as raw text, so a
    span ``<!-- m:KEY -->`` always follows a word on its line."""
    text = _prose(page.read_text().replace("<!-- m:", "\0m:"))  # keep the spans for the check
    starts = [n for n, line in enumerate(text.splitlines(), 1) if line.lstrip().startswith("\0m:")]
    assert not starts, f"{page.name}: a span starts line(s) {starts} of the prose"
