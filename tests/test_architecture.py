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
    ["lessons", "checks", "explorer"],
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
    "IPython",  # a notebook front-end only (lessons.use_projector_style)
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
