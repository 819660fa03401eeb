"""Sensorimotor data sets: motor babbling, rendering, compositing, downsampling, saving, loading.

One sample = a random right-arm posture m (radians), Pepper's view of its arm over the green
wall, the green replaced by a background, composited at the camera's 240x320 and then
area-averaged down to the output size (anti-aliased). Per sample we keep:

- ``motor``    (N, n_joints) float64, radians, in ``meta['joint_names']``'s order (the paper's four by default);
- ``images``   (N, h, w, 3) uint8, the composite the network must predict;
- ``clean``    (N, h, w, 3) uint8, the arm over green (the image before composition);
- ``coverage`` (N, h, w) float32 in [0, 1], the fraction of each output pixel that is body.

Sample i draws all its randomness from ``sample_rng(seed, i)``, so a seed gives byte-identical
files whatever the number of worker processes.
"""

from __future__ import annotations

import contextlib
import importlib.metadata as md
import multiprocessing as mp
import os
import platform
import signal
import sys
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from bodyimage_lite import __version__, pixels
from bodyimage_lite.backgrounds import make_backgrounds, rgbx_frame
from bodyimage_lite.config import SettingError
from bodyimage_lite.datafile import (  # their home: datafile, which needs no torch
    FORMAT,
    Dataset,
    DatasetError,
    load_dataset,
    sample_rng,
    save_dataset,
)
from bodyimage_lite.masks import segment_coverage
from bodyimage_lite.scenarios import make_scenario
from bodyimage_lite.scene import PepperScene
from bodyimage_lite.simulator import require_simulator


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


def drawn_backgrounds(ds, n: int) -> np.ndarray:
    """The backgrounds the first ``n`` samples of ``ds`` were made with, (n, h, w, 3) uint8: drawn
    again from each sample's own random stream (:func:`sample_rng`) and area-averaged, so they are
    the very ones used when the data set was made (Fig. 3's second row)."""
    if not 1 <= int(n) <= len(ds):
        raise SettingError(f"samples must be between 1 and the data set's {len(ds)}; got {n}", "samples")
    source = make_backgrounds(ds.meta["backgrounds"])
    out = []
    for i in range(n):
        rng = sample_rng(ds.meta["seed"], i)
        ds.arm.sample(rng)  # the motor state comes first in the stream
        out.append(pixels.area_downsample(source(rng), ds.size))
    return np.stack(out)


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
            return pixels.nearest_downsample(m, size).astype(np.float32)

        clean, keep = pixels.nearest_downsample(render, size), pixels.nearest_downsample(foreground, size)
        image = composite(clean, keep, pixels.nearest_downsample(background, size))
    else:

        def cover(m):
            return segment_coverage(m, size)  # Dataset.true_mask is masks.true_mask of it

        clean = pixels.area_downsample_rgba(rgba, size)
        image = pixels.area_downsample_rgba(_composite_rgba(rgba, foreground, background), size)
    out.update(
        image=image, clean=clean, coverage=cover(mask), extra_coverage={k: cover(v) for k, v in extra.items()}
    )
    return out


# --- worker processes -------------------------------------------------------------------------
_WORKER: dict = {}


def _init_worker(
    backgrounds_spec: str, seed: int, size: tuple[int, int], pipeline: str = "kit", scenario: str = "paper"
) -> None:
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
    out = {"python": platform.python_version()}
    for pkg in ("numpy", "pybullet", "qibullet", "pillow", "scikit-image", "scikit-learn"):
        with contextlib.suppress(md.PackageNotFoundError):
            out[pkg] = md.version(pkg)

    out["bodyimage_lite"] = __version__
    return out


def check_generation(
    n: int, backgrounds: str = "mixed", size=(60, 80), pipeline: str = "kit", scenario: str = "paper"
) -> None:
    """Refuse at once what :func:`generate_arrays` would refuse, making nothing: an unknown scenario,
    no simulator here, fewer than one sample, an unknown pipeline, a bad size, a background folder
    that is not there."""
    make_scenario(scenario)
    require_simulator("Generating a data set")
    if int(n) < 1:
        raise SettingError(f"the number of samples n must be at least 1; got {n}", "n")
    if pipeline not in PIPELINES:
        raise SettingError(f"pipeline must be one of {', '.join(PIPELINES)}; got {pipeline!r}", "pipeline")
    parse_size(size)
    make_backgrounds(backgrounds)  # in this process, on a bad folder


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
    check_generation(n, backgrounds, size, pipeline, scenario)  # before any worker starts
    kind = make_scenario(scenario)
    arm = kind.arm
    extra_names = _EXTRA_OBJECTS.get(scenario, [])
    size = parse_size(size)
    workers = max(1, min(int(workers or os.cpu_count() or 1), n))
    h, w = size
    out = {
        "motor": np.empty((n, arm.n_joints), np.float64),
        "images": np.empty((n, h, w, 3), np.uint8),
        "clean": np.empty((n, h, w, 3), np.uint8),
        "coverage": np.empty((n, h, w), np.float32),
    }
    out.update({f"{name}_coverage": np.empty((n, h, w), np.float32) for name in extra_names})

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


def generate_dataset(out, n: int, seed: int = 0, **options) -> Path:
    """Synthesize ``n`` samples and save them to ``out`` (.npz); nothing is left behind on failure.

    ``options``: as :func:`generate_arrays` (backgrounds, size, workers, progress).
    """
    out = _data_file(out)
    return save_dataset(generate_arrays(n, seed, **options), out)


def _data_file(out, setting: str | None = "out") -> Path:
    """``out`` as a Path, refused (before minutes of generating) unless a data set can be written
    there: a ``.npz`` file in a folder that exists or can be made, and that this user can write to."""
    out = Path(out)
    if out.suffix != ".npz":
        raise SettingError(f"the output must be a .npz file, e.g. data/pepper_train.npz; got {out}", setting)
    folder = next(p for p in (out.parent, *out.parent.parents) if p.exists())  # "." or "/" at the latest
    if not folder.is_dir() or not os.access(folder, os.W_OK):
        raise SettingError(
            f"cannot write the data set {out}: {folder} is not a folder you can write to; choose another place",
            setting,
        )
    return out


def ensure_dataset(path, n: int, seed: int, remake_stale: bool = False, **options) -> Dataset:
    """The data set at ``path`` if it holds ``n`` samples of ``seed`` made with these ``options``;
    otherwise it is generated there first (:func:`generate_dataset`; ``options`` as there).

    A file that holds something else (another size, seed, background source, pipeline or
    scenario, or a file that is not a data set) is an error saying what it holds, unless
    ``remake_stale``: then it is made again (the lessons' caches).
    """
    try:
        ds = check_dataset(path, n, seed, **options)
    except DatasetError:
        if not remake_stale:
            raise
        ds = None
    if ds is not None:
        return ds
    generate_dataset(path, n, seed, **options)
    return load_dataset(path)


def check_dataset(path, n: int, seed: int, **options) -> Dataset | None:
    """The data set at ``path`` when it is the one :func:`ensure_dataset` asks for (``n`` samples of
    ``seed`` made with ``options``); None when the file is missing and can be made there (the options,
    the simulator and the folder checked, nothing made); else a DatasetError saying what the file holds,
    or the SettingError that making it would end in, at once."""
    path = Path(path)
    if not path.exists():
        _data_file(path, setting=None)
        kw = {k: v for k, v in options.items() if k in ("backgrounds", "size", "pipeline", "scenario")}
        check_generation(n, **kw)
        return None
    try:
        ds = load_dataset(path)
        differs = _differences(ds, n, seed, options)
    except DatasetError as e:
        differs = [str(e)]
    if differs:
        raise DatasetError(
            f"{path} is not the data set asked for ({'; '.join(differs)}); move it away or use another data folder"
        )
    return ds


def _differences(ds: Dataset, n: int, seed: int, options: dict) -> list[str]:
    """What in ``ds`` differs from n samples of ``seed`` made with ``options``, in words."""
    want = {"seed": int(seed), "backgrounds": "mixed", "pipeline": "kit", "scenario": "paper"}
    want.update({k: str(v) for k, v in options.items() if k in ("backgrounds", "pipeline", "scenario")})
    out = [] if len(ds) == n else [f"it holds {len(ds)} samples, not {n}"]
    for key, value in want.items():
        have = ds.meta.get(key, "paper" if key == "scenario" else None)
        if have != value:
            out.append(f"its {key} is {have!r}, not {value!r}")
    params = make_scenario(want["scenario"]).params  # a set made with another geometry is stale
    if ds.meta.get("scenario_params", {}) != dict(params):
        out.append("it was made with other scenario settings")
    if "size" in options and tuple(ds.size) != parse_size(options["size"]):
        out.append(f"its size is {ds.size[0]}x{ds.size[1]}")
    return out
