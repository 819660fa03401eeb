"""The exercise checks: right answers pass, typical mistakes get their hint, stubs and crashes one line."""

from __future__ import annotations

import numpy as np
import pytest
from mistakes import (
    _BLOCK,
    GUIDE,
    NUMBER,
    RIGHT,
    VARIANTS,
    WRONG,
    _grid_crossing,
    _message,
    _neighbours,
    _sweep_arange,
    alpha_schedule,
    composite,
    guide_tables,
    run,
)

from bodyimage_lite import checks
from bodyimage_lite.checks import ExerciseFailed


@pytest.mark.parametrize("name", list(RIGHT))
def test_a_right_answer_passes(name, capsys):
    assert run(name, RIGHT[name]) is None
    out = capsys.readouterr().out
    assert out.startswith("Correct: ") and out.count("\n") == 1


@pytest.mark.parametrize(
    ("name", "wrong", "hint", "mistake"), WRONG, ids=[f"{n}-{i}" for i, (n, *_) in enumerate(WRONG)]
)
def test_a_typical_mistake_gets_its_hint(name, wrong, hint, mistake):
    with pytest.raises(ExerciseFailed) as info:
        run(name, wrong)
    message = info.value.message
    assert message.startswith(f"Exercise {NUMBER[name]} (")
    assert hint in message
    assert "\n" not in message and "Traceback" not in message


def test_the_same_mistake_again_gets_a_closer_hint():
    checks.reset_hints()
    wrong = lambda r, m, b: np.where(m, r, b)  # noqa: E731 (the missing colour axis)
    first, second = _message("composite", wrong), _message("composite", wrong)
    assert "no colour axis" in first and "Closer" not in first
    assert second.startswith(first) and "Closer: the mask's shape: give it a last axis of length 1" in second
    # another exercise's first mistake still gets its first hint alone; reset_hints starts again
    assert "Closer" not in _message("sweep_postures", _sweep_arange)
    checks.reset_hints()
    assert _message("composite", wrong) == first


def test_the_guide_lists_every_tested_mistake_and_what_the_check_says():
    """The teacher's guide's tables are the checks' own answers: run `python tools/guide_hints.py`."""
    text = GUIDE.read_text(encoding="utf-8")
    assert sorted(_BLOCK.findall(text)) == sorted((n, t) for n, t in guide_tables().items()), (
        "docs/teaching.md's tables of mistakes differ from the checks': run `python tools/guide_hints.py`"
    )
    assert {n for n, _ in _BLOCK.findall(text)} == set(checks.EXERCISES)


def test_every_check_has_two_mistakes():
    counts = {name: sum(n == name for n, _, _, _ in WRONG) for name in RIGHT}
    assert min(counts.values()) >= 2, counts


def _stubs(number):
    """The functions of SIGNATURES[number], defined as a notebook would (they raise NotImplementedError)."""
    space: dict = {}
    exec(checks.SIGNATURES[number], space)  # the kit's own stub code
    return tuple(v for k, v in space.items() if callable(v) and not k.startswith("__"))


@pytest.mark.parametrize("number", list(checks.EXERCISES))
def test_a_stub_is_not_done_yet(number):
    name, _ = checks.EXERCISES[number]
    stubs = _stubs(number)
    with pytest.raises(ExerciseFailed) as info:
        run(name, stubs if len(stubs) > 1 else stubs[0])
    first = "lr_schedule" if name == "schedules" else name
    assert info.value.message == (
        f"Exercise {number} ({first}) is not done yet: write its body in the cell "
        "above, then run this cell again."
    )
    assert info.value.__suppress_context__


@pytest.mark.parametrize("name", list(RIGHT))
def test_a_crash_is_one_line(name):
    def crash(*args):
        raise ValueError("something broke.\nsecond line of the error")

    with pytest.raises(ExerciseFailed) as info:
        run(name, (crash, alpha_schedule) if name == "schedules" else crash)
    message = info.value.message
    assert message.startswith(f"Exercise {NUMBER[name]} (") and " on " in message
    assert "it raised ValueError: something broke." in message
    assert "\n" not in message and "second line" not in message and "Traceback" not in message
    assert info.value.__suppress_context__


def test_plain_messages_for_none_shape_and_dtype():
    with pytest.raises(
        ExerciseFailed, match=r"it returned None, but the image should be a uint8 array of shape"
    ):
        checks.composite(lambda r, m, b: None)
    with pytest.raises(ExerciseFailed, match=r"should have shape \(1, 2, 1\), but it has shape \(2, 4, 1\)"):
        checks.area_downsample(lambda im, f: im * 1.0)
    with pytest.raises(ExerciseFailed, match="should be a uint8 array, but it has dtype float64"):
        checks.composite(lambda r, m, b: composite(r, m, b).astype(float))
    with pytest.raises(ExerciseFailed, match=r"at index \(0, 0\) should be 2, got 1\. Hint"):
        checks.knn_variance(lambda m, s, k: s[_neighbours(m, k)].var(axis=1))
    with pytest.raises(ExerciseFailed, match="pass the function itself"):
        checks.composite(
            composite(np.zeros((1, 1, 3), np.uint8), np.ones((1, 1), bool), np.zeros((1, 1, 3), np.uint8))
        )


def test_the_first_mask_match_case_is_six_sevenths():
    with pytest.raises(ExerciseFailed, match=r"should be 0\.8571, got 0\.5"):
        checks.mask_match(lambda p, t: np.full(len(p), 0.5))


def test_render_traceback_shows_only_the_message():
    err = ExerciseFailed("Exercise 2.1 (composite): on a case, the image is wrong.\nSecond line.")
    assert err._render_traceback_() == [
        "Exercise 2.1 (composite): on a case, the image is wrong.",
        "Second line.",
    ]
    assert str(err) == err.message


def test_exercises_signatures_and_checks_agree():
    assert set(checks.SIGNATURES) == set(checks.EXERCISES)
    for number, (name, description) in checks.EXERCISES.items():
        assert callable(getattr(checks, name)) and description
        assert f"exercise {number}" in getattr(checks, name).__doc__.lower()
        assert "raise NotImplementedError" in checks.SIGNATURES[number]


def test_a_grid_search_is_right_but_imprecise_and_told_so(capsys):
    """The authors' 1000-point grid passes, with a note that the closed form is exact; 50 points fail."""
    checks.equal_posterior_threshold(_grid_crossing(1000))
    said = capsys.readouterr().out
    assert said.startswith("Correct:") and "precision of a grid search" in said and "closed form" in said
    with pytest.raises(ExerciseFailed, match="should be"):
        checks.equal_posterior_threshold(_grid_crossing(50))


@pytest.mark.parametrize(("name", "variant"), VARIANTS, ids=[n for n, _ in VARIANTS])
def test_a_correct_variant_passes(name, variant, capsys):
    """sklearn's neighbours, scipy's brentq, skimage's block_reduce, F.l1_loss, loops, lists, float32:
    whatever is right passes."""
    assert run(name, variant) is None
    assert capsys.readouterr().out.startswith("Correct: ")


def test_every_exercise_has_a_correct_variant():
    assert {n for n, _ in VARIANTS} == set(RIGHT)
