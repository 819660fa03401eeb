"""The kit's two commands on any platform, make or not: ``python kit.py reproduce`` and ``python kit.py test``.

Run it with the Python you want the kit on (3.11, 3.12 or 3.13): it makes ``.venv`` with that Python,
installs the exact pins for it (``requirements/py3.X.txt``, written by ``python tools/pins.py``), the
kit itself, and Pepper's meshes after you accept SoftBank's licence; then runs the command. On Linux and
macOS ``make reproduce`` and ``make test`` call it; on Windows::

    py -3.13 kit.py reproduce
    py -3.13 kit.py test

Commands: ``setup`` (install only), ``reproduce``, ``test``, ``lint``; ``install-here`` installs into the
running Python with no venv (the lessons' Colab cell, ``notebooks/colab_cell.py``): there it keeps every
package already installed within the kit's supported range (``pyproject.toml``: a Colab runtime, a conda
env, a JupyterHub keep their torch, numpy and widgets) and installs only what is missing, at its pin.
On Linux x86-64 without an NVIDIA GPU, ``setup`` takes torch's CPU build from PyTorch's CPU index (about
3 GB less than PyPI's CUDA build), and PyPI's build with a one-line note when that index cannot be
reached (``--torch pypi`` always takes PyPI's, ``--torch cpu`` insists on the CPU build). ``--venv DIR`` keeps one
environment per Python side by side (``--venv .venv-3.13``); ``--with-ray`` adds Ray, the sweeps'
distributed engine (``test`` installs it, the tests start a local Ray cluster); ``--no-simulator`` installs the kit
without pybullet and qibullet (for a platform without a pybullet wheel: the lessons that read data sets
made elsewhere still run). A second run reinstalls nothing unless the pins changed.

This file uses the standard library only: it runs before anything is installed.
"""

from __future__ import annotations

import argparse
import hashlib
import importlib.metadata as metadata
import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import tomllib
import venv
from pathlib import Path

try:  # requirement ranges and markers: packaging where it is installed, else pip's own copy of it
    from packaging.requirements import Requirement
except ImportError:  # pragma: no cover - a bare venv has pip's copy only
    from pip._vendor.packaging.requirements import Requirement

ROOT = Path(__file__).resolve().parent
SUPPORTED = ((3, 11), (3, 12), (3, 13))
# torch's CPU-only builds (Linux x86-64): PyPI's Linux torch is the CUDA build, a venv about 3.7 GB larger (docs/platforms.md).
TORCH_CPU_INDEX = "https://download.pytorch.org/whl/cpu"
TORCH_CHOICES = ("auto", "cpu", "pypi")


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


def _version_in(python: Path, package: str) -> str | None:
    """The version of ``package`` installed in ``python``'s environment, or None."""
    code = f"import importlib.metadata as m\ntry: print(m.version({package!r}))\nexcept m.PackageNotFoundError: pass"
    out = subprocess.run([str(python), "-c", code], capture_output=True, text=True)
    return out.stdout.strip() or None


def _venv_version(python: Path) -> tuple[int, int] | None:
    out = subprocess.run(
        [str(python), "-c", "import sys; print(*sys.version_info[:2])"], capture_output=True, text=True
    )
    return tuple(int(x) for x in out.stdout.split()) if out.returncode == 0 else None


def setup(venv_dir: Path, simulator: bool = True, ray: bool = False, torch: str = "auto") -> Path:
    """Make ``venv_dir`` with this Python and install the pinned environment; return its interpreter.
    ``ray``: also the sweeps' engine (the ``ray`` extra), which the tests need and the main job does not.
    ``torch``: ``auto`` (the CPU build where :func:`wants_cpu_torch`), ``cpu`` or ``pypi``."""
    version = sys.version_info[:2]
    pins = pins_for(version)
    if torch not in TORCH_CHOICES:
        raise KitError(f"--torch must be one of {', '.join(TORCH_CHOICES)}; got {torch!r}")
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
    if torch != "auto":
        digest.update(f"torch {torch}".encode())
    # The stamp: the digest, then the optional extras installed beside it (kept once installed).
    have, *installed = stamp.read_text().split("\n") if stamp.exists() else [""]
    wanted = set(installed) | ({"ray"} if ray else set())
    if have == digest.hexdigest() and wanted <= set(installed):
        stamp.touch()  # make compares its date with the pins'
        return python
    has_torch = _version_in(python, "torch")
    pinned = pinned_version(pins, "torch")
    if (torch == "cpu" or (torch == "auto" and wants_cpu_torch())) and (has_torch or "").split("+")[
        0
    ] != pinned:
        install_cpu_torch(python, pins, required=torch == "cpu")
    _install(python, pins, ["dev", *(["sim"] if simulator else []), *sorted(wanted)])
    stamp.write_text("\n".join([digest.hexdigest(), *sorted(wanted)]))
    return python


def _pip(python) -> list:
    return [python, "-m", "pip", "install", "--disable-pip-version-check", "--progress-bar", "off"]


def _install(python, pins: Path, extras: list[str]) -> None:
    """The kit, editable, with ``extras`` under the pins; then qibullet without its dependencies."""
    target = f"{ROOT}[{','.join(extras)}]" if extras else str(ROOT)
    # A pybullet build from source takes 15 minutes and fails on recent macOS: wheels only.
    _run([*_pip(python), "-c", pins, "--only-binary", "pybullet,pybullet-arm64", "-e", target])
    if "sim" in extras:
        _run([*_pip(python), "--no-deps", "-r", ROOT / "requirements" / "no-deps.txt"])


def has_nvidia_gpu() -> bool:
    """An NVIDIA driver on this machine (its /proc entry, or nvidia-smi on PATH)."""
    return Path("/proc/driver/nvidia").exists() or shutil.which("nvidia-smi") is not None


def wants_cpu_torch(system: str | None = None, machine: str | None = None, gpu: bool | None = None) -> bool:
    """True on Linux x86-64 without an NVIDIA GPU: there PyPI's torch is the CUDA build, whose libraries
    (a venv 3.7 GB larger) such a machine never uses. macOS, Windows and Linux aarch64 get a CPU build from PyPI."""
    system = system or platform.system()
    machine = (machine or platform.machine()).lower()
    return (
        system == "Linux"
        and machine in ("x86_64", "amd64")
        and not (has_nvidia_gpu() if gpu is None else gpu)
    )


def pinned_version(pins: Path, name: str) -> str:
    """The version ``pins`` gives ``name`` (``name==version`` at a line's start)."""
    m = re.search(rf"^{re.escape(name)}==([^\s;]+)", pins.read_text(), flags=re.MULTILINE)
    if m is None:
        raise KitError(f"{pins.name} has no pin for {name}; run  python tools/pins.py")
    return m.group(1)


def install_cpu_torch(
    python, pins: Path, required: bool = False, index: str = TORCH_CPU_INDEX, version: str | None = None
) -> bool:
    """torch at its pin (or ``version``) from PyTorch's CPU index, before the rest (whose pins then keep
    it). Returns True when it came from there; when the index cannot be reached or lacks the version,
    says so in one line and returns False (PyPI's build follows), or, ``required``, stops with the reason."""
    version = version or pinned_version(pins, "torch")
    cmd = [*_pip(python), "--no-deps", "--index-url", index, "--timeout", "15", "--retries", "1"]
    print(f"$ pip install torch=={version} (CPU build, {index})", flush=True)
    done = subprocess.run(
        [str(c) for c in [*cmd, f"torch=={version}"]], cwd=ROOT, capture_output=True, text=True
    )
    if done.returncode == 0:
        return True
    reason = _pip_failure(done.stderr)
    if required:
        raise KitError(f"torch's CPU build could not be installed from {index}: {reason}")
    print(
        f"note: torch's CPU build could not be had from {index} ({reason}); installing PyPI's build "
        "(with CUDA libraries, a venv about 3.7 GB larger)",
        flush=True,
    )
    return False


def _pip_failure(stderr: str) -> str:
    """pip's reason for a failed install, in a few words: unreachable, or its first error line."""
    if re.search(r"NewConnectionError|Failed to establish|connection broken|timed out", stderr):
        return "the index could not be reached"
    errors = [line for line in stderr.splitlines() if line.startswith("ERROR:")]
    return (errors or stderr.strip().splitlines() or ["no output"])[0][:160]


def _norm(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def supported_ranges(simulator: bool = True) -> list[Requirement]:
    """The kit's direct needs with their supported ranges, from pyproject.toml (``dependencies`` and, with
    ``simulator``, the ``sim`` extra), those whose markers hold on this Python and platform."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    lines = project["dependencies"] + (project["optional-dependencies"]["sim"] if simulator else [])
    reqs = [Requirement(line) for line in lines]
    return [r for r in reqs if r.marker is None or r.marker.evaluate()]


def plan_runtime(requirements, installed: dict, pins: dict) -> dict:
    """What ``install-here`` does with a runtime's packages: {"keep": [name==version of each direct need
    installed within its range], "install": [each missing one's pin], "replace": [(name, old, pin) of
    each installed outside its range], "constraints": [lines]}.

    ``installed``: {normalised name: version} of the runtime; ``pins``: {normalised name: pin line}.
    The constraints pin every package the kit could install to the version the runtime has, so that pip
    changes nothing it keeps; a package it lacks (or must replace) gets the kit's pin.
    """
    keep, install, replace, out_of_range = [], [], [], set()
    for r in requirements:
        name, have = _norm(r.name), installed.get(_norm(r.name))
        if have is None:
            install.append(pins.get(name, str(r)).split(";")[0].strip())
        elif r.specifier.contains(have, prereleases=True):
            keep.append(f"{r.name}=={have}")
        else:
            out_of_range.add(name)
            replace.append((r.name, have, pins.get(name, str(r)).split(";")[0].strip()))
    constraints = [
        f"{name}=={installed[name]}" if name in installed and name not in out_of_range else line
        for name, line in sorted(pins.items())
    ]
    return {"keep": keep, "install": install, "replace": replace, "constraints": constraints}


def _pin_lines(pins: Path) -> dict:
    """{normalised name: its pin line (with its marker)} of a requirements file."""
    lines = {}
    for line in pins.read_text().splitlines():
        m = re.match(r"([A-Za-z0-9][A-Za-z0-9._-]*)==", line)
        if m:
            lines[_norm(m.group(1))] = line
    return lines


def _installed() -> dict:
    """{normalised name: version} of the running Python's packages, the kit itself left out."""
    return {
        _norm(d.metadata["Name"]): d.version
        for d in metadata.distributions()
        if d.metadata["Name"] and _norm(d.metadata["Name"]) != "bodyimage-lite"
    }


def replaced_while_imported(imported, changed, modules: dict) -> list[str]:
    """The changed distributions (normalised names) that provide a module the kernel had imported:
    those for which the runtime must restart. ``modules``: {top-level module: [distribution names]},
    as ``importlib.metadata.packages_distributions()`` gives it."""
    return sorted({_norm(d) for m in imported for d in modules.get(m, ())} & set(changed))


def install_here(simulator: bool = True, imported: tuple = ()) -> dict:
    """Install the kit into the running Python, no venv (a Colab runtime, a conda env, a JupyterHub),
    keeping each package already there within the kit's range (:func:`plan_runtime`). The lessons'
    needs only, no test tools: a notebook front-end is already there. Prints what it installed, kept
    and replaced; ``imported``: the top-level modules the calling kernel has imported, so that it asks
    for a restart only when one of them was replaced. Returns the plan."""
    pins = pins_for(sys.version_info[:2])
    before = _installed()
    plan = plan_runtime(supported_ranges(simulator), before, _pin_lines(pins))
    with tempfile.TemporaryDirectory() as tmp:
        constraints = Path(tmp) / "constraints.txt"
        constraints.write_text("\n".join(plan["constraints"]) + "\n")
        _install(sys.executable, constraints, ["sim"] if simulator else [])
    after = _installed()
    changed = sorted(n for n in before if n in after and after[n] != before[n])
    added = sorted(set(after) - set(before))
    print(f"kept ({len(plan['keep'])}): {', '.join(plan['keep']) or 'none'}")
    print(f"installed ({len(added)}): {', '.join(f'{n}=={after[n]}' for n in added) or 'none'}")
    if changed:
        print(f"replaced ({len(changed)}): {', '.join(f'{n} {before[n]} -> {after[n]}' for n in changed)}")
    stale = replaced_while_imported(imported, changed, metadata.packages_distributions())
    if stale:
        print(
            f"restart the runtime (Colab: Runtime > Restart session), then run this cell again: "
            f"{', '.join(stale)} changed while this kernel had it imported"
        )
    return plan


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
    ap.add_argument(
        "--torch",
        default="auto",
        choices=TORCH_CHOICES,
        help="torch's build in the venv: auto (the CPU build on Linux x86-64 without an NVIDIA GPU, "
        "PyPI's elsewhere or when PyTorch's CPU index cannot be reached), cpu, pypi",
    )
    ap.add_argument(
        "--imported",
        default="",
        help="install-here: the calling kernel's imported modules, comma-separated (for the restart note)",
    )
    ap.add_argument("pytest_args", nargs="*", help="for `test`: arguments passed on to pytest (after --)")
    args = ap.parse_args(argv)
    if args.command == "install-here":
        install_here(simulator=not args.no_simulator, imported=tuple(filter(None, args.imported.split(","))))
        return
    python = setup(
        ROOT / args.venv,
        simulator=not args.no_simulator,
        ray=args.with_ray or args.command == "test",
        torch=args.torch,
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
