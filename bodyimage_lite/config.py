"""All settings of the kit in one place: dataclasses whose defaults are the paper's values.

The paper is Laflaquiere & Hafner (2019); facts it leaves out come from the authors' public
code (github alaflaquiere/learn-masked-body-image), summarised in ``docs/``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

# Every joint the kit can babble and its sampling range (rad): the paper's four arm joints, and the
# head joints of the ``head`` scenario, around the paper's fixed head (yaw -0.7, pitch -0.253), in
# ranges that keep the arm in view about as often as the fixed head does (docs/scenarios.md).
JOINT_RANGES = {
    "RShoulderPitch": (-1.0, 1.0),
    "RShoulderRoll": (-1.0, 0.0),
    "RElbowRoll": (0.0, 1.0),
    "RElbowYaw": (-1.0, 1.0),
    "HeadYaw": (-0.85, -0.55),
    "HeadPitch": (-0.35, -0.15),
}
PAPER_JOINTS = ("RShoulderPitch", "RShoulderRoll", "RElbowRoll", "RElbowYaw")


def to_unit_range(motor, low, high) -> np.ndarray:
    """Motor states (..., d) mapped dimension by dimension from [low, high] (d,) to [-1, 1], float64;
    a dimension whose range is empty (low == high) maps to 0. The one motor normalisation: the
    network's input (:meth:`ArmConfig.normalise`) and lesson 01's nearest neighbours use it."""
    m = np.asarray(motor, np.float64)
    lo, hi = np.asarray(low, np.float64), np.asarray(high, np.float64)
    span = np.where(hi > lo, hi - lo, 1.0)
    return np.where(hi > lo, 2.0 * (m - lo) / span - 1.0, 0.0)


@dataclass(frozen=True)
class ArmConfig:
    """The babbled joints: names (the paper's order) and sampling ranges (rad)."""

    joint_names: tuple[str, ...] = PAPER_JOINTS
    joint_ranges: tuple[tuple[float, float], ...] = tuple(JOINT_RANGES[j] for j in PAPER_JOINTS)

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    @property
    def low(self) -> np.ndarray:
        return np.array([r[0] for r in self.joint_ranges], dtype=np.float64)

    @property
    def high(self) -> np.ndarray:
        return np.array([r[1] for r in self.joint_ranges], dtype=np.float64)

    def check_motor(self, motor) -> np.ndarray:
        """Validate motor states in radians, shape (n_joints,) or (N, n_joints); return float64 (N, n_joints).

        Raises ValueError naming the joint and its range when a value is NaN or out of range.
        """
        m = np.asarray(motor, dtype=np.float64)
        if m.ndim == 1:
            m = m[None, :]
        if m.ndim != 2 or m.shape[1] != self.n_joints:
            raise ValueError(
                f"a motor state needs {self.n_joints} joint angles in radians "
                f"({', '.join(self.joint_names)}); got an array of shape {np.shape(motor)}"
            )
        for j, (name, (lo, hi)) in enumerate(zip(self.joint_names, self.joint_ranges)):
            col = m[:, j]
            if np.isnan(col).any():
                raise ValueError(f"{name} is NaN; give an angle in radians within [{lo:g}, {hi:g}]")
            bad = (col < lo - 1e-9) | (col > hi + 1e-9)
            if bad.any():
                v = col[bad][0]
                raise ValueError(f"{name} = {v:g} rad is outside its sampling range [{lo:g}, {hi:g}] rad")
        return m

    def sample(self, rng: np.random.Generator, n: int | None = None) -> np.ndarray:
        """Uniform, independent motor babbling: (n_joints,) or (n, n_joints) float64 in radians."""
        size = (self.n_joints,) if n is None else (n, self.n_joints)
        return rng.uniform(self.low, self.high, size=size)

    def normalise(self, motor) -> np.ndarray:
        """Map radians from each joint's sampling range to [-1, 1] (float32, same shape): the network's input."""
        return to_unit_range(motor, self.low, self.high).astype(np.float32)

    def denormalise(self, motor_unit) -> np.ndarray:
        """Inverse of :meth:`normalise`: [-1, 1] back to radians (float64)."""
        u = np.asarray(motor_unit, dtype=np.float64)
        return self.low + (u + 1.0) * 0.5 * (self.high - self.low)


@dataclass(frozen=True)
class SceneConfig:
    """The authors' scene: Pepper turned by yaw 1.25*pi before a green wall, head towards the arm."""

    base_yaw: float = 1.25 * math.pi  # "to avoid shadows"
    wall_half_extents: tuple[float, float, float] = (0.1, 3.0, 1.0)
    wall_centre: tuple[float, float, float] = (-0.65, 0.0, 1.0)
    wall_rgba: tuple[float, float, float, float] = (0.0, 1.0, 0.0, 1.0)
    head_pitch: float = -0.253  # qibullet's sign convention (docs/scene.md)
    head_yaw: float = -0.7
    camera_width: int = 320
    camera_height: int = 240
    hfov_deg: float = 56.3
    vfov_deg: float = 43.7
    near: float = 0.01
    far: float = 100.0
    # "tiny": pybullet's TinyRenderer (CPU, the kit's); "egl": pybullet's OpenGL renderer through
    # its EGL plugin (Mesa's llvmpipe on a CPU): closer to the authors' GUI session, ~3x the cost.
    renderer: str = "tiny"


@dataclass(frozen=True)
class ModelConfig:
    """The two-branch deconvolutional network (docs/network.md: the authors' sizes at 60x80).

    ``init``: ``pytorch`` (PyTorch's default initialisation, the kit's) or ``glorot`` (the
    authors' TF1 default: Glorot-uniform weights, zero biases).
    """

    height: int = 60
    width: int = 80
    filters: int = 32
    n_motor: int = 4
    init: str = "pytorch"
    joints: tuple[str, ...] = PAPER_JOINTS  # what the motor input means, in order

    def __post_init__(self):
        object.__setattr__(self, "joints", tuple(self.joints))  # lists come back from saved files
        if len(self.joints) != self.n_motor:
            raise ValueError(f"a model of {self.n_motor} motor inputs needs {self.n_motor} joint names")


@dataclass(frozen=True)
class TrainConfig:
    """Training schedule: Adam, LR linear lr_start -> lr_end, alpha linear 0 -> 1 over alpha_fraction.

    ``warmup_fraction`` > 0 (the kit's option, not the paper's) first raises the LR linearly from
    0 to ``lr_start`` over that fraction of the run, then falls linearly to ``lr_end`` as usual.
    ``start_from`` (the kit's option too) starts from a trained model's weights instead of ``init``.
    """

    iterations: int = 50_000
    batch_size: int = 100
    lr_start: float = 1e-3
    lr_end: float = 1e-5
    alpha_fraction: float = 0.5  # alpha reaches 1 after this fraction of the run (25k of 50k)
    warmup_fraction: float = 0.0  # not in the paper: LR rises 0 -> lr_start over this fraction first
    filters: int = 32
    detach_error_target: bool = False  # the authors' code lets L_err's gradient reach the image branch
    seed: int = 0
    checkpoint_every: int = 500
    figure_every: int = 0  # 0: only at the end
    device: str = "auto"
    precision: str = "auto"
    # Images a forward/backward pass takes at a time, the gradients summed (the same step up to
    # rounding); 0 chooses for the machine: on a CPU in fp32 a long run times the chunkings at its start
    # (training.choose_micro_batch, MEASURE_MICRO_BATCH_FROM), a short one takes chunks of <= 16.
    micro_batch: int = 0
    init: str = "pytorch"  # or "glorot", the authors' (ModelConfig.init)
    # Not in the paper: a run folder or model.pt whose weights start this run (a second schedule
    # after a finished one); "" starts from ``init``. The run's config records it.
    start_from: str = ""
    # Levers beyond the paper, each off by default (docs/experiments.md, "Time to quality"):
    lr_shape: str = "linear"  # the paper's; "cosine": the same start and end, half a cosine between
    optimizer: str = "adam"  # the paper's; "adamw": Adam with decoupled weight decay ``weight_decay``
    weight_decay: float = 0.0
    grad_clip: float = 0.0  # > 0: the gradient's global norm is clipped to this before each step
    # > 0: the run's model is an exponential moving average of its weights (decay per iteration)
    ema_decay: float = 0.0
    error_lr_scale: float = 1.0  # the error branch's LR as a multiple of the LR


# Named training profiles. "quick" fits a class's CPU: the paper's losses and schedule shapes, batches
# of 32, an LR peak of 2e-3 and 16 filters, a deviation from the paper's 32: in the wall time the paper's
# network takes for 352 k images, 16 filters train three times the images and score 4 points more
# (why: docs/experiments.md, "Choosing the quick profile" and "Time to quality").
PROFILES: dict[str, TrainConfig] = {
    "paper": TrainConfig(),
    "quick": TrainConfig(iterations=33_000, batch_size=32, lr_start=2e-3, filters=16, checkpoint_every=500),
    # The paper's network (32 filters) at batch 32 and LR 2e-3 for 352 k images: the quick profile until
    # 2026-12-24 and the base that every experiment's runs change one thing of (the ablation, sample
    # efficiency, time to quality, sweeps), kept apart from "quick" so that their results stay what they
    # measured.
    "quick32": TrainConfig(iterations=11_000, batch_size=32, lr_start=2e-3, checkpoint_every=500),
    "ci": TrainConfig(iterations=30, batch_size=8, filters=8, checkpoint_every=10),
    # Lesson 03's own run: meant for 30x40 images (``Dataset.halved``), with 16 filters (about a sixteenth
    # of the paper's arithmetic an image); 112 k images, 3.8 min on a 2-core AVX2 EPYC, and a body mode
    # appears (docs/speed.md, "A lesson-sized run").
    "lesson": TrainConfig(iterations=3500, batch_size=32, filters=16, lr_start=2e-3, checkpoint_every=500),
}


# The profile every experiment's runs change one thing of (its name, for run settings and flags' defaults).
EXPERIMENTS_PROFILE = "quick32"


class SettingError(ValueError):
    """A setting has a value the kit cannot use; ``setting`` names it (e.g. ``"lr_start"``).

    The command line adds the matching flag (``--lr-start``) to the message.
    """

    def __init__(self, message: str, setting: str | None = None):
        super().__init__(message)
        self.setting = setting


def profile(name: str, **overrides) -> TrainConfig:
    """Return the named training profile with any fields overridden (None values are ignored)."""
    if name not in PROFILES:
        raise SettingError(f"unknown profile {name!r}; choose one of {', '.join(PROFILES)}", "profile")
    fields = {f.name for f in dataclasses.fields(TrainConfig)}
    unknown = set(overrides) - fields
    if unknown:
        raise SettingError(f"unknown training setting(s) {sorted(unknown)}; known: {sorted(fields)}")
    return dataclasses.replace(PROFILES[name], **{k: v for k, v in overrides.items() if v is not None})


@dataclass(frozen=True)
class ThresholdConfig:
    """The paper's threshold: a 2-component GMM on predicted errors of 100 training motor states.

    ``method``: ``auto`` (the paper's raw GMM when its low component is a body mode, else the
    log-domain GMM), ``gmm`` (the paper's) or ``gmm-log``. ``require_body_mode``: when False, a
    model whose errors show no body mode yet still gets a T (the mixture's crossing), flagged as
    such; the lessons use that for a barely trained stand-in model. ``max_values``: a seeded
    random subset of the 1.44 M error values keeps the fit to seconds (means move by < 1e-3).
    """

    method: str = "auto"
    n_states: int = 100
    n_init: int = 5
    seed: int = 0
    log_eps: float = 1e-3
    max_values: int = 200_000
    require_body_mode: bool = True


ARM = ArmConfig()
SCENE = SceneConfig()
HEAD_ARM = ArmConfig(
    PAPER_JOINTS + ("HeadYaw", "HeadPitch"),
    ARM.joint_ranges + (JOINT_RANGES["HeadYaw"], JOINT_RANGES["HeadPitch"]),
)


def arm_for(joint_names) -> ArmConfig:
    """The ArmConfig of these babbled joints (names known to :data:`JOINT_RANGES`), in this order."""
    names = tuple(joint_names)
    unknown = [j for j in names if j not in JOINT_RANGES]
    if unknown:
        raise SettingError(f"unknown joint(s) {unknown}; the kit babbles {', '.join(JOINT_RANGES)}", "joints")
    return ARM if names == ARM.joint_names else ArmConfig(names, tuple(JOINT_RANGES[j] for j in names))


# The kit's data sets (docs/data.md): the training set is seed 0, the test set seed 1, the validation set
# (for choosing, never the test set) seed 2; sample i of seed s draws from dataset.sample_rng(s, i).
TRAIN_SEED, TEST_SEED, VALIDATION_SEED = 0, 1, 2
# Their sizes in samples (the paper's 8000 and 2000, Sec. IV; the validation set is the kit's).
N_TRAIN, N_TEST, N_VALIDATION = 8000, 2000, 500

# The paper's threshold T on the predicted error (Sec. IV), for the kit's comparisons at a fixed T.
PAPER_THRESHOLD = 0.056

# Paper's reported numbers, for side-by-side tables (these are the paper's, not ours).
PAPER_RESULTS = {
    "threshold": PAPER_THRESHOLD,
    "mask_match_mean": 0.888,
    "mask_match_std": 0.133,
    "appearance_match_mean": 0.983,
    "appearance_match_std": 0.007,
}
