"""kit.py, the set-up behind the two commands: which pins for which Python, and its refusals."""

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
spec = importlib.util.spec_from_file_location("kit", ROOT / "kit.py")
kit = importlib.util.module_from_spec(spec)
spec.loader.exec_module(kit)


def test_each_supported_python_has_its_pins_and_no_other_does():
    for version in kit.SUPPORTED:
        pins = kit.pins_for(version)
        assert pins.exists() and "torch==2.13.0" in pins.read_text()
    with pytest.raises(kit.KitError, match=r"Python 3.14; the kit is pinned for Python 3.11, 3.12, 3.13"):
        kit.pins_for((3, 14))


def test_the_pins_choose_one_pybullet_build_by_markers():
    for version in kit.SUPPORTED:
        text = kit.pins_for(version).read_text()
        assert "pybullet-arm64==3.2.8" in text
        assert ("pybullet==3.2.7" in text) == (version == (3, 11))
    assert "qibullet==1.4.6" in (ROOT / "requirements" / "no-deps.txt").read_text()


def test_a_venv_of_another_python_is_refused_with_the_way_out(tmp_path):
    venv = tmp_path / ".venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    other = (3, 12) if sys.version_info[:2] != (3, 12) else (3, 13)
    code = (
        f"import sys, importlib.util; spec = importlib.util.spec_from_file_location('kit', {str(ROOT / 'kit.py')!r}); "
        "kit = importlib.util.module_from_spec(spec); spec.loader.exec_module(kit); "
        f"kit.sys.version_info = {other!r} + (0, 'final', 0); kit.setup(__import__('pathlib').Path({str(venv)!r}))"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode != 0
    assert f"holds Python {sys.version_info[0]}.{sys.version_info[1]}, not {other[0]}.{other[1]}" in r.stderr
    assert f"VENV=.venv-{other[0]}.{other[1]}" in r.stderr
