"""One simulator for every page (bodyimage_lite/explorer/renderer.py): the render server gives the
arrays a page's own PepperScene gives, for the paper's joints and the head scenario's; a client
without the key is refused; a page whose server has gone renders for itself."""

from __future__ import annotations

import os

import numpy as np
import pytest

from bodyimage_lite import meshes
from bodyimage_lite.config import ARM, HEAD_ARM
from bodyimage_lite.explorer import renderer, truth
from bodyimage_lite.scene import PepperScene

pytestmark = pytest.mark.skipif(not meshes.meshes_installed(), reason="Pepper's meshes are not installed")


@pytest.fixture
def server(monkeypatch):
    monkeypatch.delenv(renderer.ADDRESS_ENV, raising=False)
    monkeypatch.delenv(renderer.KEY_ENV, raising=False)
    proc = renderer.start()
    assert proc is not None, "the render server did not start"
    try:
        yield proc
    finally:
        renderer.stop(proc)


def test_the_render_server_renders_what_a_scene_of_ones_own_does(server):
    for arm, motors in (
        (ARM, [[0.0, -0.5, 0.5, 0.0], [0.4, -0.2, 0.9, -0.5]]),
        (HEAD_ARM, [[0.0, -0.5, 0.5, 0.0, -0.6, -0.2]]),
    ):
        remote = renderer.connect(arm)
        assert isinstance(remote, renderer.RemoteScene)
        with PepperScene(arm=arm) as own:
            for m in motors:
                (rgb, body), (rgb_own, body_own) = remote.render(m), own.render(m)
                assert rgb.dtype == np.uint8 and rgb.shape == (240, 320, 3) and body.dtype == bool
                assert np.array_equal(rgb, rgb_own) and np.array_equal(body, body_own)
                assert body.any() or m != motors[0]  # the reference posture shows the arm
    # the explorer's truth goes through it, and says nothing of it
    source = truth.SceneTruth(arm=ARM)
    assert isinstance(source.scene, renderer.RemoteScene) and source.note == ""
    with pytest.raises(ValueError, match="RShoulderPitch"):
        source(np.array([9.0, 0.0, 0.0, 0.0]))  # out of range: refused before it is sent


def test_a_client_without_the_key_is_refused_and_a_page_outlives_its_server(server, monkeypatch):
    key = os.environ[renderer.KEY_ENV]
    monkeypatch.setenv(renderer.KEY_ENV, os.urandom(16).hex())
    assert renderer.connect(ARM) is None  # the wrong key: no connection, the page makes its own scene
    monkeypatch.setenv(renderer.KEY_ENV, key)
    remote = renderer.connect(ARM)
    first = remote.render([0.0, -0.5, 0.5, 0.0])
    server.kill()
    server.wait(10)
    again = remote.render([0.0, -0.5, 0.5, 0.0])  # rendered in this process now
    assert remote._local is not None and np.array_equal(first[0], again[0])
