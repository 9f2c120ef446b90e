"""The user docs: a README short enough to read, naming the two commands users and CI rely on;
README and doc/ stating current facts (no issue numbers, no dates); their relative links resolve."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
PAGES = [README, *sorted((ROOT / "doc").glob("*.md"))]
MAX_README_LINES = 220
# what history looks like in a doc: an issue number or a date (the commit log holds those)
HISTORY = re.compile(r"issue [0-9]|issues? #[0-9]+|20[0-9]{2}-[0-9]{2}-[0-9]{2}", re.IGNORECASE)
LINK = re.compile(r"\]\(([^)#\s]+)(?:#[^)\s]*)?\)")


def test_the_readme_is_short():
    lines = README.read_text().splitlines()
    assert len(lines) <= MAX_README_LINES, f"README.md has {len(lines)} lines (at most {MAX_README_LINES})"


def test_the_readme_names_both_commands():
    text = README.read_text()
    assert "./dev demo" in text and "./dev test" in text


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_a_page_states_no_issue_numbers_or_dates(page):
    found = [f"{page.name}:{n}: {line.strip()}" for n, line in enumerate(page.read_text().splitlines(), 1)
             if HISTORY.search(line)]
    assert not found, "\n".join(found)


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_the_relative_links_of_a_page_resolve(page):
    targets = [t for t in LINK.findall(page.read_text()) if "://" not in t]
    missing = [t for t in targets if not (page.parent / t).exists()]
    assert not missing, f"{page.name}: links to {missing}"
