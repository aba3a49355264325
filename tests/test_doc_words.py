"""The user documentation speaks of the software, not of how it was made: no issue references."""

from __future__ import annotations

import re
from pathlib import Path

from conftest import ROOT

#: README.md and docs/*.md; docs/reproduction.md is written by ``vanet reproduce``.
PAGES = [ROOT / "README.md"] + sorted(
    page for page in (ROOT / "docs").glob("*.md") if page.name != "reproduction.md"
)

#: The word "issue(s)", and ``#`` with digits as a word: not inside a word, an HTML entity
#: (``&#8212;``) or a markdown link's own anchor (``](#8-the-compiled-backend)``).
ISSUE = re.compile(r"\b(issue|issues)\b|(?<![\w&])(?<!\]\()#\d+\b", re.IGNORECASE)


def issue_references(page: Path) -> list[str]:
    """``file:line: text`` for every line of ``page`` that refers to an issue."""
    return [
        f"{page.relative_to(ROOT)}:{number}: {line.strip()}"
        for number, line in enumerate(page.read_text().splitlines(), start=1)
        if ISSUE.search(line)
    ]


def test_the_pattern_catches_issue_references_and_spares_anchors():
    caught = ["as issue 14 asks", "Issues: none", "(#15 phase 2)", "see #16.", "#27's targets"]
    spared = ["[faults](#faults)", "[§8](generation.md#8-the-compiled-backend)", "&#8212;"]
    spared += ["[§8](#8-the-compiled-backend)", "C#1", "tissue", "issued", "a #define"]
    assert [text for text in caught if not ISSUE.search(text)] == []
    assert [text for text in spared if ISSUE.search(text)] == []


def test_the_user_documentation_names_no_issues():
    assert len(PAGES) > 1
    found = [reference for page in PAGES for reference in issue_references(page)]
    assert found == [], "issue references in the user documentation:\n" + "\n".join(found)
