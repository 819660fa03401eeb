"""The kit's two commands on any platform, make or not: ``python kit.py reproduce`` and ``python kit.py test``.

Run it with the Python you want the kit on (3.11, 3.12 or 3.13): it makes ``.venv`` with that Python,
installs the exact pins for it (``requirements/py3.X.txt``, written by ``python tools/pins.py``), the
kit itself, and Pepper's meshes after you accept SoftBank's licence; then runs the command. On Linux and
macOS ``make reproduce`` and ``make test`` call it; on Windows::

    py -3.13 kit.py reproduce
    py -3.13 kit.py test

Commands: ``setup`` (install only), ``reproduce``, ``test``, ``lint``; ``install-here`` installs into the
running Python with no venv (the lessons' Colab cell, ``notebooks/colab_cell.py``). ``--venv DIR`` keeps one
environment per Python side by side (``--venv .venv-3.13``); ``--with-ray`` adds Ray, the sweeps'
distributed engine (``test`` installs it, the tests start a local Ray cluster); ``--no-simulator`` installs the kit
without pybullet and qibullet (for a platform without a pybullet wheel: the lessons that read data sets
made elsewhere still run). A second run reinstalls nothing unless the pins changed.

This file uses the standard library only: it runs before anything is installed.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import subprocess
import sys
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent
SUPPORTED = ((3, 11), (3, 12), (3, 13))


class KitError(SystemExit):
    """A set-up problem the user can fix; the message says how."""

    def __init__(self, message: str):
        super().__init__(f"error: {message}")


def venv_python(venv_dir: Path) -> Path:
    """The virtual environment's interpreter: ``bin/python`` (Linux, macOS) or ``Scripts\\python.exe``."""
    if os.name == "nt":
        return venv_dir / "Scripts" / "python.exe"
    return venv_dir / "bin" / "python"


def pins_for(version: tuple[int, int]) -> Path:
    """The exact pins of one Python, or a clear error for a Python the kit has none for."""
    if version not in SUPPORTED:
        have = ", ".join(f"{a}.{b}" for a, b in SUPPORTED)
        raise KitError(
            f"this is Python {version[0]}.{version[1]}; the kit is pinned for Python {have}.\n"
            f"Run this file with one of those, e.g.  python3.13 kit.py ...  (Windows: py -3.13 kit.py ...),\n"
            "or on Linux and macOS  make PYTHON=python3.13 ..."
        )
    return ROOT / "requirements" / f"py{version[0]}.{version[1]}.txt"


def _run(cmd: list, **kw) -> None:
    print("$", " ".join(str(c) for c in cmd), flush=True)
    done = subprocess.run([str(c) for c in cmd], cwd=ROOT, **kw)
    if done.returncode != 0:
        raise KitError(f"this step failed (exit {done.returncode}); its output is above.")


def _venv_version(python: Path) -> tuple[int, int] | None:
    out = subprocess.run(
        [str(python), "-c", "import sys; print(*sys.version_info[:2])"], capture_output=True, text=True
    )
    return tuple(int(x) for x in out.stdout.split()) if out.returncode == 0 else None


def setup(venv_dir: Path, simulator: bool = True, ray: bool = False) -> Path:
    """Make ``venv_dir`` with this Python and install the pinned environment; return its interpreter.
    ``ray``: also the sweeps' engine (the ``ray`` extra), which the tests need and the main job does not."""
    version = sys.version_info[:2]
    pins = pins_for(version)
    python = venv_python(venv_dir)
    if python.exists():
        have = _venv_version(python)
        if have != version:
            raise KitError(
                f"{venv_dir} holds Python {'.'.join(map(str, have)) if have else '(broken)'}, "
                f"not {version[0]}.{version[1]}.\n"
                f"Remove it, or keep both:  python{version[0]}.{version[1]} kit.py ... --venv {venv_dir.name}-{version[0]}.{version[1]}"
                f"  (with make: make PYTHON=python{version[0]}.{version[1]} VENV={venv_dir.name}-{version[0]}.{version[1]} ...)"
            )
    else:
        print(f"making {venv_dir} with Python {version[0]}.{version[1]} ({sys.executable})", flush=True)
        venv.create(venv_dir, with_pip=True)
    stamp = venv_dir / ".installed-stamp"
    digest = hashlib.sha256()
    for f in (pins, ROOT / "requirements" / "no-deps.txt", ROOT / "pyproject.toml"):
        digest.update(f.read_bytes())
    digest.update(b"simulator" if simulator else b"no simulator")
    # The stamp: the digest, then the optional extras installed beside it (kept once installed).
    have, *installed = stamp.read_text().split("\n") if stamp.exists() else [""]
    wanted = set(installed) | ({"ray"} if ray else set())
    if have == digest.hexdigest() and wanted <= set(installed):
        stamp.touch()  # make compares its date with the pins'
        return python
    _install(python, pins, ["dev", *(["sim"] if simulator else []), *sorted(wanted)])
    stamp.write_text("\n".join([digest.hexdigest(), *sorted(wanted)]))
    return python


def _install(python, pins: Path, extras: list[str]) -> None:
    """The kit, editable, with ``extras`` under the pins; then qibullet without its dependencies."""
    pip = [python, "-m", "pip", "install", "--disable-pip-version-check", "--progress-bar", "off"]
    target = f"{ROOT}[{','.join(extras)}]" if extras else str(ROOT)
    # A pybullet build from source takes 15 minutes and fails on recent macOS: wheels only.
    _run([*pip, "-c", pins, "--only-binary", "pybullet,pybullet-arm64", "-e", target])
    if "sim" in extras:
        _run([*pip, "--no-deps", "-r", ROOT / "requirements" / "no-deps.txt"])


def install_here(simulator: bool = True) -> None:
    """Install the kit and its pins into the running Python, no venv (a Colab runtime, a conda env).
    The lessons' needs only, no test tools: a notebook front-end is already there."""
    _install(sys.executable, pins_for(sys.version_info[:2]), ["sim"] if simulator else [])


def _has_simulator(python: Path) -> bool:
    return subprocess.run([str(python), "-c", "import pybullet_data"], capture_output=True).returncode == 0


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="kit.py", description="set up the kit, then reproduce or test")
    ap.add_argument("command", choices=["setup", "reproduce", "test", "lint", "install-here"])
    ap.add_argument("--venv", default=".venv", help="the virtual environment (default .venv)")
    ap.add_argument("--no-simulator", action="store_true", help="install without pybullet and qibullet")
    ap.add_argument(
        "--with-ray", action="store_true", help="also install Ray, the sweeps' engine (`test` always does)"
    )
    ap.add_argument("pytest_args", nargs="*", help="for `test`: arguments passed on to pytest (after --)")
    args = ap.parse_args(argv)
    if args.command == "install-here":
        install_here(simulator=not args.no_simulator)
        return
    python = setup(
        ROOT / args.venv, simulator=not args.no_simulator, ray=args.with_ray or args.command == "test"
    )
    cli = [python, "-m", "bodyimage_lite.cli"]
    if args.command == "setup":
        return
    if _has_simulator(python):
        # Shows where SoftBank's licence lies and asks for acceptance (or BODYIMAGE_ACCEPT_PEPPER_LICENSE=1).
        _run([*cli, "setup-pepper"])
    else:
        print(
            "no pybullet in this environment: Pepper's meshes are not installed (the simulator's lessons "
            "will say so)",
            flush=True,
        )
    if args.command in ("lint", "test"):
        _run([python, "-m", "ruff", "format", "--check", "."])
        _run([python, "-m", "ruff", "check", "."])
    if args.command == "test":
        _run([python, "-m", "pytest", *args.pytest_args], env={**os.environ, "BODYIMAGE_FAST": "1"})
    elif args.command == "reproduce":
        _run([*cli, "reproduce", "--profile", "quick"])


if __name__ == "__main__":
    main()
