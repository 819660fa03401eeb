"""The lessons' notebooks and their editions (notebooks/editions.py).

- the committed notebooks/0N_name.ipynb match their sources notebooks/0N_name.py;
- every lesson's student edition builds: no solutions, no outputs, each exercise a stub;
- (marker ``student``) the student edition runs top to bottom with the instructor's solutions put
  back, and with the stubs left in it stops at the first exercise's check, saying it is not done yet.

Lessons without exercises skip the last two; the machinery is proven on a synthetic lesson.
"""

from __future__ import annotations

import ast
import importlib.util
import re
import sys
from pathlib import Path

import nbformat
import pytest
from nbclient.exceptions import CellExecutionError

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = ROOT / "notebooks"
RUN_TIMEOUT = 600  # seconds (nbclient applies it to each cell)


def _load_editions():
    spec = importlib.util.spec_from_file_location("notebook_editions", NOTEBOOKS / "editions.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


editions = _load_editions()
SOURCES = editions.lesson_sources(NOTEBOOKS)
LESSONS = pytest.mark.parametrize("source", SOURCES, ids=[p.stem for p in SOURCES])
ANSI = re.compile(r"\x1b\[[0-9;]*[A-Za-z]")
NO_EXERCISES = "lesson has no exercises yet (no cell tagged 'solution')"


def test_the_eight_lessons_have_sources():
    assert [p.stem[:2] for p in SOURCES] == ["01", "02", "03", "04", "05", "06", "07", "08"], SOURCES


def _cells(nb):
    return [(c.cell_type, c.source, editions.tags_of(c)) for c in nb.cells]


# ------------------------------------------------------------------------------------------------
# The committed instructor edition


@LESSONS
def test_committed_notebook_matches_its_source(source):
    target = source.with_suffix(".ipynb")
    assert target.exists(), f"{target.name} is missing: run `make notebooks`"
    built, committed = _cells(editions.read_source(source)), _cells(nbformat.read(target, as_version=4))
    if built == committed:
        return
    i = next(
        (i for i, (a, b) in enumerate(zip(built, committed, strict=False)) if a != b),
        min(len(built), len(committed)),
    )
    where = (
        f"cell {i}: the source has {built[i] if i < len(built) else 'no cell'!r}, "
        f"the notebook {committed[i] if i < len(committed) else 'no cell'!r}"
    )
    pytest.fail(
        f"{target.name} is out of date with {source.name} ({len(built)} vs {len(committed)} cells; first "
        f"difference at {where}): run `make notebooks`"
    )


@LESSONS
def test_checked_cells_have_reference_outputs(source):
    """nbval silently skips comparing a checked cell whose stored reference was never run."""
    nb = nbformat.read(source.with_suffix(".ipynb"), as_version=4)
    unrun = [
        c.get("id")
        for c in nb.cells
        if c.cell_type == "code" and "nbval-check-output" in editions.tags_of(c) and c.execution_count is None
    ]
    assert not unrun, (
        f"{source.with_suffix('.ipynb').name}: cells {unrun} are tagged nbval-check-output but have no stored "
        f"output to compare with: run `make notebooks-executed`"
    )


def test_building_is_deterministic():
    source = SOURCES[0]
    first = editions.dumps(editions.instructor_notebook(source))
    assert first == editions.dumps(editions.instructor_notebook(source))
    nb = editions.read_source(source)
    assert [c.id for c in nb.cells] == [f"{source.stem[:2]}-{i:02d}" for i in range(len(nb.cells))]


# ------------------------------------------------------------------------------------------------
# The student edition


def _stub_defs_ok(source: str, number: str) -> list[str]:
    """The names of the stub's functions; fails unless each body is [docstring] + the exercise's raise."""
    names = []
    for node in ast.parse(source).body:
        if not isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            assert isinstance(node, ast.Import | ast.ImportFrom), ast.dump(node)
            continue
        body = list(node.body)
        if isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
            body = body[1:]
        assert len(body) == 1 and isinstance(body[0], ast.Raise), f"{node.name}: {ast.unparse(node)}"
        raised = ast.unparse(body[0].exc)
        assert raised == f"NotImplementedError('Exercise {number}: {node.name}')", raised
        names.append(node.name)
    assert names, source
    return names


def _check_student_edition(student, instructor):
    assert not any(editions.SOLUTION in editions.tags_of(c) for c in student.cells)
    assert not any(editions.SOLUTION_ONLY in editions.tags_of(c) for c in student.cells)
    for cell in student.cells:
        if cell.cell_type == "code":
            assert cell.outputs == [] and cell.execution_count is None, cell.id
    solutions = editions.solution_cells(instructor)
    stubs = editions.stub_cells(student)
    numbers = [editions.exercise_of(c.source)[0] for c in solutions]
    assert sorted(n for _, n in stubs) == sorted(numbers)
    for index, number in stubs:
        _stub_defs_ok(student.cells[index].source, number)
    assert "jupytext" not in student.metadata
    editions.dumps(student)  # a valid notebook


@LESSONS
def test_student_edition_builds(source):
    instructor = editions.read_source(source)
    student = editions.student_notebook(instructor, name=source.name)
    _check_student_edition(student, instructor)
    assert editions.dumps(student) == editions.dumps(editions.student_notebook(instructor, name=source.name))


GUIDE = ROOT / "docs" / "teaching.md"
THINK_RE = re.compile(r"^# > \*\*Think! (\d\.\d[a-z]?)\.?\*\*", re.M)
LINK_RE = re.compile(r"\[an answer in the teacher's guide\]\(\.\./docs/teaching\.md#think-(\w+)\)")


@LESSONS
def test_every_think_links_to_its_answer_and_the_student_edition_hides_the_links(source):
    text = source.read_text()
    numbers = THINK_RE.findall(text)
    assert numbers, f"{source.name} has no Think! question"
    answers = set(re.findall(r"^#### Think! (\d\.\d[a-z]?)$", GUIDE.read_text(), re.M))
    # GitHub's anchor of the heading "Think! 1.1" is think-11
    anchors = {"".join(ch for ch in n if ch.isalnum()): n for n in answers}
    links = LINK_RE.findall(text)
    assert [anchors.get(a) for a in links] == numbers, (
        f"{source.name}: Think! {numbers}, answers linked {links}"
    )
    student = editions.student_notebook(editions.read_source(source), name=source.name)
    assert not any("teaching.md#think" in c.source for c in student.cells)
    assert sum(c.source.count("**Think! ") for c in student.cells) == len(numbers)


def _run_until_error(nb, cwd):
    """Execute ``nb`` (BODYIMAGE_FAST=1) expecting a failure: (failing cell index, its error text,
    nbclient's message), ANSI colours removed."""

    with pytest.raises(CellExecutionError) as info:
        editions.execute(nb, cwd=cwd, fast=True, timeout=RUN_TIMEOUT)
    message = ANSI.sub("", str(info.value))
    for i, cell in enumerate(nb.cells):
        for out in cell.get("outputs", []):
            if out.output_type == "error":
                text = ANSI.sub("", "\n".join([*out.traceback, f"{out.ename}: {out.evalue}"]))
                return i, text, message
    pytest.fail(f"nbclient failed but no cell shows an error:\n{message}")


def _assert_stops_at_first_exercise(student, cwd):
    stubs = editions.stub_cells(student)
    first_index, first_number = stubs[0]
    stop_before = stubs[1][0] if len(stubs) > 1 else len(student.cells)
    index, text, message = _run_until_error(student, cwd)
    assert first_index < index < stop_before, (
        f"expected the failure in the check of Exercise {first_number} (after cell {first_index}), "
        f"got it in cell {index}:\n{message}"
    )
    for shown in (text, message):
        assert "Exercise" in shown and "not done yet" in shown, shown
        assert f"Exercise {first_number}" in shown, shown
        assert "Traceback" not in shown, f"the check should print its message only, not a traceback:\n{shown}"
        assert not re.search(r"bodyimage_lite[/\\]\w+\.py", shown), (
            f"a frame from inside the package:\n{shown}"
        )


def _editions(source):
    """(instructor, student) editions of a lesson; skips a lesson without exercises."""
    instructor = editions.read_source(source)
    if not editions.solution_cells(instructor):
        pytest.skip(NO_EXERCISES)
    return instructor, editions.student_notebook(instructor, name=source.name)


@pytest.mark.student
@LESSONS
def test_student_edition_runs_with_solutions(source):
    instructor, student = _editions(source)
    injected = editions.inject_solutions(student, instructor)
    editions.execute(injected, cwd=NOTEBOOKS, fast=True, timeout=RUN_TIMEOUT)


@pytest.mark.student
@LESSONS
def test_student_edition_stops_at_first_exercise(source):
    _assert_stops_at_first_exercise(_editions(source)[1], NOTEBOOKS)


# ------------------------------------------------------------------------------------------------
# The machinery, on a synthetic lesson

SYNTHETIC = '''\
# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Lesson 91 - a synthetic lesson


# %%
class ExerciseFailed(Exception):
    """What bodyimage_lite.checks raises: IPython shows the message only."""

    def _render_traceback_(self):
        return [f"ExerciseFailed: {self}"]


def check_add(add):
    try:
        result = add(2, 3)
    except NotImplementedError as err:
        raise ExerciseFailed(f"Exercise 9.1 (add) is not done yet: {err}") from None
    if result != 5:
        raise ExerciseFailed(f"Exercise 9.1 (add): add(2, 3) gave {result}, not 5")
    print("Exercise 9.1 done")


# %% [markdown]
# ### Exercise 9.1
# Write `add`.

# %% tags=["solution"]
# Exercise 9.1: add
import operator


def add(a, b):
    """Add."""
    return operator.add(a, b)


print("instructors see this line run")

# %% [markdown] tags=["solution-only"]
# Instructor's note: students often forget to return.

# %% tags=["nbval-check-output"]
check_add(add)

# %% tags=["solution"]
# Exercise 9.2: double and halve
def double(x: float) -> float:
    """Twice ``x``."""
    return 2 * x


def halve(x):
    return x / 2


# %%
assert double(halve(3.0)) == 3.0
'''

ADD_STUB = '''\
# Exercise 9.1: add
import operator


def add(a, b):
    """Add."""
    raise NotImplementedError("Exercise 9.1: add")'''

DOUBLE_STUB = '''\
# Exercise 9.2: double and halve
def double(x: float) -> float:
    """Twice ``x``."""
    raise NotImplementedError("Exercise 9.2: double")


def halve(x):
    raise NotImplementedError("Exercise 9.2: halve")'''


@pytest.fixture
def synthetic(tmp_path):
    path = tmp_path / "91_synthetic.py"
    path.write_text(SYNTHETIC, encoding="utf-8")
    return path


def test_synthetic_instructor_edition(synthetic):
    nb = editions.instructor_notebook(synthetic)
    assert [c.id for c in nb.cells] == [f"91-{i:02d}" for i in range(9)]
    assert [c.cell_type for c in nb.cells] == ["markdown", "code", "code", "markdown", "code", "markdown"] + [
        "code"
    ] * 3
    # after the title, the Colab set-up cell, the same in every notebook
    assert editions.tags_of(nb.cells[1]) == [editions.COLAB_TAG]
    assert nb.cells[1].source == editions.COLAB_CELL.read_text().rstrip("\n")
    assert editions.tags_of(nb.cells[4]) == ["solution"]
    assert editions.tags_of(nb.cells[6]) == ["nbval-check-output"]
    assert nb.cells[6].source == "check_add(add)"
    assert nb.metadata.kernelspec.name == "python3"
    assert nb.metadata.jupytext == {"formats": "ipynb,py:percent"}
    assert all(set(c.metadata) <= {"tags"} for c in nb.cells)
    assert editions.build_instructor([synthetic], log=lambda *_: None) == [synthetic.with_suffix(".ipynb")]
    assert editions.build_instructor([synthetic], log=lambda *_: None) == []  # same bytes: not rewritten


def test_synthetic_keeps_outputs_of_unchanged_cells(synthetic):
    nb = editions.instructor_notebook(synthetic)
    for cell in nb.cells:
        if cell.cell_type == "code":
            cell.outputs = [nbformat.v4.new_output("stream", name="stdout", text=f"out of {cell.id}\n")]
            cell.execution_count = 1
    editions.write_if_changed(nb, synthetic.with_suffix(".ipynb"))
    # edit one cell and add one above it: the others keep their outputs, the edited and new ones have none
    text = synthetic.read_text().replace("check_add(add)", "check_add(add)  # edited")
    text = text.replace(
        "# %% [markdown]\n# ### Exercise 9.1", "# %%\nprint('new')\n\n# %% [markdown]\n# ### Exercise 9.1"
    )
    synthetic.write_text(text)
    rebuilt = editions.instructor_notebook(synthetic)
    outs = {
        c.source.splitlines()[0]: (c.outputs, c.execution_count)
        for c in rebuilt.cells
        if c.cell_type == "code"
    }
    assert outs["print('new')"] == ([], None)
    assert outs["check_add(add)  # edited"] == ([], None)
    assert outs["# Exercise 9.1: add"][0][0]["text"] == "out of 91-04\n"
    assert outs["assert double(halve(3.0)) == 3.0"][0][0]["text"] == "out of 91-08\n"
    assert outs["assert double(halve(3.0)) == 3.0"][1] == 1


def test_synthetic_student_edition(synthetic, tmp_path):
    instructor = editions.instructor_notebook(synthetic)
    student = editions.student_notebook(instructor, name=synthetic.name)
    _check_student_edition(student, instructor)
    sources = [c.source for c in student.cells]
    assert ADD_STUB in sources and DOUBLE_STUB in sources
    assert not any("Instructor's note" in s or "instructors see this" in s for s in sources)
    assert len(student.cells) == len(instructor.cells) - 1
    assert editions.tags_of(student.cells[5]) == ["nbval-check-output"]  # other tags are kept
    assert [c.id for c in student.cells] == [c.id for c in instructor.cells if c.id != "91-05"]
    # the stubs raise with their exercise's number
    namespace = {}
    exec(compile(ADD_STUB, "stub", "exec"), namespace)
    with pytest.raises(NotImplementedError, match=r"^Exercise 9\.1: add$"):
        namespace["add"](1, 2)
    assert namespace["add"].__doc__ == "Add."
    # written deterministically
    out = tmp_path / "student"
    assert editions.build_student([synthetic], out, log=lambda *_: None) == [out / "91_synthetic.ipynb"]
    assert editions.build_student([synthetic], out, log=lambda *_: None) == []
    assert editions.dumps(nbformat.read(out / "91_synthetic.ipynb", as_version=4)) == editions.dumps(student)


def test_inject_solutions(synthetic):
    instructor = editions.instructor_notebook(synthetic)
    student = editions.student_notebook(instructor)
    solved = editions.inject_solutions(student, instructor)
    solutions = [c.source for c in editions.solution_cells(instructor)]
    stubs = [i for i, _ in editions.stub_cells(student)]
    assert [solved.cells[i].source for i in stubs] == solutions
    assert editions.stub_cells(solved) == []
    others = [i for i in range(len(student.cells)) if i not in stubs]
    assert [solved.cells[i].source for i in others] == [student.cells[i].source for i in others]
    assert student.cells[stubs[0]].source == ADD_STUB  # the student notebook itself is not changed
    del instructor.cells[4]  # a solution missing
    with pytest.raises(editions.EditionError, match="do not match"):
        editions.inject_solutions(student, instructor)


@pytest.mark.parametrize(
    ("cell", "error"),
    [
        ('def add(a, b):\n    """Add."""\n    return a + b', "does not start with an exercise line"),
        ("# Exercise 9.1: add\nresult = 1 + 2", "has no top-level def"),
        ("# Exercise 9.1: add\n%time def add(a, b): return a + b", "is not plain Python"),
    ],
)
def test_bad_solution_cells_fail_the_build(tmp_path, cell, error):
    path = tmp_path / "92_bad.py"
    path.write_text(f'# %% tags=["solution"]\n{cell}\n', encoding="utf-8")
    with pytest.raises(editions.EditionError, match=error):
        editions.student_notebook(editions.read_source(path), name=path.name)


def test_two_solutions_of_one_exercise_fail_the_build(tmp_path):
    cell = '# %% tags=["solution"]\n# Exercise 9.1: add\ndef add(a, b):\n    return a + b\n\n'
    path = tmp_path / "93_twice.py"
    path.write_text(cell + cell, encoding="utf-8")
    with pytest.raises(editions.EditionError, match="already has a solution cell"):
        editions.student_notebook(editions.read_source(path), name=path.name)


@pytest.mark.student
def test_synthetic_student_edition_runs_with_solutions(synthetic, tmp_path):
    instructor = editions.instructor_notebook(synthetic)
    solved = editions.inject_solutions(editions.student_notebook(instructor), instructor)
    editions.execute(solved, cwd=tmp_path, fast=True, timeout=RUN_TIMEOUT)
    check = next(c for c in solved.cells if c.source == "check_add(add)")
    assert check.outputs[0]["text"] == "Exercise 9.1 done\n"


@pytest.mark.student
def test_synthetic_student_edition_stops_at_first_exercise(synthetic, tmp_path):
    student = editions.student_notebook(editions.instructor_notebook(synthetic))
    _assert_stops_at_first_exercise(student, tmp_path)


@pytest.mark.student
def test_a_check_that_shows_a_traceback_is_caught(synthetic, tmp_path):
    """Without ``_render_traceback_`` IPython prints the whole traceback: the test above must see it."""
    text = synthetic.read_text().replace("    def _render_traceback_(self):\n", "    def _unused(self):\n")
    synthetic.write_text(text)
    student = editions.student_notebook(editions.instructor_notebook(synthetic))
    with pytest.raises(AssertionError, match="not a traceback"):
        _assert_stops_at_first_exercise(student, tmp_path)


def test_synthetic_executed_edition(synthetic, monkeypatch):
    """`make notebooks-executed`: every output stored, run without BODYIMAGE_FAST; `make notebooks`
    afterwards changes nothing."""
    monkeypatch.setenv("BODYIMAGE_FAST", "1")
    synthetic.write_text(
        synthetic.read_text() + '\n# %%\nimport os\n\nprint(os.environ.get("BODYIMAGE_FAST"))\n'
    )
    target = synthetic.with_suffix(".ipynb")
    assert editions.build_instructor([synthetic], run=True, timeout=RUN_TIMEOUT, log=lambda *_: None) == [
        target
    ]
    nb = nbformat.read(target, as_version=4)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert all(c.execution_count is not None for c in code)
    assert code[-1].outputs[0]["text"] == "None\n"
    assert next(c for c in code if c.source == "check_add(add)").outputs[0]["text"] == "Exercise 9.1 done\n"
    assert nb.metadata.language_info == editions.LANGUAGE_INFO  # no interpreter version
    assert all(set(c.metadata) <= {"tags"} for c in nb.cells)  # no execution timings
    assert editions.build_instructor([synthetic], log=lambda *_: None) == []


# ------------------------------------------------------------------------------------------------
# Colab: the committed student edition, the links, the course's repository


@LESSONS
def test_committed_student_edition_is_what_make_notebooks_writes(source):
    target = NOTEBOOKS / "student" / f"{source.stem}.ipynb"
    assert target.exists(), f"{target} is missing: run `make notebooks` and commit notebooks/student/"
    built = editions.dumps(editions.student_notebook(editions.read_source(source), name=source.name))
    assert target.read_text(encoding="utf-8") == built, f"{target} is out of date: run `make notebooks`"


@LESSONS
def test_each_edition_links_to_itself_on_colab_and_clones_the_courses_repo(source):
    setting = editions.course()
    instructor = editions.read_source(source)
    student = editions.student_notebook(instructor, name=source.name)
    for nb, path in ((instructor, f"{source.stem}.ipynb"), (student, f"student/{source.stem}.ipynb")):
        links = editions.COLAB_LINK_RE.findall(nb.cells[0].source)
        assert links == [editions.colab_url(path, setting)], links
        assert f'KIT_REPO = "https://github.com/{setting["repo"]}"' in nb.cells[1].source


def test_the_readme_lists_every_lesson_in_both_editions():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert editions.readme_links(SOURCES) in text, (
        "README's Colab links are out of date: run `make notebooks`"
    )
    clones = editions.README_CLONE_RE.findall(text)
    assert clones == [f"git clone --depth 1 https://github.com/{editions.course()['repo']}"], clones


def test_one_setting_moves_every_link_and_the_cell(tmp_path):
    setting = {"repo": "my-school/body-kit", "branch": "autumn"}
    url = editions.colab_url("student/01_x.ipynb", setting)
    assert (
        url
        == "https://colab.research.google.com/github/my-school/body-kit/blob/autumn/notebooks/student/01_x.ipynb"
    )
    assert 'KIT_REPO = "https://github.com/my-school/body-kit"' in editions.colab_cell_source(setting)
    assert "my-school/body-kit" in editions.readme_links(SOURCES, setting)
    bad = tmp_path / "course.json"
    bad.write_text('{"repo": "https://github.com/x/y"}')
    with pytest.raises(editions.EditionError, match="owner/name"):
        editions.course(bad)
