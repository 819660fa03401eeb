"""Installing Pepper's meshes (SoftBank's licence first) on any Python, 3.11 included.

qibullet 1.4.6 ships the meshes encrypted; its unlocking installers are compiled for
Python 2.7 and 3.5-3.9 only. On a newer Python we run qibullet's own installer with an
older interpreter (``BODYIMAGE_INSTALLER_PYTHON``, PATH, pyenv, or one uv finds), and where there
is none, with the user's consent, one that uv installs. Whether they are installed:
:func:`meshes_installed`; whether the simulator itself is here: :mod:`bodyimage_lite.simulator`.

Standard library only: the lessons' first cell (``notebooks/colab_cell.py``) imports it.
"""

from __future__ import annotations

import contextlib
import glob
import io
import os
import shutil
import subprocess
import sys
from pathlib import Path

from bodyimage_lite.simulator import PepperSetupError, quiet_stdout_fd, require_simulator, simulator_missing

ACCEPT_ENV = "BODYIMAGE_ACCEPT_PEPPER_LICENSE"
INTERPRETER_ENV = "BODYIMAGE_INSTALLER_PYTHON"
INSTALL_ENV = "BODYIMAGE_INSTALL_PYTHON"  # consent to `uv python install 3.9` without a question
UV_REQUEST = ">=3.5,<3.10"
UV_INSTALL = "3.9"
SUPPORTED = ((3, 5), (3, 6), (3, 7), (3, 8), (3, 9))


def _qibullet_paths() -> tuple[Path, Path]:
    with quiet_stdout_fd():
        import qibullet

    data = Path(qibullet.__file__).parent / "robot_data"
    return data, data / "LICENSE"


def license_path() -> Path:
    """Where SoftBank's licence for the meshes lies (inside the installed qibullet)."""
    return _qibullet_paths()[1]


def license_text() -> str:
    """SoftBank's licence for the meshes, as qibullet ships it (the text a user accepts or declines)."""
    return license_path().read_text(encoding="utf-8", errors="replace").strip()


def resources_folder() -> Path:
    """The folder qibullet loads Pepper from: ``~/.qibullet/<resources version>``."""
    with quiet_stdout_fd():
        from qibullet import tools

    return Path(tools._get_resources_folder())


def meshes_installed() -> bool:
    """qibullet's own check that URDFs and meshes are installed (its chatter silenced); False without it."""
    if simulator_missing():
        return False
    with quiet_stdout_fd():
        from qibullet import tools

    with contextlib.redirect_stdout(io.StringIO()):
        return bool(tools._check_resources_installed())


def _version_of(python: str) -> tuple[int, int] | None:
    try:
        out = subprocess.run(
            [python, "-c", "import sys; print('%d %d' % sys.version_info[:2])"],
            capture_output=True,
            text=True,
            timeout=30,
        )
    except (OSError, subprocess.TimeoutExpired):
        return None
    if out.returncode != 0:
        return None
    major, minor = out.stdout.split()
    return int(major), int(minor)


def _uv() -> str | None:
    """The uv executable: on PATH, or the one the ``uv`` package (a kit dependency) ships."""
    found = shutil.which("uv")
    if found:
        return found
    try:
        from uv import find_uv_bin

        return find_uv_bin()
    except (ImportError, FileNotFoundError):
        return None


def _uv_find(uv: str) -> str | None:
    """A 3.5-3.9 interpreter that ``uv python find`` knows (PATH, uv's own installs, Windows' registry)."""
    try:
        out = subprocess.run(
            [uv, "python", "find", "--no-project", UV_REQUEST],
            capture_output=True,
            text=True,
            timeout=60,
        )
    except (OSError, subprocess.TimeoutExpired):
        return None
    found = out.stdout.strip().splitlines()
    return found[-1] if out.returncode == 0 and found else None


def _pyenv_pythons() -> list[str]:
    """pyenv's (Linux, macOS) and pyenv-win's interpreters, newest minor first."""
    roots = [Path(os.environ.get("PYENV_ROOT", Path.home() / ".pyenv"))]
    roots.append(roots[0] / "pyenv-win")  # pyenv-win keeps its versions one folder down
    found = []
    for a, b in reversed(SUPPORTED):
        for root in roots:
            for exe in ("bin/python", "python.exe"):
                found += sorted(glob.glob(str(root / "versions" / f"{a}.{b}*" / exe)), reverse=True)
    return found


def find_installer_python() -> str | None:
    """An interpreter that qibullet's installers support (3.5-3.9), or None.

    Looks at ``BODYIMAGE_INSTALLER_PYTHON``, then python3.9..3.5 on PATH, then pyenv's versions, then
    asks uv (``uv python find``), which also knows uv's own installs and, on Windows, the registry.
    """
    named = os.environ.get(INTERPRETER_ENV)
    if named:
        if _version_of(named) in SUPPORTED:
            return named
        raise PepperSetupError(
            f"{INTERPRETER_ENV}={named} is not a Python 3.5-3.9 interpreter that runs; "
            "point it at one (e.g. ~/.pyenv/versions/3.9.18/bin/python) or unset it."
        )
    candidates = [shutil.which(f"python{a}.{b}") for a, b in reversed(SUPPORTED)]
    for c in [*candidates, *_pyenv_pythons()]:
        if c and _version_of(c) in SUPPORTED:
            return c
    uv = _uv()
    found = _uv_find(uv) if uv else None
    if found and _version_of(found) in SUPPORTED:
        return found
    return None


def _ask(question: str, stdin, stdout) -> bool:
    """A y/N question on a terminal; False where there is no terminal to ask."""
    if not (stdin is not None and hasattr(stdin, "isatty") and stdin.isatty()):
        return False
    stdout.write(question + " [y/N] ")
    stdout.flush()
    return stdin.readline().strip().lower() in ("y", "yes")


def install_installer_python(consent: bool = False, stdin=None, stdout=None) -> str:
    """Install a Python 3.9 with uv (after the user's consent); return its interpreter.

    Consent: ``consent=True``, ``BODYIMAGE_INSTALL_PYTHON=1``, or "y" at the terminal's question.
    """
    stdin = stdin or sys.stdin
    stdout = stdout or sys.stdout
    uv = _uv()
    if uv is None:
        raise PepperSetupError(_no_interpreter_message("uv is not installed either (pip install uv)."))
    where = subprocess.run([uv, "python", "dir"], capture_output=True, text=True).stdout.strip()
    what = (
        f"qibullet's mesh installer needs Python 3.5-3.9, and none was found. uv can install one:\n"
        f"  {uv} python install {UV_INSTALL}\n"
        f"downloads a standalone CPython {UV_INSTALL} build (the python-build-standalone project's release,\n"
        f"from GitHub) into {where or 'uv python dir'}; it changes no other Python and can be removed with\n"
        f"  uv python uninstall {UV_INSTALL}"
    )
    agreed = consent or os.environ.get(INSTALL_ENV, "") in ("1", "yes", "true", "y")
    if not agreed:
        stdout.write(what + "\n")
        if not _ask("Install it?", stdin, stdout):
            raise PepperSetupError(
                _no_interpreter_message(
                    f"To let the kit install one with uv: bodyimage setup-pepper --install-python "
                    f"(or {INSTALL_ENV}=1)."
                ),
                "install_python",
            )
    else:
        stdout.write(what.replace("uv can install one", "Installing one with uv") + "\n")
    stdout.flush()
    done = subprocess.run([uv, "python", "install", UV_INSTALL], capture_output=True, text=True)
    found = _uv_find(uv) if done.returncode == 0 else None
    if found is None:
        tail = "\n".join((done.stdout + done.stderr).strip().splitlines()[-4:])
        raise PepperSetupError(_no_interpreter_message(f"uv could not install Python {UV_INSTALL}:\n{tail}"))
    return found


def _no_interpreter_message(first: str) -> str:
    """What to do on this platform when no 3.5-3.9 interpreter can be found or installed."""
    if os.name == "nt":
        ways = (
            "  - install Python 3.9 from python.org (Windows installer), then run this again\n"
            "  - or with uv:  uv python install 3.9"
        )
    elif sys.platform == "darwin":
        ways = (
            "  - with uv:  uv python install 3.9\n"
            "  - with pyenv:  pyenv install 3.9  (Homebrew: brew install pyenv)"
        )
    else:
        ways = (
            "  - with uv:  uv python install 3.9\n"
            "  - with pyenv:  pyenv install 3.9  (it is then found by itself)\n"
            "  - or put python3.9 on PATH (your distribution's package, or conda)"
        )
    return (
        f"{first}\nqibullet's mesh installer runs only on Python 3.5-3.9. Any one of these works:\n{ways}\n"
        f"  - name one:  {INTERPRETER_ENV}=/path/to/python3.9 bodyimage setup-pepper"
    )


def _ask_acceptance(accept: bool, stdin=None, stdout=None) -> None:
    stdin = stdin or sys.stdin
    stdout = stdout or sys.stdout
    if accept or os.environ.get(ACCEPT_ENV, "") in ("1", "yes", "true", "y"):
        return
    where = license_path()
    if not (stdin is not None and hasattr(stdin, "isatty") and stdin.isatty()):
        raise PepperSetupError(
            "Pepper's meshes are under SoftBank Robotics' licence, which must be accepted first.\n"
            f"Read it: {where}\n"
            f"Then, in a non-interactive run, call setup_pepper(accept_license=True) or set {ACCEPT_ENV}=1.",
            "accept_license",
        )
    question = f"Pepper's meshes are under SoftBank Robotics' end-user licence:\n  {where}\nDo you accept it?"
    if not _ask(question, stdin, stdout):
        raise PepperSetupError("Licence not accepted: Pepper's meshes were not installed.")


def _run_installer(python: str | None, installers: Path, target: Path) -> bool:
    code = (
        "import sys; sys.path.insert(0, %r)\n"
        "import meshes_installer_%d%d as m\n"
        "sys.exit(0 if m._install_meshes(%r, agreement=True) else 1)\n"
    )
    if python is None:  # this interpreter is supported: run in-process
        major, minor = sys.version_info[:2]
        sys.path.insert(0, str(installers))
        try:
            mod = __import__(f"meshes_installer_{major}{minor}")
            with contextlib.redirect_stdout(io.StringIO()):  # it prints the whole licence again
                return bool(mod._install_meshes(str(target), agreement=True))
        finally:
            sys.path.remove(str(installers))
    major, minor = _version_of(python)
    out = subprocess.run(
        [python, "-c", code % (str(installers), major, minor, str(target))],
        capture_output=True,
        text=True,
    )
    if out.returncode != 0:
        tail = "\n".join((out.stdout + out.stderr).strip().splitlines()[-5:])
        raise PepperSetupError(f"qibullet's installer failed under {python}:\n{tail}")
    return True


def setup_pepper(accept_license: bool = False, install_python: bool = False, stdin=None, stdout=None) -> Path:
    """Install Pepper's meshes and URDFs where qibullet looks for them; return that folder.

    Does nothing when they are already installed. Asks for SoftBank's licence first; then finds a
    Python 3.5-3.9 for qibullet's installer or, with consent (``install_python``), installs one with uv.
    """
    stdout = stdout or sys.stdout
    require_simulator("Installing Pepper's meshes")
    if meshes_installed():
        stdout.write(f"Pepper's meshes are already installed in {resources_folder()}\n")
        return resources_folder()
    _ask_acceptance(accept_license, stdin=stdin, stdout=stdout)
    data, _ = _qibullet_paths()
    installers = data / "installers"
    if sys.version_info[:2] in SUPPORTED:
        python = None
    else:
        python = find_installer_python()
        if python is None:
            python = install_installer_python(install_python, stdin=stdin, stdout=stdout)
    target = resources_folder()
    target.mkdir(parents=True, exist_ok=True)
    how = f"qibullet's installer under {python}" if python else "qibullet's installer"
    stdout.write(f"Installing Pepper's meshes into {target} ({how}) ...\n")
    if not _run_installer(python, installers, target):
        raise PepperSetupError("qibullet's installer did not extract the meshes (see its output above).")
    for urdf in data.glob("*.urdf"):
        shutil.copy2(urdf, target)
    if not meshes_installed():
        raise PepperSetupError(
            f"qibullet still does not find its resources in {target}; remove that folder and retry."
        )
    stdout.write("Pepper's meshes are installed.\n")
    return target


def setup_pepper_asking(ask=input, stdout=None) -> Path | None:
    """:func:`setup_pepper` for a notebook, where there is no terminal: ``ask(question)`` gets each answer.

    Asks for SoftBank's licence and, only where no Python 3.5-3.9 is found, whether uv may install one.
    Returns the meshes' folder, or None when the user declined (and says what then does not run).
    """
    stdout = stdout or sys.stdout
    if meshes_installed():
        return setup_pepper(stdout=stdout)
    require_simulator("Installing Pepper's meshes")
    yes = ("y", "yes")
    stdout.write(
        f"Pepper's meshes are under SoftBank Robotics' end-user licence ({license_path()}):\n\n"
        f"{license_text()}\n\n"
    )
    if ask("Do you accept SoftBank Robotics' licence above? [y/N] ").strip().lower() not in yes:
        stdout.write(
            "Not accepted: Pepper's meshes are not installed (lessons 02, 06 and 07 need them). "
            "Run this cell again to be asked again.\n"
        )
        return None
    install = False
    if sys.version_info[:2] not in SUPPORTED and find_installer_python() is None:
        stdout.write(
            "qibullet's mesh installer needs Python 3.5-3.9, and none is here. uv can download a standalone\n"
            f"CPython {UV_INSTALL} (python-build-standalone, from GitHub) for it; nothing else changes.\n"
        )
        install = ask(f"Install Python {UV_INSTALL} with uv? [y/N] ").strip().lower() in yes
        if not install:
            stdout.write(
                "Not installed: " + _no_interpreter_message("no Python 3.5-3.9 for the installer.") + "\n"
            )
            return None
    return setup_pepper(accept_license=True, install_python=install, stdout=stdout)


def offer_meshes(ask=input, stdout=None) -> Path | None:
    """The lessons' first cell: while the simulator is here and Pepper's meshes are not, show SoftBank's
    licence in full and ask (:func:`setup_pepper_asking`), so that a student who declined is asked again
    by the same cell; with ``BODYIMAGE_ACCEPT_PEPPER_LICENSE=1`` the licence counts as accepted. Says
    nothing where the meshes are installed or there is no simulator (those lessons then say what they
    need). Returns the meshes' folder, or None."""
    if simulator_missing():
        return None
    if meshes_installed():
        return resources_folder()
    if os.environ.get(ACCEPT_ENV, "") in ("1", "yes", "true", "y"):
        return setup_pepper(accept_license=True, stdout=stdout)
    return setup_pepper_asking(ask, stdout=stdout)
