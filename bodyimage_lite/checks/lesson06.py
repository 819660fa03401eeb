"""The checks of lesson 06: sweeping a joint."""

from __future__ import annotations

import numpy as np

from bodyimage_lite.checks.feedback import (
    Hint,
    _correct,
    _Exercise,
    _fmt,
    _kind,
)
from bodyimage_lite.config import ARM


def sweep_postures(student) -> None:
    """Check exercise 6.1: ``sweep_postures(base, joint, n_steps)``.

    base (4,) radians, joint 0-3 -> (n_steps, 4): the base posture with that joint swept linearly over its
    whole range in ``config.ARM.joint_ranges`` (both ends included), the other joints held.
    """
    ex = _Exercise("6.1")
    rng = np.random.default_rng(61)
    base = np.array([0.1, -0.5, 0.5, 0.2])
    cases = [(base, 0, 3), (base, 2, 5), (rng.uniform(*np.transpose(ARM.joint_ranges)), 1, 7)]
    for b, joint, n in cases:
        lo, hi = ARM.joint_ranges[joint]
        case = (
            f"base [{', '.join(_fmt(v) for v in b)}], joint={joint} ({ARM.joint_names[joint]}, range "
            f"[{_fmt(lo)}, {_fmt(hi)}]), n_steps={n}"
        )
        got = ex.call(student, (b, joint, n), case)
        sweep = np.linspace(lo, hi, n)

        def posture(values, held=b, column=joint):
            out = np.tile(held, (len(values), 1))
            out[:, column] = values
            return out

        def wrong_column(arr, sweep=sweep, joint=joint):
            cols = [j for j in range(4) if j != joint and np.allclose(arr[:, j], sweep)]
            return f"you swept column {cols[0]}; the joint to sweep is column {joint}." if cols else None

        ends = Hint(
            "the sweep includes both ends of the joint's range, in n_steps evenly spaced values.",
            "numpy's evenly spaced values with both ends included come from linspace, not arange.",
        )
        mistakes = [
            (posture(sweep, held=np.zeros(4)), "the other joints must keep the base posture's angles."),
            (
                posture(np.linspace(-1, 1, n)) if (lo, hi) != (-1, 1) else None,
                f"sweep over this joint's own range, ARM.joint_ranges[{joint}] = ({_fmt(lo)}, {_fmt(hi)}).",
            ),
            (posture(lo + (hi - lo) * np.arange(n) / n), ends),
        ]
        shape_hints = {(n - 1, 4): ends, (4, n): "one posture per row: the result is (n_steps, 4)."}
        ex.compare(
            got,
            posture(sweep),
            case,
            "the postures",
            mistakes=mistakes,
            dtype="float",
            shape_hints=shape_hints,
            diagnose=wrong_column,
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
        ("3 postures with IoUs (0.9, 0.2, 0.7)", hand, np.array([0.9, 0.2, 0.7])),
        (
            "20 random postures and IoUs",
            rng.uniform(*np.transpose(ARM.joint_ranges), (20, 4)),
            rng.uniform(0.3, 1.0, 20),
        ),
    ]
    for case, motors, ious in cases:
        got = ex.call(student, (motors, ious), case)
        if not isinstance(got, (tuple, list)) or len(got) != 2:
            ex.fail(f"on {case} it returned {_kind(got)}; return the pair (index, motor row).")
        worst = int(np.argmin(ious))
        ex.compare(
            got[0],
            worst,
            case,
            "the index",
            mistakes=[
                (
                    int(np.argmax(ious)),
                    Hint(
                        "that is the best posture: the worst one has the lowest IoU.",
                        "take the index of the smallest IoU, not of the largest.",
                    ),
                )
            ],
        )
        ex.compare(
            got[1],
            motors[worst],
            case,
            "the motor row",
            shape_hints={motors.shape: "return only the worst posture's row, motors[index]."},
        )
    _correct("worst_posture finds the posture with the lowest IoU.")
