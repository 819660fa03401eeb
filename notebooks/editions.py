"""Build the lessons' notebooks from their jupytext sources: the instructor and the student editions.

The source of truth is ``notebooks/0N_name.py``, in jupytext's percent format. From it:

    .venv/bin/python notebooks/editions.py instructor            # notebooks/0N_name.ipynb  (make notebooks)
    .venv/bin/python notebooks/editions.py instructor --execute  # ... and run them          (make notebooks-executed)
    .venv/bin/python notebooks/editions.py student               # notebooks/student/*.ipynb (make student)
    .venv/bin/python notebooks/editions.py student 02 05         # only some lessons (name prefixes)

Instructor edition (committed): every cell of the source. A code cell whose source did not change
keeps the outputs and execution count the previous ``.ipynb`` had (nbval compares the cells tagged
``nbval-check-output`` against them); a changed or new cell has none until ``--execute``, which
runs the notebook without ``BODYIMAGE_FAST`` and stores every output (the figures).

Student edition (``notebooks/student/``, committed too, so that Colab can open it): no outputs; each cell tagged ``solution`` is
replaced by its stub (its ``# Exercise X.Y: title`` line, its imports, and each top-level ``def``'s
signature and docstring, the body being ``raise NotImplementedError("Exercise X.Y: name")``); cells
tagged ``solution-only`` are dropped; every other tag is kept.

Cell tags in a source (percent format), e.g.::

    # %% tags=["nbval-check-output"]           nbval compares this cell's output
    # %% tags=["solution"]                     an exercise's worked solution (stubbed for students)
    # %% [markdown] tags=["solution-only"]     shown to instructors only

Both editions carry an "Open in Colab" link under the title (to the same edition), and the first code
cell clones the kit from the course's repository: ``notebooks/course.json`` names it, set with
``editions.py course owner/name`` (``make colab REPO=owner/name``), which rebuilds both editions and the
README's table of links.

Both editions are deterministic (same source and previous notebook, same bytes): cell ids are the
lesson's number and the cell's position (``02-07``), the notebook metadata is fixed.
"""

from __future__ import annotations

import argparse
import ast
import copy
import io
import json
import os
import re
import sys
import tokenize
from pathlib import Path

import jupytext
import nbformat

HERE = Path(__file__).resolve().parent
STUDENT_DIR = HERE / "student"
SOURCE_FORMAT = "py:percent"
LESSON_GLOB = "[0-9][0-9]_*.py"

SOLUTION = "solution"
SOLUTION_ONLY = "solution-only"
# The instructor edition (which self-taught students read) links each Think! to its answer in the
# teacher's guide; the student edition, for a class, leaves the links out with the answers.
ANSWER_LINK_RE = re.compile(
    r"\n>\n> \*After your own attempt:\* \[an answer in the teacher's guide\]\([^)]*\)\."
)
EXERCISE_RE = re.compile(r"^#\s*Exercise\s+(?P<number>\d+(?:\.\d+)*)\s*:\s*(?P<title>\S.*?)\s*$")

NBFORMAT_MINOR = 5
KERNELSPEC = {"display_name": "Python 3", "language": "python", "name": "python3"}
LANGUAGE_INFO = {
    "codemirror_mode": {"name": "ipython", "version": 3},
    "file_extension": ".py",
    "mimetype": "text/x-python",
    "name": "python",
    "nbconvert_exporter": "python",
    "pygments_lexer": "ipython3",
}
# Cell metadata jupytext uses for the text round trip only (blank lines, markers): not for the .ipynb.
_JUPYTEXT_CELL_KEYS = (
    "cell_marker",
    "lines_to_next_cell",
    "lines_to_end_of_cell_marker",
    "skipline",
    "noskipline",
)
# Notebook metadata that execution adds and nobody needs to commit.
_VOLATILE_NOTEBOOK_KEYS = ("widgets", "papermill", "varInspector", "toc")

DEFAULT_TIMEOUT = 1800  # seconds per cell when executing (a lesson may train a small model)


class EditionError(ValueError):
    """A lesson source that cannot become an edition; the message says which cell and why."""


# ------------------------------------------------------------------------------------------------
# Reading and writing


COLAB_CELL = HERE / "colab_cell.py"
COLAB_TAG = "colab-setup"
COURSE_FILE = HERE / "course.json"
README = HERE.parent / "README.md"
COLAB_BADGE = "https://colab.research.google.com/assets/colab-badge.svg"
COLAB_LINK_RE = re.compile(r"\[!\[Open In Colab\]\([^)]*\)\]\((?P<url>[^)]*)\)")
README_LINKS = ("<!-- colab-links: written by notebooks/editions.py -->", "<!-- colab-links end -->")
REPO_RE = re.compile(r"^[A-Za-z0-9_.-]+/[A-Za-z0-9_.-]+$")
README_CLONE_RE = re.compile(r"git clone --depth 1 https://github\.com/[A-Za-z0-9_.-]+/[A-Za-z0-9_.-]+")


def course(path: Path | str = COURSE_FILE) -> dict:
    """The course's repository on GitHub: {"repo": "owner/name", "branch": "main"} (``course.json``)."""
    setting = json.loads(Path(path).read_text(encoding="utf-8"))
    if not REPO_RE.match(setting.get("repo", "")):
        raise EditionError(f"{path}: repo must be a GitHub owner/name, e.g. my-school/bodyimage_lite")
    return {"repo": setting["repo"], "branch": setting.get("branch") or "main"}


def colab_url(notebook: str, setting: dict | None = None) -> str:
    """Colab's address of ``notebook`` (a path under notebooks/, e.g. ``student/02_data_synthesis.ipynb``)."""
    setting = setting or course()
    return f"https://colab.research.google.com/github/{setting['repo']}/blob/{setting['branch']}/notebooks/{notebook}"


def colab_cell_source(setting: dict | None = None) -> str:
    """``colab_cell.py`` with KIT_REPO set to the course's repository."""
    setting = setting or course()
    text = COLAB_CELL.read_text().rstrip("\n")
    return re.sub(
        r'^KIT_REPO = ".*"$', f'KIT_REPO = "https://github.com/{setting["repo"]}"', text, flags=re.M
    )


def readme_links(sources, setting: dict | None = None) -> str:
    """The README's table of Colab links, one row per lesson, both editions (between its markers)."""
    rows = [README_LINKS[0], "| lesson | open in Colab |", "|---|---|"]
    for source in map(Path, sources):
        student, instructor = (
            colab_url(f"student/{source.stem}.ipynb", setting),
            colab_url(f"{source.stem}.ipynb", setting),
        )
        rows.append(
            f"| `{source.stem}` | [student edition]({student}) · [instructor edition]({instructor}) |"
        )
    return "\n".join([*rows, README_LINKS[1]])


def write_readme_links(sources, readme: Path = README, log=print) -> bool:
    """Put :func:`readme_links` between the README's markers, and the course's repository in its clone
    command; True if it changed."""
    text = readme.read_text(encoding="utf-8")
    start, end = text.index(README_LINKS[0]), text.index(README_LINKS[1]) + len(README_LINKS[1])
    new = text[:start] + readme_links(sources) + text[end:]
    new = README_CLONE_RE.sub(f"git clone --depth 1 https://github.com/{course()['repo']}", new)
    if new == text:
        log(f"{readme.name}'s Colab links are up to date")
        return False
    readme.write_text(new, encoding="utf-8")
    log(f"wrote {readme.name}'s Colab links")
    return True


def lesson_sources(directory: Path | str = HERE, only: tuple[str, ...] | list[str] = ()) -> list[Path]:
    """The lesson sources ``0N_name.py`` in ``directory``, sorted; ``only``: name prefixes (``"02"``)."""
    paths = sorted(Path(directory).glob(LESSON_GLOB))
    if only:
        paths = [p for p in paths if any(p.stem.startswith(prefix) for prefix in only)]
    return paths


def _id_prefix(path: Path) -> str:
    prefix = re.sub(r"[^A-Za-z0-9-]", "", Path(path).stem.split("_")[0])
    return prefix or "cell"


def tags_of(cell) -> list[str]:
    return list(cell.get("metadata", {}).get("tags", []))


def _set_tags(cell, tags: list[str]) -> None:
    if tags:
        cell.metadata["tags"] = tags
    else:
        cell.metadata.pop("tags", None)


def normalise(nb, id_prefix: str, *, keep_outputs: bool = True, pair: bool = True):
    """Fix what makes a notebook's bytes vary: ids by position, fixed metadata, no jupytext internals."""
    nb.nbformat, nb.nbformat_minor = 4, NBFORMAT_MINOR
    metadata = {k: v for k, v in dict(nb.metadata).items() if k not in _VOLATILE_NOTEBOOK_KEYS}
    jt = dict(metadata.pop("jupytext", {}) or {})
    jt.pop("text_representation", None)
    if pair and jt:
        metadata["jupytext"] = jt
    metadata.setdefault("kernelspec", dict(KERNELSPEC))
    metadata["language_info"] = copy.deepcopy(LANGUAGE_INFO)
    nb.metadata = nbformat.from_dict(metadata)
    for i, cell in enumerate(nb.cells):
        cell["id"] = f"{id_prefix}-{i:02d}"
        for key in _JUPYTEXT_CELL_KEYS + ("execution",):
            cell.metadata.pop(key, None)
        if cell.cell_type == "code":
            cell.setdefault("outputs", [])
            cell.setdefault("execution_count", None)
            if not keep_outputs:
                cell.outputs, cell.execution_count = [], None
        else:
            cell.pop("outputs", None)
            cell.pop("execution_count", None)
    return nb


def read_source(path: Path | str):
    """The notebook a percent-format source describes: no outputs, ids ``NN-ii``, fixed metadata.

    The title cell ends with an "Open in Colab" link to this notebook (the instructor edition). After it comes the Colab set-up cell (``colab_cell.py``, one file for every lesson):
    on Colab, or in a Python without the kit, it installs the kit; elsewhere it does nothing.
    """
    path = Path(path)
    nb = jupytext.read(path, fmt=SOURCE_FORMAT)
    setting = course()
    title = nb.cells[0] if nb.cells else None
    if title is not None and title.cell_type == "markdown":  # a lesson's title cell gets the link
        link = f"[![Open In Colab]({COLAB_BADGE})]({colab_url(f'{path.stem}.ipynb', setting)})"
        title.source = f"{title.source}\n\n{link}"
    cell = nbformat.v4.new_code_cell(colab_cell_source(setting))
    _set_tags(cell, [COLAB_TAG])
    nb.cells.insert(1, cell)
    return normalise(nb, _id_prefix(path), keep_outputs=False)


def merge_outputs(nb, previous) -> int:
    """Copy outputs and execution counts from ``previous`` into ``nb``'s code cells whose source is
    unchanged (same text; in order first, then anywhere, each previous cell used once). Returns how
    many cells got outputs back."""
    old = [c for c in previous.cells if c.cell_type == "code"]
    used: set[int] = set()
    matches: dict[int, int] = {}
    new = [(i, c) for i, c in enumerate(nb.cells) if c.cell_type == "code"]
    start = 0
    for i, cell in new:  # in order: a cell moved down does not steal the outputs of those above it
        for j in range(start, len(old)):
            if old[j].source == cell.source:
                matches[i], start = j, j + 1
                used.add(j)
                break
    for i, cell in new:  # moved cells
        if i in matches:
            continue
        for j, old_cell in enumerate(old):
            if j not in used and old_cell.source == cell.source:
                matches[i] = j
                used.add(j)
                break
    for i, j in matches.items():
        nb.cells[i].outputs = copy.deepcopy(old[j].get("outputs", []))
        nb.cells[i].execution_count = old[j].get("execution_count")
    return sum(1 for i in matches if nb.cells[i].outputs or nb.cells[i].execution_count is not None)


def dumps(nb) -> str:
    """The notebook's bytes (as text): validated, keys sorted, one-space indent, final newline."""
    nbformat.validate(nb)
    return nbformat.writes(nb) + "\n"


def _write(nb, target: Path, written: list, log) -> None:
    """Write ``nb`` to ``target`` unless it holds these bytes already; say which, and list it if written."""
    if write_if_changed(nb, target):
        written.append(target)
        log(f"wrote {target}")
    else:
        log(f"{target} is up to date")


def write_if_changed(nb, path: Path | str) -> bool:
    """Write ``nb`` to ``path`` unless it holds these bytes already; True if it wrote."""
    path = Path(path)
    text = dumps(nb)
    if path.exists() and path.read_text(encoding="utf-8") == text:
        return False
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".partial")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(path)
    return True


# ------------------------------------------------------------------------------------------------
# Instructor edition


def instructor_notebook(source: Path | str, previous: Path | str | None = None):
    """The instructor edition of ``source``, with the unchanged cells' outputs from ``previous``
    (default: the ``.ipynb`` beside the source, when there is one)."""
    source = Path(source)
    nb = read_source(source)
    previous = source.with_suffix(".ipynb") if previous is None else Path(previous)
    if previous.exists():
        merge_outputs(nb, nbformat.read(previous, as_version=4))
    return nb


def execute(
    nb,
    *,
    cwd: Path | str = HERE,
    fast: bool = False,
    timeout: int = DEFAULT_TIMEOUT,
    kernel_name: str = "python3",
):
    """Run ``nb`` in place with nbclient (kernel ``python3``: this interpreter's ipykernel), in
    ``cwd``, with ``BODYIMAGE_FAST=1`` if ``fast`` and without it otherwise. Raises nbclient's
    ``CellExecutionError`` at the first failing cell (the outputs up to it are in ``nb``)."""
    from nbclient import NotebookClient

    env = dict(os.environ)
    if fast:
        env["BODYIMAGE_FAST"] = "1"
    else:
        env.pop("BODYIMAGE_FAST", None)
    client = NotebookClient(
        nb,
        timeout=timeout,
        kernel_name=kernel_name,
        record_timing=False,
        resources={"metadata": {"path": str(cwd)}},
    )
    client.execute(env=env)
    return nb


def build_instructor(sources, *, run: bool = False, timeout: int = DEFAULT_TIMEOUT, log=print) -> list[Path]:
    """Write ``0N_name.ipynb`` beside each source (executed first if ``run``); the paths written."""
    written = []
    for source in map(Path, sources):
        target = source.with_suffix(".ipynb")
        nb = instructor_notebook(source, target)
        if run:
            log(f"executing {source.name} (no BODYIMAGE_FAST) ...")
            execute(nb, cwd=source.parent, fast=False, timeout=timeout)
            normalise(nb, _id_prefix(source))
        _write(nb, target, written, log)
    return written


# ------------------------------------------------------------------------------------------------
# Student edition


def exercise_of(source: str) -> tuple[str, str] | None:
    """``(number, title)`` from a cell's ``# Exercise X.Y: title`` line among its leading comments."""
    for line in source.splitlines():
        stripped = line.strip()
        if not stripped:
            continue
        if not stripped.startswith("#"):
            return None
        m = EXERCISE_RE.match(stripped)
        if m:
            return m["number"], m["title"]
    return None


def _number_key(number: str) -> tuple[int, ...]:
    return tuple(int(part) for part in number.split("."))


def _signature_end(lines: list[str], node: ast.FunctionDef | ast.AsyncFunctionDef) -> tuple[int, int]:
    """(0-based line, column) of the ``:`` that ends ``node``'s signature."""
    text = "\n".join(lines[node.lineno - 1 :]) + "\n"
    depth, seen_def = 0, False
    try:
        for tok in tokenize.generate_tokens(io.StringIO(text).readline):
            if tok.type == tokenize.NAME and tok.string == "def":
                seen_def = True
            elif seen_def and tok.type == tokenize.OP:
                if tok.string in "([{":
                    depth += 1
                elif tok.string in ")]}":
                    depth -= 1
                elif tok.string == ":" and depth == 0:
                    return node.lineno - 1 + tok.start[0] - 1, tok.start[1]
    except tokenize.TokenError:
        pass
    raise EditionError(f"cannot find where the signature of {node.name}() ends")


def _stub_def(source: str, lines: list[str], node, number: str) -> str:
    first = min([d.lineno for d in node.decorator_list] + [node.lineno])
    end_line, end_col = _signature_end(lines, node)
    head = lines[first - 1 : end_line] + [lines[end_line][: end_col + 1]]
    body0 = node.body[0]
    if body0.lineno > end_line + 1:  # the body starts on its own line: use its indentation
        indent = lines[body0.lineno - 1][: body0.col_offset]
    else:
        indent = " " * (node.col_offset + 4)
    out = head
    if (
        isinstance(body0, ast.Expr)
        and isinstance(body0.value, ast.Constant)
        and isinstance(body0.value.value, str)
    ):
        out.append(indent + ast.get_source_segment(source, body0))
    out.append(f'{indent}raise NotImplementedError("Exercise {number}: {node.name}")')
    return "\n".join(out)


def stub_source(source: str, where: str = "a solution cell") -> str:
    """The student's version of a solution cell: its ``# Exercise X.Y: title`` line, its imports, and
    each top-level function's signature and docstring with ``raise NotImplementedError("Exercise
    X.Y: name")`` as the body. Everything else in the cell is dropped."""
    found = exercise_of(source)
    if found is None:
        raise EditionError(
            f"{where} is tagged {SOLUTION!r} but does not start with an exercise line "
            f"like '# Exercise 2.1: composite the arm over the background'"
        )
    number, _ = found
    try:
        tree = ast.parse(source)
    except SyntaxError as err:
        raise EditionError(
            f"{where} (Exercise {number}) is not plain Python, so it cannot be stubbed: "
            f"{err.msg} at line {err.lineno}"
        ) from None
    lines = source.splitlines()
    comment = next(line.strip() for line in lines if EXERCISE_RE.match(line.strip()))
    imports, defs = [], []
    for node in tree.body:
        if isinstance(node, ast.Import | ast.ImportFrom):
            imports.append(ast.get_source_segment(source, node))
        elif isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            defs.append(_stub_def(source, lines, node, number))
    if not defs:
        raise EditionError(
            f"{where} (Exercise {number}) has no top-level def: a solution cell holds the "
            f"exercise line, the imports it needs and the function(s) the student writes"
        )
    head = "\n".join([comment] + imports)
    return head + ("\n\n\n" if imports else "\n") + "\n\n\n".join(defs)


def student_notebook(nb, name: str = "notebook"):
    """The student edition of an instructor notebook (``nb`` is not changed)."""
    out = copy.deepcopy(nb)
    cells, numbers = [], {}
    for cell in out.cells:
        tags = tags_of(cell)
        if SOLUTION_ONLY in tags:
            continue
        if SOLUTION in tags:
            where = f"{name}, cell {cell.get('id', len(cells))}"
            if cell.cell_type != "code":
                raise EditionError(
                    f"{where} is tagged {SOLUTION!r} but is not a code cell "
                    f"(use {SOLUTION_ONLY!r} for an instructor's note)"
                )
            cell.source = stub_source(cell.source, where)
            number = exercise_of(cell.source)[0]
            if number in numbers:
                raise EditionError(
                    f"{where}: Exercise {number} already has a solution cell ({numbers[number]})"
                )
            numbers[number] = where
            _set_tags(cell, [t for t in tags if t != SOLUTION])
        if cell.cell_type == "code":
            cell.outputs, cell.execution_count = [], None
        else:
            cell.source = ANSWER_LINK_RE.sub("", cell.source)
            # the Colab link opens this edition: notebooks/student/0N_name.ipynb
            cell.source = COLAB_LINK_RE.sub(
                lambda m: m[0].replace(m["url"], m["url"].replace("/notebooks/", "/notebooks/student/", 1)),
                cell.source,
            )
        cells.append(cell)
    out.cells = cells
    out.metadata.pop("jupytext", None)  # no pairing: a student's saves must not write a .py
    return out


def solution_cells(nb) -> list:
    """The cells tagged ``solution``, in the notebook's order."""
    return [c for c in nb.cells if c.cell_type == "code" and SOLUTION in tags_of(c)]


def stub_cells(nb) -> list[tuple[int, str]]:
    """``(index, exercise number)`` of a student edition's exercise stubs."""
    found = []
    for i, cell in enumerate(nb.cells):
        ex = exercise_of(cell.source) if cell.cell_type == "code" else None
        if ex and f'raise NotImplementedError("Exercise {ex[0]}:' in cell.source:
            found.append((i, ex[0]))
    return found


def inject_solutions(student_nb, instructor_nb):
    """A copy of ``student_nb`` with each exercise stub's source replaced by the instructor's solution
    of the same exercise (paired in the order of the exercise numbers)."""
    out = copy.deepcopy(student_nb)
    stubs = sorted(stub_cells(out), key=lambda s: _number_key(s[1]))
    solutions = []
    for cell in solution_cells(instructor_nb):
        ex = exercise_of(cell.source)
        if ex is None:
            raise EditionError(f"solution cell {cell.get('id')} has no '# Exercise X.Y: title' line")
        solutions.append((ex[0], cell.source))
    solutions.sort(key=lambda s: _number_key(s[0]))
    if [n for _, n in stubs] != [n for n, _ in solutions]:
        raise EditionError(
            f"the student edition's exercises {[n for _, n in stubs]} do not match the "
            f"instructor's solutions {[n for n, _ in solutions]}"
        )
    for (index, _), (_, source) in zip(stubs, solutions, strict=True):
        out.cells[index].source = source
    return out


def build_student(sources, out_dir: Path | str = STUDENT_DIR, log=print) -> list[Path]:
    """Write ``out_dir/0N_name.ipynb`` for each source; the paths written."""
    out_dir = Path(out_dir)
    written = []
    for source in map(Path, sources):
        nb = student_notebook(read_source(source), name=source.name)
        target = out_dir / f"{source.stem}.ipynb"
        _write(nb, target, written, log)
    return written


# ------------------------------------------------------------------------------------------------


def main(argv=None) -> int:
    from nbclient.exceptions import CellExecutionError, CellTimeoutError, DeadKernelError

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="edition", required=True)
    p_inst = sub.add_parser("instructor", help="write notebooks/0N_name.ipynb from the sources")
    p_inst.add_argument(
        "--execute", action="store_true", help="run each notebook (no BODYIMAGE_FAST) and store every output"
    )
    p_inst.add_argument(
        "--timeout", type=int, default=DEFAULT_TIMEOUT, help="seconds per cell (default %(default)s)"
    )
    p_stud = sub.add_parser("student", help="write notebooks/student/0N_name.ipynb")
    p_stud.add_argument("--out", type=Path, default=STUDENT_DIR, help="folder (default notebooks/student)")
    p_both = sub.add_parser("both", help="both editions and the README's Colab links (make notebooks)")
    for p in (p_inst, p_stud, p_both):
        p.add_argument("only", nargs="*", help="lesson name prefixes, e.g. 02 05 (default: all)")
    p_course = sub.add_parser(
        "course", help="set the course's repository (notebooks/course.json), then rebuild both editions"
    )
    p_course.add_argument("repo", help="the course's copy of the kit on GitHub: owner/name")
    p_course.add_argument("--branch", default="main", help="its branch (default main)")
    args = ap.parse_args(argv)
    if args.edition == "course":
        if not REPO_RE.match(args.repo):
            print(
                f"error: {args.repo!r} is not a GitHub owner/name, e.g. my-school/bodyimage_lite",
                file=sys.stderr,
            )
            return 1
        COURSE_FILE.write_text(json.dumps({"repo": args.repo, "branch": args.branch}, indent=2) + "\n")
        print(f"wrote {COURSE_FILE.name}: Colab links and the first cell now use {args.repo} ({args.branch})")
        args.edition, args.only = "both", []

    sources = lesson_sources(HERE, args.only)
    if not sources:
        print(f"no lesson source matches {args.only or LESSON_GLOB} in {HERE}", file=sys.stderr)
        return 1
    try:
        if args.edition == "instructor":
            build_instructor(sources, run=args.execute, timeout=args.timeout)
        elif args.edition == "student":
            build_student(sources, args.out)
        else:
            build_instructor(sources)
            build_student(sources)
            write_readme_links(lesson_sources(HERE))
    except EditionError as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    except (CellExecutionError, CellTimeoutError, DeadKernelError) as err:  # under --execute
        print(f"error: a lesson failed while executing; nothing was written for it.\n{err}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
