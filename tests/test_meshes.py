"""Installing Pepper's meshes (bodyimage_lite.meshes): the licence first, an installer Python found or
installed with consent, qibullet's own installer run into a fresh home; the lessons' offer_meshes."""

import io
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from bodyimage_lite import meshes
from bodyimage_lite.meshes import setup_pepper
from bodyimage_lite.simulator import PepperSetupError


class FakeTerminal(io.StringIO):
    def isatty(self):
        return True


def test_installed_already_means_nothing_to_do():
    out = io.StringIO()
    setup_pepper(stdout=out)
    assert "already installed" in out.getvalue()


def test_non_interactive_without_acceptance_stops_and_says_how(monkeypatch):
    monkeypatch.setattr(meshes, "meshes_installed", lambda: False)
    monkeypatch.delenv(meshes.ACCEPT_ENV, raising=False)
    with pytest.raises(PepperSetupError) as e:
        setup_pepper(stdin=io.StringIO(""), stdout=io.StringIO())
    msg = str(e.value)
    assert "accept_license=True" in msg and "BODYIMAGE_ACCEPT_PEPPER_LICENSE=1" in msg
    assert e.value.setting == "accept_license"  # the command line adds --accept-license
    assert str(meshes.license_path()) in msg and Path(meshes.license_path()).exists()


def test_terminal_prompt_shows_the_licence_and_no_means_no(monkeypatch):
    monkeypatch.setattr(meshes, "meshes_installed", lambda: False)
    monkeypatch.delenv(meshes.ACCEPT_ENV, raising=False)
    out = io.StringIO()
    with pytest.raises(PepperSetupError, match="not accepted"):
        setup_pepper(stdin=FakeTerminal("n\n"), stdout=out)
    assert "LICENSE" in out.getvalue() and "[y/N]" in out.getvalue()


def test_no_usable_interpreter_lists_the_ways_to_get_one(monkeypatch, tmp_path):
    monkeypatch.setattr(meshes, "meshes_installed", lambda: False)
    monkeypatch.setenv("PATH", str(tmp_path))
    monkeypatch.setenv("PYENV_ROOT", str(tmp_path))
    monkeypatch.delenv(meshes.INTERPRETER_ENV, raising=False)
    with pytest.raises(PepperSetupError) as e:
        setup_pepper(accept_license=True, stdout=io.StringIO())
    msg = str(e.value)
    assert "3.5-3.9" in msg and "pyenv install" in msg and meshes.INTERPRETER_ENV in msg


def test_a_named_interpreter_that_is_not_39_is_refused(monkeypatch):
    monkeypatch.setattr(meshes, "meshes_installed", lambda: False)
    monkeypatch.setenv(meshes.INTERPRETER_ENV, sys.executable)  # this is 3.11
    with pytest.raises(PepperSetupError, match=r"not a Python 3.5-3.9"):
        setup_pepper(accept_license=True, stdout=io.StringIO())


@pytest.mark.skipif(meshes.find_installer_python() is None, reason="no Python 3.5-3.9 on this machine")
def test_real_install_into_a_fresh_home(tmp_path):
    """qibullet's own installer, run under an older Python, into an empty home; then qibullet's check."""
    env = dict(os.environ, HOME=str(tmp_path), BODYIMAGE_ACCEPT_PEPPER_LICENSE="1")
    code = "from bodyimage_lite.meshes import setup_pepper, meshes_installed; setup_pepper(); print(meshes_installed())"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().endswith("True")
    folder = tmp_path / ".qibullet" / "1.4.3"
    assert (folder / "pepper.urdf").exists() and (folder / "meshes").is_dir()
    again = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert "already installed" in again.stdout


def _no_interpreter_anywhere(monkeypatch, tmp_path):
    """PATH with uv only, no pyenv, an empty uv folder: no 3.5-3.9 interpreter to be found."""
    monkeypatch.setattr(meshes, "meshes_installed", lambda: False)
    uv_dir = tmp_path / "bin"
    uv_dir.mkdir()
    (uv_dir / "uv").symlink_to(meshes._uv())
    monkeypatch.setenv("PATH", str(uv_dir))
    monkeypatch.setenv("PYENV_ROOT", str(tmp_path / "no-pyenv"))
    monkeypatch.setenv("UV_PYTHON_INSTALL_DIR", str(tmp_path / "uv-pythons"))
    monkeypatch.delenv(meshes.INTERPRETER_ENV, raising=False)
    monkeypatch.delenv(meshes.INSTALL_ENV, raising=False)


def test_an_interpreter_that_only_uv_knows_is_found(monkeypatch, tmp_path):
    """A Python 3.9 among uv's own installs (PATH and pyenv empty) is found through `uv python find`."""
    have = meshes.find_installer_python()
    if have is None or meshes._version_of(have) != (3, 9):
        pytest.skip("no Python 3.9 on this machine to lay out as uv's")
    _no_interpreter_anywhere(monkeypatch, tmp_path)
    prefix = Path(
        subprocess.run(
            [have, "-c", "import sys; print(sys.prefix)"], capture_output=True, text=True
        ).stdout.strip()
    )
    managed = tmp_path / "uv-pythons" / "cpython-3.9.99-linux-x86_64-gnu"
    try:  # uv's layout: <dir>/cpython-<version>-<platform>/bin/python3.9; hard links cost no space
        shutil.copytree(prefix, managed, copy_function=os.link, symlinks=True)
    except OSError:
        pytest.skip("cannot hard-link the interpreter into a temporary folder here")
    found = meshes.find_installer_python()
    assert found is not None and Path(found).is_relative_to(managed)
    assert meshes._version_of(found) == (3, 9)


def test_no_interpreter_and_no_consent_says_what_uv_would_download(monkeypatch, tmp_path):
    _no_interpreter_anywhere(monkeypatch, tmp_path)
    assert meshes.find_installer_python() is None
    out = io.StringIO()
    with pytest.raises(PepperSetupError) as e:
        setup_pepper(accept_license=True, stdin=FakeTerminal("n\n"), stdout=out)
    said = out.getvalue()
    assert "uv python install 3.9" in said and str(tmp_path / "uv-pythons") in said and "[y/N]" in said
    assert e.value.setting == "install_python" and "BODYIMAGE_INSTALL_PYTHON=1" in str(e.value)
    assert not (tmp_path / "uv-pythons").exists()  # nothing downloaded without consent


def test_with_consent_uv_installs_one_or_says_why_not(monkeypatch, tmp_path):
    """Where the download is reachable uv installs 3.9 into the temporary folder; where not, a clear error."""
    _no_interpreter_anywhere(monkeypatch, tmp_path)
    out = io.StringIO()
    try:
        found = meshes.install_installer_python(consent=True, stdout=out)
    except PepperSetupError as e:
        assert "uv could not install Python 3.9" in str(e) and "pyenv install 3.9" in str(e)
    else:
        assert meshes._version_of(found) == (3, 9) and Path(found).is_relative_to(tmp_path)
    assert "Installing one with uv" in out.getvalue()


def test_the_lessons_cell_shows_the_licence_text_and_asks_again_after_a_no(monkeypatch):
    monkeypatch.setattr(meshes, "meshes_installed", lambda: False)
    monkeypatch.delenv(meshes.ACCEPT_ENV, raising=False)
    questions = []

    def say_no(question):
        questions.append(question)
        return "n"

    for _ in range(2):  # the same cell, run twice: asked both times
        out = io.StringIO()
        assert meshes.offer_meshes(say_no, stdout=out) is None
        text = out.getvalue()
        assert "END USER LICENSE AGREEMENT" in text and "SOFTBANK ROBOTICS" in text  # the text, not a path
        assert text.index("END USER LICENSE") < text.index("Not accepted")
        assert "Run this cell again to be asked again" in text
    assert len(questions) == 2 and all("[y/N]" in q for q in questions)


def test_the_lessons_cell_is_silent_where_the_meshes_are_installed():
    out = io.StringIO()
    assert meshes.offer_meshes(lambda q: pytest.fail(f"asked {q!r}"), stdout=out) == meshes.resources_folder()
    assert out.getvalue() == ""
