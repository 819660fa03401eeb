"""Where and why the masks fail: the analyses behind the README's and lesson 05's limits.

All take :class:`bodyimage_lite.metrics.Scores` (per-sample predictions, masks and measures).
"""

from __future__ import annotations

import numpy as np

from .metrics import Scores


def boundary_band(true_mask: np.ndarray, width: int = 1) -> np.ndarray:
    """Pixels within ``width`` pixels of the edge of the body, (N, h, w) bool (inside or outside)."""
    from scipy import ndimage

    m = np.asarray(true_mask, bool)
    st = np.zeros((1, 3, 3), bool)
    st[0] = ndimage.generate_binary_structure(2, 1)
    grown = ndimage.binary_dilation(m, st, iterations=width)
    shrunk = ndimage.binary_erosion(m, st, iterations=width, border_value=1)
    return grown & ~shrunk


def where_masks_fail(ev: Scores, width: int = 1) -> dict:
    """Where the wrong mask components are: on the body's edge, inside it, or out in the world.

    Returns fractions of all wrong components (pred != true, R, G, B counted separately):
    "edge" (within ``width`` px of the true boundary), "body_interior" (missed inside the body),
    "world" (extra, far from the body), and "edge_area": the share of all components that are
    edge, for comparison. Also the counts "missed" and "extra".
    """
    true3 = np.broadcast_to(ev.true_mask[..., None], ev.pred_mask.shape)
    wrong = ev.pred_mask != true3
    edge = np.broadcast_to(boundary_band(ev.true_mask, width)[..., None], wrong.shape)
    n = max(int(wrong.sum()), 1)
    return {
        "edge": float((wrong & edge).sum() / n),
        "body_interior": float((wrong & ~edge & true3).sum() / n),
        "world": float((wrong & ~edge & ~true3).sum() / n),
        "edge_area": float(edge.mean()),
        "missed": int((true3 & ~ev.pred_mask).sum()),
        "extra": int((~true3 & ev.pred_mask).sum()),
    }


def missed_body(ev: Scores, width: int = 1) -> dict:
    """Which body components the mask drops: the share of true body components (R, G, B counted
    apart) predicted world, over all of them, per channel, on the outline band (within ``width`` px
    of the boundary) and inside it. Floats in [0, 1]; NaN where there is no such component."""
    true3 = np.broadcast_to(ev.true_mask[..., None], ev.pred_mask.shape)
    missed = true3 & ~ev.pred_mask
    edge = np.broadcast_to(boundary_band(ev.true_mask, width)[..., None], true3.shape)

    def share(where) -> float:
        n = int((true3 & where).sum())
        return float((missed & where).sum() / n) if n else float("nan")

    out = {"all": share(np.ones_like(true3)), "edge": share(edge), "interior": share(~edge)}
    for c, name in enumerate("RGB"):
        channel = np.zeros(true3.shape, bool)
        channel[..., c] = True
        out[name] = share(channel)
    return out


def error_rate_map(ev: Scores) -> np.ndarray:
    """How often each pixel's mask is wrong over the test set (any channel), (h, w) float in [0, 1]."""
    true3 = np.broadcast_to(ev.true_mask[..., None], ev.pred_mask.shape)
    return (ev.pred_mask != true3).any(-1).mean(0)


def mask_match_by_arm_size(ev: Scores, bins=(0, 0.01, 0.05, 0.1, 0.2, 1.0)) -> list[dict]:
    """Mean mask match by the fraction of the image the arm covers: small arms are the hard cases.

    Rows {"from", "to", "n", "mask_match"} (mask_match NaN for an empty bin); samples with no
    arm at all are a row of their own (from = to = 0).
    """
    area = ev.true_mask.mean((1, 2))
    edges = [(0.0, 0.0, area == 0)] + [
        (lo, hi, (area > lo) & (area <= hi)) for lo, hi in zip(bins[:-1], bins[1:])
    ]
    return [
        {
            "from": lo,
            "to": hi,
            "n": int(sel.sum()),
            "mask_match": float(ev.mask_match[sel].mean()) if sel.any() else float("nan"),
        }
        for lo, hi, sel in edges
    ]


# --- lesson 05: agreement per pixel; lesson 06: a sweep scored against the true render ---------------

# Categories of :func:`pixel_agreement`, in the order of their codes 0-3.
AGREEMENT = ("right: world", "right: body", "missed", "extra")


def pixel_agreement(true_mask: np.ndarray, pred_mask: np.ndarray) -> np.ndarray:
    """Each pixel's agreement of the predicted and the true mask, (N, h, w) uint8 codes of :data:`AGREEMENT`.

    true_mask (N, h, w) bool; pred_mask (N, h, w, 3) bool (R, G, B components). 0: world, no
    component predicted; 1: body, all three predicted; 2 (missed): body, at least one component
    not predicted; 3 (extra): world, at least one component predicted.
    """
    true = np.asarray(true_mask, bool)
    pred = np.asarray(pred_mask, bool)
    code = np.zeros(true.shape, np.uint8)
    code[true & pred.all(-1)] = 1
    code[true & ~pred.all(-1)] = 2
    code[~true & pred.any(-1)] = 3
    return code


def sweep_against_truth(model, threshold: float, scene, motors, size=(60, 80)) -> dict:
    """Score the network's mask against the true render for each posture (a Fig. 7 sweep, say).

    ``motors`` (n, 4) radians; ``scene`` a :class:`bodyimage_lite.scene.PepperScene` (its 240x320
    render and segmentation); ``size`` (h, w) the network's output size. The ground truth is made
    as :func:`bodyimage_lite.dataset.synthesize` makes it: the segmentation's body mask
    area-averaged to ``size``, body where the coverage is >= 0.5. Returns a dict:

    - "motor" (n, 4) float64 rad; "iou" (n,) float (:func:`metrics.mask_match`, 1 where both are empty);
    - "pred_fraction" (n,): share of the R, G, B components predicted as body (e_hat <= T);
    - "true_fraction" (n,): share of the pixels that are body (the same share of components);
    - "pred_mask" (n, h, w, 3) bool, "true_mask" (n, h, w) bool, "s_hat" (n, h, w, 3) float32 in
      [0, 1], "clean" (n, h, w, 3) uint8 (the render area-averaged to ``size``).
    """
    from .config import ARM
    from .dataset import area_coverage, area_downsample
    from .inference import predict
    from .metrics import mask_match
    from .threshold import body_mask

    motor = ARM.check_motor(motors)
    s_hat, e_hat = predict(model, motor)
    if s_hat.shape[1:3] != tuple(size):
        raise ValueError(
            f"the model predicts {s_hat.shape[1]}x{s_hat.shape[2]} images, not {size[0]}x{size[1]}"
        )
    true, clean = [], []
    for m in motor:
        render, mask = scene.render(m)
        true.append(area_coverage(mask, size) >= 0.5)
        clean.append(area_downsample(render, size))
    true_mask, pred_mask = np.stack(true), body_mask(e_hat, threshold)
    return {
        "motor": motor,
        "iou": mask_match(pred_mask, true_mask),
        "pred_fraction": pred_mask.mean((1, 2, 3)),
        "true_fraction": true_mask.mean((1, 2)),
        "pred_mask": pred_mask,
        "true_mask": true_mask,
        "s_hat": s_hat,
        "clean": np.stack(clean),
    }


# --- lesson 01: a kNN-variance function at a few samples; lesson 02: a window on the arm's outline --


def local_knn_variance(knn_variance, motor, sensors, k: int, query, pool: int = 200, ranges=None):
    """Run a kNN conditional-variance function (``knn_variance(motor, sensors, k) -> (N, S)``, e.g. a
    student's) at the samples ``query`` only, each over the whole data set.

    For each query sample its ``pool`` nearest samples in normalised motor space (itself first) are
    found with :func:`bodyimage_lite.variance.knn_indices`; ``knn_variance`` is run on them alone and
    its first row kept. The query's k nearest neighbours among all N are among its ``pool`` nearest,
    so that row is the estimate over all N samples (for k <= pool), at the cost of a pool-sized problem.

    motor (N, d) in radians (normalised to [-1, 1] by ``ranges`` [(lo, hi), ...], else by the data's
    min/max, as ``variance.knn_conditional_variance`` does); sensors (N, ...) float, or uint8 images
    scaled to [0, 1]; query (Q,) indices. Returns (Q, ...) float32, in the sensors' unit squared.
    """
    from .variance import knn_indices, normalise_motor

    sensors = np.asarray(sensors)
    scale = np.float32(1 / 255 if sensors.dtype == np.uint8 else 1)
    pool = min(int(pool), len(sensors))
    if not 2 <= k <= pool:
        raise ValueError(f"k must be between 2 and pool ({pool}); got {k}")
    _, nearest = knn_indices(motor, pool, query, ranges)
    unit = normalise_motor(motor, ranges)
    rows = []
    for idx in nearest:
        block = sensors[idx].reshape(len(idx), -1).astype(np.float32) * scale
        rows.append(np.asarray(knn_variance(unit[idx], block, k), np.float32)[0])
    return np.stack(rows).reshape((len(nearest),) + sensors.shape[1:])


def outline_window(coverage, size=(15, 20)) -> tuple[int, int, int, int]:
    """A window (r0, r1, c0, c1) of ``size`` (h, w) pixels, inside the image, centred on the body's outline.

    coverage (H, W): the fraction of each pixel that is body (float in [0, 1]) or a bool mask. The
    outline is the pixels partly covered (0 < coverage < 1), or, where there are none (a 0/1 mask),
    the body pixels next to the world (:func:`boundary_band`). The centre is the outline pixel nearest
    to the outline's mean position; with no body at all, the image's centre.
    """
    cov = np.asarray(coverage, np.float32)
    big_h, big_w = cov.shape
    h, w = min(size[0], big_h), min(size[1], big_w)
    edge = (cov > 0) & (cov < 1)
    if not edge.any():
        body = cov >= 0.5
        edge = boundary_band(body[None])[0] & body
    if edge.any():
        pts = np.argwhere(edge)
        r, c = pts[np.argmin(((pts - pts.mean(0)) ** 2).sum(1))]
    else:
        r, c = big_h // 2, big_w // 2
    r0 = int(np.clip(r - h // 2, 0, big_h - h))
    c0 = int(np.clip(c - w // 2, 0, big_w - w))
    return r0, r0 + h, c0, c0 + w


# --- lessons 03 and 04: a run's errors mid-training, mask match against T, kNN absolute deviation ---


def run_errors(run, motor) -> np.ndarray:
    """The predicted errors e_hat of a run folder's latest weights at motor states (N, n_joints) rad.

    The weights are those of ``checkpoint.pt`` (written whenever ``training.train`` stops, also
    with ``until=``: the run can be looked at half-way and resumed), else of ``model.pt``; the
    network's size comes from the run's ``config.json``. Returns (N, h, w, 3) float32, >= 0.
    """
    from pathlib import Path

    import torch

    from .config import ModelConfig
    from .inference import predict
    from .model import BodyImageNet
    from .runs import load_model, read_json

    run = Path(run)
    ckpt = run / "checkpoint.pt"
    if ckpt.exists():
        record = read_json(run / "config.json") or {}
        if "model" not in record:
            raise ValueError(f"{run} has a checkpoint but no config.json with the model's settings")
        model = BodyImageNet(ModelConfig(**record["model"]))
        model.load_state_dict(torch.load(ckpt, map_location="cpu", weights_only=True)["model"])
    elif (run / "model.pt").exists():
        model, _ = load_model(run / "model.pt")
    else:
        raise FileNotFoundError(f"{run} holds neither checkpoint.pt nor model.pt: train into it first")
    return predict(model, motor)[1]


def mask_match_vs_threshold(e_hat, true_mask, thresholds) -> dict:
    """Mean and std of the mask match (IoU, :func:`bodyimage_lite.metrics.mask_match`) at each threshold.

    e_hat (N, h, w, 3) float predicted errors; true_mask (N, h, w) bool ground truth; thresholds
    (n_T,) float. It needs ground truth, so it is for insight only: T itself never comes from it.
    Returns {"threshold", "mean", "std"}, (n_T,) float arrays.
    """
    from .metrics import mask_match
    from .threshold import body_mask

    ts = np.asarray(thresholds, np.float64).ravel()
    scores = np.stack([mask_match(body_mask(e_hat, t), true_mask) for t in ts])  # (n_T, N)
    return {"threshold": ts, "mean": scores.mean(1), "std": scores.std(1)}


def knn_abs_deviation(motor, sensors, k: int, query=None, ranges=None, chunk_bytes: int = 64 * 2**20):
    """Lesson 01's kNN estimate in e_hat's units: the mean absolute deviation from the median over the
    k nearest samples in motor space (each sample its own first neighbour).

    An L1-trained e_hat tends to a conditional median absolute deviation, not a variance
    (docs/losses.md); this is the kNN counterpart, in the sensors' unit (uint8 images scaled to
    [0, 1]) like e_hat. motor (N, d) rad (normalised by ``ranges`` [(lo, hi), ...], else the data's
    min/max, as in :func:`bodyimage_lite.variance.knn_indices`); sensors (N, ...); query (Q,) indices
    (default all). Returns (Q, ...) float32.
    """
    from .variance import knn_indices

    sensors = np.asarray(sensors)
    if len(sensors) != len(motor):
        raise ValueError(f"motor has {len(motor)} samples but sensors has {len(sensors)}")
    scale = np.float32(1 / 255 if sensors.dtype == np.uint8 else 1)
    _, idx = knn_indices(motor, k, query, ranges)
    flat = sensors.reshape(len(sensors), -1)
    out = np.empty((len(idx), flat.shape[1]), np.float32)
    rows = max(1, int(chunk_bytes // max(k * flat.shape[1] * 4, 1)))
    for start in range(0, len(idx), rows):
        block = flat[idx[start : start + rows]].astype(np.float32) * scale  # (rows, k, C)
        out[start : start + rows] = np.abs(block - np.median(block, axis=1, keepdims=True)).mean(1)
    return out.reshape((len(idx),) + sensors.shape[1:])


def object_in_mask(pred_mask: np.ndarray, object_coverage: np.ndarray, min_coverage: float = 0.5) -> dict:
    """How much of a scenario's object (a held tool, a distractor) the body mask takes.

    pred_mask (N, h, w, 3) bool (e_hat <= T); object_coverage (N, h, w) float in [0, 1], the
    object's share of each pixel (``Dataset.extra_coverage[name]``). Components count separately,
    as in the mask match. Returns {"share": the fraction of all the object's components predicted
    body, "per_sample": (N,) that fraction per sample (NaN where the object is not in view),
    "n_components": how many object components there were}.
    """
    obj = np.broadcast_to((np.asarray(object_coverage) >= min_coverage)[..., None], pred_mask.shape)
    inside = (obj & pred_mask).sum((1, 2, 3))
    total = obj.sum((1, 2, 3))
    with np.errstate(invalid="ignore", divide="ignore"):
        per_sample = np.where(total > 0, inside / np.maximum(total, 1), np.nan)
    return {
        "share": float(inside.sum() / max(int(total.sum()), 1)),
        "per_sample": per_sample,
        "n_components": int(total.sum()),
    }
