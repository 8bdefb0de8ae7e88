"""Every relative link of README.md, ARCHITECTURE.md and docs/*.md points at a file that exists (and at a heading
of it, for a #anchor); the README stays a manual of at most 30 KB that prints the command CI runs."""

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", ROOT / "ARCHITECTURE.md", *sorted((ROOT / "docs").glob("*.md"))]
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")


def prose(text: str) -> str:
    """``text`` without its fenced code blocks (a link there is code, not a link)."""
    return re.sub(r"^```.*?^```", "", text, flags=re.S | re.M)


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces as hyphens."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def anchors(page: Path) -> set[str]:
    return {slug(m) for m in re.findall(r"^#+ (.*)$", prose(page.read_text(encoding="utf-8")), re.M)}


def relative_links(page: Path) -> list[str]:
    return [t for t in LINK.findall(prose(page.read_text(encoding="utf-8")))
            if not re.match(r"^[a-z][a-z0-9+.-]*:", t)]


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_resolves(page):
    for target in relative_links(page):
        path, _, anchor = target.partition("#")
        dest = (page.parent / path).resolve() if path else page
        assert dest.is_file(), f"{page.relative_to(ROOT)}: link {target!r}: no file {dest}"
        if anchor and dest.suffix == ".md":
            assert anchor in anchors(dest), f"{page.relative_to(ROOT)}: link {target!r}: no such heading"


def test_the_readme_links_every_docs_page():
    linked = {(ROOT / t.partition("#")[0]).resolve() for t in relative_links(ROOT / "README.md")}
    for page in sorted((ROOT / "docs").glob("*.md")):
        assert page.resolve() in linked, f"README.md links no {page.relative_to(ROOT)}"


def test_the_readme_is_a_manual_of_at_most_30_kb():
    assert len((ROOT / "README.md").read_bytes()) <= 30_000


def test_the_readme_prints_the_test_command_ci_runs():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    assert "`python3 -m pytest -q tests`" in readme and "\npython3 -m pytest -q tests\n" in ci
    setup = readme.split("\n## Set-up", 1)[1].split("\n## ", 1)[0]
    assert "    python3 -m pip install -r requirements.lock && python3 -m pip install --no-deps . && armgen table1" in setup
    assert "    bash .ci/run" in setup
