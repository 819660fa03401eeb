"""What the explorer compares the network with: the true image of a posture, and the kit's data.

- :class:`SceneTruth`: the simulator's render of the posture (:class:`bodyimage_lite.scene.PepperScene`)
  and its exact mask, made into the 60x80 ground truth as a data set's (:func:`bodyimage_lite.masks.segment_true_mask`:
  area-average, body where at least half the pixel is body).
- :class:`NearestSampleTruth`: when Pepper's meshes are not installed, the nearest sample of a test
  set (its ``clean`` image and ``coverage``), with a note that says so and how far away it is.
- :class:`NoTruth`: neither; its note says what is missing and how to get it.

The postures of the kit's data sets need no data file: sample ``i`` of the set of seed ``s`` draws
its motor state first from ``dataset.sample_rng(s, i)``, so :func:`dataset_postures` regenerates them.

Postures are motor states in the model's joints (``model.config.joints``: the paper's four arm
joints, or six with the ``head`` scenario's HeadYaw and HeadPitch); ``arm`` arguments are the
:class:`~bodyimage_lite.config.ArmConfig` of those joints (default: the paper's four).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bodyimage_lite import meshes, runfiles, simulator
from bodyimage_lite.config import ARM, PAPER_JOINTS, TEST_SEED, ArmConfig, arm_for
from bodyimage_lite.datafile import Dataset, DatasetError, load_dataset, sample_rng
from bodyimage_lite.explorer import renderer
from bodyimage_lite.masks import segment_true_mask
from bodyimage_lite.numpy_net import as_numpy_net, read_model_file
from bodyimage_lite.pixels import area_downsample
from bodyimage_lite.scenarios import SCENARIOS, make_scenario
from bodyimage_lite.scene import PepperScene
from bodyimage_lite.simulator import PepperSetupError

# The kit's test set (README, Makefile): 2000 samples of config.TEST_SEED.
TEST_N = 2000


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
    """The simulator's truth: one render per posture.

    ``scene``: a PepperScene that sets the joints of ``arm`` (None: the app's render server when it
    runs one, :mod:`bodyimage_lite.explorer.renderer`, shared by every page; else a new PepperScene;
    with the head joints babbled its camera moves with them, as in the ``head`` data set); ``size``:
    (h, w) of the ground truth.
    """

    available = True
    kind = "scene"
    note = ""

    def __init__(self, scene=None, size=(60, 80), arm: ArmConfig = ARM):
        if scene is None:
            scene = renderer.connect(arm) or PepperScene(arm=arm)
        # A scene of other joints would refuse (or misread) every posture: say so once, here.
        theirs = getattr(getattr(scene, "arm", None), "joint_names", None)
        if theirs is not None and tuple(theirs) != arm.joint_names:
            raise ValueError(
                f"the scene sets the joints {', '.join(theirs)} but the model's are "
                f"{', '.join(arm.joint_names)}: give PepperScene(arm=arm_for(model.config.joints)), "
                "or truth='auto'"
            )
        self.scene, self.size, self.arm = scene, tuple(size), arm

    def __call__(self, motor) -> Truth:
        render, body = self.scene.render(motor)
        return Truth(
            image=render, clean=area_downsample(render, self.size), mask=segment_true_mask(body, self.size)
        )


class NearestSampleTruth:
    """The nearest sample (Euclidean distance in radians) of a data set stands in for the truth.

    ``arm``: the model's joints, which must be the data set's (default: the data set's own).
    """

    available = True
    kind = "nearest sample"

    def __init__(
        self, dataset, reason: str = "Pepper's meshes are not installed", arm: ArmConfig | None = None
    ):
        own = getattr(dataset, "arm", ARM)
        if arm is not None and own.joint_names != arm.joint_names:
            raise ValueError(
                f"the data set's motor states are the joints {', '.join(own.joint_names)} but the "
                f"model's are {', '.join(arm.joint_names)}"
            )
        self.arm = own if arm is None else arm
        self.dataset, self.reason = dataset, reason
        self._nearest = NearestPosture(dataset.motor, label="data set", arm=self.arm)
        self._mask = dataset.true_mask()
        name = dataset.path.name if getattr(dataset, "path", None) else "the test set"
        self.note = f"{reason}: the truth panels show the nearest sample of {name} instead"

    def __call__(self, motor) -> Truth:
        d, i = self._nearest(motor)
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


def make_truth(truth="auto", test_set="auto", size=(60, 80), arm: ArmConfig = ARM):
    """The truth source of the explorer of a model of the joints ``arm``.

    ``truth``: "auto" (the simulator when Pepper's meshes are installed, else the nearest sample
    of ``test_set``), a PepperScene of those joints, a Dataset (its nearest sample), or None (no
    truth panels). ``test_set``: "auto" (the kit's test set of those joints when it exists:
    :func:`test_set_paths`), a Dataset, or None.
    """
    if truth is None:
        return NoTruth("no truth for this explorer (truth=None)")
    if isinstance(truth, Dataset):
        return NearestSampleTruth(truth, "the truth is a data set", arm)
    if truth != "auto":  # a PepperScene (or anything with its render method)
        return SceneTruth(truth, size, arm)

    missing = simulator.simulator_missing()
    reason = (
        f"{missing} {'are' if ' and ' in missing else 'is'} not installed here, so there is no simulator "
        "(docs/platforms.md)"
        if missing
        else "Pepper's meshes are not installed (`bodyimage setup-pepper`)"
    )
    if meshes.meshes_installed():
        try:
            return SceneTruth(size=size, arm=arm)
        except (PepperSetupError, OSError, RuntimeError) as e:
            reason = f"the simulated scene could not start ({e})"
    ds = load_test_set(arm.joint_names) if test_set == "auto" else test_set
    if ds is None:
        return NoTruth(
            f"{reason}, and there is no test set to stand in ({_generate_hint(arm.joint_names)}): "
            "no truth panels"
        )
    return NearestSampleTruth(ds, reason, arm)


def test_set_paths(joints=PAPER_JOINTS) -> list[tuple[Path, str]]:
    """Where the kit keeps test sets of these joints: [(path, scenario)], ``data/pepper_test.npz``
    for the paper's joints, ``data/scenarios/<scenario>_test.npz`` for a scenario that babbles others."""
    joints = tuple(joints)
    if joints == PAPER_JOINTS:
        return [(runfiles.REPO_ROOT / "data" / "pepper_test.npz", "paper")]
    return [
        (runfiles.REPO_ROOT / "data" / "scenarios" / f"{name}_test.npz", name)
        for name in SCENARIOS
        if make_scenario(name).arm.joint_names == joints
    ]


def _generate_hint(joints) -> str:
    """The command that makes the kit's test set of these joints (or what is missing)."""
    paths = test_set_paths(joints)
    if not paths:
        return f"the kit makes none of the joints {', '.join(joints)}"
    path, scenario = paths[0]
    flag = "" if scenario == "paper" else f" --scenario {scenario}"
    return f"`bodyimage generate --n 2000 --seed 1{flag} --out {path.relative_to(runfiles.REPO_ROOT)}`"


def load_test_set(joints=PAPER_JOINTS):
    """The kit's test set of these joints (:func:`test_set_paths`) when it exists, reads and holds
    those joints, else None (default: ``data/pepper_test.npz``)."""
    for path, _ in test_set_paths(joints):
        if not path.exists():
            continue
        try:
            ds = load_dataset(path)
        except DatasetError:
            continue
        if ds.arm.joint_names == tuple(joints):
            return ds
    return None


# --- the kit's data sets, without their files ----------------------------------------------------
def dataset_postures(seed: int, n: int, joints=PAPER_JOINTS) -> np.ndarray:
    """The motor states (n, n_joints) rad of the data set of ``seed`` with ``n`` samples babbling
    ``joints`` (default: the paper's four), regenerated (``bodyimage generate`` draws sample i's
    motor first from ``dataset.sample_rng(seed, i)``, in every scenario). Read-only, cached."""
    return _dataset_postures(int(seed), int(n), tuple(joints))


@functools.lru_cache(maxsize=8)
def _dataset_postures(seed: int, n: int, joints: tuple) -> np.ndarray:
    arm = arm_for(joints)
    out = np.stack([arm.sample(sample_rng(seed, i)) for i in range(n)])
    out.setflags(write=False)
    return out


def pretrained_training_postures() -> np.ndarray:
    """The postures the shipped model was trained on (``data/pretrained/config.json`` names the set)."""
    config = runfiles.read_json(runfiles.PRETRAINED / "config.json") or {}
    data = config.get("data", {})
    return dataset_postures(int(data.get("seed", 0)), int(data.get("n", 8000)))


def _per_sample(path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    """(mask match (N,), the arm's share of each image (N,) or None for an older file) of a
    ``per_sample_metrics.npz``."""
    with np.load(path, allow_pickle=False) as z:
        share = np.asarray(z["arm_share"], np.float64) if "arm_share" in z.files else None
        return np.asarray(z["mask_match"], np.float64), share


def pretrained_test_scores() -> tuple | None:
    """(test postures (2000, 4) rad, the shipped model's mask match on each, the arm's share of
    each test image or None), or None when ``data/pretrained/per_sample_metrics.npz`` is missing."""
    path = runfiles.PRETRAINED / "per_sample_metrics.npz"
    if not path.exists():
        return None
    mask_match, share = _per_sample(path)
    return dataset_postures(TEST_SEED, len(mask_match)), mask_match, share


def run_training_postures(run, joints=PAPER_JOINTS) -> np.ndarray | None:
    """The postures (n, n_joints) rad a run folder's model was trained on, regenerated from the
    seed and size its ``config.json`` records; None when it records neither."""
    data = (runfiles.read_json(Path(run) / "config.json") or {}).get("data") or {}
    if data.get("seed") is None or data.get("n") is None:
        return None
    return dataset_postures(int(data["seed"]), int(data["n"]), joints)


def run_test_scores(run, joints=PAPER_JOINTS) -> tuple | None:
    """(test postures (N, n_joints) rad, mask match (N,), arm share (N,) or None) from a run
    folder's evaluation, or None
    without its ``per_sample_metrics.npz``. The postures are the motor states of the test set that
    ``metrics.json`` names when that file is there and fits, else the kit's test set (seed 1) regenerated."""
    run = Path(run)
    path = run / "per_sample_metrics.npz"
    if not path.exists():
        return None
    mask_match, share = _per_sample(path)
    test = (runfiles.read_json(run / "metrics.json") or {}).get("test_set")
    test_path = None if not test else Path(test) if Path(test).is_absolute() else runfiles.REPO_ROOT / test
    if test_path is not None and test_path.exists():
        with np.load(test_path, allow_pickle=False) as z:
            motor = np.asarray(z["motor"], np.float64) if "motor" in z.files else None
        if motor is not None and motor.shape == (len(mask_match), len(tuple(joints))):
            return motor, mask_match, share
    return dataset_postures(TEST_SEED, len(mask_match), joints), mask_match, share


_PRETRAINED_PARAMS: dict = {}


def is_pretrained(model) -> bool:
    """Does ``model`` (a NumpyNet, or a torch BodyImageNet) hold exactly the weights of
    ``data/pretrained/model.pt``?"""
    path = runfiles.PRETRAINED / "model.pt"
    if not path.exists():
        return False
    if "params" not in _PRETRAINED_PARAMS:
        _PRETRAINED_PARAMS["params"] = read_model_file(path)[1]
    ref = _PRETRAINED_PARAMS["params"]
    try:
        mine = as_numpy_net(model).weights
    except (AttributeError, ValueError):  # not a network of the kit's architecture
        return False
    return mine.keys() == ref.keys() and all(np.array_equal(mine[k], ref[k]) for k in ref)


class NearestPosture:
    """The nearest of a set of postures (N, n_joints) rad (the training set's) to a motor state,
    Euclidean in radians over the joints of ``arm`` (the model's; default: the paper's four)."""

    def __init__(self, postures, label: str = "training", arm: ArmConfig = ARM):
        self.arm = arm
        self.postures = arm.check_motor(postures)
        self.label = label
        self._typical = None

    def __call__(self, motor) -> tuple[float, int]:
        """(distance in radians, index) of the posture nearest ``motor`` (n_joints,) rad."""
        m = self.arm.check_motor(motor)[0]
        d = np.linalg.norm(self.postures - m, axis=1)
        i = int(np.argmin(d))
        return float(d[i]), i

    @property
    def typical(self) -> float:
        """The median distance from a random posture (uniform in the ranges) to its nearest one."""
        if self._typical is None:
            queries = self.arm.sample(np.random.default_rng(12345), 500)
            d2 = (
                (queries**2).sum(1)[:, None]
                - 2 * queries @ self.postures.T
                + (self.postures**2).sum(1)[None, :]
            )
            self._typical = float(np.median(np.sqrt(np.maximum(d2.min(1), 0.0))))
        return self._typical
