"""Mutation testing of the exercise checks: every mutant of every reference solution that computes
something else is caught by its check; the ones that compute the same are listed with the reason.

The catalogue (per exercise: mutants made, equivalent, caught) is docs/checks.md's table, written by
``python tools/guide_hints.py``; a test keeps the two equal.
"""

from __future__ import annotations

import functools
import re
from pathlib import Path

import pytest
from mutants import Mutant, mutants, verdict
from solutions import solutions

DOC = Path(__file__).resolve().parents[1] / "docs" / "checks.md"
_BLOCK = re.compile(r"<!-- mutants -->\n(.*?)<!-- /mutants -->", re.S)

_BROADCAST = "broadcasting adds the leading axis of length 1 by itself: the difference is the same"
_GUARD = (
    "the maximum only keeps the division away from 0 / 0 in the branch np.where throws away where the "
    "count is 0: it changes no value that is kept"
)
_EMPTY = "where the count is 0 the other branch gives 1 - 0 / 1 = 1 too"

# exercise -> {mutant's key: why it computes the same as the solution on the exercise's domain}
EQUIVALENT: dict[str, dict[str, str]] = {
    "1.1": {"motor[None, :, :] -> motor": _BROADCAST},
    "4.1": {
        "abs(a) < 1e-12 * abs(b) -> abs(a) <= 1e-12 * abs(b)": (
            "a = s2^2 - s1^2 is 0 exactly for equal stds and far above the bound otherwise; equality with "
            "a nonzero a is a measure-zero set, where both branches give the same T"
        ),
        "1e-12 * abs(b) -> 1e-12 / abs(b)": (
            "the bound tells equal stds (a = 0 exactly) from different ones; the two bounds disagree only "
            "for stds equal to 1e-12 to 1e-10 relative, where the solution's quadratic branch loses digits "
            "and the linear one does not: the two T differ by under 1e-4 of the distance between the means "
            "(3000 random pairs), inside the check's tolerance of 1/500 (a grid search's)"
        ),
        "1e-12 * abs(b) -> 1e-12": "as 1e-12 / abs(b): only stds equal to 1e-12 relative, T within 1e-4",
        "abs(b) -> b": (
            "the linear branch matters only where a = 0, i.e. equal stds s, and then b = 2 s^2 (m2 - m1) > 0 "
            "with the means sorted: abs(b) = b"
        ),
        "-b - root -> -b + root": (
            "the root between the means is always (-b + root) / (2a): the parabola's vertex -b / (2a) lies "
            "below m1 when a > 0 and above m2 when a < 0, so the other root is outside; both roots "
            "made the same, the choice still finds it"
        ),
        "-b - root -> -b": (
            "the first root becomes the vertex -b / (2a), which always lies outside the means (see the "
            "mutant above), so it is never chosen"
        ),
        "roots >= m1 -> roots > m1": (
            "differs only where the crossing is exactly at a mean, a measure-zero set of parameters "
            "(where rounding decides for the solution too)"
        ),
        "roots <= m2 -> roots < m2": "as roots > m1: only a crossing exactly at a mean",
        "0 -> -1": (
            "at most one root lies between the means (between them one log-density falls and the other "
            "rises, so their difference is monotone): the first and the last of them are the same"
        ),
    },
    "4.2": {
        "5 -> 6": (
            "EM from 6 starts ends at the same best fit as from 5 on two well-separated components: "
            "T is the same to the last digit on the check's errors (a single start is off by 6e-5)"
        ),
        "5 -> 4": "as n_init=6: the same optimum from 4 starts",
        "0 -> 1": "another seed for the starts: the same optimum, as n_init=6",
        "1 -> 2": "np.reshape takes any negative size as 'the rest': (-2, 1) is (-1, 1)",
    },
    "5.1": {
        "1 -> 2 #3": (
            "a union of 1 or 2 components has no true pixel (one holds 3 components), so its intersection "
            "is 0 and 0 / 1 = 0 / 2"
        ),
        "1 -> 0 #3": _GUARD,
    },
    "5.2": {
        "n > 0 -> n >= 0": _EMPTY,
        "0 -> -1": "n > -1 is always true; " + _EMPTY,
        "1 -> 0 #3": _GUARD,
    },
    "7.2": {"1 -> 0": "scipy's generate_binary_structure takes connectivity 0 as 1, the same cross"},
    "8.1": {"train[None, :, :] -> train": _BROADCAST},
    "8.2": {
        "float -> int": "numbers of samples are whole numbers: as ints they are the same",
        "float -> int #3": "n[0] is a whole number of samples: int or float, the same number",
    },
}


@functools.cache
def verdicts(number: str) -> tuple[tuple[Mutant, str], ...]:
    """Each mutant of the exercise's solution with what its check made of it."""
    return tuple((m, verdict(m)) for m in mutants(number))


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


def catalogue() -> str:
    """docs/checks.md's table: per exercise, mutants made, equivalent and caught; then the equivalent
    ones with their reasons."""
    rows = ["| exercise | check | mutants | equivalent | caught |", "|---|---|---:|---:|---:|"]
    totals = [0, 0, 0]
    for number, solution in solutions().items():
        found = verdicts(number)
        counts = (
            len(found),
            len(EQUIVALENT.get(number, {})),
            sum(v == "caught" for _, v in found),
        )
        totals = [t + c for t, c in zip(totals, counts, strict=True)]
        rows.append(f"| {number} | {solution.check} | {counts[0]} | {counts[1]} | {counts[2]} |")
    rows.append(f"| all | | {totals[0]} | {totals[1]} | {totals[2]} |")
    lines = ["", "The equivalent mutants and why they compute the same:", ""]
    for number, reasons in EQUIVALENT.items():
        for key, reason in reasons.items():
            lines.append(f"- {number}, `{key}`: {reason}.")
    return "\n".join(rows + lines) + "\n"


def doc_with_catalogue(text: str) -> str:
    """``text`` (docs/checks.md) with its catalogue block replaced by :func:`catalogue`'s."""
    return _BLOCK.sub(lambda m: f"<!-- mutants -->\n{catalogue()}<!-- /mutants -->", text)


def test_the_catalogue_in_the_docs_is_the_tests():
    """docs/checks.md's table is what these tests find: run `python tools/guide_hints.py`."""
    found = _BLOCK.findall(DOC.read_text(encoding="utf-8"))
    assert found == [catalogue()], (
        "docs/checks.md's mutation catalogue is stale: run `python tools/guide_hints.py`"
    )
