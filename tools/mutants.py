"""A small AST mutator: mechanical mutants of each exercise's reference solution, their verdicts, and
docs/checks.md's catalogue of them (the equivalent ones with the reason; tests/test_check_mutants.py).

A mutant changes one place of a solution's function bodies (docstrings aside):

- arithmetic: + and - swapped, * and / swapped, / for //, ** for *, & and | swapped;
- a dropped term: ``a + b`` -> ``a`` or ``b`` (likewise -, *, /, &, |), ``-x`` and ``~x`` -> ``x``;
- comparisons: < <= > >= == != each to its strict or non-strict twin and to its reverse;
- numbers: each integer and float constant +1 and -1 (off-by-one in ranges, divisors, axes, ddof);
- slices: a missing start -> 1, a stop -> stop + 1 and stop - 1;
- a dropped new axis: ``x[..., None]`` -> ``x``; an index off by one: ``x[i]`` -> ``x[i + 1]``, ``x[i - 1]``;
- two arguments of a call in the other order (but of min, max, minimum, maximum); a returned pair in the other order;
- calls: argmin/argmax, min/max, minimum/maximum, any/all, mean/sum, var/std, log2/log10, abs dropped;
- a dtype change: float -> int (the name, float64, float32);
- a reversed sort: ``argsort(x)`` -> ``argsort(-x)``.

:func:`mutants` makes them for one exercise; :func:`verdict` runs the exercise's check on one:
"caught" (the check fails it), "passed" (the check accepts it) or "broken" (it does not even compile).
"""

from __future__ import annotations

import ast
import contextlib
import copy
import functools
import io
import re
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from solutions import FUNCTIONS, run_check, solutions

from bodyimage_lite.checks import ExerciseFailed

_SWAP_OPS = {
    ast.Add: [ast.Sub],
    ast.Sub: [ast.Add],
    ast.Mult: [ast.Div],
    ast.Div: [ast.Mult, ast.FloorDiv],
    ast.FloorDiv: [ast.Div],
    ast.Pow: [ast.Mult],
    ast.BitAnd: [ast.BitOr],
    ast.BitOr: [ast.BitAnd],
}
_SWAP_CMP = {
    ast.Lt: [ast.LtE, ast.Gt],
    ast.LtE: [ast.Lt, ast.GtE],
    ast.Gt: [ast.GtE, ast.Lt],
    ast.GtE: [ast.Gt, ast.LtE],
    ast.Eq: [ast.NotEq],
    ast.NotEq: [ast.Eq],
}
_SWAP_CALLS = {
    "argmin": "argmax",
    "argmax": "argmin",
    "min": "max",
    "max": "min",
    "minimum": "maximum",
    "maximum": "minimum",
    "any": "all",
    "all": "any",
    "mean": "sum",
    "sum": "mean",
    "var": "std",
    "std": "var",
    "log2": "log10",
}
_COMMUTATIVE = {"min", "max", "minimum", "maximum"}  # swapping their arguments changes nothing
_DTYPES = {"float": "int", "float64": "int64", "float32": "int32"}


@dataclass(frozen=True)
class Mutant:
    """One mutant of an exercise's solution: ``key`` names the change ("old -> new", with "#2" for a
    second place with the same text), ``source`` is the mutated solution cell."""

    number: str
    key: str
    line: int
    source: str


def _binop(node: ast.BinOp) -> Iterator[ast.AST]:
    for op in _SWAP_OPS.get(type(node.op), []):
        yield ast.BinOp(node.left, op(), node.right)
    if type(node.op) in _SWAP_OPS:  # a dropped term
        yield node.left
        yield node.right


def _unary(node: ast.UnaryOp) -> Iterator[ast.AST]:
    if isinstance(node.op, (ast.USub, ast.Invert, ast.Not)):
        yield node.operand


def _compare(node: ast.Compare) -> Iterator[ast.AST]:
    if len(node.ops) == 1:
        for op in _SWAP_CMP.get(type(node.ops[0]), []):
            yield ast.Compare(node.left, [op()], node.comparators)


def _constant(node: ast.Constant) -> Iterator[ast.AST]:
    if type(node.value) in (int, float):
        yield ast.Constant(node.value + 1)
        yield ast.Constant(node.value - 1)


def _slice(node: ast.Slice) -> Iterator[ast.AST]:
    if node.lower is None and node.upper is not None:
        yield ast.Slice(ast.Constant(1), node.upper, node.step)
    if node.upper is not None and not isinstance(node.upper, ast.Constant):
        yield ast.Slice(node.lower, ast.BinOp(node.upper, ast.Add(), ast.Constant(1)), node.step)
        yield ast.Slice(node.lower, ast.BinOp(node.upper, ast.Sub(), ast.Constant(1)), node.step)


def _subscript(node: ast.Subscript) -> Iterator[ast.AST]:
    elts = node.slice.elts if isinstance(node.slice, ast.Tuple) else [node.slice]
    if any(isinstance(e, ast.Constant) and e.value is None for e in elts):
        yield node.value  # the new axis dropped
    for i, e in enumerate(elts):  # an index off by one
        if isinstance(e, ast.Name):
            for op in (ast.Add(), ast.Sub()):
                new = [*elts[:i], ast.BinOp(e, op, ast.Constant(1)), *elts[i + 1 :]]
                index = ast.Tuple(new, ast.Load()) if isinstance(node.slice, ast.Tuple) else new[0]
                yield ast.Subscript(node.value, index, node.ctx)


def _return(node: ast.Return) -> Iterator[ast.AST]:
    if isinstance(node.value, ast.Tuple) and len(node.value.elts) == 2:
        yield ast.Return(ast.Tuple(node.value.elts[::-1], ast.Load()))


def _call(node: ast.Call) -> Iterator[ast.AST]:
    func = node.func
    name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", None)
    if name in _SWAP_CALLS:
        other = _SWAP_CALLS[name]
        new = ast.Attribute(func.value, other) if isinstance(func, ast.Attribute) else ast.Name(other)
        yield ast.Call(new, node.args, node.keywords)
    if name == "abs" and len(node.args) == 1:
        yield node.args[0]
    if isinstance(func, ast.Attribute) and name == "abs" and not node.args:
        yield func.value
    for i in range(len(node.args) - 1 if name not in _COMMUTATIVE else 0):  # two arguments swapped
        args = [*node.args[:i], node.args[i + 1], node.args[i], *node.args[i + 2 :]]
        if ast.unparse(args[i]) != ast.unparse(args[i + 1]):
            yield ast.Call(func, args, node.keywords)
    if name == "argsort" and node.args:  # a reversed sort
        yield ast.Call(func, [ast.UnaryOp(ast.USub(), node.args[0]), *node.args[1:]], node.keywords)


def _dtype(node: ast.Name | ast.Attribute) -> Iterator[ast.AST]:
    if isinstance(node, ast.Name) and node.id in _DTYPES:
        yield ast.Name(_DTYPES[node.id])
    elif isinstance(node, ast.Attribute) and node.attr in _DTYPES:
        yield ast.Attribute(node.value, _DTYPES[node.attr])


_MUTATORS = {
    ast.BinOp: _binop,
    ast.UnaryOp: _unary,
    ast.Compare: _compare,
    ast.Constant: _constant,
    ast.Slice: _slice,
    ast.Subscript: _subscript,
    ast.Return: _return,
    ast.Call: _call,
    ast.Name: _dtype,
    ast.Attribute: _dtype,
}


def _replacements(node: ast.AST) -> Iterator[ast.AST]:
    """Every one-step mutation of ``node`` itself (its children are mutated in their own turn)."""
    mutate = _MUTATORS.get(type(node))
    return mutate(node) if mutate else iter(())


def _sites(tree: ast.Module) -> Iterator[tuple[list, ast.AST]]:
    """(path from the root, node) of every node in the bodies of the cell's functions, docstrings aside."""

    def walk(node, path):
        yield path, node
        for field, value in ast.iter_fields(node):
            if isinstance(value, list):
                for i, child in enumerate(value):
                    if isinstance(child, ast.AST):
                        yield from walk(child, [*path, (field, i)])
            elif isinstance(value, ast.AST):
                yield from walk(value, [*path, (field, None)])

    for i, top in enumerate(tree.body):
        if not isinstance(top, ast.FunctionDef):
            continue
        for j, stmt in enumerate(top.body):
            if j == 0 and isinstance(stmt, ast.Expr) and isinstance(stmt.value, ast.Constant):
                continue  # the docstring
            yield from walk(stmt, [("body", i), ("body", j)])


def _replace(tree: ast.Module, path: list, new: ast.AST) -> ast.Module:
    """A copy of ``tree`` with the node at ``path`` replaced by ``new``."""
    tree = copy.deepcopy(tree)
    parent = tree
    for field, index in path[:-1]:
        parent = getattr(parent, field)[index] if index is not None else getattr(parent, field)
    field, index = path[-1]
    if index is None:
        setattr(parent, field, new)
    else:
        getattr(parent, field)[index] = new
    return ast.fix_missing_locations(tree)


def mutants(number: str) -> list[Mutant]:
    """Every mutant of exercise ``number``'s solution, in the order of the source."""
    tree = ast.parse(solutions()[number].source)
    out, seen = [], {}
    for path, node in _sites(tree):
        for new in _replacements(node):
            old_text, new_text = ast.unparse(node), ast.unparse(new)
            if old_text == new_text:
                continue
            key = f"{old_text} -> {new_text}"
            seen[key] = seen.get(key, 0) + 1
            key = key if seen[key] == 1 else f"{key} #{seen[key]}"
            source = ast.unparse(_replace(tree, path, copy.deepcopy(new)))
            out.append(Mutant(number, key, getattr(node, "lineno", 0), source))
    return out


def _prelude(number: str) -> dict:
    """The namespace a mutant's cell runs in: the lesson's earlier solution cells (4.2 calls 4.1's)."""
    space: dict = {}
    for other, solution in solutions().items():
        if other[0] == number[0] and other < number:
            exec(solution.source, space)  # the lesson's own code
    return space


def verdict(mutant: Mutant) -> str:
    """ "caught", "passed" or "broken": what the exercise's check makes of the mutant."""
    space = _prelude(mutant.number)
    try:
        exec(compile(mutant.source, f"mutant {mutant.number}", "exec"), space)
    except Exception:
        return "broken"
    names = FUNCTIONS.get(mutant.number, (solutions()[mutant.number].check,))
    with warnings.catch_warnings(), np.errstate(all="ignore"), contextlib.redirect_stdout(io.StringIO()):
        warnings.simplefilter("ignore")
        try:
            run_check(mutant.number, tuple(space[n] for n in names))
        except ExerciseFailed:
            return "caught"
    return "passed"


# --- the catalogue of docs/checks.md: the equivalent mutants and why, the table -----------------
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
