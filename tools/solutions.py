"""The lessons' reference solutions, read from their jupytext sources (the cells tagged ``solution``).

Each lesson's solution cells are run in order in one namespace, as the notebook runs them (4.2 uses
4.1's function). :func:`solutions` gives, per exercise number, the cell's source and the functions
the exercise's check takes; :func:`run_check` hands functions to the check of an exercise.
"""

from __future__ import annotations

import ast
import functools
import re
from dataclasses import dataclass
from pathlib import Path

from bodyimage_lite import checks

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"
_CELL = re.compile(r"^# %%(?P<head>.*)$", re.M)
_EXERCISE = re.compile(r"^#\s*Exercise\s+(\d+\.\d+)\s*:", re.M)
# the functions each check takes, in order: the check's name unless it takes two
FUNCTIONS = {"3.2": ("lr_schedule", "alpha_schedule")}


@dataclass(frozen=True)
class Solution:
    """One exercise's reference solution: its number, check, cell source and the functions."""

    number: str
    check: str
    source: str
    functions: tuple


def _solution_cells(path: Path) -> list[tuple[str, str]]:
    """(exercise number, source) of each cell tagged ``solution`` in a percent-format source."""
    text = path.read_text(encoding="utf-8")
    marks = list(_CELL.finditer(text))
    cells = []
    for mark, after in zip(marks, [*marks[1:], None], strict=True):
        if '"solution"' not in mark["head"]:
            continue
        body = text[mark.end() : after.start() if after else len(text)].strip("\n") + "\n"
        cells.append((_EXERCISE.search(body)[1], body))
    return cells


@functools.lru_cache(maxsize=1)
def solutions() -> dict[str, Solution]:
    """Every exercise's solution, by number, run from the lesson sources."""
    out = {}
    for path in sorted(NOTEBOOKS.glob("[0-9][0-9]_*.py")):
        space: dict = {}
        for number, source in _solution_cells(path):
            exec(compile(source, f"{path.name}:{number}", "exec"), space)  # the lesson's own code
            check = checks.EXERCISES[number][0]
            names = FUNCTIONS.get(number, (check,))
            out[number] = Solution(number, check, source, tuple(space[n] for n in names))
    return out


def defined_names(source: str) -> set[str]:
    """The identifiers a solution's code uses: variables, arguments, attributes, keywords, functions."""
    names = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Name):
            names.add(node.id)
        elif isinstance(node, ast.Attribute):
            names.add(node.attr)
        elif (isinstance(node, ast.keyword) and node.arg) or isinstance(node, ast.arg):
            names.add(node.arg)
        elif isinstance(node, (ast.FunctionDef, ast.alias)):
            names.add(getattr(node, "name", None) or "")
    return names - {""}


def run_check(number: str, functions: tuple) -> None:
    """Hand ``functions`` (one, or the two of 3.2) to the check of exercise ``number``."""
    getattr(checks, checks.EXERCISES[number][0])(*functions)
