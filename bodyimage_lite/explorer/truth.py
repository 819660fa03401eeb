"""What the explorer compares the network with: the true image of a posture, and the kit's data.

- :class:`SceneTruth`: the simulator's render of the posture (:class:`bodyimage_lite.scene.PepperScene`)
  and its exact mask, made into the 60x80 ground truth exactly as :func:`bodyimage_lite.dataset.synthesize`
  does (area-average, body where at least half the pixel is body).
- :class:`NearestSampleTruth`: when Pepper's meshes are not installed, the nearest sample of a test
  set (its ``clean`` image and ``coverage``), with a note that says so and how far away it is.
- :class:`NoTruth`: neither; its note says what is missing and how to get it.

The postures of the kit's data sets need no data file: sample ``i`` of the set of seed ``s`` draws
its motor state first from ``dataset.sample_rng(s, i)``, so :func:`dataset_postures` regenerates them.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from .. import runs
from ..config import ARM

# The kit's test set (README, Makefile): 2000 samples of seed 1 (lessons.TEST_SEED).
TEST_SEED, TEST_N = 1, 2000


@dataclass
class Truth:
    """The truth for one posture.

    ``image``: the picture to show, (H, W, 3) uint8 (the 240x320 render, or a test sample's 60x80
    clean image); ``clean`` (h, w, 3) uint8, the arm over green at the network's size (what the
    appearance match compares with); ``mask`` (h, w) bool, the ground-truth body mask; ``note``: ""
    for the simulator's truth, else what it is instead.
    """

    image: np.ndarray
    clean: np.ndarray
    mask: np.ndarray
    note: str = ""


class SceneTruth:
    """The simulator's truth: one render per posture."""

    available = True
    kind = "scene"
    note = ""

    def __init__(self, scene=None, size=(60, 80)):
        if scene is None:
            from ..scene import PepperScene

            scene = PepperScene()
        self.scene, self.size = scene, tuple(size)

    def __call__(self, motor) -> Truth:
        from ..dataset import area_coverage, area_downsample

        render, body = self.scene.render(motor)
        mask = area_coverage(body, self.size) >= 0.5
        return Truth(image=render, clean=area_downsample(render, self.size), mask=mask)


class NearestSampleTruth:
    """The nearest sample (Euclidean distance in radians) of a data set stands in for the truth."""

    available = True
    kind = "nearest sample"

    def __init__(self, dataset, reason: str = "Pepper's meshes are not installed"):
        self.dataset, self.reason = dataset, reason
        self._mask = dataset.body_mask()
        name = dataset.path.name if getattr(dataset, "path", None) else "the test set"
        self.note = f"{reason}: the truth panels show the nearest sample of {name} instead"

    def nearest(self, motor) -> tuple[int, float]:
        m = ARM.check_motor(motor)[0]
        d = np.linalg.norm(self.dataset.motor - m, axis=1)
        i = int(np.argmin(d))
        return i, float(d[i])

    def __call__(self, motor) -> Truth:
        i, d = self.nearest(motor)
        clean = self.dataset.clean[i]
        note = f"{self.note}: sample #{i}, {d:.3f} rad from this posture"
        return Truth(image=clean, clean=clean, mask=self._mask[i], note=note)


class NoTruth:
    available = False
    kind = "none"

    def __init__(self, note: str):
        self.note = note

    def __call__(self, motor):
        return None


def make_truth(truth="auto", test_set="auto", size=(60, 80)):
    """The truth source of the explorer.

    ``truth``: "auto" (the simulator when Pepper's meshes are installed, else the nearest sample
    of ``test_set``), a PepperScene, a Dataset (its nearest sample), or None (no truth panels).
    ``test_set``: "auto" (``data/pepper_test.npz`` when it exists), a Dataset, or None.
    """
    from ..dataset import Dataset

    if truth is None:
        return NoTruth("no truth for this explorer (truth=None)")
    if isinstance(truth, Dataset):
        return NearestSampleTruth(truth, "the truth is a data set")
    if truth != "auto":  # a PepperScene (or anything with its render method)
        return SceneTruth(truth, size)
    from ..pepper import PepperSetupError, meshes_installed

    reason = "Pepper's meshes are not installed (`bodyimage setup-pepper`)"
    if meshes_installed():
        try:
            return SceneTruth(size=size)
        except (PepperSetupError, OSError, RuntimeError) as e:
            reason = f"the simulated scene could not start ({e})"
    ds = load_test_set() if test_set == "auto" else test_set
    if ds is None:
        return NoTruth(
            f"{reason}, and there is no test set to stand in (`bodyimage generate --n 2000 --seed 1 "
            "--out data/pepper_test.npz`): no truth panels"
        )
    return NearestSampleTruth(ds, reason)


def load_test_set():
    """``data/pepper_test.npz`` when it exists and reads, else None."""
    from ..dataset import DatasetError, load_dataset

    path = runs.REPO_ROOT / "data" / "pepper_test.npz"
    if not path.exists():
        return None
    try:
        return load_dataset(path)
    except DatasetError:
        return None


# --- the kit's data sets, without their files ----------------------------------------------------
@functools.lru_cache(maxsize=8)
def dataset_postures(seed: int, n: int) -> np.ndarray:
    """The motor states (n, 4) rad of the data set of ``seed`` with ``n`` samples, regenerated
    (``bodyimage generate`` draws sample i's motor first from ``dataset.sample_rng(seed, i)``)."""
    from ..dataset import sample_rng

    out = np.stack([ARM.sample(sample_rng(seed, i)) for i in range(int(n))])
    out.setflags(write=False)
    return out


def pretrained_training_postures() -> np.ndarray:
    """The postures the shipped model was trained on (``data/pretrained/config.json`` names the set)."""
    config = runs.read_json(runs.PRETRAINED / "config.json") or {}
    data = config.get("data", {})
    return dataset_postures(int(data.get("seed", 0)), int(data.get("n", 8000)))


def pretrained_test_scores() -> tuple[np.ndarray, np.ndarray] | None:
    """(test postures (2000, 4) rad, the shipped model's mask match on each), or None when
    ``data/pretrained/per_sample_metrics.npz`` is missing."""
    path = runs.PRETRAINED / "per_sample_metrics.npz"
    if not path.exists():
        return None
    with np.load(path, allow_pickle=False) as z:
        mask_match = np.asarray(z["mask_match"], np.float64)
    return dataset_postures(TEST_SEED, len(mask_match)), mask_match


_PRETRAINED_PARAMS: dict = {}


def is_pretrained(model) -> bool:
    """Does ``model`` hold exactly the weights of ``data/pretrained/model.pt``?"""
    import torch

    path = runs.PRETRAINED / "model.pt"
    if not path.exists():
        return False
    if "params" not in _PRETRAINED_PARAMS:
        net, _ = runs.load_model(path)
        _PRETRAINED_PARAMS["params"] = {k: v.detach() for k, v in net.state_dict().items()}
    ref = _PRETRAINED_PARAMS["params"]
    try:
        mine = model.state_dict()
    except AttributeError:
        return False
    return mine.keys() == ref.keys() and all(
        mine[k].shape == ref[k].shape and torch.equal(mine[k].detach().cpu(), ref[k]) for k in ref
    )


class NearestPosture:
    """The nearest of a set of postures (the training set's) to a motor state, in radians."""

    def __init__(self, postures, label: str = "training"):
        self.postures = ARM.check_motor(postures)
        self.label = label
        self._typical = None

    def __call__(self, motor) -> tuple[float, int]:
        m = ARM.check_motor(motor)[0]
        d = np.linalg.norm(self.postures - m, axis=1)
        i = int(np.argmin(d))
        return float(d[i]), i

    @property
    def typical(self) -> float:
        """The median distance from a random posture (uniform in the ranges) to its nearest one."""
        if self._typical is None:
            queries = ARM.sample(np.random.default_rng(12345), 500)
            d2 = (
                (queries**2).sum(1)[:, None]
                - 2 * queries @ self.postures.T
                + (self.postures**2).sum(1)[None, :]
            )
            self._typical = float(np.median(np.sqrt(np.maximum(d2.min(1), 0.0))))
        return self._typical
