"""The ceiling of the data: the best mask any predictor of the image from the motor state could give.

Under the L1 loss the best prediction of a component from the motor state is its median over the
backgrounds the world can show, and the error branch's best answer is the expected absolute error
around it, e* = E|x - median| (docs/losses.md). Both can be computed without a network: render a
posture once, composite it with K backgrounds drawn exactly as :func:`dataset.synthesize` draws them,
downsample as the kit does, and take the per-component median and mean absolute deviation over the K
images. Thresholding e* at T and scoring it like a model gives the mask match the data allow at that T;
the network's own score can only approach it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from bodyimage_lite import figures
from bodyimage_lite.backgrounds import make_backgrounds
from bodyimage_lite.config import ARM, PAPER_THRESHOLD, ArmConfig
from bodyimage_lite.dataset import PIPELINES, Dataset, sample_rng, synthesize
from bodyimage_lite.masks import body_mask, fully_covered
from bodyimage_lite.metrics import score_predictions
from bodyimage_lite.runs import write_json
from bodyimage_lite.scene import PepperScene


def dispersion(stack: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-component median and mean absolute deviation around it over axis 0.

    stack (K, ...) float in [0, 1] -> (median, e_star), each of the stack's other shape, float32.
    """
    stack = np.asarray(stack, np.float32)
    median = np.median(stack, axis=0)
    return median.astype(np.float32), np.abs(stack - median).mean(0).astype(np.float32)


class _RenderOnce:
    """A scene that renders each posture once: :func:`synthesize` then composites the same render
    with every background it draws (the arm is the same pixels whatever the background)."""

    def __init__(self, scene):
        self._scene, self._cached = scene, None
        self.robot_id = scene.robot_id

    def set_posture(self, motor) -> None:
        key = tuple(np.asarray(motor, np.float64).round(12))
        if self._cached is None or self._cached[0] != key:
            self._scene.set_posture(motor)
            self._cached = (key, self._scene.render_rgba())

    def render_rgba(self, light=None):
        return self._cached[1]

    def object_mask(self, seg, body_id):
        return self._scene.object_mask(seg, body_id)


def revisit(
    motor,
    k: int = 64,
    backgrounds: str = "mixed",
    pipeline: str = "kit",
    seed: int = 0,
    size=(60, 80),
    arm: ArmConfig = ARM,
    progress: bool = True,
) -> dict:
    """Revisit each posture K times: render it once, composite it with K backgrounds (drawn as
    :func:`dataset.synthesize` draws them), downsample, and take the statistics over the K images.

    motor (P, n_joints) rad. Returns {"ds": a :class:`Dataset` of the postures (the first composite as
    ``images``), "median", "e_star" (mean |x - median|), "variance" (the exact Var(s_i | m) over the
    backgrounds, Eq. 1)}: arrays (P, h, w, 3) float32 in image units [0, 1] (variance in their square).
    """
    if pipeline not in PIPELINES:
        raise ValueError(f"pipeline must be one of {', '.join(PIPELINES)}; got {pipeline!r}")
    if k < 2:
        raise ValueError(f"need at least 2 backgrounds a posture; got {k}")
    motor = arm.check_motor(motor).astype(np.float32)
    source = make_backgrounds(backgrounds)
    firsts, cleans, covers, medians, stars, variances = [], [], [], [], [], []
    with PepperScene(arm=arm) as real:
        scene = _RenderOnce(real)
        for p in tqdm(range(len(motor)), desc=f"{k} backgrounds a posture", disable=not progress):
            images = []
            for j in range(k):
                s = synthesize(scene, source, motor[p], sample_rng(seed, p * k + j), size, pipeline)
                images.append(s["image"][..., :3])
            stack = np.stack(images).astype(np.float32) / 255.0
            median, e_star = dispersion(stack)
            firsts.append(images[0])
            cleans.append(s["clean"][..., :3])
            covers.append(s["coverage"])
            medians.append(median)
            stars.append(e_star)
            variances.append(stack.var(0))
    meta = {"n": len(motor), "seed": seed, "backgrounds": backgrounds, "pipeline": pipeline, "k": k}
    meta["joint_names"] = list(arm.joint_names)
    ds = Dataset(motor, np.stack(firsts), np.stack(cleans), np.stack(covers), meta)
    return {"ds": ds, "median": np.stack(medians), "e_star": np.stack(stars), "variance": np.stack(variances)}


def ceiling_samples(n_postures: int = 100, seed: int = 0, arm: ArmConfig = ARM, **options):
    """:func:`revisit` at ``n_postures`` random postures drawn from ``seed`` (``options``: ``k``,
    ``backgrounds``, ``pipeline``, ``size``, ``progress``, as there): ``(ds, median, e_star)``."""
    if n_postures < 1:
        raise ValueError(f"need at least 1 posture; got {n_postures}")
    motor = arm.sample(np.random.default_rng(seed), n_postures)
    r = revisit(motor, seed=seed, arm=arm, **options)
    return r["ds"], r["median"], r["e_star"]


def ceiling_curve(ds: Dataset, median, e_star, thresholds, protocol: str = "kit") -> dict:
    """Mask match (and appearance) of the mask e* <= T against the ground truth, at each T.

    Returns {"threshold", "mean", "std", "appearance"} arrays: the same curve dict that
    :func:`figures.threshold_curve_figure` draws for a network.
    """
    rows = [score_predictions(median, e_star, float(t), ds, protocol) for t in thresholds]
    return {
        "threshold": np.asarray(thresholds, np.float64),
        "mean": np.array([r.mask_match.mean() for r in rows]),
        "std": np.array([r.mask_match.std() for r in rows]),
        "appearance": np.array([r.appearance_match.mean() for r in rows]),
    }


def predictable_world_map(ds: Dataset, e_star, threshold: float) -> np.ndarray:
    """Where the world is predictable: per pixel, the share of postures whose world component has
    e* <= T (any of R, G, B), among the postures where that pixel is world. (h, w) float, NaN where a
    pixel is never world."""
    world = ~ds.true_mask()
    below = body_mask(e_star, threshold).any(-1) & world
    n = world.sum(0)
    return np.where(n > 0, below.sum(0) / np.maximum(n, 1), np.nan)


# The thresholds the ceiling is tabled at: the paper's T, a low and a high one (docs/threshold.md).
TABLE_THRESHOLDS = (0.02, PAPER_THRESHOLD, 0.12)


def run_ceiling(
    out,
    n_postures: int = 100,
    k: int = 64,
    backgrounds: str = "mixed",
    pipeline: str = "kit",
    seed: int = 0,
    model_threshold: float | None = None,
    progress: bool = True,
) -> dict:
    """``bodyimage ceiling``: the samples, the curve for both protocols, the map; written into ``out``.

    Writes ``ceiling.json`` (the table and the curves) and ``ceiling.png`` (curve and maps).
    Returns the JSON's dict.
    """
    out = Path(out)
    ds, median, e_star = ceiling_samples(
        n_postures, seed, k=k, backgrounds=backgrounds, pipeline=pipeline, progress=progress
    )
    grid = np.round(np.linspace(0.0, 0.3, 61), 4)
    marks = {"paper": PAPER_THRESHOLD}
    if model_threshold is not None:
        marks["model's GMM"] = float(model_threshold)
    table_t = sorted({*TABLE_THRESHOLDS, *marks.values()})
    interior = fully_covered(ds.coverage)  # the pixels the arm covers wholly
    result = {
        "settings": {
            "postures": n_postures,
            "k": k,
            "backgrounds": backgrounds,
            "pipeline": pipeline,
            "seed": seed,
        },
        "marks": marks,
        "world_e_star_mean": float(e_star[~ds.true_mask()].mean()),
        "body_e_star_mean": float(e_star[interior].mean()) if interior.any() else None,
    }
    for protocol in ("kit", "authors"):
        curve = ceiling_curve(ds, median, e_star, grid, protocol)
        table = ceiling_curve(ds, median, e_star, table_t, protocol)
        result[protocol] = {
            "curve": {key: v.tolist() for key, v in curve.items()},
            "table": {f"{t:.3f}": float(m) for t, m in zip(table["threshold"], table["mean"])},
        }
        if protocol == "kit":
            kit_curve = curve
    # Where the world is predictable: at the model's T (or the paper's) and at 0.15, past the drop.
    map_ts = (marks.get("model's GMM", PAPER_THRESHOLD), 0.15)
    world_maps = {t: predictable_world_map(ds, e_star, t) for t in map_ts}
    result["world_predictable_share"] = {f"{t:.3f}": float(np.nanmean(m)) for t, m in world_maps.items()}
    out.mkdir(parents=True, exist_ok=True)
    fig = figures.ceiling_figure(kit_curve, marks, world_maps)
    figures.save_figure(fig, out / "ceiling.png")
    write_json(out / "ceiling.json", result)
    return result
