"""Write the teacher's guide's tables of typical mistakes from the checks' tests.

Each exercise's section in docs/teaching.md holds a block between ``<!-- mistakes N.M -->`` and
``<!-- /mistakes -->``: every mistake of ``tests/test_checks.py``'s WRONG list, what the check says
the first time and what a second try adds. This script runs each mistake through its check and
rewrites the blocks; ``tests/test_checks.py`` fails when the guide and the checks disagree.

    python tools/guide_hints.py
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

import test_checks  # noqa: E402 (the tests hold the mistakes, next to the assertions on their hints)


def main() -> None:
    text = test_checks.GUIDE.read_text(encoding="utf-8")
    new = test_checks.guide_with_tables(text)
    if new == text:
        print(f"{test_checks.GUIDE.relative_to(ROOT)} is up to date")
        return
    tmp = test_checks.GUIDE.with_suffix(".md.partial")
    tmp.write_text(new, encoding="utf-8")
    tmp.replace(test_checks.GUIDE)
    print(f"rewrote the tables of mistakes in {test_checks.GUIDE.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
