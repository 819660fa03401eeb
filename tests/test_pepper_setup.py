import io
import os
import subprocess
import sys
from pathlib import Path

import pytest

from bodyimage_lite import pepper
from bodyimage_lite.pepper import PepperSetupError, setup_pepper


class FakeTerminal(io.StringIO):
    def isatty(self):
        return True


def test_installed_already_means_nothing_to_do():
    out = io.StringIO()
    setup_pepper(stdout=out)
    assert "already installed" in out.getvalue()


def test_non_interactive_without_acceptance_stops_and_says_how(monkeypatch):
    monkeypatch.setattr(pepper, "meshes_installed", lambda: False)
    monkeypatch.delenv(pepper.ACCEPT_ENV, raising=False)
    with pytest.raises(PepperSetupError) as e:
        setup_pepper(stdin=io.StringIO(""), stdout=io.StringIO())
    msg = str(e.value)
    assert "accept_license=True" in msg and "BODYIMAGE_ACCEPT_PEPPER_LICENSE=1" in msg
    assert e.value.setting == "accept_license"  # the command line adds --accept-license
    assert str(pepper.license_path()) in msg and Path(pepper.license_path()).exists()


def test_terminal_prompt_shows_the_licence_and_no_means_no(monkeypatch):
    monkeypatch.setattr(pepper, "meshes_installed", lambda: False)
    monkeypatch.delenv(pepper.ACCEPT_ENV, raising=False)
    out = io.StringIO()
    with pytest.raises(PepperSetupError, match="not accepted"):
        setup_pepper(stdin=FakeTerminal("n\n"), stdout=out)
    assert "LICENSE" in out.getvalue() and "[y/N]" in out.getvalue()


def test_no_usable_interpreter_lists_the_ways_to_get_one(monkeypatch, tmp_path):
    monkeypatch.setattr(pepper, "meshes_installed", lambda: False)
    monkeypatch.setenv("PATH", str(tmp_path))
    monkeypatch.setenv("PYENV_ROOT", str(tmp_path))
    monkeypatch.delenv(pepper.INTERPRETER_ENV, raising=False)
    with pytest.raises(PepperSetupError) as e:
        setup_pepper(accept_license=True, stdout=io.StringIO())
    msg = str(e.value)
    assert "3.5-3.9" in msg and "pyenv install" in msg and pepper.INTERPRETER_ENV in msg


def test_a_named_interpreter_that_is_not_39_is_refused(monkeypatch):
    monkeypatch.setattr(pepper, "meshes_installed", lambda: False)
    monkeypatch.setenv(pepper.INTERPRETER_ENV, sys.executable)  # this is 3.11
    with pytest.raises(PepperSetupError, match="not a Python 3.5-3.9"):
        setup_pepper(accept_license=True, stdout=io.StringIO())


@pytest.mark.skipif(pepper.find_installer_python() is None, reason="no Python 3.5-3.9 on this machine")
def test_real_install_into_a_fresh_home(tmp_path):
    """qibullet's own installer, run under an older Python, into an empty home; then qibullet's check."""
    env = dict(os.environ, HOME=str(tmp_path), BODYIMAGE_ACCEPT_PEPPER_LICENSE="1")
    code = "from bodyimage_lite.pepper import setup_pepper, meshes_installed; setup_pepper(); print(meshes_installed())"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().endswith("True")
    folder = tmp_path / ".qibullet" / "1.4.3"
    assert (folder / "pepper.urdf").exists() and (folder / "meshes").is_dir()
    again = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert "already installed" in again.stdout
