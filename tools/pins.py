"""Write the exact pins for every supported Python: ``python tools/pins.py`` (needs ``uv`` on PATH or
in the running environment).

For each Python in ``PYTHONS`` it runs ``uv pip compile pyproject.toml --extra dev --extra sim --extra ray --universal`` into
``requirements/py3.X.txt``: one file per Python, valid on Linux, macOS and Windows (environment markers
choose the pybullet build, pywinpty, appnope, torch's CUDA libraries on Linux). An existing file's
versions are kept where they still resolve (uv reads it as preferences), and a new Python starts from
the oldest Python's pins, so the versions move only when someone passes ``--upgrade``.

The files are used as *constraints* (``pip install -c requirements/py3.X.txt -e .[dev,sim]``, as
``kit.py`` does): every installed package then has its exact version, and a package only some builds
need (torch's CUDA libraries, which the CPU build of torch does not use) is not installed where it is
not needed. ``requirements/no-deps.txt`` holds what is installed without its dependencies (qibullet,
whose declared ``pybullet`` would pull an sdist build where the fork is used).

It also writes ``environment.txt`` at the top level: the kit's direct dependencies (pyproject.toml's, every
extra, and qibullet) at their exact versions for the reference platform, CPython 3.11 on Linux x86-64,
read from ``requirements/py3.11.txt``; ``--check`` compares it too.
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

from packaging.requirements import Requirement

ROOT = Path(__file__).resolve().parent.parent
REQUIREMENTS = ROOT / "requirements"
PYTHONS = ("3.11", "3.12", "3.13")
EXTRAS = ("dev", "sim", "ray")  # every optional extra of pyproject.toml: one pin file serves them all
NO_DEPS = (
    "# Installed with --no-deps, after the pins (kit.py): qibullet declares a dependency on the official\n"
    "# `pybullet`, which would be built from source where the kit uses the fork `pybullet-arm64`.\n"
    "# The marker is the union of the two pybullet markers in pyproject.toml: no simulator, no qibullet.\n"
    "qibullet==1.4.6 ; (python_version == '3.11' and sys_platform == 'linux' and platform_machine == 'x86_64')"
    " or (python_version >= '3.12' and python_version < '3.14' and sys_platform == 'linux' and platform_machine == 'x86_64')"
    " or (python_version < '3.14' and sys_platform == 'darwin')"
    " or (python_version < '3.14' and sys_platform == 'win32' and platform_machine == 'AMD64')\n"
)


ENVIRONMENT = ROOT / "environment.txt"
REFERENCE = {
    "python_version": "3.11",
    "python_full_version": "3.11.7",
    "sys_platform": "linux",
    "platform_machine": "x86_64",
    "platform_system": "Linux",
    "os_name": "posix",
}


def _norm(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def environment_text(root: Path = ROOT) -> str:
    """``environment.txt``: each direct dependency ``name==version`` as ``requirements/py3.11.txt`` pins it
    for the reference platform, grouped as pyproject.toml groups them."""
    project = tomllib.loads((root / "pyproject.toml").read_text())["project"]
    versions = {}
    for line in (root / "requirements" / f"py{PYTHONS[0]}.txt").read_text().splitlines():
        m = re.match(r"([A-Za-z0-9][A-Za-z0-9._-]*)==([^\s;]+)", line)
        if m:
            versions[_norm(m[1])] = m[2]
    groups = [("the kit (pyproject.toml: dependencies)", project["dependencies"])]
    groups += [(f"extra [{e}]", project["optional-dependencies"][e]) for e in EXTRAS]
    lines = [
        "# The kit's direct dependencies at their exact versions on the reference platform: CPython 3.11 on",
        "# Linux x86-64. Written by `python tools/pins.py` from pyproject.toml and requirements/py3.11.txt",
        "# (CI: `python tools/pins.py --check`). Each platform installs requirements/py3.X.txt (README).",
    ]
    for title, reqs in groups:
        lines.append(f"# {title}")
        for r in map(Requirement, reqs):
            if r.marker is None or r.marker.evaluate({**REFERENCE, "extra": ""}):
                lines.append(f"{r.name}=={versions[_norm(r.name)]}")
    qibullet = re.search(r"^(qibullet==[^\s;]+)", NO_DEPS, flags=re.M)[1]
    lines += ["# installed without its dependencies (requirements/no-deps.txt)", qibullet]
    return "\n".join(lines) + "\n"


def find_uv() -> str:
    uv = shutil.which("uv")
    if uv is None:
        try:
            from uv import find_uv_bin
        except ImportError:
            sys.exit("uv is needed: pip install uv (it is pinned in requirements/), then run this again.")
        uv = find_uv_bin()
    return str(Path(uv).resolve())


def compile_command(uv: str, version: str) -> list[str]:
    """uv's command for one Python's file, run in the repository root."""
    cmd = [
        uv,
        "pip",
        "compile",
        "pyproject.toml",
        *(a for e in EXTRAS for a in ("--extra", e)),
        "--universal",
    ]
    cmd += ["--python-version", version, "--quiet", "-o", f"requirements/py{version}.txt"]
    return cmd + ["--custom-compile-command", "python tools/pins.py"]


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--upgrade", action="store_true", help="take the newest versions, not the files' own")
    ap.add_argument(
        "--check", action="store_true", help="write nothing; fail if a file is not what it would be"
    )
    args = ap.parse_args(argv)
    if args.check:
        sys.exit(check())
    uv = find_uv()
    REQUIREMENTS.mkdir(exist_ok=True)
    for version in PYTHONS:
        out = REQUIREMENTS / f"py{version}.txt"
        if not out.exists() and (REQUIREMENTS / f"py{PYTHONS[0]}.txt").exists():
            shutil.copy(REQUIREMENTS / f"py{PYTHONS[0]}.txt", out)  # start from the oldest's versions
        cmd = compile_command(uv, version)
        if args.upgrade:
            cmd.append("--upgrade")
        print("$", " ".join(cmd[1:]))
        subprocess.run(cmd, cwd=ROOT, check=True)
    (REQUIREMENTS / "no-deps.txt").write_text(NO_DEPS)
    ENVIRONMENT.write_text(environment_text())
    print(
        f"wrote {', '.join(f'requirements/py{v}.txt' for v in PYTHONS)}, requirements/no-deps.txt and environment.txt"
    )


def check() -> int:
    """0 when every pin file is what this command writes from pyproject.toml (compiled into a temporary
    copy, the files' own versions as preferences); else 1, naming the files that differ."""
    with tempfile.TemporaryDirectory() as tmp:
        copy = Path(tmp)
        shutil.copy(ROOT / "pyproject.toml", copy / "pyproject.toml")
        (copy / "requirements").mkdir()
        for f in REQUIREMENTS.glob("*.txt"):
            shutil.copy(f, copy / "requirements" / f.name)
        uv = find_uv()
        for version in PYTHONS:
            subprocess.run(compile_command(uv, version), cwd=copy, check=True)
        (copy / "requirements" / "no-deps.txt").write_text(NO_DEPS)
        differ = [
            f.name
            for f in REQUIREMENTS.glob("*.txt")
            if f.read_text() != (copy / "requirements" / f.name).read_text()
        ]
        have = ENVIRONMENT.read_text() if ENVIRONMENT.exists() else ""
        if have != environment_text(copy):
            differ.append(ENVIRONMENT.name)
    if differ:
        print(f"not what `python tools/pins.py` writes: {', '.join(differ)} (run it, then commit the files)")
        return 1
    print(f"the pins are what `python tools/pins.py` writes ({len(PYTHONS)} Pythons)")
    return 0


if __name__ == "__main__":
    main()
