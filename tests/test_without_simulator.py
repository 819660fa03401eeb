"""Without pybullet and qibullet (a platform with no wheel): the kit imports, and what needs the
simulator says so at once, in words. The real environment is made by `.ci/other-pythons`
(`kit.py setup --no-simulator`); here the two modules are blocked in a subprocess."""

import subprocess
import sys

BLOCK = "import sys; sys.modules['pybullet'] = None; sys.modules['qibullet'] = None\n"


def _run(code: str, *args: str):
    return subprocess.run(
        [sys.executable, "-c", BLOCK + code, *args], capture_output=True, text=True, timeout=120
    )


def test_the_package_imports_and_knows_the_simulator_is_missing():
    r = _run(
        "import bodyimage_lite.cli, bodyimage_lite.lesson_setup, bodyimage_lite.explorer.app\n"
        "from bodyimage_lite.meshes import meshes_installed\n"
        "from bodyimage_lite.simulator import simulator_missing\n"
        "print(simulator_missing(), meshes_installed())"
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "pybullet and qibullet False"


def test_generate_and_setup_pepper_say_what_to_do(tmp_path):
    out = tmp_path / "x.npz"
    for argv in (["generate", "--n", "5", "--out", str(out)], ["setup-pepper"], ["check-render"]):
        r = _run("from bodyimage_lite.cli import main; raise SystemExit(main(sys.argv[1:]))", *argv)
        assert r.returncode == 2, (argv, r.stderr)
        assert "needs the simulator" in r.stderr and "copy data sets made there into data/" in r.stderr
        assert "Traceback" not in r.stderr
    assert not out.exists() and not list(tmp_path.iterdir())  # nothing half-written


def test_a_notebook_shows_the_message_not_a_traceback():
    r = _run(
        "from bodyimage_lite.simulator import SimulatorMissingError, require_simulator\n"
        "try:\n    require_simulator('Lesson 02')\nexcept SimulatorMissingError as e:\n"
        "    print(e._render_traceback_())"
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("['SimulatorMissingError: Lesson 02 needs the simulator")


def test_the_explorers_truth_panel_says_there_is_no_simulator():
    r = _run(
        "from bodyimage_lite.explorer.truth import make_truth\n"
        "t = make_truth('auto', test_set=None)\n"
        "print(type(t).__name__, '|', t.note)"
    )
    assert r.returncode == 0, r.stderr
    assert "pybullet and qibullet are not installed here, so there is no simulator" in r.stdout
