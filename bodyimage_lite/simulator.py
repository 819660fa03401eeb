"""Is the simulator here? pybullet and qibullet, found without importing them, and the error that
says what needs them and what to do instead (:func:`require_simulator`); silencing their C-level
banners (:func:`quiet_stdout_fd`).

Installing Pepper's meshes, which the simulator also needs, is :mod:`bodyimage_lite.meshes`.
"""

from __future__ import annotations

import contextlib
import importlib.util
import os
import sys


def _flush_c_stdout() -> None:
    with contextlib.suppress(Exception):
        import ctypes

        ctypes.CDLL(None).fflush(None)


@contextlib.contextmanager
def quiet_stdout_fd():
    """Silence C-level prints on stdout and stderr (pybullet's build-time banner on import).

    Python exceptions are unaffected: they propagate after the descriptors are restored.
    """
    try:
        saved = [os.dup(1), os.dup(2)]
    except OSError:  # no real descriptors (e.g. some notebook front-ends)
        yield
        return
    sys.stdout.flush()
    sys.stderr.flush()
    with open(os.devnull, "w") as null:
        os.dup2(null.fileno(), 1)
        os.dup2(null.fileno(), 2)
        try:
            yield
        finally:
            _flush_c_stdout()  # C stdio buffers when piped; flush while still pointed at devnull
            for fd, target in zip(saved, (1, 2)):
                os.dup2(fd, target)
                os.close(fd)


class PepperSetupError(RuntimeError):
    """Pepper cannot run here (no simulator, or its meshes are not installed or failed to install);
    the message says why and what to do.

    ``setting``: the parameter that would fix it, if any (the command line names its flag).
    """

    def __init__(self, message: str, setting: str | None = None):
        super().__init__(message)
        self.setting = setting


class SimulatorMissingError(PepperSetupError):
    """pybullet or qibullet is not installed here: what needs the simulator cannot run.

    In a notebook it shows as its message alone (no traceback from inside the kit).
    """

    def _render_traceback_(self) -> list[str]:  # IPython's hook for a custom error display
        return [f"SimulatorMissingError: {self}"]


def simulator_missing() -> str | None:
    """None when pybullet and qibullet import here; else which of them is missing."""

    def absent(name: str) -> bool:
        try:
            return importlib.util.find_spec(name) is None
        except (ImportError, ValueError):  # a module blocked in sys.modules counts as absent
            return True

    return " and ".join(m for m in ("pybullet", "qibullet") if absent(m)) or None


def require_simulator(what: str) -> None:
    """Raise :class:`SimulatorMissingError` saying why ``what`` cannot run here and what to do instead."""
    missing = simulator_missing()
    if missing is None:
        return
    raise SimulatorMissingError(
        f"{what} needs the simulator, and {missing} {'are' if ' and ' in missing else 'is'} not installed "
        "in this environment "
        f"(Python {sys.version_info[0]}.{sys.version_info[1]} on {sys.platform}; pybullet has wheels for "
        "Linux x86-64, macOS and Windows x86-64 on Python 3.11-3.13, none for Linux ARM or newer Pythons).\n"
        "What to do instead:\n"
        "  - run it on a machine with the simulator (python kit.py setup, docs/platforms.md), or\n"
        "  - copy data sets made there into data/ (data/pepper_train.npz, data/pepper_test.npz): lessons 03,\n"
        "    04, 05 and 08, training, evaluation and the explorer (its truth panels from the test set) run from them."
    )
