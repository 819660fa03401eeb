"""Every relative link in the README, docs/, the data folders' READMEs and the lessons' sources points at a file that exists and, with ``#anchor``, at a
heading of that page (GitHub's anchors: lower case, punctuation dropped, spaces as hyphens, a repeated
heading numbered ``-1``, ``-2``, ...). A heading reworded without its links fails here, with the page."""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# the guides, the data folders' READMEs and the lessons' sources (their markdown cells link to docs/)
PAGES = sorted(
    [ROOT / "README.md", *(ROOT / "docs").glob("*.md"), *(ROOT / "data").rglob("README.md")]
    + sorted((ROOT / "notebooks").glob("0*.py"))
)
FENCED = re.compile(r"```.*?```", re.S)  # code blocks hold no links, and their "# comments" no headings
LINK = re.compile(r"\]\(([^)\s]+)\)")


def github_anchor(heading: str) -> str:
    """The anchor GitHub gives a heading: "The paper's schedule (5 M)" -> "the-papers-schedule-5-m"."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def anchors(page: Path) -> Iterator[str]:
    """The anchors of a markdown page's headings, in order."""
    seen: dict[str, int] = {}
    for heading in re.findall(r"^#+ (.+)$", FENCED.sub("", page.read_text(encoding="utf-8")), re.M):
        a = github_anchor(heading)
        seen[a] = seen.get(a, -1) + 1
        yield a if seen[a] == 0 else f"{a}-{seen[a]}"


def test_github_anchor_rule(tmp_path):
    assert github_anchor("Think! 3.5") == "think-35"
    assert github_anchor("Time to quality at the quick profile's budget (352 k images)") == (
        "time-to-quality-at-the-quick-profiles-budget-352-k-images"
    )
    page = tmp_path / "page.md"
    page.write_text(
        "# Results\n```bash\n# not a heading\n```\n## Results\n### Think! 1.1\n", encoding="utf-8"
    )
    assert list(anchors(page)) == ["results", "results-1", "think-11"]


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_reach_their_file_and_heading(page):
    broken = []
    for target in LINK.findall(FENCED.sub("", page.read_text(encoding="utf-8"))):
        if re.match(r"[a-z]+:", target):  # https:, mailto:
            continue
        path, _, fragment = target.partition("#")
        dest = (page.parent / path).resolve() if path else page
        if not dest.exists():
            broken.append(f"{target} (no such file)")
        elif fragment and dest.suffix == ".md" and fragment not in set(anchors(dest)):
            broken.append(f"{target} (no heading with that anchor in {dest.name})")
    assert not broken, f"{page.relative_to(ROOT)}: broken links: {broken}"
