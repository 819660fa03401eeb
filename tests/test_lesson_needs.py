"""What each lesson needs (the kit's data sets, Pepper's renderer, a shipped model), as the teacher's
guide states it, against what the lesson's cells really call; and the guide's first-course timings
against their rule."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

from bodyimage_lite import checks

ROOT = Path(__file__).resolve().parents[1]
GUIDE = ROOT / "docs" / "teaching.md"
LESSONS = sorted((ROOT / "notebooks").glob("0[1-8]_*.py"))
DATA = "bodyimage_lite.lesson_setup.lesson_data"
RENDERER = "bodyimage_lite.scene.PepperScene"
SHIPPED = "bodyimage_lite.runs.PRETRAINED"


def _module(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _aliases(tree: ast.Module) -> dict[str, str]:
    """Local name -> the kit's module or object it was imported as."""
    out = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("bodyimage_lite"):
            out.update({a.asname or a.name: f"{node.module}.{a.name}" for a in node.names})
        elif isinstance(node, ast.Import):
            out.update(
                {a.asname or a.name: a.name for a in node.names if a.name.startswith("bodyimage_lite")}
            )
    return out


def _uses(node: ast.AST, aliases: dict[str, str], module: str, local: set[str]) -> set[str]:
    """The kit's objects a piece of code refers to: ``alias.name``, imported names, the module's own."""
    out = set()
    for n in ast.walk(node):
        if isinstance(n, ast.Attribute) and isinstance(n.value, ast.Name) and n.value.id in aliases:
            out.add(f"{aliases[n.value.id]}.{n.attr}")
        elif isinstance(n, ast.Name) and n.id in aliases:
            out.add(aliases[n.id])
        elif isinstance(n, ast.Name) and n.id in local:
            out.add(f"{module}.{n.id}")
    return out


def _graph() -> dict[str, set[str]]:
    """Each top-level function, class and constant of the kit -> the kit's objects it refers to."""
    graph: dict[str, set[str]] = {}
    for path in (ROOT / "bodyimage_lite").rglob("*.py"):
        module, tree = _module(path), ast.parse(path.read_text(encoding="utf-8"))
        aliases = _aliases(tree)
        local = {n.name for n in tree.body if isinstance(n, (ast.FunctionDef, ast.ClassDef))}
        for node in tree.body:
            if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
                graph[f"{module}.{node.name}"] = _uses(node, aliases, module, local)
            elif isinstance(node, ast.Assign):
                for target in node.targets:
                    if isinstance(target, ast.Name):
                        graph[f"{module}.{target.id}"] = _uses(node, aliases, module, local)
    return graph


def _reaching(graph: dict[str, set[str]], root: str, stop: frozenset = frozenset()) -> set[str]:
    """Everything in the kit that refers to ``root``, directly or through others (not through ``stop``)."""
    marked = {root}
    grew = True
    while grew:
        grew = False
        for name, uses in graph.items():
            if name not in marked and name not in stop and uses & marked:
                marked.add(name)
                grew = True
    return marked


def derived_needs() -> dict[str, tuple[bool, bool, bool]]:
    """Lesson number -> (data sets, renders Pepper, a shipped model), from its source's calls. The data
    sets are the kit's (made once by rendering, or copied); sets of another size are always made in the
    lesson cache, by rendering."""
    graph = _graph()
    renders = _reaching(graph, RENDERER, stop=frozenset({DATA}))
    shipped = _reaching(graph, SHIPPED)
    out = {}
    for path in LESSONS:
        tree = ast.parse(path.read_text(encoding="utf-8"))
        uses = _uses(tree, _aliases(tree), "notebook", set())
        sized = any(
            isinstance(n, ast.Call)
            and getattr(n.func, "attr", None) == "lesson_data"
            and any(k.arg == "size" for k in n.keywords)
            for n in ast.walk(tree)
        )
        out[path.name[:2]] = (DATA in uses, bool(uses & renders) or sized, bool(uses & shipped))
    return out


def _table(name: str) -> list[list[str]]:
    """The rows of the guide's table between ``<!-- name -->`` and ``<!-- /name -->``, cells stripped."""
    block = re.search(rf"<!-- {name} -->\n(.*?)<!-- /{name} -->", GUIDE.read_text(encoding="utf-8"), re.S)
    assert block, f"docs/teaching.md has no {name} table"
    rows = [[c.strip() for c in line.strip("|").split("|")] for line in block[1].strip().splitlines()]
    return rows[2:]  # the header and its rule


def test_the_guide_states_each_lessons_needs_as_its_cells_run():
    stated = {row[0]: tuple(cell.split(":")[0] == "yes" for cell in row[1:4]) for row in _table("needs")}
    assert stated == derived_needs()


def test_the_derivation_finds_the_renderer_behind_the_kits_calls():
    """Lesson 01 renders through ceiling.revisit, lesson 07 through its scenarios' test samples."""
    renders = _reaching(_graph(), RENDERER, stop=frozenset({DATA}))
    assert "bodyimage_lite.experiments.ceiling.revisit" in renders
    assert "bodyimage_lite.lesson_setup.scenario_lesson" in renders
    assert DATA not in renders and "bodyimage_lite.lesson_setup.lesson_model" not in renders


HARD = {"1.1", "4.1", "8.1", "8.2"}  # 10-20 minutes each after one ML course; the others 3-7


@pytest.mark.parametrize("row", _table("first course"), ids=lambda r: r[0])
def test_the_first_course_timings_follow_their_rule(row):
    lesson, prepared, course = row
    timed = re.search(rf"## Lesson {lesson} .*?### Timing \(about (\d+) minutes", GUIDE.read_text(), re.S)
    assert timed and int(prepared) == int(timed[1])
    numbers = [n for n in checks.EXERCISES if n.split(".")[0] == str(int(lesson))]
    # the timed minutes count 3 a first try: an ordinary exercise adds 0-4, a hard one 7-17
    low = int(prepared) + 7 * sum(n in HARD for n in numbers)
    high = int(prepared) + 4 * sum(n not in HARD for n in numbers) + 17 * sum(n in HARD for n in numbers)
    assert course == f"{low}-{high}"
