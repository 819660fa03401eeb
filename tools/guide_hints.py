"""Write the teacher's guide's tables of typical mistakes from the checks' tests.

Each exercise's section in docs/teaching.md holds a block between ``<!-- mistakes N.M -->`` and
``<!-- /mistakes -->``: every mistake of ``tools/mistakes.py``'s WRONG list, what the check says
the first time and what a second try adds. This script runs each mistake through its check and
rewrites the blocks; ``tests/test_checks.py`` fails when the guide and the checks disagree.
It also rewrites docs/checks.md's catalogue of mutants (``tools/mutants.py``, asserted by
``tests/test_check_mutants.py``): per
exercise, the mutants of its reference solution made, equivalent and caught.

    python tools/guide_hints.py
"""

from __future__ import annotations

from pathlib import Path

import mistakes  # tools/ (this script's folder): the mistakes, which tests/test_checks.py asserts on
import mutants  # tools/: the mutants' verdicts and reasons, which tests/test_check_mutants.py asserts on

ROOT = Path(__file__).resolve().parents[1]


def _rewrite(path: Path, rewrite, what: str) -> None:
    """Replace ``path``'s text by ``rewrite(text)`` (through a partial file), saying what it did."""
    text = path.read_text(encoding="utf-8")
    new = rewrite(text)
    if new == text:
        print(f"{path.relative_to(ROOT)} is up to date")
        return
    tmp = path.with_suffix(".md.partial")
    tmp.write_text(new, encoding="utf-8")
    tmp.replace(path)
    print(f"rewrote the {what} in {path.relative_to(ROOT)}")


def main() -> None:
    _rewrite(mistakes.GUIDE, mistakes.guide_with_tables, "tables of mistakes")
    _rewrite(mutants.DOC, mutants.doc_with_catalogue, "catalogue of mutants")


if __name__ == "__main__":
    main()
