"""Sensorimotor data sets: motor babbling, rendering, compositing, downsampling, saving, loading.

One sample = a random right-arm posture m (radians), Pepper's view of its arm over the green
wall, the green replaced by a background, composited at the camera's 240x320 and then
area-averaged down to the output size (anti-aliased). Per sample we keep:

- ``motor``    (N, 4) float64, radians, paper order;
- ``images``   (N, h, w, 3) uint8, the composite the network must predict;
- ``clean``    (N, h, w, 3) uint8, the arm over green (the image before composition);
- ``coverage`` (N, h, w) float32 in [0, 1], the fraction of each output pixel that is body.

Sample i draws all its randomness from ``sample_rng(seed, i)``, so a seed gives byte-identical
files whatever the number of worker processes.
"""

from __future__ import annotations

import contextlib
import json
import multiprocessing as mp
import os
import platform
import signal
import sys
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from PIL import Image

from . import pixels
from .backgrounds import rgbx_frame
from .config import ARM, ArmConfig, SettingError, arm_for
from .pepper import require_simulator

FORMAT = "bodyimage_lite.dataset/1"
KEYS = ("motor", "images", "clean", "coverage", "meta")


def parse_size(size) -> tuple[int, int]:
    """``"60x80"`` or (60, 80) -> (height, width), checked to fit the 240x320 camera."""
    if isinstance(size, str):
        try:
            h, w = (int(v) for v in size.lower().split("x"))
        except ValueError:
            raise ValueError(f"size {size!r} is not HEIGHTxWIDTH, e.g. 60x80") from None
    else:
        h, w = size
    if not (1 <= h <= 240 and 1 <= w <= 320):
        raise ValueError(f"size {h}x{w} must be between 1x1 and the camera's 240x320")
    return int(h), int(w)


def sample_rng(seed: int, index: int) -> np.random.Generator:
    """The random stream of sample ``index`` in the data set of ``seed``: motor first, then background."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(index)]))


def area_downsample(image: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Area-average (box filter) ``image`` (H, W, 3) uint8 or (H, W) float to ``size`` (h, w)."""
    h, w = size
    if image.dtype == np.uint8:
        return np.asarray(Image.fromarray(image).resize((w, h), Image.BOX))
    return np.asarray(Image.fromarray(image.astype(np.float32), mode="F").resize((w, h), Image.BOX))


def _area_downsample_rgba(rgba: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """:func:`area_downsample` of ``rgba[..., :3]`` for a (H, W, 4) uint8 C-contiguous frame: the
    same bytes, a few times faster, because Pillow keeps 4-byte pixels as they are."""
    h, w = size
    big_h, big_w = rgba.shape[:2]
    if (big_h, big_w) == (4 * h, 4 * w):  # the default 240x320 -> 60x80: Pillow's box, byte for byte
        small = pixels.box4(pixels.words(rgba))
        return np.ascontiguousarray(small.view(np.uint8).reshape(h, w, 4)[..., :3])
    img = Image.frombuffer("RGBX", (big_w, big_h), rgba, "raw", "RGBX", 0, 1)
    return np.ascontiguousarray(np.asarray(img.resize((w, h), Image.BOX))[..., :3])


def nearest_downsample(image: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Pick pixels as ``cv2.resize(image, (w, h), interpolation=cv2.INTER_NEAREST)`` does.

    Output pixel (i, j) is source pixel (floor(i * H / h), floor(j * W / w)): for 240x320 to
    60x80, rows 0, 4, ..., 236 and columns 0, 4, ..., 316 (docs/authors_pipeline.md). Any
    (H, W[, C]) array; no pixel mixes two source pixels.
    """
    big_h, big_w = image.shape[:2]
    h, w = size
    rows = np.floor(np.arange(h) * (big_h / h)).astype(int)
    cols = np.floor(np.arange(w) * (big_w / w)).astype(int)
    return image[rows][:, cols]


def area_coverage(mask: np.ndarray, size=(60, 80)) -> np.ndarray:
    """The share of each output pixel a full-size (H, W) bool mask covers: (h, w) float32 in [0, 1].

    The kit's ground truth is body where this is >= 0.5 (:meth:`Dataset.body_mask`).
    """
    big_h, big_w = mask.shape
    h, w = size
    fh, fw = big_h // h, big_w // w
    exact = big_h == fh * h and big_w == fw * w and fh * fw <= 128 and not (fh & (fh - 1) or fw & (fw - 1))
    if mask.dtype == bool and (fh, fw) == (4, 4) and exact and mask.flags.c_contiguous:
        # The default 240x320 -> 60x80: a uint32 word holds a block row's 4 pixels (bytes of 0 or 1);
        # multiplying by 0x01010101 sums them into its top byte. The same counts as the path below.
        rows = (mask.view(np.uint32) * np.uint32(0x01010101)) >> np.uint32(24)
        return rows.reshape(h, 4, w).sum(1, dtype=np.uint32).astype(np.float32) / np.float32(16)
    if mask.dtype == bool and exact:
        # Powers-of-two blocks: Pillow's 8-bit box filter counts a block's pixels exactly when each
        # pixel is worth fh * fw, and count / (fh * fw) is exact in float32: the same numbers as
        # the float path below, three times faster (data synthesis does this for every object).
        worth = np.multiply(mask, fh * fw, dtype=np.uint8)
        img = Image.frombuffer("L", (big_w, big_h), worth, "raw", "L", 0, 1)
        return np.asarray(img.resize((w, h), Image.BOX)).astype(np.float32) / np.float32(fh * fw)
    return np.clip(area_downsample(mask.astype(np.float32), size), 0.0, 1.0)


def composite(render: np.ndarray, body_mask: np.ndarray, background: np.ndarray) -> np.ndarray:
    """Replace every non-body pixel of ``render`` by ``background``; (H, W, 3) uint8, mask (H, W) bool."""
    out = np.array(background, copy=True)  # copyto: np.where's result, about a third faster
    np.copyto(out, render, where=body_mask[..., None])
    return out


def _composite_rgba(rgba: np.ndarray, foreground: np.ndarray, background: np.ndarray) -> np.ndarray:
    """:func:`composite` into 4-byte pixels: (H, W, 4) uint8 whose first three channels are
    ``composite(rgba[..., :3], foreground, background)``.

    A background that ``backgrounds.upscale`` made is 4-byte pixels already (``backgrounds.rgbx_frame``)
    and is composited a whole pixel at a time (one 32-bit copy), several times faster than channel by
    channel.
    """
    four = rgbx_frame(background)
    if four is not None and four.shape == rgba.shape:
        frame = four.copy()
        np.copyto(frame.view(np.uint32)[..., 0], rgba.view(np.uint32)[..., 0], where=foreground)
        return frame
    frame = rgba.copy()
    np.copyto(frame[..., :3], background, where=~foreground[..., None])
    return frame


# How a 240x320 frame becomes a 60x80 sample (docs/authors_pipeline.md):
# "kit": composite at 240x320, then area-average (outline pixels mix arm and background);
# "paper": the authors' nearest-neighbour resize, composite at 60x80 (no mixed pixels).
PIPELINES = ("kit", "paper")
# The objects a scenario adds to the image (their pixels are foreground, not body).
_EXTRA_OBJECTS = {"tool": ["tool"], "distractor": ["distractor"]}


def synthesize(
    scene,
    backgrounds,
    motor: np.ndarray,
    rng: np.random.Generator,
    size=(60, 80),
    pipeline: str = "kit",
    scenario=None,
) -> dict:
    """Render one posture and compose it with a background drawn from ``rng``.

    ``scenario``: a :class:`~bodyimage_lite.scenarios.Scenario` already attached to ``scene``
    (None: the paper's scene); its objects are foreground in the composite, not body.
    Returns a dict with the full-size ``render``, ``mask`` (the robot), ``background``, and the
    downsampled ``image``, ``clean`` (h, w, 3) uint8, ``coverage`` (h, w) float32 in [0, 1]
    (0 or 1 for the paper's pipeline) and ``extra_coverage`` {object name: (h, w) float32}.
    """
    scene.set_posture(motor)
    background = backgrounds(rng)
    light = scenario.arrange(scene, motor, rng) if scenario is not None else None
    rgba, seg = scene.render_rgba(light)
    render = rgba[..., :3]
    mask = scene.object_mask(seg, scene.robot_id)
    extra = {}
    for name, ids in (scenario.objects if scenario is not None else {}).items():
        extra[name] = np.logical_or.reduce([scene.object_mask(seg, i) for i in ids])
    foreground = np.logical_or.reduce([mask, *extra.values()])
    out = {"render": render, "mask": mask, "background": background}
    if pipeline == "paper":

        def cover(m):
            return nearest_downsample(m, size).astype(np.float32)

        clean, keep = nearest_downsample(render, size), nearest_downsample(foreground, size)
        image = composite(clean, keep, nearest_downsample(background, size))
    else:

        def cover(m):
            return area_coverage(m, size)

        clean = _area_downsample_rgba(rgba, size)
        image = _area_downsample_rgba(_composite_rgba(rgba, foreground, background), size)
    out.update(
        image=image, clean=clean, coverage=cover(mask), extra_coverage={k: cover(v) for k, v in extra.items()}
    )
    return out


# --- worker processes -------------------------------------------------------------------------
_WORKER: dict = {}


def _init_worker(
    backgrounds_spec: str, seed: int, size: tuple[int, int], pipeline: str = "kit", scenario: str = "paper"
) -> None:
    from .backgrounds import make_backgrounds
    from .scenarios import make_scenario
    from .scene import PepperScene

    if mp.current_process().name != "MainProcess":
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C
    chosen = make_scenario(scenario)
    scene = PepperScene(arm=chosen.arm)
    chosen.attach(scene)
    _WORKER.update(
        scene=scene,
        backgrounds=make_backgrounds(backgrounds_spec),
        seed=seed,
        size=size,
        pipeline=pipeline,
        scenario=chosen,
    )


def _make_sample(index: int):
    rng = sample_rng(_WORKER["seed"], index)
    w = _WORKER
    motor = w["scenario"].arm.sample(rng)
    s = synthesize(w["scene"], w["backgrounds"], motor, rng, w["size"], w["pipeline"], w["scenario"])
    return index, motor, s["image"], s["clean"], s["coverage"], s["extra_coverage"]


def _versions() -> dict:
    import importlib.metadata as md

    out = {"python": platform.python_version()}
    for pkg in ("numpy", "pybullet", "qibullet", "pillow", "scikit-image", "scikit-learn"):
        with contextlib.suppress(md.PackageNotFoundError):
            out[pkg] = md.version(pkg)
    from . import __version__

    out["bodyimage_lite"] = __version__
    return out


def generate_arrays(
    n: int,
    seed: int = 0,
    backgrounds: str = "mixed",
    size=(60, 80),
    workers: int | None = None,
    progress: bool = True,
    pipeline: str = "kit",
    scenario: str = "paper",
) -> dict:
    """Synthesize ``n`` samples; returns the arrays of the module docstring plus ``meta`` (a dict).

    ``pipeline``: ``kit`` (composite at 240x320, area-average; the default) or ``paper`` (the
    authors' nearest-neighbour resize and compositing at 60x80); see :data:`PIPELINES`.
    ``scenario``: ``paper`` (default) or one of ``bodyimage_lite.scenarios.SCENARIOS``; a
    scenario's objects get ``<name>_coverage`` arrays (N, h, w) float32 beside ``coverage``.
    """
    from .scenarios import make_scenario

    kind = make_scenario(scenario)  # fails early on an unknown name
    require_simulator("Generating a data set")  # before any worker starts
    arm = kind.arm
    extra_names = _EXTRA_OBJECTS.get(scenario, [])
    if int(n) < 1:
        raise SettingError(f"the number of samples n must be at least 1; got {n}", "n")
    if pipeline not in PIPELINES:
        raise SettingError(f"pipeline must be one of {', '.join(PIPELINES)}; got {pipeline!r}", "pipeline")
    size = parse_size(size)
    workers = max(1, min(int(workers or os.cpu_count() or 1), n))
    from .backgrounds import make_backgrounds

    make_backgrounds(backgrounds)  # fail early, in this process, on a bad folder
    h, w = size
    out = {
        "motor": np.empty((n, arm.n_joints), np.float64),
        "images": np.empty((n, h, w, 3), np.uint8),
        "clean": np.empty((n, h, w, 3), np.uint8),
        "coverage": np.empty((n, h, w), np.float32),
    }
    out.update({f"{name}_coverage": np.empty((n, h, w), np.float32) for name in extra_names})
    from tqdm.auto import tqdm

    bar = tqdm(
        total=n,
        unit="sample",
        desc=f"generating {n} samples ({workers} worker{'s' * (workers > 1)})",
        disable=not progress,
        smoothing=0.1,
    )
    pool = None
    try:
        if workers == 1:
            _init_worker(backgrounds, seed, size, pipeline, scenario)
            results = map(_make_sample, range(n))
        else:
            ctx = mp.get_context("fork" if sys.platform.startswith("linux") else "spawn")
            pool = ctx.Pool(
                workers, initializer=_init_worker, initargs=(backgrounds, seed, size, pipeline, scenario)
            )
            results = pool.imap_unordered(_make_sample, range(n), chunksize=8)
        for i, motor, image, clean, coverage, extra in results:
            out["motor"][i], out["images"][i], out["clean"][i], out["coverage"][i] = (
                motor,
                image,
                clean,
                coverage,
            )
            for name, cov in extra.items():
                out[f"{name}_coverage"][i] = cov
            bar.update(1)
    except BaseException:
        if pool is not None:
            pool.terminate()
        raise
    finally:
        bar.close()
        if pool is not None:
            pool.close()
            pool.join()
        elif "scene" in _WORKER:
            _WORKER.pop("scene").close()
    out["meta"] = {
        "format": FORMAT,
        "n": n,
        "seed": int(seed),
        "size": [h, w],
        "camera_size": [240, 320],
        "backgrounds": str(backgrounds),
        "pipeline": pipeline,
        "scenario": scenario,
        "joint_names": list(arm.joint_names),
        "joint_ranges": [list(r) for r in arm.joint_ranges],
        "versions": _versions(),
    }
    if kind.params:
        out["meta"]["scenario_params"] = dict(kind.params)
    return out


# Entries written without deflate (see save_dataset).
_STORED = ("images",)


def save_dataset(arrays: dict, path) -> Path:
    """Write a data set atomically (temporary name, then rename) as an uncompressed-metadata .npz.

    The zip entries carry a fixed timestamp so that the same data give the same bytes. Every array
    but the composites is deflated: ``images`` (the varied backgrounds) would shrink by only a third
    for half the time of the whole save, so it is stored as it is (np.load reads both alike).
    """
    from .runs import atomic_path

    path = Path(path)
    if path.suffix != ".npz":
        raise ValueError(f"data sets are .npz files; got {path}")
    with atomic_path(path) as tmp:
        with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=1) as zf:
            for key in KEYS + tuple(sorted(k for k in arrays if k.endswith("_coverage"))):
                value = arrays[key]
                if key == "meta":
                    value = np.array(json.dumps(value, sort_keys=True))
                info = zipfile.ZipInfo(f"{key}.npy", date_time=(1980, 1, 1, 0, 0, 0))
                info.compress_type = zipfile.ZIP_STORED if key in _STORED else zipfile.ZIP_DEFLATED
                with zf.open(info, "w", force_zip64=True) as f:
                    np.lib.format.write_array(
                        f, value if value.ndim == 0 else np.ascontiguousarray(value), allow_pickle=False
                    )
    return path


def generate_dataset(out, n: int, seed: int = 0, **options) -> Path:
    """Synthesize ``n`` samples and save them to ``out`` (.npz); nothing is left behind on failure.

    ``options``: as :func:`generate_arrays` (backgrounds, size, workers, progress).
    """
    out = Path(out)
    if out.suffix != ".npz":
        raise SettingError(f"the output must be a .npz file, e.g. data/pepper_train.npz; got {out}", "out")
    return save_dataset(generate_arrays(n, seed, **options), out)


@dataclass
class Dataset:
    """A loaded data set; arrays as in the module docstring, ``meta`` a dict."""

    motor: np.ndarray
    images: np.ndarray
    clean: np.ndarray
    coverage: np.ndarray
    meta: dict
    path: Path | None = None
    extra_coverage: dict = field(default_factory=dict)  # scenario objects: {"tool": (N, h, w) float32}

    def __len__(self) -> int:
        return len(self.motor)

    @property
    def size(self) -> tuple[int, int]:
        return tuple(self.images.shape[1:3])

    @property
    def arm(self) -> ArmConfig:
        """The babbled joints (names and ranges) that ``motor``'s columns hold."""
        return arm_for(self.meta.get("joint_names", ARM.joint_names))

    def subset(self, n: int) -> Dataset:
        """The first ``n`` samples (a data set of seed s and n samples is the first n of any larger one)."""
        if not 1 <= n <= len(self):
            raise SettingError(
                f"samples must be between 1 and the data set's {len(self)}; got {n}", "samples"
            )
        if n == len(self):
            return self
        meta = {**self.meta, "n": int(n), "subset_of": int(self.meta.get("n", len(self)))}
        extra = {k: v[:n] for k, v in self.extra_coverage.items()}
        return Dataset(
            self.motor[:n], self.images[:n], self.clean[:n], self.coverage[:n], meta, self.path, extra
        )

    def body_mask(self, min_coverage: float = 0.5) -> np.ndarray:
        """Ground-truth body mask (N, h, w) bool: pixels at least half covered by the body."""
        return self.coverage >= min_coverage


class DatasetError(ValueError):
    """A file is not a valid bodyimage_lite data set; the message says what is wrong."""


def load_dataset(path, arm: ArmConfig | None = None) -> Dataset:
    """Load and check a data set written by :func:`save_dataset` (``bodyimage generate``).

    ``arm``: the joints the motor states must be (default: those the data set names).
    """
    path = Path(path)
    hint = "make one with dataset.generate_dataset(path, n=8000, seed=0), or `bodyimage generate`"
    if not path.exists():
        raise DatasetError(f"data set {path} does not exist; {hint}")
    try:
        with np.load(path, allow_pickle=False) as z:
            missing = [k for k in KEYS if k not in z.files]
            if missing:
                raise DatasetError(f"{path} is not a bodyimage_lite data set: it lacks {', '.join(missing)}")
            arrays = {k: z[k] for k in KEYS}
            extra = {k[: -len("_coverage")]: z[k] for k in z.files if k.endswith("_coverage")}
    except DatasetError:
        raise
    except Exception as e:  # zipfile.BadZipFile, EOFError, ValueError from a truncated entry...
        raise DatasetError(
            f"{path} cannot be read as a data set (truncated or not an .npz?): {e}; {hint}"
        ) from None
    try:
        meta = json.loads(str(arrays["meta"].reshape(-1)[0]))
    except (json.JSONDecodeError, IndexError):
        raise DatasetError(f"{path}: its metadata is not valid JSON") from None
    if meta.get("format") != FORMAT:
        raise DatasetError(f"{path}: format {meta.get('format')!r} is not {FORMAT!r}")
    n = len(arrays["motor"])
    h, w = meta["size"]
    if arm is None:
        try:
            arm = arm_for(meta.get("joint_names", ARM.joint_names))
        except SettingError as e:
            raise DatasetError(f"{path}: {e}") from None
    expected = {
        "motor": ((n, arm.n_joints), np.float64),
        "images": ((n, h, w, 3), np.uint8),
        "clean": ((n, h, w, 3), np.uint8),
        "coverage": ((n, h, w), np.float32),
    }
    expected.update({f"{k}_coverage": ((n, h, w), np.float32) for k in extra})
    arrays.update({f"{k}_coverage": v for k, v in extra.items()})
    for key, (shape, dtype) in expected.items():
        a = arrays[key]
        if a.shape != shape or a.dtype != dtype:
            raise DatasetError(f"{path}: {key} is {a.dtype}{a.shape}, expected {np.dtype(dtype)}{shape}")
    if meta.get("n") != n:
        raise DatasetError(f"{path}: metadata says {meta.get('n')} samples but it holds {n}")
    if list(meta.get("joint_names", [])) != list(arm.joint_names):
        raise DatasetError(f"{path}: joints {meta.get('joint_names')} are not {list(arm.joint_names)}")
    arm.check_motor(arrays["motor"]) if n else None
    return Dataset(arrays["motor"], arrays["images"], arrays["clean"], arrays["coverage"], meta, path, extra)
