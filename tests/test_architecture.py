"""The package's layout keeps its own rules (docs/architecture.md): read from the source, no import run.

- no import cycles between the package's modules (function-level imports included);
- a module imports only modules of its own layer or below (``LAYERS``): the method's steps never
  import the experiments, the teaching or the command line, and figures never import training;
- imports sit at the top of a module, except the simulator's and the optional tools' (``LAZY``),
  which a machine without them must not need to import the package;
- each rule has one home: the body mask, the ground truth and the paper's T are written once.
"""

from __future__ import annotations

import ast
import importlib
import json
import re
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "bodyimage_lite"

# Lowest first. A module may import its own layer and the layers below it.
LAYERS = [
    # settings and plain rules: numpy at most (runfiles, datafile: reading a run folder, a data set)
    [
        "config",
        "pixels",
        "masks",
        "simulator",
        "meshes",
        "variance",
        "schedules",
        "losses",
        "runfiles",
        "datafile",
    ]
    + ["formatting", "subsets"],  # a share as a reader reads it; a random n of N
    # the network (numpy_net: its forward pass without torch), the scene, the backgrounds, files of a run
    ["model", "numpy_net", "scene", "backgrounds", "scenarios", "render_check", "runs"]
    + ["hardware", "flops", "devices"],  # the machine, a step's FLOPs, the device and precision a run takes
    # data sets; running a network; every figure (arrays in, a Figure out)
    ["dataset", "inference", "figures"],
    # the method's steps
    ["threshold", "training", "metrics"],
    ["analysis", "evaluation", "report"],
    # questions asked of the method
    ["experiments"],
    # teaching and the explorer
    ["lesson_setup", "checks", "explorer"],
    # the command line
    ["cli"],
]
LAZY = (
    "pybullet",
    "qibullet",
    "playwright",
    "voila",
    "psutil",
    "ctypes",
    "uv",
    "ray",
    "jupyter_server",  # these three: the explorer's server only (explorer/app.py)
    "tornado",
    "traitlets",
    "IPython",  # a notebook front-end only (lesson_setup.use_projector_style)
)


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = path
    return out


MODULES = _modules()


def _imports(name: str, path: Path) -> list[tuple[ast.AST, str, bool]]:
    """(node, imported kit module or other top-level name, at module top?) for every import."""
    tree = ast.parse(path.read_text())
    top = {id(n) for n in tree.body}
    package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package[: len(package) - node.level + 1] + ([base] if base else []))
            subs = [f"{base}.{a.name}" for a in node.names if f"{base}.{a.name}" in MODULES]
            targets = subs or [base]
        else:
            continue
        for t in targets:
            found.append((node, t, id(node) in top))
    return found


def _graph() -> dict[str, set[str]]:
    graph = {name: set() for name in MODULES}
    for name, path in MODULES.items():
        for _, target, _ in _imports(name, path):
            # importing a submodule runs its package's __init__: not an edge of its own
            if target in MODULES and target != name and not name.startswith(target + "."):
                graph[name].add(target)
    return graph


def _layer(name: str) -> int:
    short = name.removeprefix("bodyimage_lite").lstrip(".").split(".")[0]
    if not short:
        return 0
    for i, layer in enumerate(LAYERS):
        if short in layer:
            return i
    raise AssertionError(
        f"bodyimage_lite.{short} has no layer in tests/test_architecture.py: add it to LAYERS"
    )


def test_every_module_has_a_layer():
    for name in MODULES:
        _layer(name)


def test_no_import_cycles():
    graph, seen, stack, cycles = _graph(), set(), [], []

    def visit(node):
        if node in stack:
            cycles.append(stack[stack.index(node) :] + [node])
            return
        if node in seen:
            return
        seen.add(node)
        stack.append(node)
        for nxt in sorted(graph[node]):
            visit(nxt)
        stack.pop()

    for node in sorted(graph):
        visit(node)
    assert not cycles, "import cycles: " + "; ".join(" -> ".join(c) for c in cycles)


def test_no_module_imports_a_higher_layer():
    upward = [
        f"{name} (layer {_layer(name)}) imports {target} (layer {_layer(target)})"
        for name, targets in _graph().items()
        for target in sorted(targets)
        if _layer(target) > _layer(name)
    ]
    assert not upward, "\n".join(upward)


def test_imports_sit_at_the_top():
    inside = [
        f"{MODULES[name].relative_to(PACKAGE.parent)}:{node.lineno} imports {target}"
        for name, path in MODULES.items()
        for node, target, at_top in _imports(name, path)
        if not at_top and target.split(".")[0] not in LAZY
    ]
    assert not inside, "imports inside functions (move them to the top):\n" + "\n".join(inside)


def test_relative_imports_are_not_used():
    relative = [
        f"{path.relative_to(PACKAGE.parent)}:{node.lineno}"
        for name, path in MODULES.items()
        for node, _, _ in _imports(name, path)
        if isinstance(node, ast.ImportFrom) and node.level
    ]
    assert not relative, "absolute imports only (from bodyimage_lite.x import y): " + ", ".join(relative)


@pytest.mark.parametrize(
    ("rule", "pattern", "home"),
    [
        ("the body mask", r"e_hat\w*\s*<=\s*(self\.)?(threshold|t)\b", "masks.py"),
        ("the ground truth", r"coverage\w*\)?\s*>=\s*0\.5", "masks.py"),
        ("the paper's T", r"(?<![\d.])0\.056(?!\d)", "config.py"),
    ],
)
def test_each_rule_is_written_once(rule, pattern, home):
    code = re.compile(pattern)
    where = []
    for path in sorted(PACKAGE.rglob("*.py")):
        if path.parent.name == "checks":
            continue  # the exercises' checks spell the rules out to compare a student's code with
        for i, line in enumerate(path.read_text().splitlines(), 1):
            text = line.split("#", 1)[0]
            if code.search(text) and not text.lstrip().startswith(('"', "'", "``")) and '"""' not in text:
                where.append(f"{path.relative_to(PACKAGE)}:{i}")
    assert {w.split(":")[0] for w in where} <= {home}, f"{rule} is written outside {home}: {where}"


@pytest.mark.parametrize("name", sorted(MODULES))
def test_every_module_imports(name):
    importlib.import_module(name)


# --- one home: formatting and small rules
# A share is written for a reader by formatting.percent / formatting.mean_std ("89.3 %", "89.3 ± 16.3 %"),
# losses.csv is read by runs.read_losses (beside its writer), a random n of N is subsets.random_subset,
# the nearest posture is explorer.truth.NearestPosture (one return order: distance, index), the motor
# normalisation is config.to_unit_range and a network is run on motor states by inference.predict
# (numpy_net's torch-free forward pass, the explorer's, is a deliberate second implementation that
# tests/test_numpy_net.py holds to torch's). Read: the package, the lessons' code cells but the
# exercises' solutions (tag "solution", notebooks/editions.py: the student writes those), tools/ and
# benchmarks/.

ROOT = PACKAGE.parent
# what spells the exercises' rules out on purpose (a right answer and its typical mistakes, to check
# a student's code with): the rules' checks below do not read it, the formatting's does
EXERCISE_MATERIAL = ("bodyimage_lite/checks/", "tools/mistakes.py", "tools/mutants.py", "tools/solutions.py")
_CELL = re.compile(r"# %%(?P<markdown> \[markdown\])?(?: tags=(?P<tags>\[.*\]))?")


def _small_rule_code() -> list[tuple[str, int, str, ast.Module]]:
    """(file, the line its text starts at, text, tree) of every module, lesson code cell (but an
    exercise's solution), tool and benchmark."""
    out = []
    files = [
        *MODULES.values(),
        *sorted((ROOT / "tools").glob("*.py")),
        *sorted((ROOT / "benchmarks").glob("*.py")),
    ]
    for path in files:
        text = path.read_text()
        out.append((str(path.relative_to(ROOT)), 1, text, ast.parse(text)))
    for path in sorted((ROOT / "notebooks").glob("0[0-9]_*.py")):
        lines = path.read_text().splitlines(keepends=True)
        marks = [i for i, line in enumerate(lines) if _CELL.match(line)]
        for start, end in zip(marks, marks[1:] + [len(lines)]):
            mark = _CELL.match(lines[start])
            if mark["markdown"] or "solution" in (json.loads(mark["tags"]) if mark["tags"] else []):
                continue
            text = "".join(lines[start + 1 : end])
            out.append((f"notebooks/{path.name}", start + 2, text, ast.parse(text)))
    return out


SMALL_RULE_CODE = _small_rule_code()


def _small_rule_scopes(*skip: str):
    """(file, its first line, text, scope name, the scope's nodes) of each function of the code read and
    of each file's top level (a nested function's body counted in its own scope only), but of the files
    named in ``skip`` (repository paths)."""

    def own(root):
        todo, nodes = list(ast.iter_child_nodes(root)), []
        while todo:
            n = todo.pop()
            nodes.append(n)
            if not isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef | ast.Lambda):
                todo.extend(ast.iter_child_nodes(n))
        return nodes

    for f, first, text, tree in SMALL_RULE_CODE:
        if f in skip:
            continue
        yield f, first, text, "<top level>", own(tree)
        for n in ast.walk(tree):
            if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef):
                yield f, first, text, n.name, own(n)


def _calls(node) -> str | None:
    """The name a call calls (``np.linalg.norm(...)`` -> ``norm``), else None."""
    if not isinstance(node, ast.Call):
        return None
    return getattr(node.func, "attr", None) or getattr(node.func, "id", None)


def _percent_by_hand(node: ast.JoinedStr) -> list[str]:
    """The pieces of an f-string that write a percentage themselves: ``{x:.1%}`` (any ``%`` format), or
    a fixed-point ``{100 * x:.1f}`` followed by " %" or "%" (a CSS length, "%;" or "%'", is not one)."""
    found, parts = [], node.values
    for i, part in enumerate(parts):
        if not isinstance(part, ast.FormattedValue) or part.format_spec is None:
            continue
        spec = "".join(v.value for v in part.format_spec.values if isinstance(v, ast.Constant))
        after = parts[i + 1].value if i + 1 < len(parts) and isinstance(parts[i + 1], ast.Constant) else ""
        css = re.match(r"%\s*[;']", after)
        if spec.endswith("%") or (spec.endswith("f") and re.match(r" ?%", after) and not css):
            found.append(f"{{...:{spec}}}{after[:2]}")
    return found


def test_percentages_are_written_only_by_formatting():
    where = []
    written_out = re.compile(r"\{[^{}]*:[^{}]*%\}|%\.\d+f ?%%")  # "{:.1%}".format(x), "%.1f %%" % x
    for f, first, _, tree in SMALL_RULE_CODE:
        if f == "bodyimage_lite/formatting.py":
            continue
        for n in ast.walk(tree):
            if isinstance(n, ast.JoinedStr):
                where += [f"{f}:{first + n.lineno - 1}: {p}" for p in _percent_by_hand(n)]
            elif isinstance(n, ast.Constant) and isinstance(n.value, str) and written_out.search(n.value):
                where.append(f"{f}:{first + n.lineno - 1}: {n.value[:40]!r}")
    assert not where, (
        "a percentage formatted by hand: write formatting.percent(x) ('89.3 %') or "
        "formatting.mean_std(mean, std) ('89.3 ± 16.3 %'):\n" + "\n".join(where)
    )


def _docstrings(tree: ast.Module) -> set[int]:
    """id() of every docstring's Constant node."""
    out = set()
    for n in ast.walk(tree):
        if isinstance(n, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef) and n.body:
            first = n.body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant):
                out.add(id(first.value))
    return out


def test_losses_csv_is_read_only_by_runs_read_losses():
    where = []
    for f, first, _, tree in SMALL_RULE_CODE:
        if f in ("bodyimage_lite/runs.py", "bodyimage_lite/runfiles.py"):
            continue
        docs = _docstrings(tree)  # a docstring may name the file; code that opens it may not
        for n in ast.walk(tree):
            text = n.value if isinstance(n, ast.Constant) and id(n) not in docs else None
            if isinstance(text, str) and "losses.csv" in text:
                where.append(f"{f}:{first + n.lineno - 1}")
    assert not where, "losses.csv opened outside runs: call runs.read_losses(run):\n" + "\n".join(where)


def test_a_random_n_of_N_is_drawn_only_by_random_subset():
    where = []
    for f, first, text, tree in SMALL_RULE_CODE:
        if f == "bodyimage_lite/subsets.py":
            continue
        for n in ast.walk(tree):
            without = _calls(n) == "choice" and any(
                kw.arg == "replace" and isinstance(kw.value, ast.Constant) and kw.value.value is False
                for kw in n.keywords
            )
            sliced = (
                isinstance(n, ast.Subscript)
                and _calls(n.value) in ("permutation", "shuffle")
                and isinstance(n.slice, ast.Slice)
            )
            sampled = (
                _calls(n) == "sample"
                and isinstance(n.func, ast.Attribute)
                and getattr(n.func.value, "id", None) == "random"
            )
            if without or sliced or sampled:
                where.append(f"{f}:{first + n.lineno - 1}: {ast.get_source_segment(text, n)}")
    assert not where, "a random n of N drawn by hand: call subsets.random_subset(N, n, rng):\n" + "\n".join(
        where
    )


def test_the_nearest_posture_is_found_only_by_nearest_posture():
    # a search for the nearest of a set of motor states: a norm of differences and its argmin in one scope
    where = []
    for f, _, _, scope, nodes in _small_rule_scopes():
        if (f == "bodyimage_lite/explorer/truth.py" and scope == "__call__") or f.startswith(
            EXERCISE_MATERIAL
        ):
            continue  # NearestPosture.__call__: (distance in radians, index)
        calls = {_calls(n) for n in nodes}
        if "norm" in calls and calls & {"argmin", "argsort", "argpartition"}:
            where.append(f"{f}: {scope}")
    assert not where, (
        "a nearest posture found by hand: use explorer.truth.NearestPosture(postures, arm=...)(motor), "
        "which returns (distance, index):\n" + "\n".join(where)
    )


def _is_number(node, value) -> bool:
    return isinstance(node, ast.Constant) and type(node.value) in (int, float) and node.value == value


def test_the_motor_normalisation_is_only_config_to_unit_range():
    # 2 * (m - lo) / (hi - lo) - 1 written out: the left of "- 1" is a division whose numerator is 2 * (...)
    where = []
    for f, first, text, tree in SMALL_RULE_CODE:
        if f == "bodyimage_lite/config.py" or f.startswith(EXERCISE_MATERIAL):
            continue
        for n in ast.walk(tree):
            if not (isinstance(n, ast.BinOp) and isinstance(n.op, ast.Sub) and _is_number(n.right, 1)):
                continue
            div = n.left
            num = div.left if isinstance(div, ast.BinOp) and isinstance(div.op, ast.Div) else None
            if (
                isinstance(num, ast.BinOp)
                and isinstance(num.op, ast.Mult)
                and (_is_number(num.left, 2) or _is_number(num.right, 2))
            ):
                where.append(f"{f}:{first + n.lineno - 1}: {ast.get_source_segment(text, n)}")
    assert not where, "a motor normalisation by hand: call config.to_unit_range(motor, low, high) (or " + (
        "ArmConfig.normalise):\n" + "\n".join(where)
    )


def test_a_network_is_run_on_motor_states_only_by_inference_predict():
    # Normalising motor states and running the network on them without gradients, or turning its
    # (N, 3, h, w) outputs into images (N, h, w, 3), is a second predict: inference.py's, once.
    # numpy_net.py is the explorer's torch-free forward pass, held to torch's by its tests.
    where = []
    for f, first, text, scope, nodes in _small_rule_scopes(
        "bodyimage_lite/inference.py", "bodyimage_lite/numpy_net.py"
    ):
        calls = {_calls(n) for n in nodes}
        if "normalise" in calls and calls & {"no_grad", "inference_mode"}:
            where.append(f"{f}: {scope} runs the network on normalised motor states itself")
        for n in nodes:
            if _calls(n) in ("permute", "transpose") and [
                a.value for a in n.args if isinstance(a, ast.Constant)
            ] in ([0, 2, 3, 1], [1, 2, 0]):
                where.append(f"{f}:{first + n.lineno - 1}: {ast.get_source_segment(text, n)}")
    assert not where, "a forward pass of its own: call inference.predict(model, motor_rad):\n" + "\n".join(
        where
    )


# --- one home: opening a model and its T
# runs.open_model (runfiles.open_with without torch) opens a model with its T and threshold.json in one
# call, with one error when T is missing; runs.latest_weights answers "checkpoint or model.pt?";
# runs.changed_settings "same settings as the saved run?"; training.train_or_resume "train or resume?"
# and dataset.ensure_dataset "make the data if missing?". The lessons' sources count as code, but for
# their exercise cells (tagged "solution", notebooks/editions.py), which are the student's to write.

LESSON_DIR = PACKAGE.parent / "notebooks"  # notebooks/0N_*.py
MODEL_HOMES = {"runs.py", "runfiles.py"}


def _lesson_code(path: Path) -> str:
    """A lesson's source (jupytext percent format), its exercise cells blanked (line numbers kept)."""
    cells = re.split(r"(?m)^(?=# %%)", path.read_text())
    exercise = re.compile(r"# %%[^\n]*tags=\[[^\]\n]*\"solution\"")
    return "".join("\n" * c.count("\n") if exercise.match(c) else c for c in cells)


def _code_files() -> dict[str, ast.Module]:
    """{package file or lesson source, relative to the repository: its syntax tree}."""
    out = {str(p.relative_to(PACKAGE.parent)): ast.parse(p.read_text()) for p in MODULES.values()}
    for path in sorted(LESSON_DIR.glob("0[0-9]_*.py")):
        out[str(path.relative_to(PACKAGE.parent))] = ast.parse(_lesson_code(path))
    return out


CODE = _code_files()


def _outside(*homes: str) -> dict[str, ast.Module]:
    """The code files but those named (file names within the package, or repository paths)."""
    return {f: t for f, t in CODE.items() if Path(f).name not in homes and f not in homes}


def _scopes(tree: ast.Module):
    """(name, the nodes of that scope): the module's top level, then each function, nested
    functions' bodies not counted in the scope around them."""

    def own(root):
        todo, nodes = list(ast.iter_child_nodes(root)), []
        while todo:
            n = todo.pop()
            nodes.append(n)
            if not isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
                todo.extend(ast.iter_child_nodes(n))
        return nodes

    yield "<module>", own(tree)
    for n in ast.walk(tree):
        if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef):
            yield n.name, own(n)


def _called(node) -> str | None:
    """The name a call calls (``runs.load_model(...)`` -> ``load_model``), else None."""
    if isinstance(node, ast.Call):
        f = node.func
        return f.attr if isinstance(f, ast.Attribute) else f.id if isinstance(f, ast.Name) else None
    return None


def test_only_runs_reads_a_models_threshold_record():
    """threshold.json is named, read and judged (is there a T?) in runs/runfiles only: elsewhere a
    model is opened with its T by runs.open_model (runfiles.open_with)."""
    where = []
    for f, tree in _outside(*MODEL_HOMES).items():
        for n in ast.walk(tree):
            if (
                isinstance(n, ast.Constant)
                and isinstance(n.value, str)
                and n.value.endswith("threshold.json")
            ):
                where.append(f"{f}:{n.lineno} names threshold.json")
            if _called(n) in ("load_threshold", "threshold_file"):
                where.append(f"{f}:{n.lineno} reads the threshold record itself ({_called(n)})")
            if isinstance(n, ast.Name | ast.Attribute) and getattr(n, "id", getattr(n, "attr", "")) == (
                "THRESHOLD_FILE"
            ):
                where.append(f"{f}:{n.lineno} uses THRESHOLD_FILE")
    assert not where, "open the model with runs.open_model (its T and record in one call):\n" + "\n".join(
        where
    )


CHECKPOINT_READERS = {"load_checkpoint", "load_checkpoint_model", "Checkpoint"}
MODEL_READERS = {"load_model", "model_path", "open_model", "open_with", "read_model_file"}


def test_checkpoint_or_model_is_answered_once():
    """No code outside runs picks between a run's checkpoint and its model.pt (runs.latest_weights), nor
    asks "is there a checkpoint?" outside runs and training (training.train_or_resume)."""
    where = []
    for f, tree in _outside(*MODEL_HOMES).items():
        for scope, nodes in _scopes(tree):
            calls = {_called(n) for n in nodes}
            if calls & CHECKPOINT_READERS and calls & MODEL_READERS:
                both = sorted(calls & (CHECKPOINT_READERS | MODEL_READERS))
                where.append(f"{f}: {scope} reads a checkpoint and a model file ({', '.join(both)})")
    for f, tree in _outside(*MODEL_HOMES, "training.py").items():
        for n in ast.walk(tree):
            if _called(n) == "has_checkpoint":
                where.append(f"{f}:{n.lineno} asks has_checkpoint itself")
            if (
                _called(n) == "exists"
                and isinstance(n.func, ast.Attribute)
                and isinstance(n.func.value, ast.BinOp)
                and isinstance(n.func.value.right, ast.Constant)
                and n.func.value.right.value in ("model.pt", "checkpoint.pt")
            ):
                where.append(
                    f"{f}:{n.lineno} asks whether {n.func.value.right.value} exists (runs.is_finished)"
                )
    assert not where, "use runs.latest_weights / runs.is_finished / training.train_or_resume:\n" + "\n".join(
        where
    )


def test_same_settings_is_checked_once():
    """Whether a run folder holds a run of these settings is answered by runs.changed_settings (and
    runs.run_settings_changed) only: no code elsewhere compares stored training settings itself."""

    def settings_like(node) -> bool:
        for n in ast.walk(node):
            if _called(n) in ("asdict", "train_settings", "json_roundtrip"):
                return True
            key = n.slice if isinstance(n, ast.Subscript) else None
            if isinstance(key, ast.Constant) and key.value in ("train", "train_config"):
                return True
        return False

    where = []
    for f, tree in _outside("runs.py").items():
        for n in ast.walk(tree):
            if _called(n) == "train_settings":
                where.append(f"{f}:{n.lineno} normalises stored settings itself (train_settings)")
            equal = isinstance(n, ast.Compare) and any(isinstance(o, ast.Eq | ast.NotEq) for o in n.ops)
            if equal and any(settings_like(side) for side in [n.left, *n.comparators]):
                where.append(f"{f}:{n.lineno} compares training settings itself")
    assert not where, "use runs.changed_settings / runs.run_settings_changed:\n" + "\n".join(where)


def test_data_and_training_are_made_if_missing_in_one_place():
    """Making a data set only when its file is missing is dataset.ensure_dataset's, training or resuming
    a run training.train_or_resume's: no code elsewhere checks a file and then makes it or resumes."""
    where = []
    for f, tree in _outside("dataset.py", "training.py").items():
        for scope, nodes in _scopes(tree):
            calls = {_called(n) for n in nodes}
            if "generate_dataset" in calls and calls & {"exists", "is_file"}:
                where.append(
                    f"{f}: {scope} makes a data set when its file is missing (dataset.ensure_dataset)"
                )
        for n in ast.walk(tree):
            if _called(n) in ("train", "run_training"):
                for kw in n.keywords:
                    if kw.arg == "resume" and any(_called(c) == "has_checkpoint" for c in ast.walk(kw.value)):
                        where.append(f"{f}:{n.lineno} trains or resumes itself (training.train_or_resume)")
    # the Makefile's recipes go through the same two: `generate --if-missing`, `train --if-unfinished`
    for i, line in enumerate((PACKAGE.parent / "Makefile").read_text().splitlines(), 1):
        if re.search(r"\btest -[ef]\b.*\|\|.*bodyimage (generate|train)|wildcard [^)]*checkpoint", line):
            where.append(f"Makefile:{i} makes data or resumes a run itself (--if-missing, --if-unfinished)")
    assert not where, "\n".join(where)


# --- names and places
# A module is named for one idea and lives where its users can reach it: no re-export shim (the
# widgets module was one), no tool or benchmark reaching into tests/ (the browser harness lives in
# explorer.browser), and test files named for the module or behaviour they test, not for when
# they were added (tests/test_lessons_extra_0N.py were).

REPO = PACKAGE.parent
TEST_MODULES = {p.stem for p in (REPO / "tests").glob("*.py")} | {"tests"}


def test_no_module_is_a_re_export_shim():
    """A package module (not a package's __init__) holds code: one that only imports names and lists
    them again (``widgets`` re-exporting the explorer) is a second name for one idea."""
    shims = []
    for path in MODULES.values():
        if path.name == "__init__.py":
            continue
        body = ast.parse(path.read_text()).body
        if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
            body = body[1:]  # the docstring
        only_names = all(
            isinstance(n, ast.Import | ast.ImportFrom)
            or (isinstance(n, ast.Assign) and [getattr(t, "id", "") for t in n.targets] == ["__all__"])
            for n in body
        )
        if only_names:
            shims.append(
                f"{path.relative_to(REPO)}: imports and re-exports only; import from the real module"
            )
    assert not shims, "\n".join(shims)
    assert not [n for n in MODULES if n.split(".")[-1] == "widgets"], (
        "no widgets module: bodyimage_lite.explorer"
    )


def test_tools_and_benchmarks_do_not_import_the_tests():
    """tools/ and benchmarks/ import the package (or each other), never a module of tests/, and do not
    put tests/ on sys.path: what they share with the tests lives in the package."""
    where = []
    for path in sorted([*(REPO / "tools").glob("*.py"), *(REPO / "benchmarks").glob("*.py")]):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [a.name.split(".")[0] for a in node.names]
            elif isinstance(node, ast.ImportFrom) and not node.level:
                names = [(node.module or "").split(".")[0]]
            elif (
                isinstance(node, ast.Call)
                and isinstance(node.func, ast.Attribute)
                and node.func.attr in ("insert", "append")
                and ast.unparse(node.func.value) == "sys.path"
            ):
                names = ["tests"] if "tests" in ast.unparse(node) else []
            else:
                continue
            where += [
                f"{path.relative_to(REPO)}:{node.lineno} imports {n}" for n in names if n in TEST_MODULES
            ]
    assert not where, "move what they share with the tests into the package:\n" + "\n".join(where)


def test_test_files_are_named_for_what_they_test():
    """No tests/test_*_extra_*.py and no test file numbered like a sequence (test_x_01.py): a test file
    is named for the module or behaviour it tests (test_figures.py, test_sweep_against_truth.py)."""
    named = [
        p.name
        for p in sorted((REPO / "tests").glob("test_*.py"))
        if "_extra" in p.stem or re.search(r"_\d+$", p.stem)
    ]
    assert not named, "name these for what they test: " + ", ".join(named)


# --- one home: mask rules
# The paper's mask (e_hat <= T), the ground truth (coverage >= 0.5, and of one render's segmentation at
# h x w), an object's pixels (its coverage >= 0.5) and "fully covered" (coverage 1) are functions of
# masks.py; every module and every lesson's cell calls them. The exercises spell the rules out on purpose:
# the checks/ package (it compares a student's code with them) and the lessons' cells tagged "solution"
# (the exercises' worked solutions, notebooks/editions.py) are not read.

# what a threshold and a predicted error (or a variance estimate) are called where the mask is made
_THRESHOLD_NAME = re.compile(r"^(t|T|thr\w*|\w*threshold\w*|\w*_T|T_\w*)$")
_ERROR_NAME = re.compile(r"^(e|e_[a-z]+|\w*e_hat\w*|var|var_\w+|\w*variance\w*|errors?)$")


def _mask_rule_code() -> list[tuple[str, int, str, ast.AST]]:
    """(file, line offset, source, tree) of the package's modules but masks.py (the rules' home) and
    checks/, and of the lessons' sources with their exercise cells blanked (``_lesson_code``)."""
    out = []
    for path in sorted(PACKAGE.rglob("*.py")):
        if path.parent.name == "checks" or path.name == "masks.py":
            continue
        text = path.read_text()
        out.append((str(path.relative_to(PACKAGE.parent)), 1, text, ast.parse(text)))
    for path in sorted(LESSON_DIR.glob("0[0-9]_*.py")):
        text = _lesson_code(path)
        out.append((str(path.relative_to(PACKAGE.parent)), 1, text, ast.parse(text)))
    return out


def _name(node: ast.AST) -> str:
    """The name a value is read from: ``e_hat`` of ``e_hat``, ``sc.e_hat``, ``e_hat[i]``, ``e_hat.mean()``."""
    while isinstance(node, (ast.Subscript, ast.Call)) or (
        isinstance(node, ast.Attribute) and node.attr in ("mean", "any", "all")
    ):
        node = node.value if not isinstance(node, ast.Call) else node.func
    return node.id if isinstance(node, ast.Name) else node.attr if isinstance(node, ast.Attribute) else ""


def _comparisons():
    """(file:line, its source, op, left node, right node) of every comparison, a chain in pairs."""
    for where, first, text, tree in _mask_rule_code():
        for node in ast.walk(tree):
            if isinstance(node, ast.Compare):
                left = node.left
                for op, right in zip(node.ops, node.comparators):
                    yield f"{where}:{first + node.lineno - 1}", text, op, left, right
                    left = right


def _coverage_against(constant) -> list[str]:
    """Where a coverage (a name with "cov" in it) is compared with a number for which ``constant`` holds."""
    found = []
    for where, text, op, left, right in _comparisons():
        for side, number in ((left, right), (right, left)):
            if (
                isinstance(number, ast.Constant)
                and type(number.value) in (int, float)
                and constant(number.value)
                and not isinstance(op, (ast.Is, ast.IsNot, ast.In, ast.NotIn))
                and "cov" in (ast.get_source_segment(text, side) or "").lower()
            ):
                found.append(f"{where}: {ast.get_source_segment(text, side)} vs {number.value}")
    return found


def test_the_body_mask_is_made_only_by_masks_body_mask():
    by_hand = [
        f"{where}: {ast.get_source_segment(text, low)} <= {ast.get_source_segment(text, high)}"
        for where, text, op, left, right in _comparisons()
        if isinstance(op, (ast.LtE, ast.GtE))
        for low, high in [(left, right) if isinstance(op, ast.LtE) else (right, left)]
        if _THRESHOLD_NAME.match(_name(high))
        or (_ERROR_NAME.match(_name(low)) and not (isinstance(high, ast.Constant) and high.value == 0))
    ]
    assert not by_hand, "the body mask by hand: call masks.body_mask(e_hat, threshold):\n" + "\n".join(
        by_hand
    )


def test_fully_covered_is_only_masks_fully_covered():
    by_hand = _coverage_against(lambda c: 0.9 <= c <= 1)
    assert not by_hand, (
        "'fully covered' by hand: call masks.fully_covered(coverage) (its complement: "
        "~masks.fully_covered):\n" + "\n".join(by_hand)
    )


def test_the_truth_and_an_objects_pixels_are_only_masks_functions():
    by_hand = _coverage_against(lambda c: c == 0.5)
    assert not by_hand, (
        "coverage against one half by hand: call masks.true_mask(coverage) (the arm) or "
        "masks.object_pixels(coverage) (a scenario's object):\n" + "\n".join(by_hand)
    )


def test_the_truth_of_a_render_is_only_masks_segment_true_mask():
    # a segmentation made into coverage by hand: pixels.area_coverage, or the area average of a mask
    # made float, outside masks.py (and pixels.py, the resizes' home)
    by_hand = []
    for where, first, text, tree in _mask_rule_code():
        if where.endswith("bodyimage_lite/pixels.py"):
            continue
        for node in ast.walk(tree):
            if not isinstance(node, ast.Call) or _name(node.func) not in ("area_coverage", "area_downsample"):
                continue
            arg = ast.get_source_segment(text, node.args[0]) if node.args else ""
            if _name(node.func) == "area_coverage" or ".astype(" in arg:
                by_hand.append(f"{where}:{first + node.lineno - 1}: {ast.get_source_segment(text, node)}")
    assert not by_hand, (
        "a render's segmentation made into the truth by hand: call masks.segment_true_mask(segment, size) "
        "(or masks.segment_coverage for the coverage):\n" + "\n".join(by_hand)
    )


def test_a_data_sets_truth_is_called_true_mask():
    # Dataset.body_mask() returned the truth while masks.body_mask is the prediction: no method of that
    # name, and no call of one without arguments (a data set's), in the package or the lessons
    found = []
    for where, first, text, tree in _mask_rule_code():
        for node in ast.walk(tree):
            if isinstance(node, ast.ClassDef):
                found += [
                    f"{where}:{first + f.lineno - 1}: {node.name}.body_mask"
                    for f in node.body
                    if isinstance(f, ast.FunctionDef) and f.name == "body_mask"
                ]
            if (
                isinstance(node, ast.Call)
                and isinstance(node.func, ast.Attribute)
                and node.func.attr == "body_mask"
                and not node.args
            ):
                found.append(f"{where}:{first + node.lineno - 1}: {ast.get_source_segment(text, node)}")
    assert not found, "a data set's truth is Dataset.true_mask(), not body_mask():\n" + "\n".join(found)
