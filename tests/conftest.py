"""Shared fixtures: one small real data set (real Pepper renders) per test session."""

from __future__ import annotations

import numpy as np
import pytest

from bodyimage_lite import dataset
from bodyimage_lite.checks import reset_hints
from bodyimage_lite.dataset import generate_dataset, load_dataset
from bodyimage_lite.scene import PepperScene


@pytest.fixture(scope="session")
def small_dataset_path(tmp_path_factory):
    """48 real samples at 60x80, seed 7, made with 2 workers."""
    path = tmp_path_factory.mktemp("data") / "small.npz"
    return generate_dataset(path, n=48, seed=7, workers=2, progress=False)


@pytest.fixture(scope="session")
def small_dataset(small_dataset_path):
    return load_dataset(small_dataset_path)


@pytest.fixture(scope="session")
def scene():
    s = PepperScene()
    yield s
    s.close()


@pytest.fixture(scope="session")
def link_frame():
    """``frame(scene, link) -> (position (3,), rotation (3, 3))``: a link's pose in the world, as pybullet
    computes it for the scene's present posture (what the explorer's stick figure must agree with)."""

    def frame(scene, name):
        links = {n: j.getIndex() for n, j in scene.robot.link_dict.items()}
        st = scene.pb.getLinkState(
            scene.robot_id, links[name], computeForwardKinematics=True, physicsClientId=scene.client
        )
        return np.array(st[4]), np.array(scene.pb.getMatrixFromQuaternion(st[5])).reshape(3, 3)

    return frame


@pytest.fixture
def rng():
    return np.random.default_rng(0)


@pytest.fixture(autouse=True)
def _first_hints():
    """Each test sees the checks' first hints: what a hint showed before is per session."""
    reset_hints()


class Generated(Exception):
    """A data set was about to be generated: what a sweep or a command must not start before its checks."""


@pytest.fixture
def no_generation(monkeypatch):
    """Generating a data set raises :class:`Generated` at once (minutes saved, and the proof of order);
    returns the exception, for ``pytest.raises``."""

    def generate(*args, **kw):
        raise Generated(args)

    monkeypatch.setattr(dataset, "generate_dataset", generate)
    return Generated
