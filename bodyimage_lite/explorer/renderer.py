"""One simulator for every page: the render server the app starts beside Voila.

A simulated scene (pybullet with Pepper's meshes, :class:`bodyimage_lite.scene.PepperScene`) holds
about 45 MiB; in a kernel of its own each page would hold one. ``python -m bodyimage_lite.explorer.app``
starts this server once (:func:`start`, a process beside Voila, stopped with it) and tells the
kernels where it is (:data:`ADDRESS_ENV`, :data:`KEY_ENV`); a page's :class:`~bodyimage_lite.explorer.truth.SceneTruth`
then renders through a :class:`RemoteScene`: the same arrays as its own PepperScene would give, one
scene per set of joints in the server, renders one at a time.

The connection is a Unix socket in a folder only this user can open, and every client must prove it
holds the server's random key (``multiprocessing.connection``'s HMAC challenge) before a message is
read. Where the server cannot be reached (it was stopped, or never started: a notebook, the tests), a
page makes its own PepperScene, as before.

:func:`main` is the server's process (the key in :data:`KEY_ENV`).
"""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
import tempfile
import threading
import time
from multiprocessing.connection import AuthenticationError, Client, Listener
from pathlib import Path

import numpy as np

from bodyimage_lite.config import ARM, ArmConfig, arm_for
from bodyimage_lite.scene import PepperScene

ADDRESS_ENV = "BODYIMAGE_RENDERER"  # the server's socket (a path), for the kernels
KEY_ENV = "BODYIMAGE_RENDERER_KEY"  # its key, hex


class RemoteScene:
    """A PepperScene's :meth:`render` done by the render server at ``address`` (``key``: bytes), for
    the joints of ``arm``. If the server goes away, renders go on in a PepperScene of this process."""

    def __init__(self, address: str, key: bytes, arm: ArmConfig = ARM):
        self.arm, self._local = arm, None
        self._conn = Client(address, family="AF_UNIX", authkey=key)
        self._lock = threading.Lock()  # one request at a time on the connection

    def render(self, motor) -> tuple[np.ndarray, np.ndarray]:
        """rgb (240, 320, 3) uint8, body mask (240, 320) bool of posture ``motor`` (n_joints,) rad."""
        motor = self.arm.check_motor(motor)[0]
        if self._local is None:
            try:
                with self._lock:
                    self._conn.send((self.arm.joint_names, motor))
                    ok, value = self._conn.recv()
            except (OSError, EOFError):  # the server is gone: this page renders for itself from now on
                self._local = PepperScene(arm=self.arm)
            else:
                if not ok:
                    raise RuntimeError(f"the render server could not render this posture: {value}")
                return value
        return self._local.render(motor)


def connect(arm: ArmConfig = ARM) -> RemoteScene | None:
    """A RemoteScene of the server the environment names, or None when it names none or the
    server does not answer (the caller then makes its own PepperScene)."""
    address, key = os.environ.get(ADDRESS_ENV), os.environ.get(KEY_ENV)
    if not address or not key:
        return None
    try:
        return RemoteScene(address, bytes.fromhex(key), arm)
    except (OSError, EOFError, ValueError, AuthenticationError):
        return None


def _answer(conn, scenes: dict, lock: threading.Lock) -> None:
    """Serve one client's requests ((joint names, motor) -> (True, (rgb, body)) or (False, why))."""
    with conn:
        while True:
            try:
                joints, motor = conn.recv()
            except (EOFError, OSError):
                return
            try:
                with lock:  # one pybullet client per scene, one render at a time
                    if joints not in scenes:
                        scenes[joints] = PepperScene(arm=arm_for(joints))
                    reply = (True, scenes[joints].render(np.asarray(motor, np.float64)))
            except Exception as e:  # told to the page (its status line), the server goes on
                reply = (False, f"{type(e).__name__}: {e}")
            try:
                conn.send(reply)
            except OSError:
                return


def serve(address: str, key: bytes) -> None:
    """Answer renders at ``address`` until killed: a thread per page, the scenes shared."""
    scenes, lock = {}, threading.Lock()
    with Listener(address, family="AF_UNIX", authkey=key) as listener:
        while True:
            try:
                conn = listener.accept()
            except (AuthenticationError, OSError, EOFError):
                continue  # a client without the key, or one that left at once
            threading.Thread(target=_answer, args=(conn, scenes, lock), daemon=True).start()


def start(timeout: float = 30.0) -> subprocess.Popen | None:
    """Start the render server (a child process) and put its address and key in this process's
    environment, for the kernels it starts; None (and nothing set) when it does not come up."""
    folder = Path(tempfile.mkdtemp(prefix="bodyimage-renderer-"))  # mode 0700: this user only
    address = str(folder / "socket")
    key = os.urandom(16).hex()
    # -c, not -m: the package (bodyimage_lite.explorer) imports this module before -m would run it
    code = "import sys; from bodyimage_lite.explorer import renderer; renderer.main(sys.argv[1])"
    proc = subprocess.Popen([sys.executable, "-c", code, address], env={**os.environ, KEY_ENV: key})
    deadline = time.monotonic() + timeout
    while not os.path.exists(address):
        if proc.poll() is not None or time.monotonic() > deadline:
            stop(proc, address)
            return None
        time.sleep(0.05)
    os.environ[ADDRESS_ENV], os.environ[KEY_ENV] = address, key
    return proc


def stop(proc: subprocess.Popen | None, address: str | None = None) -> None:
    """Stop the render server :func:`start` started, and remove its socket and the socket's folder
    (``address``: default the one in the environment)."""
    if proc is None:
        return
    proc.terminate()
    with contextlib.suppress(subprocess.TimeoutExpired):
        proc.wait(10)
    if proc.poll() is None:
        proc.kill()
    address = address or os.environ.get(ADDRESS_ENV)
    if address:
        with contextlib.suppress(OSError):
            os.unlink(address)
        with contextlib.suppress(OSError):
            os.rmdir(os.path.dirname(address))


def main(address: str) -> None:
    """The server process :func:`start` runs: :func:`serve` at ``address``, the key from :data:`KEY_ENV`."""
    serve(address, bytes.fromhex(os.environ[KEY_ENV]))
