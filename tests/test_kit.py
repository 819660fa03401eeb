"""kit.py, the set-up behind the two commands: which pins for which Python, and its refusals."""

import importlib.util
import re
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


def _pins(*lines):
    return {kit._norm(line.split("==")[0]): line for line in lines}


def test_a_runtime_keeps_what_is_in_range_and_gets_only_what_is_missing():
    reqs = [kit.Requirement(r) for r in ("torch>=2.11", "numpy>=2.1", "ipywidgets>=7.7,<9", "uv")]
    pins = _pins("torch==2.13.0", "numpy==2.4.6", "ipywidgets==8.1.9", "uv==0.13.15", "filelock==3.20.0")
    colab = {"torch": "2.11.0+cu128", "numpy": "2.1.3", "ipywidgets": "7.7.1", "filelock": "3.19.1"}
    plan = kit.plan_runtime(reqs, colab, pins)
    assert plan["keep"] == ["torch==2.11.0+cu128", "numpy==2.1.3", "ipywidgets==7.7.1"]
    assert plan["install"] == ["uv==0.13.15"] and plan["replace"] == []
    # every package the kit could install is held where the runtime has it: pip changes none of them
    assert set(plan["constraints"]) == {
        "torch==2.11.0+cu128",
        "numpy==2.1.3",
        "ipywidgets==7.7.1",
        "filelock==3.19.1",
        "uv==0.13.15",
    }


def test_a_package_outside_its_range_is_replaced_by_its_pin():
    reqs = [kit.Requirement(r) for r in ("numpy>=2.1", "ipywidgets>=7.7,<9")]
    pins = _pins("numpy==2.4.6 ; python_version >= '3.11'", "ipywidgets==8.1.9")
    plan = kit.plan_runtime(reqs, {"numpy": "1.26.4", "ipywidgets": "9.0.0"}, pins)
    assert plan["keep"] == []
    assert plan["replace"] == [
        ("numpy", "1.26.4", "numpy==2.4.6"),
        ("ipywidgets", "9.0.0", "ipywidgets==8.1.9"),
    ]
    assert "numpy==2.4.6 ; python_version >= '3.11'" in plan["constraints"]


def test_the_supported_ranges_are_pyprojects_and_admit_colab_and_the_pins():
    ranges = {kit._norm(r.name): r.specifier for r in kit.supported_ranges()}
    assert {"torch", "numpy", "ipywidgets", "matplotlib", "scikit-learn", "uv"} <= set(ranges)
    colab = dict(
        line.split("==")
        for line in (ROOT / "requirements" / "colab-runtime.txt").read_text().splitlines()
        if line and not line.startswith("#")
    )
    pins = kit._pin_lines(kit.pins_for(sys.version_info[:2]))
    for name, spec in ranges.items():
        if name in colab:  # Colab's version is the range's lower end, and in range
            assert spec.contains(colab[name]), (name, colab[name])
        assert spec.contains(pins[name].split("==")[1].split(";")[0].strip()), name
    assert not ranges["ipywidgets"].contains("9.0")


def test_the_cpu_build_is_chosen_on_linux_x86_without_an_nvidia_gpu_only():
    assert kit.wants_cpu_torch("Linux", "x86_64", gpu=False)
    assert not kit.wants_cpu_torch("Linux", "x86_64", gpu=True)
    assert not kit.wants_cpu_torch("Linux", "aarch64", gpu=False)  # PyPI's aarch64 torch is a CPU build
    assert not kit.wants_cpu_torch("Darwin", "arm64", gpu=False)
    assert not kit.wants_cpu_torch("Windows", "AMD64", gpu=False)


def test_an_unreachable_cpu_index_falls_back_to_pypi_with_a_note(tmp_path, capsys):
    # port 9 on loopback: nothing listens, so pip is refused at once, as behind a closed network
    args = (sys.executable, kit.pins_for(sys.version_info[:2]))
    kw = dict(index="http://127.0.0.1:9/simple", version="0.0.1")
    assert kit.install_cpu_torch(*args, **kw) is False
    out = capsys.readouterr().out
    assert "note: torch's CPU build could not be had" in out and "installing PyPI's build" in out
    with pytest.raises(kit.KitError, match="CPU build could not be installed"):
        kit.install_cpu_torch(*args, required=True, **kw)


def _make_with(tmp_path, *pythons, broken=()):
    """``make which-python`` with a PATH of only these Pythons (links to real interpreters), and
    ``broken`` ones that fail as a pyenv shim of a version not active does (exit 127)."""
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir(parents=True)
    for name in pythons:
        (bin_dir / name).symlink_to(sys.executable)
    for name in broken:
        (bin_dir / name).write_text("#!/bin/sh\necho 'pyenv: command not found' >&2\nexit 127\n")
        (bin_dir / name).chmod(0o755)
    env = {"PATH": str(bin_dir), "HOME": str(tmp_path)}
    return subprocess.run(
        ["/usr/bin/make", "-s", "-C", str(ROOT), "which-python", f"VENV={tmp_path / 'no-venv'}"],
        capture_output=True,
        text=True,
        env=env,
    )


@pytest.mark.skipif(not Path("/usr/bin/make").exists(), reason="make is not installed")
def test_make_picks_the_newest_supported_python_on_path_or_says_what_to_install(tmp_path):
    assert _make_with(tmp_path, "python3.11", "python3.13", "python3.12").stdout.strip() == "python3.13"
    assert _make_with(tmp_path / "b", "python3.11", "python3.10").stdout.strip() == "python3.11"
    shim = _make_with(tmp_path / "s", "python3.11", broken=["python3.13"])
    assert shim.stdout.strip() == "python3.11", shim.stderr
    none = _make_with(tmp_path / "c", "python3.10")
    assert none.returncode != 0 and "no supported Python on PATH" in none.stderr
    assert "brew install python@3.13" in none.stderr


def test_environment_txt_pins_every_direct_dependency_as_the_pins_do():
    spec = importlib.util.spec_from_file_location("pins", ROOT / "tools" / "pins.py")
    pins = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(pins)
    text = (ROOT / "environment.txt").read_text()
    assert text == pins.environment_text(), "environment.txt is out of date: run  python tools/pins.py"
    lines = [line for line in text.splitlines() if line and not line.startswith("#")]
    assert lines and all(re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._-]*==[^\s=]+", line) for line in lines), lines
    pinned = kit.pins_for((3, 11)).read_text()
    for line in lines[:-1]:  # qibullet, the last, is pinned in requirements/no-deps.txt
        assert re.search(rf"^{re.escape(line)}( |$)", pinned, flags=re.M), line
    assert "torch==2.13.0" in lines and "pybullet==3.2.7" in lines and "qibullet==1.4.6" in lines


def test_a_restart_is_asked_for_only_when_an_imported_package_was_replaced():
    modules = {"numpy": ["numpy"], "sklearn": ["scikit-learn"], "uv": ["uv"]}
    assert kit.replaced_while_imported(["numpy", "sys"], ["numpy"], modules) == ["numpy"]
    assert kit.replaced_while_imported(["sklearn"], ["scikit-learn"], modules) == ["scikit-learn"]
    assert kit.replaced_while_imported(["numpy"], [], modules) == []  # kept: no restart
    assert kit.replaced_while_imported(["sys"], ["numpy"], modules) == []  # replaced, never imported
