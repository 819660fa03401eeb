"""Mutation testing of the exercise checks: every mutant of every reference solution that computes
something else is caught by its check; the ones that compute the same are listed with the reason.

The catalogue (per exercise: mutants made, equivalent, caught) is docs/checks.md's table, written by
``python tools/guide_hints.py``; a test keeps the two equal.
"""

from __future__ import annotations

import pytest
from mutants import _BLOCK, DOC, EQUIVALENT, catalogue, verdicts
from solutions import solutions


@pytest.mark.parametrize("number", list(solutions()))
def test_every_mutant_that_computes_something_else_is_caught(number):
    found = verdicts(number)
    assert len(found) >= 3, f"{number}: only {len(found)} mutants"
    missed = [m.key for m, v in found if v != "caught" and m.key not in EQUIVALENT.get(number, {})]
    assert not missed, f"exercise {number}: the check accepts mutants {missed}"


@pytest.mark.parametrize("number", list(EQUIVALENT))
def test_the_equivalent_mutants_exist_and_pass(number):
    """An equivalent mutant that the check catches is not equivalent; one no longer made is stale."""
    made = {m.key: v for m, v in verdicts(number)}
    for key in EQUIVALENT[number]:
        assert key in made, f"{number}: no mutant {key!r} any more"
        assert made[key] == "passed", f"{number}: {key!r} is {made[key]}, not equivalent"


def test_the_catalogue_in_the_docs_is_the_tests():
    """docs/checks.md's table is what these tests find: run `python tools/guide_hints.py`."""
    found = _BLOCK.findall(DOC.read_text(encoding="utf-8"))
    assert found == [catalogue()], (
        "docs/checks.md's mutation catalogue is stale: run `python tools/guide_hints.py`"
    )
