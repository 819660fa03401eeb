"""What the checks make of the values a student's function returns: a right computation in float32
or torch passes, a lower precision passes or is named, an odd value gets one line, and a hint is shown
only when it is earned and hands over no code."""

from __future__ import annotations

import ast
import inspect
import re

import numpy as np
import pytest
import torch
from solutions import defined_names, run_check, solutions

from bodyimage_lite import checks
from bodyimage_lite.checks import (
    ExerciseFailed,
    lesson01,
    lesson02,
    lesson03,
    lesson04,
    lesson05,
    lesson06,
    lesson07,
    lesson08,
)
from bodyimage_lite.checks.feedback import Hint
from bodyimage_lite.config import ARM

SOLUTIONS = solutions()
NUMBERS = list(checks.EXERCISES)
MODULES = (lesson01, lesson02, lesson03, lesson04, lesson05, lesson06, lesson07, lesson08)


def _message(number: str, functions: tuple) -> str | None:
    """The check's failure message, or None when it passes."""
    checks.reset_hints()
    try:
        run_check(number, functions)
    except ExerciseFailed as err:
        return err.message
    return None


# --- precision: float32, torch, float16 and bfloat16 variants of every reference solution --------------


def _cast(value, numpy_dtype=None, torch_dtype=None, to_torch=False):
    """``value`` with its floats in another precision (numpy arrays, numbers, tensors, in tuples and
    lists), as numpy or, with ``to_torch``, as torch tensors. Bools, integers and None stay as they are,
    except that ``to_torch`` makes arrays and numbers tensors too."""
    if isinstance(value, (tuple, list)):
        return type(value)(_cast(v, numpy_dtype, torch_dtype, to_torch) for v in value)
    if value is None or isinstance(value, str):
        return value
    if isinstance(value, torch.Tensor):
        return value.to(torch_dtype) if torch_dtype is not None and value.is_floating_point() else value
    arr = np.asarray(value)
    if arr.dtype.kind == "f" and numpy_dtype is not None:
        arr = arr.astype(numpy_dtype)
    if to_torch:
        t = torch.as_tensor(arr)
        return t.to(torch_dtype) if torch_dtype is not None and t.is_floating_point() else t
    if isinstance(value, (float, np.floating)) and numpy_dtype is not None:
        return numpy_dtype(value)
    return arr if isinstance(value, np.ndarray) else value


def _variant(fn, inputs=None, outputs=None):
    """``fn`` with its float inputs cast by ``inputs(x)`` and its result by ``outputs(x)``."""

    def variant(*args):
        args = tuple(inputs(a) for a in args) if inputs else args
        out = fn(*args)
        return outputs(out) if outputs else out

    variant.__name__ = fn.__name__
    return variant


VARIANTS = {
    # computed in float32 from float32 inputs (torch tensors in float32 already: 3.1 in float64)
    "float32": (
        lambda x: _cast(x, np.float32, torch.float64),
        lambda x: _cast(x, np.float32),
    ),
    "torch": (None, lambda x: _cast(x, to_torch=True)),
    "torch-float32": (lambda x: _cast(x, np.float32), lambda x: _cast(x, np.float32, torch.float32, True)),
    "float16": (None, lambda x: _cast(x, np.float16, torch.float16)),
    "bfloat16": (None, lambda x: _cast(x, None, torch.bfloat16, True)),
}


@pytest.mark.parametrize("variant", list(VARIANTS))
@pytest.mark.parametrize("number", NUMBERS)
def test_a_right_computation_in_another_precision_passes_or_is_named(number, variant, capsys):
    """float32 and torch results of the reference solution pass; float16 and bfloat16 pass, or the
    message names the precision ("your result is float16; ...")."""
    inputs, outputs = VARIANTS[variant]
    functions = tuple(_variant(f, inputs, outputs) for f in SOLUTIONS[number].functions)
    said = _message(number, functions)
    if variant in ("float16", "bfloat16"):
        assert said is None or f"your result is {variant}" in said, said
    else:
        assert said is None, said
        assert capsys.readouterr().out.startswith("Correct: ")


def test_float16_where_it_cannot_hold_the_answer_is_told_so():
    """8.2's n up to 16,000 in float16 (3 significant digits) is named, not just "should be 1414"."""
    fn = SOLUTIONS["8.2"].functions[0]
    said = _message("8.2", (lambda n, m, t: None if fn(n, m, t) is None else np.float16(fn(n, m, t)),))
    assert said is not None and "your result is float16; its 3 or so significant digits" in said, said
    assert "compute it in float32 or float64" in said and "\n" not in said


# --- odd return values: one line saying what came back and what was expected ------------------------


def _generator():
    yield 1.0


ODD = {
    "None": (None, "None"),
    "a string": ("done", "str ('done')"),
    "NaN": (float("nan"), "NaN"),
    "a generator": (_generator(), "generator"),
    "a torch tensor": (torch.zeros(7, 7), "shape"),
    "a tensor needing grad": (torch.zeros(5, requires_grad=True), "shape"),
    "a wrong shape": (np.zeros((7, 7, 7)), "shape"),
    "a ragged list": ([1.0, [2.0, 3.0]], "list of 2 items"),
    "a dict": ({"value": 1.0}, "dict"),
    "an object": (object(), "object"),
    "a pair of strings": (("a", "b"), ""),
    "complex numbers": (np.ones(3, complex), "complex"),
}


def _returning(number: str, value, which: int = 0) -> tuple:
    """The exercise's functions, the ``which``-th replaced by one that returns ``value``."""
    functions = list(SOLUTIONS[number].functions)
    functions[which] = lambda *args: value
    return tuple(functions)


@pytest.mark.parametrize("odd", list(ODD))
@pytest.mark.parametrize("number", NUMBERS)
def test_an_odd_return_value_gets_one_line(number, odd):
    value, shown = ODD[odd]
    for which in range(len(SOLUTIONS[number].functions)):
        said = _message(number, _returning(number, value, which))
        if number == "8.2" and value is None:
            assert said is not None and "it returned None, but the number of samples should be" in said
            continue
        assert said is not None, f"{number} accepted {odd}"
        assert said.startswith(f"Exercise {number} (") and "\n" not in said and "Traceback" not in said
        assert " should " in said or " expected" in said, said  # what was expected
        pair = number in ("3.1", "6.2") and isinstance(value, (list, tuple)) and len(value) == 2
        assert pair or shown in said, said  # what came back (a pair's parts are told apart)
        assert "the check cannot read" not in said, said


def test_a_generator_is_named_as_one():
    said = _message("1.3", (lambda n, dr, d: (x for x in [n ** (d / dr)]),))
    assert "it returned a generator" in said and "return the values instead" in said


def test_a_torch_result_needing_grad_is_read():
    """A tensor that requires grad is detached, not a crash inside the kit."""
    fn = SOLUTIONS["1.1"].functions[0]
    assert _message("1.1", (lambda m, s, k: torch.tensor(fn(m, s, k), requires_grad=True),)) is None


# --- hints are earned: one value or one word of an error text no longer brings a hint ------------------


def test_an_error_that_merely_mentions_a_word_gets_no_hint():
    """A TypeError saying "integer" is not the argsort mistake."""

    def typo(motor, sensors, k):
        raise TypeError("an integer is required")

    said = _message("1.1", (typo,))
    assert "it raised TypeError: an integer is required." in said and "Hint" not in said


def test_coincidences_earn_no_hint():
    sol = {n: s.functions[0] for n, s in SOLUTIONS.items()}
    # an overflowing uint8 composite has its mask's colour axis: no hint about it
    said = _message("2.1", (lambda r, m, b: np.where(m[..., None], r + b, b),))
    assert said is not None and "Hint" not in said, said
    # linspace without the end is not told to use linspace
    said = _message("6.1", (lambda b, j, n: _sweep_no_end(sol["6.1"], b, j, n),))
    assert "Hint: the sweep includes both ends" in said and "arange" not in said, said
    # thresholding the coverages at 0.5 in 7.2 is not "grow the arm by one pixel"
    said = _message("7.2", (lambda a, o: sol["7.2"](np.where(a >= 0.5, a, 0), np.where(o >= 0.5, o, 0)),))
    assert "grow the arm by one pixel" not in said and "any coverage counts" in said, said


def _sweep_no_end(solution, base, joint, n):
    out = solution(base, joint, n)
    lo, hi = ARM.joint_ranges[joint]
    out[:, joint] = np.linspace(lo, hi, n, endpoint=False)
    return out


def _knn_mask_skip_nearest(m, i, q, k, r, t):
    lo, hi = np.asarray(r, float).T
    d = np.linalg.norm(
        (2 * (q - lo) / (hi - lo) - 1)[:, None] - (2 * (m - lo) / (hi - lo) - 1)[None], axis=-1
    )
    idx = np.argsort(d, axis=1)[:, 1 : k + 1]
    return (i[idx] / 255).var(axis=1, ddof=1) <= t


def _knn_mask_std(m, i, q, k, r, t):
    lo, hi = np.asarray(r, float).T
    d = np.linalg.norm(
        (2 * (q - lo) / (hi - lo) - 1)[:, None] - (2 * (m - lo) / (hi - lo) - 1)[None], axis=-1
    )
    idx = np.argsort(d, axis=1)[:, :k]
    return (i[idx] / 255).std(axis=1, ddof=1) <= t


def test_the_hints_of_8_1_fit_the_mistake():
    said = _message("8.1", (_knn_mask_skip_nearest,))
    assert "use <=" not in said and "at most, not below" not in said and "is not one of the training" in said
    said = _message("8.1", (_knn_mask_std,))
    assert "255" not in said and "not on the standard deviation" in said, said


def test_a_mistake_on_one_case_only_gets_no_hint():
    """A function right on the first case and NaN-for-empty on the others is not the NaN mistake."""
    right = SOLUTIONS["5.1"].functions[0]

    def half(p, t):
        out = right(p, t)
        return out if len(p) == 1 else np.where(out == 1.0, np.nan, out) * 1.0

    said = _message("5.1", (half,))
    assert said is not None and "not NaN" in said  # this one is the NaN mistake on every case
    calls = []

    def sometimes(p, t):
        calls.append(1)
        out = right(p, t)
        return np.where(out == 1.0, np.nan, out) if len(calls) == 2 else out

    said = _message("5.1", (sometimes,))
    assert said is not None and "Hint" not in said, said  # NaN on one case, right on another: no hint


def test_the_iou_as_pixel_accuracy_gets_its_hint():
    said = _message("5.1", (lambda p, t: np.mean(p == t[..., None], axis=(1, 2, 3)),))
    assert "Hint: that is the pixel accuracy" in said, said


# --- hints hand over no code ---------------------------------------------------------------------------


def _hints() -> list[tuple[str, Hint]]:
    """Every Hint(...) written in the check modules (module, its idea and closer as literals)."""
    found = []
    for module in MODULES:
        for node in ast.walk(ast.parse(inspect.getsource(module))):
            if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "Hint":
                idea, closer = (ast.literal_eval(a) for a in node.args)
                found.append((module.__name__.rsplit(".", 1)[1], Hint(idea, closer)))
    return found


HINTS = _hints()
# names of the solutions that are also plain words of the hints' prose
ENGLISH = set(
    re.findall(
        r"\w+",
        """
    mean sum where all any axis image images mask render background threshold factor variance error
    errors weights means motors joint base blocks coverage match target query train nearest
    neighbours order root roots inter union total out float dist index motor sensors clean reached
    four obj stds n k d f s T a b c w m lo hi i it iterations fraction ious gmm ranges nan array
""",
    )
)
OPERATORS = re.compile(r"<=|>=|==|!=|\*\*|//|[+*/=<>|&~%^`]|\s-\s|[A-Za-z_]\.[A-Za-z_]|[()\[\]{}]")


def test_every_check_module_has_its_hints_found():
    assert len(HINTS) >= 60 and {m for m, _ in HINTS} == {m.__name__.rsplit(".", 1)[1] for m in MODULES}


@pytest.mark.parametrize(("module", "hint"), HINTS, ids=[f"{m}-{i}" for i, (m, _) in enumerate(HINTS)])
def test_a_first_hint_holds_no_code(module, hint):
    """No brackets, calls, operators or backticks, and no name of a solution's code."""
    assert not OPERATORS.search(hint.idea), (hint.idea, OPERATORS.search(hint.idea)[0])
    lesson = module[-1]
    names = set().union(*(defined_names(s.source) for n, s in SOLUTIONS.items() if n[0] == lesson))
    words = set(re.findall(r"[A-Za-z_][A-Za-z0-9_]*", hint.idea))
    assert not (words & names) - ENGLISH, (hint.idea, (words & names) - ENGLISH)


def _expressions(source: str) -> set[str]:
    """Every call, operation, comparison and subscript of a solution, as code without spaces."""
    kinds = (ast.Call, ast.BinOp, ast.Compare, ast.Subscript, ast.BoolOp, ast.UnaryOp)
    found = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, kinds):
            code = re.sub(r"\s", "", ast.unparse(node))
            if len(code) >= 8:
                found.add(code)
    return found


@pytest.mark.parametrize(("module", "hint"), HINTS, ids=[f"{m}-{i}" for i, (m, _) in enumerate(HINTS)])
def test_a_closer_names_the_piece_not_the_line(module, hint):
    """A closer names what to change; no expression of the solution's code is in it."""
    lesson = module[-1]
    closer = re.sub(r"\s", "", hint.closer)
    for number, solution in SOLUTIONS.items():
        if number[0] == lesson:
            leaked = [e for e in _expressions(solution.source) if e in closer]
            assert not leaked, (hint.closer, leaked)
    assert not re.search(r"\breturn\b.*\(|=\s*\S+\(", hint.closer), hint.closer
