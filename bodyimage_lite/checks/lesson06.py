"""The checks of lesson 06: sweeping a joint."""

from __future__ import annotations

import numpy as np

from bodyimage_lite.checks.feedback import Case, Hint, Pair, Result, _correct, _Exercise, _fmt
from bodyimage_lite.config import ARM


def _posture(base, joint: int, values, column: int | None = None) -> np.ndarray:
    """(len(values), 4): ``base`` in every row, ``values`` in column ``column`` (the joint's by default)."""
    out = np.tile(np.asarray(base, np.float64), (len(values), 1))
    out[:, joint if column is None else column] = values
    return out


def _sweep(joint: int, n: int) -> np.ndarray:
    return np.linspace(*ARM.joint_ranges[joint], n)


_ENDS = Hint(
    "the sweep includes both ends of the joint's range, in as many evenly spaced values as there are steps.",
    "the spacing of the values: the last one must land on the range's upper end, so there is one step "
    "fewer than values.",
)
_COLUMN = Hint(
    "the sweep goes in the column of the joint you were given, counted from 0; the other columns hold "
    "the base posture.",
    "the column you assign the sweep to.",
)


def sweep_postures(student) -> None:
    """Check exercise 6.1: ``sweep_postures(base, joint, n_steps)``.

    base (4,) radians, joint 0-3 -> (n_steps, 4): the base posture with that joint swept linearly over its
    whole range in ``config.ARM.joint_ranges`` (both ends included), the other joints held.
    """
    ex = _Exercise("6.1")
    rng = np.random.default_rng(61)
    base = np.array([0.1, -0.5, 0.5, 0.2])
    cases = []
    for b, joint, n in [
        (base, 0, 3),
        (base, 2, 5),
        (rng.uniform(*np.transpose(ARM.joint_ranges)), 1, 7),
        (rng.uniform(*np.transpose(ARM.joint_ranges)), 3, 4),
    ]:
        lo, hi = ARM.joint_ranges[joint]
        text = (
            f"base [{', '.join(_fmt(v) for v in b)}], joint={joint} ({ARM.joint_names[joint]}, range "
            f"[{_fmt(lo)}, {_fmt(hi)}]), n_steps={n}"
        )
        cases.append(Case(text, (b, joint, n)))

    def arange(b, j, n):
        lo, hi = ARM.joint_ranges[j]
        return lo + (hi - lo) * np.arange(n) / n

    mistakes = [
        (
            lambda b, j, n: _posture(np.zeros(4), j, _sweep(j, n)),
            Hint(
                "the other joints must keep the base posture's angles.",
                "the rows you start from: copies of the base posture, not zeros.",
            ),
        ),
        (
            lambda b, j, n: _posture(b, j, np.linspace(-1, 1, n)),
            Hint(
                "sweep over this joint's own range, from the arm's joint ranges, not from minus one to one.",
                "the two ends of the sweep: the joint's entry in the arm's joint ranges.",
            ),
        ),
        (lambda b, j, n: _posture(b, j, arange(b, j, n)), _ENDS),
        (lambda b, j, n: _posture(b, j, arange(b, j, n))[: n - 1], _ENDS),
        # (linspace without its end point gives the same values as the arange: one hint fits both)
        (lambda b, j, n: _posture(b, j, _sweep(j, n), column=(j + 1) % 4), _COLUMN),
        (lambda b, j, n: _posture(b, j, _sweep(j, n), column=(j - 1) % 4), _COLUMN),
        (
            lambda b, j, n: _posture(b, j, _sweep(j, n)).T,
            Hint(
                "one posture per row: the result has a row of 4 angles for each step.",
                "the order of the axes.",
            ),
        ),
    ]
    ex.check(
        student,
        cases,
        lambda b, j, n: _posture(b, j, _sweep(j, n)),
        Result("the postures", "float", rtol=1e-9, atol=1e-12, cond=30),
        mistakes,
    )
    _correct(
        "sweep_postures sweeps one joint over its whole range, both ends included, and holds the others."
    )


def worst_posture(student) -> None:
    """Check exercise 6.2: ``worst_posture(motors, ious)`` -> (index, motor row) of the lowest IoU."""
    ex = _Exercise("6.2")
    rng = np.random.default_rng(62)
    hand = np.array([[0.0, -0.5, 0.5, 0.0], [0.5, -0.2, 0.9, -0.5], [-0.5, -0.8, 0.1, 0.5]])
    cases = [
        Case("3 postures with IoUs (0.9, 0.2, 0.7)", (hand, np.array([0.9, 0.2, 0.7]))),
        Case(
            "20 random postures and IoUs",
            (rng.uniform(*np.transpose(ARM.joint_ranges), (20, 4)), rng.uniform(0.3, 1.0, 20)),
        ),
        Case(
            "4 random postures with IoUs (0.6, 0.8, 0.5, 0.9)",
            (rng.uniform(*np.transpose(ARM.joint_ranges), (4, 4)), np.array([0.6, 0.8, 0.5, 0.9])),
        ),
    ]
    pair = Hint(
        "return the pair of the index and the motor row, in that order.",
        "the return statement: two values.",
    )
    mistakes = [
        (
            lambda m, i: (int(np.argmax(i)), m[int(np.argmax(i))]),
            Hint(
                "that is the best posture: the worst one has the lowest IoU.",
                "the index you take: of the smallest IoU, not of the largest.",
            ),
        ),
        (lambda m, i: int(np.argmin(i)), pair),
        (lambda m, i: m[int(np.argmin(i))], pair),
        (lambda m, i: (m[int(np.argmin(i))], int(np.argmin(i))), pair),
        (
            lambda m, i: (int(np.argmin(i)), m),
            Hint(
                "return only the worst posture's row with its index, not all the postures.",
                "the second value: one row of the motors.",
            ),
        ),
    ]
    ex.check(
        student,
        cases,
        lambda m, i: (int(np.argmin(i)), m[int(np.argmin(i))]),
        Pair("(index, motor row)", Result("the index"), Result("the motor row", rtol=0.0, atol=0.0)),
        mistakes,
    )
    _correct("worst_posture finds the posture with the lowest IoU.")
